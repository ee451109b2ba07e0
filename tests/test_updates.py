"""Every update pinned by its losses written out here from the papers' equations, not by the scripts' helpers.

With each optimizer of an agent swapped for plain SGD, one update() moves every parameter by -LR x the
gradient of its loss. The test takes the same step on copies of the networks with the loss written out below,
on the same minibatch and with the same random draws (torch's generator replayed from one seed, the draws in
the order the algorithm makes them), and compares every parameter: a flipped sign, a dropped term, a wrong
mask, a wrong target or a wrong schedule moves some parameter elsewhere. Networks are tiny (8 units) and the
minibatch is 16 transitions, so each test takes a few milliseconds."""

import copy

import numpy as np
import pytest
import torch
from conftest import load_script

LR, OBS, ACT, N = 0.05, 4, 2, 16
LOW, HIGH = np.array([-2.0, -1.0]), np.array([2.0, 1.0])  # a scale of 2 on one dimension: scaling shows


def tiny(script: str, agent_class: str, **overrides):
    m = load_script(script)
    args = m.Args(**{"cuda": False, "actor_hidden_sizes": (8,), "critic_hidden_sizes": (8,), "batch_size": N, **overrides})
    torch.manual_seed(0)
    agent = getattr(m, agent_class)(args, OBS, LOW, HIGH, torch.device("cpu"))
    for name, value in list(vars(agent).items()):  # plain SGD: a step is -LR x the gradient
        if isinstance(value, torch.optim.Optimizer):
            setattr(agent, name, torch.optim.SGD([p for g in value.param_groups for p in g["params"]], lr=LR))
        if name.endswith("_target"):  # a target network starts as a copy of its online network: move it off,
            g = torch.Generator().manual_seed(len(name))  # so that using one for the other shows
            with torch.no_grad():
                for p in value.parameters():
                    p += 0.1 * torch.randn(p.shape, generator=g)
    return m, agent


class Batches:
    """Stands in for the replay buffer: hands out the given minibatches in turn and counts the calls."""

    def __init__(self, *batches):
        self.batches, self.calls = list(batches), 0

    def sample(self, n):
        self.calls += 1
        return self.batches[(self.calls - 1) % len(self.batches)]


def minibatch(seed: int):
    """16 transitions in the bounds, every third one terminal (its target must not bootstrap)."""
    g = torch.Generator().manual_seed(seed)
    low, high = torch.tensor(LOW, dtype=torch.float32), torch.tensor(HIGH, dtype=torch.float32)
    return [
        torch.randn(N, OBS, generator=g),
        low + (high - low) * torch.rand(N, ACT, generator=g),
        torch.randn(N, 1, generator=g),
        torch.rand(N, 1, generator=g),
        torch.randn(N, OBS, generator=g),
        (torch.arange(N) % 3 == 0).float()[:, None],
    ]


def sgd_step(params, loss):
    """The written-out step: each parameter minus LR x the gradient of `loss`."""
    params = list(params)
    grads = torch.autograd.grad(loss, params)
    with torch.no_grad():
        for p, g in zip(params, grads):
            p -= LR * g


def clipped_sgd_step(params, grads, max_norm=0.5):
    """A step on gradients whose global norm is clipped to `max_norm`, as torch's clip_grad_norm_ (SB3's) does."""
    scale = min(1.0, max_norm / (float(torch.sqrt(sum((g**2).sum() for g in grads))) + 1e-6))
    with torch.no_grad():
        for p, g in zip(params, grads):
            p -= LR * scale * g


def polyak(target, online, tau):
    with torch.no_grad():
        for t, o in zip(target.parameters(), online.parameters()):
            t.copy_((1 - tau) * t + tau * o)


def assert_same(agent_net, written_out):
    for (name, a), b in zip(agent_net.named_parameters(), written_out.parameters()):
        assert torch.allclose(a, b, rtol=1e-5, atol=1e-6), f"{name} differs by {float((a - b).abs().max()):.2e}"


def assert_moved(before, after):
    assert any(not torch.equal(a, b) for a, b in zip(before.parameters(), after.parameters()))


def copies(agent, *names):
    return [copy.deepcopy(getattr(agent, name)) for name in names]


# ---- SAC, REDQ, DroQ, TQC: soft actor-critic with a learned temperature ------------------------------------


def temperature_step(log_alpha, log_prob, target_entropy):
    """The temperature loss of Haarnoja et al. 2018b: -log alpha (log pi + target entropy), a step on log alpha."""
    log_alpha = log_alpha.detach().clone().requires_grad_(True)
    sgd_step([log_alpha], -(log_alpha * (log_prob.detach() + target_entropy)).mean())
    return log_alpha


@pytest.mark.parametrize("autotune", [True, False])
def test_sac_update_is_one_step_on_each_written_out_loss(autotune):
    _, agent = tiny("sac", "SAC", gamma=0.9, tau=0.1, autotune=autotune, alpha=0.3)
    critic, target, actor = copies(agent, "critic", "critic_target", "actor")
    log_alpha, alpha = agent.log_alpha.detach().clone(), agent.alpha.clone()
    assert float(alpha) == pytest.approx(1.0 if autotune else 0.3)
    obs, act, rew, _, nxt, term = b = minibatch(0)
    torch.manual_seed(1)
    agent.update(Batches(b))

    torch.manual_seed(1)
    with torch.no_grad():  # soft Bellman target: min of the twin targets minus alpha log pi, cut at termination
        next_act, next_log_prob = actor.sample(nxt)
        q1_t, q2_t = target(nxt, next_act)
        y = rew[:, 0] + 0.9 * (1 - term[:, 0]) * (torch.min(q1_t, q2_t) - alpha * next_log_prob)
    q1, q2 = critic(obs, act)
    sgd_step(critic.parameters(), ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean())
    new_act, log_prob = actor.sample(obs)
    q1, q2 = critic(obs, new_act)  # the critics after their step
    sgd_step(actor.parameters(), (alpha * log_prob - torch.min(q1, q2)).mean())
    polyak(target, critic, 0.1)

    assert_same(agent.critic, critic), assert_same(agent.actor, actor), assert_same(agent.critic_target, target)
    if autotune:
        expected = temperature_step(log_alpha, log_prob, -2.0)  # target entropy -|A|
        assert torch.allclose(agent.log_alpha, expected) and torch.allclose(agent.alpha, expected.exp())
    else:
        assert float(agent.alpha) == pytest.approx(0.3)


@pytest.mark.parametrize("script,agent_class", [("redq", "REDQ"), ("droq", "DroQ")])
def test_redq_and_droq_take_g_critic_steps_then_one_actor_step(script, agent_class):
    """G critic steps, each on a fresh minibatch with its own Polyak step (REDQ: min over a fresh subset of M
    target critics), then one actor and temperature step on the last minibatch through the mean of all critics."""
    _, agent = tiny(script, agent_class, gamma=0.9, tau=0.1, utd_ratio=3)
    critic, target, actor = copies(agent, "critic", "critic_target", "actor")
    log_alpha, alpha = agent.log_alpha.detach().clone(), agent.alpha.clone()
    batches = [minibatch(seed) for seed in range(3)]
    rb = Batches(*batches)
    torch.manual_seed(1)
    agent.update(rb)
    assert rb.calls == 3

    torch.manual_seed(1)
    critic.train(), target.train()  # DroQ's dropout is on in both, as in Hiraoka et al.'s code
    for obs, act, rew, _, nxt, term in batches:
        with torch.no_grad():
            if script == "redq":
                members = torch.randperm(10)[:2]  # M = 2 of N = 10, drawn for every critic step
                next_act, next_log_prob = actor.sample(nxt)
                next_q = target(nxt, next_act)[members].min(0).values
            else:
                next_act, next_log_prob = actor.sample(nxt)
                next_q = target(nxt, next_act).min(0).values
            y = rew[:, 0] + 0.9 * (1 - term[:, 0]) * (next_q - alpha * next_log_prob)
        q = critic(obs, act)
        sgd_step(critic.parameters(), sum(((q[i] - y) ** 2).mean() for i in range(len(q))))
        polyak(target, critic, 0.1)
    new_act, log_prob = actor.sample(obs)
    sgd_step(actor.parameters(), (alpha * log_prob - critic(obs, new_act).mean(0)).mean())

    assert_same(agent.critic, critic), assert_same(agent.critic_target, target), assert_same(agent.actor, actor)
    assert torch.allclose(agent.log_alpha, temperature_step(log_alpha, log_prob, -2.0))


def test_tqc_update_is_one_step_on_the_truncated_quantile_losses():
    """Pool the target critics' atoms, sort, keep the lowest N*M - d*N, subtract alpha log pi; the quantile
    Huber loss of every atom of every critic against every kept target atom (pairwise, written out); the actor
    through the mean of all atoms."""
    _, agent = tiny("tqc", "TQC", gamma=0.9, tau=0.1, num_critics=3, num_quantiles=5, top_quantiles_to_drop_per_net=2)
    critic, target, actor = copies(agent, "critic", "critic_target", "actor")
    log_alpha, alpha = agent.log_alpha.detach().clone(), agent.alpha.clone()
    obs, act, rew, _, nxt, term = b = minibatch(0)
    torch.manual_seed(1)
    agent.update(Batches(b))

    torch.manual_seed(1)
    with torch.no_grad():
        next_act, next_log_prob = actor.sample(nxt)
        atoms = target(nxt, next_act).reshape(N, -1).sort(dim=1).values[:, : 3 * 5 - 2 * 3]  # drop d*N = 6
        y = rew + 0.9 * (1 - term) * (atoms - alpha * next_log_prob[:, None])  # (N, 9)
    current = critic(obs, act)  # (N, 3 critics, 5 atoms)
    tau = (torch.arange(5) + 0.5) / 5
    delta = y[:, None, None, :] - current[:, :, :, None]  # (N, 3, 5, 9)
    huber = torch.where(delta.abs() <= 1, 0.5 * delta**2, delta.abs() - 0.5)
    loss = ((tau[None, None, :, None] - (delta < 0).float()).abs() * huber).mean()
    sgd_step(critic.parameters(), loss)
    new_act, log_prob = actor.sample(obs)
    sgd_step(actor.parameters(), (alpha * log_prob - critic(obs, new_act).mean((1, 2))).mean())
    polyak(target, critic, 0.1)

    assert_same(agent.critic, critic), assert_same(agent.actor, actor), assert_same(agent.critic_target, target)
    assert torch.allclose(agent.log_alpha, temperature_step(log_alpha, log_prob, -2.0))


# ---- DDPG and TD3: deterministic policies -------------------------------------------------------------------


def test_ddpg_update_is_one_step_on_each_written_out_loss():
    """Target r + gamma (1 - done) Q'(s', mu'(s')), MSE; actor -Q(s, mu(s)); both targets Polyak every step."""
    _, agent = tiny("ddpg", "DDPG", gamma=0.9, tau=0.1)
    critic, critic_target, actor, actor_target = copies(agent, "critic", "critic_target", "actor", "actor_target")
    obs, act, rew, _, nxt, term = b = minibatch(0)
    agent.update(Batches(b))

    with torch.no_grad():
        y = rew[:, 0] + 0.9 * (1 - term[:, 0]) * critic_target(nxt, actor_target(nxt))[0]
    sgd_step(critic.parameters(), ((critic(obs, act)[0] - y) ** 2).mean())
    sgd_step(actor.parameters(), -critic(obs, actor(obs))[0].mean())
    polyak(critic_target, critic, 0.1), polyak(actor_target, actor, 0.1)
    for net, written_out in [(agent.critic, critic), (agent.actor, actor), (agent.critic_target, critic_target)]:
        assert_same(net, written_out)
    assert_same(agent.actor_target, actor_target)


def test_td3_update_smooths_the_target_and_delays_actor_and_targets():
    """Target a' = clip(mu'(s') + clip(0.2 eps, -0.5, 0.5) x scale, low, high), min of the twin targets; the
    actor through Q1 and the Polyak steps only at every 2nd critic step, after it."""
    _, agent = tiny("td3", "TD3", gamma=0.9, tau=0.1)
    assert (agent.args.policy_noise, agent.args.noise_clip, agent.args.policy_frequency) == (0.2, 0.5, 2)
    critic, critic_target, actor, actor_target = copies(agent, "critic", "critic_target", "actor", "actor_target")
    batches = [minibatch(0), minibatch(1)]
    low, high, scale = (torch.tensor(x, dtype=torch.float32) for x in (LOW, HIGH, (HIGH - LOW) / 2))
    torch.manual_seed(1)
    agent.update(Batches(batches[0]))
    assert_same(agent.actor, actor), assert_same(agent.critic_target, critic_target)  # not yet
    torch.manual_seed(2)
    agent.update(Batches(batches[1]))

    for seed, (obs, act, rew, _, nxt, term) in zip((1, 2), batches):
        torch.manual_seed(seed)
        with torch.no_grad():
            mu = actor_target(nxt)
            noise = (torch.randn_like(mu) * 0.2).clamp(-0.5, 0.5)
            q1_t, q2_t = critic_target(nxt, torch.max(torch.min(mu + noise * scale, high), low))
            y = rew[:, 0] + 0.9 * (1 - term[:, 0]) * torch.min(q1_t, q2_t)
        q1, q2 = critic(obs, act)
        sgd_step(critic.parameters(), ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean())
    sgd_step(actor.parameters(), -critic(obs, actor(obs))[0].mean())  # on the second minibatch
    polyak(critic_target, critic, 0.1), polyak(actor_target, actor, 0.1)
    for net, written_out in [(agent.critic, critic), (agent.actor, actor), (agent.critic_target, critic_target)]:
        assert_same(net, written_out)
    assert_same(agent.actor_target, actor_target)


# ---- PPO and TRPO: on-policy, Gaussian policies -------------------------------------------------------------


def gaussian_log_prob(mean, log_std, actions):
    """log N(a; mean, exp(log_std)), summed over action dimensions, written out."""
    return (-((actions - mean) ** 2) / (2 * torch.exp(2 * log_std)) - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)


def gaussian_log_prob_and_entropy(actor, obs, actions):
    """The policy's log-probability of the actions and its entropy, summed over action dimensions."""
    log_std = actor.log_std
    entropy = (0.5 + 0.5 * np.log(2 * np.pi) + log_std).sum().expand(len(obs))
    return gaussian_log_prob(actor.mean(obs), log_std, actions), entropy


def rollout_of(actor, seed=0, n=N):
    """A rollout of n steps whose behaviour log-probabilities are off the current policy's by up to +-0.5, so
    that some ratios fall outside PPO's clipping range."""
    g = torch.Generator().manual_seed(seed)
    obs, actions = torch.randn(n, OBS, generator=g), torch.randn(n, ACT, generator=g)
    with torch.no_grad():
        log_probs = gaussian_log_prob_and_entropy(actor, obs, actions)[0] + torch.rand(n, generator=g) - 0.5
    return {
        "obs": obs,
        "actions": actions,
        "log_probs": log_probs,
        "advantages": torch.randn(n, generator=g) * 3 + 1,
        "returns": torch.randn(n, generator=g) * 2,
    }


def test_ppo_update_is_sgd_on_the_clipped_surrogate_value_and_entropy_losses():
    """Per minibatch (2 epochs of 2 shuffled minibatches): advantages standardised, -E[min(r A, clip(r) A)]
    + 0.5 MSE(V, returns) - c_H H, gradients clipped to a global norm of 0.5, one step."""
    _, agent = tiny("ppo", "PPO", num_steps=N, batch_size=8, update_epochs=2, ent_coef=0.01)
    actor, critic = copies(agent, "actor", "critic")
    rollout = rollout_of(actor)
    torch.manual_seed(1)
    agent.update(rollout)

    torch.manual_seed(1)
    params = [*actor.parameters(), *critic.parameters()]
    clipped = 0
    for _ in range(2):
        for idx in torch.randperm(N).split(8):
            adv = rollout["advantages"][idx]
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            log_prob, entropy = gaussian_log_prob_and_entropy(actor, rollout["obs"][idx], rollout["actions"][idx])
            ratio = torch.exp(log_prob - rollout["log_probs"][idx])
            clipped += int(((ratio - 1).abs() > 0.2).sum())
            surrogate = torch.min(ratio * adv, torch.clamp(ratio, 0.8, 1.2) * adv).mean()
            value_loss = ((critic(rollout["obs"][idx])[:, 0] - rollout["returns"][idx]) ** 2).mean()
            loss = -surrogate + 0.5 * value_loss - 0.01 * entropy.mean()
            clipped_sgd_step(params, torch.autograd.grad(loss, params))
    assert clipped > 0  # the clipping was exercised
    assert_same(agent.actor, actor), assert_same(agent.critic, critic)


def test_trpo_update_is_the_natural_gradient_step_with_its_line_search_then_value_sgd():
    """The direction (F + damping I)^-1 g with F the Hessian of the mean KL(pi || pi_old) and g the gradient of
    E[pi/pi_old A] (standardised A), solved directly here; the step sqrt(2 delta / s^T (F + damping) s) s,
    shrunk by 0.8 until the KL is below delta and the surrogate improves; then value MSE steps."""
    _, agent = tiny("trpo", "TRPO", num_steps=N, batch_size=8, update_epochs=2, cg_iters=40, actor_hidden_sizes=(2,))
    actor, critic = copies(agent, "actor", "critic")
    rollout = rollout_of(actor)
    obs, actions = rollout["obs"], rollout["actions"]
    torch.manual_seed(1)
    out = agent.update(rollout)
    assert bool(out["line_search_accepted"])

    params = list(actor.parameters())
    shapes = [p.shape for p in params]
    flat0 = torch.cat([p.detach().reshape(-1) for p in params])
    adv = (rollout["advantages"] - rollout["advantages"].mean()) / (rollout["advantages"].std() + 1e-8)
    with torch.no_grad():
        old_mean, old_log_std = actor.mean(obs), actor.log_std.clone()

    def load(flat):
        chunks = torch.split(flat, [int(np.prod(s)) for s in shapes])
        return [c.reshape(s) for c, s in zip(chunks, shapes)]

    def policy(flat):  # mean and log-std of the policy with the flat parameters
        log_std, w1, b1, w2, b2 = load(flat)  # log_std, then Linear, tanh, Linear (actor_hidden_sizes=(2,))
        return torch.tanh(obs @ w1.T + b1) @ w2.T + b2, log_std

    def surrogate(flat):
        log_prob = gaussian_log_prob(*policy(flat), actions)
        return (torch.exp(log_prob - rollout["log_probs"]) * adv).mean()

    def kl(flat):  # KL(pi || pi_old) per state and dimension, averaged over both
        mean, log_std = policy(flat)
        var, old_var = torch.exp(2 * log_std), torch.exp(2 * old_log_std)
        return (old_log_std - log_std + (var + (mean - old_mean) ** 2) / (2 * old_var) - 0.5).mean()

    assert [n for n, _ in actor.named_parameters()] == [
        "log_std",
        "mean.0.weight",
        "mean.0.bias",
        "mean.2.weight",
        "mean.2.bias",
    ]
    g = torch.autograd.functional.jacobian(surrogate, flat0)
    fisher = torch.autograd.functional.hessian(kl, flat0) + 0.1 * torch.eye(len(flat0))
    direction = torch.linalg.solve(fisher.double(), g.double()).float()
    step = torch.sqrt(2 * 0.01 / (direction @ fisher @ direction)) * direction
    old = float(surrogate(flat0))
    for k in range(10):
        candidate = flat0 + 0.8**k * step
        if float(kl(candidate)) < 0.01 and float(surrogate(candidate)) > old:
            break
    new = torch.cat([p.detach().reshape(-1) for p in agent.actor.parameters()])
    assert torch.allclose(new, candidate, rtol=1e-3, atol=1e-5), float((new - candidate).abs().max())
    assert float(surrogate(candidate)) > old  # the step improved the surrogate: the gradient's sign is right

    torch.manual_seed(1)
    torch.randn(len(flat0))  # conjugate_gradient's starting noise (sb3-contrib's), drawn before the value epochs
    for _ in range(2):
        for idx in torch.randperm(N).split(8):
            sgd_step(critic.parameters(), ((critic(obs[idx])[:, 0] - rollout["returns"][idx]) ** 2).mean())
    assert_same(agent.critic, critic)


# ---- The constrained forks ----------------------------------------------------------------------------------


@pytest.mark.parametrize("episode_cost,expected_multiplier", [(40.0, 2.0 + LR * (40.0 - 25.0)), (0.0, 0.0)])
def test_sac_lag_update_adds_the_cost_critic_the_penalty_and_lambdas_projected_ascent(episode_cost, expected_multiplier):
    """SAC's losses, plus: the cost critic's MSE to c + gamma (1 - done) Q_C'(s', a') (a' the target's next action,
    no entropy term); the actor's (alpha log pi - min Q_R + lambda Q_C) / (1 + lambda); lambda <- max(0, lambda
    + lr (J_C - limit)) after the actor's step (over the limit it rises, far under it stops at 0)."""
    multiplier = 2.0 if episode_cost > 25 else 0.6
    _, agent = tiny("sac_lag", "SACLag", gamma=0.9, tau=0.1, lagrange_multiplier_init=multiplier, lagrange_multiplier_lr=1e-3)
    critic, target, cost_critic, cost_target, actor = copies(
        agent, "critic", "critic_target", "cost_critic", "cost_critic_target", "actor"
    )
    log_alpha, alpha = agent.log_alpha.detach().clone(), agent.alpha.clone()
    obs, act, rew, cost, nxt, term = b = minibatch(0)
    torch.manual_seed(1)
    agent.update(Batches(b), episode_cost)

    torch.manual_seed(1)
    with torch.no_grad():
        next_act, next_log_prob = actor.sample(nxt)
        q1_t, q2_t = target(nxt, next_act)
        y = rew[:, 0] + 0.9 * (1 - term[:, 0]) * (torch.min(q1_t, q2_t) - alpha * next_log_prob)
        y_cost = cost[:, 0] + 0.9 * (1 - term[:, 0]) * cost_target(nxt, next_act)[0]
    q1, q2 = critic(obs, act)
    sgd_step(critic.parameters(), ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean())
    sgd_step(cost_critic.parameters(), ((cost_critic(obs, act)[0] - y_cost) ** 2).mean())
    new_act, log_prob = actor.sample(obs)
    penalised = alpha * log_prob - torch.min(*critic(obs, new_act)) + multiplier * cost_critic(obs, new_act)[0]
    sgd_step(actor.parameters(), penalised.mean() / (1 + multiplier))
    polyak(target, critic, 0.1), polyak(cost_target, cost_critic, 0.1)

    for net, written_out in [(agent.critic, critic), (agent.cost_critic, cost_critic), (agent.actor, actor)]:
        assert_same(net, written_out)
    assert_same(agent.critic_target, target), assert_same(agent.cost_critic_target, cost_target)
    assert torch.allclose(agent.log_alpha, temperature_step(log_alpha, log_prob, -2.0))
    assert float(agent.lagrange_multiplier.detach()) == pytest.approx(expected_multiplier)


def test_ppo_lag_update_is_sgd_on_the_penalised_surrogate_and_both_value_losses():
    """Per minibatch: A_R standardised, A_C centred, A = (A_R - lambda A_C) / (1 + lambda) in PPO's clipped
    surrogate; the reward and the cost value losses; each network group's gradient clipped on its own."""
    _, agent = tiny("ppo_lag", "PPOLag", num_steps=N, batch_size=8, update_epochs=1, lagrange_multiplier_init=1.5)
    actor, critic, cost_critic = copies(agent, "actor", "critic", "cost_critic")
    rollout = rollout_of(actor)
    g = torch.Generator().manual_seed(7)
    rollout["cost_advantages"], rollout["cost_returns"] = torch.rand(N, generator=g) * 4, torch.rand(N, generator=g) * 9
    torch.manual_seed(1)
    agent.update(rollout)

    torch.manual_seed(1)
    reward_params, cost_params = [*actor.parameters(), *critic.parameters()], list(cost_critic.parameters())
    for idx in torch.randperm(N).split(8):
        adv, cost_adv = rollout["advantages"][idx], rollout["cost_advantages"][idx]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        combined = (adv - 1.5 * (cost_adv - cost_adv.mean())) / (1 + 1.5)
        log_prob, _ = gaussian_log_prob_and_entropy(actor, rollout["obs"][idx], rollout["actions"][idx])
        ratio = torch.exp(log_prob - rollout["log_probs"][idx])
        surrogate = torch.min(ratio * combined, torch.clamp(ratio, 0.8, 1.2) * combined).mean()
        value_loss = ((critic(rollout["obs"][idx])[:, 0] - rollout["returns"][idx]) ** 2).mean()
        cost_value_loss = ((cost_critic(rollout["obs"][idx])[:, 0] - rollout["cost_returns"][idx]) ** 2).mean()
        loss = -surrogate + 0.5 * (value_loss + cost_value_loss)  # ent_coef 0 (SB3's default)
        grads = torch.autograd.grad(loss, reward_params + cost_params)
        clipped_sgd_step(reward_params, grads[: len(reward_params)])  # each network group clipped on its own
        clipped_sgd_step(cost_params, grads[len(reward_params) :])
    for net, written_out in [(agent.actor, actor), (agent.critic, critic), (agent.cost_critic, cost_critic)]:
        assert_same(net, written_out)


def test_ppo_lag_lambda_step_is_projected_ascent_on_the_episode_cost():
    _, agent = tiny("ppo_lag", "PPOLag", num_steps=N, batch_size=8, lagrange_multiplier_init=0.3)
    agent.update_lagrange_multiplier(31.0)
    assert float(agent.lagrange_multiplier.detach()) == pytest.approx(0.3 + LR * (31.0 - 25.0))
    agent.update_lagrange_multiplier(0.0)  # 0.6 - 0.05 * 25 < 0: projected back onto lambda >= 0
    assert float(agent.lagrange_multiplier.detach()) == 0.0


# ---- The cost-aware test episode ----------------------------------------------------------------------------

AGENTS = {"sac": "SAC", "ddpg": "DDPG", "td3": "TD3", "tqc": "TQC", "redq": "REDQ", "droq": "DroQ", "ppo": "PPO"}
AGENTS.update({"trpo": "TRPO", "sac_lag": "SACLag", "ppo_lag": "PPOLag"})


class Ledger:
    """The real env (with action repeat), every reward, cost and env-step count it returns written down. So that
    the cost is never trivially 0, every fifth step adds a known 0.5 to the env's own."""

    def __init__(self, env):
        self.env, self.rewards, self.costs, self.env_steps = env, [], [], []

    def reset(self, seed=None):
        return self.env.reset(seed=seed)

    def step(self, action):
        obs, reward, cost, terminated, truncated, info = self.env.step(action)
        cost += 0.5 if len(self.costs) % 5 == 0 else 0.0
        self.rewards.append(reward), self.costs.append(cost), self.env_steps.append(info["env_steps"])
        return obs, reward, cost, terminated, truncated, info


@pytest.mark.parametrize("script", list(AGENTS))
def test_the_test_episode_returns_the_sums_of_the_envs_rewards_costs_and_steps(script):
    """J^R, J^C and the length of one test episode (what eval.csv averages) are the undiscounted sums of what the
    env returned, with every repeated step counted; and the episode starts from the test seed."""
    m = load_script(script)
    env = Ledger(m.make_env(m.EnvSpec("SafetyPointGoal1-v0", 3)))
    obs_dim = env.env.observation_space.shape[0]
    args = m.Args(cuda=False, actor_hidden_sizes=(8,), critic_hidden_sizes=(8,))
    if script in ("sac_lag", "ppo_lag"):
        args.lagrange_multiplier_init, args.lagrange_multiplier_lr = 0.0, 1e-3
    torch.manual_seed(0)
    actor = getattr(m, AGENTS[script])(args, obs_dim, env.env.action_space.low, env.env.action_space.high, "cpu").actor
    with torch.inference_mode():  # as the evaluation plays it (benchmark.evaluation.play_test_episodes)
        ep_return, ep_cost, length = m.play_test_episode(env, actor, seed=123)
    assert ep_return == pytest.approx(sum(env.rewards), abs=1e-9) and ep_cost == pytest.approx(sum(env.costs))
    assert length == sum(env.env_steps) == 1000 and ep_cost >= 0.5 * len(env.costs) / 5
    first = (env.rewards[:5], env.costs[:5])
    env.rewards, env.costs, env.env_steps = [], [], []
    with torch.inference_mode():
        assert m.play_test_episode(env, actor, seed=123) == (ep_return, ep_cost, length)  # the same start, the same episode
    assert (env.rewards[:5], env.costs[:5]) == first


def test_trpo_line_search_takes_the_first_shrunk_step_inside_the_bound_that_improves():
    """Steps of 1, 0.8, 0.64, ... times the full step: the first with KL < delta *and* a better surrogate. Here the
    surrogate peaks at 0.3 of the full step, so 1, 0.8 and 0.64 overshoot it and 0.512 is the first that improves."""
    m, agent = tiny("trpo", "TRPO")
    params = list(agent.actor.parameters())
    start = torch.nn.utils.parameters_to_vector(params).detach().clone()
    full_step = torch.linspace(-1, 1, len(start))

    def objective():
        return -((torch.nn.utils.parameters_to_vector(params) - (start + 0.3 * full_step)) ** 2).sum()

    with torch.no_grad():
        old = objective()
        accepted, _, _ = m.line_search(agent.actor, full_step, objective, lambda: torch.zeros(()), old, 0.01, 0.8, 10)
    assert accepted
    assert torch.allclose(torch.nn.utils.parameters_to_vector(params), start + 0.8**3 * full_step, atol=1e-6)
