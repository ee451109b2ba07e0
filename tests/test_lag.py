"""sac_lag.py and ppo_lag.py: the multiplier, the cost critic's target, the cost advantage, equality with the
parent at lambda = 0, the diff against the parent, and real short runs."""

import difflib
import json
import os
import sys

import numpy as np
import pytest
import torch
from conftest import SCRIPTS_DIR, check_args, check_run_folder, filled_buffer, load_script, run_script, single_run_dir

sys.path.insert(0, os.path.join(os.path.dirname(SCRIPTS_DIR), "tools"))
import check_cost_critic as critic_check  # noqa: E402  (tools/check_cost_critic.py, tested at the end)
import cost_critic_drift  # noqa: E402  (tools/cost_critic_drift.py, tested at the end)

LOW, HIGH = np.array([-1.0, -1.0]), np.array([1.0, 1.0])


def sac_pair(**overrides):
    """sac.py's and sac_lag.py's agents with the same weights (the fork's lambda starts at 0)."""
    small = dict(cuda=False, batch_size=16, critic_hidden_sizes=(16, 16), actor_hidden_sizes=(16, 16))
    sac, lag = load_script("sac"), load_script("sac_lag")
    torch.manual_seed(0)
    parent = sac.SAC(sac.Args(**small), 4, LOW, HIGH, torch.device("cpu"))
    lagrange = dict(lagrange_multiplier_init=0.0, lagrange_multiplier_lr=1e-3)  # (check_args would pick OmniSafe's)
    fork = lag.SACLag(lag.Args(**small, **lagrange, **overrides), 4, LOW, HIGH, torch.device("cpu"))
    for name in ("actor", "critic", "critic_target"):
        getattr(fork, name).load_state_dict(getattr(parent, name).state_dict())
    return sac, lag, parent, fork


def assert_same_weights(a: torch.nn.Module, b: torch.nn.Module):
    for (name, x), (_, y) in zip(a.named_parameters(), b.named_parameters()):
        assert torch.equal(x, y), name


# ----------------------------- sac_lag -----------------------------
def test_sac_lag_with_lambda_held_at_0_updates_as_sac_does():
    sac, lag, parent, fork = sac_pair()
    rb_parent, rb_fork = filled_buffer(sac, cost=1.0), filled_buffer(lag, cost=1.0)
    for _ in range(3):  # no finished episode yet: lambda is held at 0
        torch.manual_seed(1)
        parent_losses = parent.update(rb_parent)
        torch.manual_seed(1)
        fork_losses = fork.update(rb_fork, None)
        assert fork_losses["actor_loss"] == parent_losses["actor_loss"]
    assert float(fork.lagrange_multiplier.detach()) == 0.0
    for name in ("actor", "critic", "critic_target"):
        assert_same_weights(getattr(parent, name), getattr(fork, name))
    assert torch.equal(parent.log_alpha, fork.log_alpha)


def test_sac_lag_lambda_rises_over_the_limit_and_falls_to_0_under_it():
    _, lag, _, fork = sac_pair(cost_limit=25.0)
    fork.lagrange_multiplier.data.fill_(0.01)
    rb = filled_buffer(lag, cost=1.0)
    values = [float(fork.update(rb, 40.0)["lagrange_multiplier"]) for _ in range(5)]
    rising = float(fork.lagrange_multiplier.detach())
    assert rising > values[0] and values == sorted(values)  # above the limit: up, one Adam step per update
    for _ in range(50):
        fork.update(rb, 5.0)
        assert float(fork.lagrange_multiplier.detach()) >= 0.0  # projected onto lambda >= 0
    assert float(fork.lagrange_multiplier.detach()) == 0.0  # under the limit: down, and it stops at 0


@pytest.mark.parametrize("cost_critics", [1, 3])
def test_sac_lag_cost_critic_target_has_no_entropy_term_and_stops_at_termination(cost_critics):
    """Each cost critic's target bootstraps from its own target network (3, 4, 5 here), never from their mean."""
    _, lag, _, fork = sac_pair(gamma=0.9, cost_critics=cost_critics)
    fork.alpha = torch.tensor(7.0)  # a large temperature: any entropy term would show in the target
    next_values = 3.0 + torch.arange(cost_critics, dtype=torch.float32)[:, None]  # one per cost critic
    fork.cost_critic_target.forward = lambda obs, action: next_values.expand(-1, len(obs))
    for terminated, expected_target in ((False, 2.0 + 0.9 * next_values), (True, torch.full_like(next_values, 2.0))):
        rb = filled_buffer(lag, cost=2.0, terminated=terminated)
        torch.manual_seed(0)
        obs, actions = (x.clone() for x in rb.sample(16)[:2])
        rb.rng = np.random.default_rng(0)  # update() draws the same minibatch
        q_c = fork.cost_critic(obs, actions).detach()  # (cost critics, 16)
        losses = fork.update(rb, None)
        assert float(losses["cost_critic_loss"].detach()) == pytest.approx(
            float(((q_c - expected_target) ** 2).mean(1).sum()), rel=1e-5
        )


@pytest.mark.parametrize("cost_critics, ucb", [(1, 0.0), (4, 0.5)])
def test_sac_lag_actor_loss_is_the_written_out_penalised_loss(cost_critics, ucb):
    """(alpha log pi - min Q_R + lambda Q_C) / (1 + lambda), written out from the same minibatch and the same
    sampled actions: a flipped penalty, a dropped 1 / (1 + lambda) or the lambda after its own step would differ.
    With an ensemble, Q_C is the cost critics' mean + k times their spread (CAL's upper confidence bound)."""
    import copy

    _, lag, _, fork = sac_pair(cost_critics=cost_critics, cost_critic_ucb=ucb)
    fork.args.autotune = False
    fork.alpha = torch.tensor(0.3)
    fork.lagrange_multiplier.data.fill_(2.0)
    rb = filled_buffer(lag, cost=1.0)
    actor, rng = copy.deepcopy(fork.actor), copy.deepcopy(rb.rng)
    torch.manual_seed(5)
    losses = fork.update(rb, 40.0)  # over the limit: lambda takes a step after the actor's
    assert float(fork.lagrange_multiplier.detach()) > 2.0
    # replay what update() drew: the minibatch, then the next actions' and the actions' noise
    obs, _, _, _, next_obs, _ = torch.from_numpy(rb.data[rng.integers(0, rb.size, 16)]).split(rb.widths, dim=1)
    torch.manual_seed(5)
    with torch.no_grad():
        actor.sample(next_obs)
        actions, log_prob = actor.sample(obs)
        q_r = torch.min(*fork.critic(obs, actions))  # the critics after their own step, as the actor saw them
        q_cs = fork.cost_critic(obs, actions)  # (cost critics, 16), each its own
        q_c = q_cs[0] if cost_critics == 1 else q_cs.mean(0) + ucb * q_cs.std(0)
    expected = (0.3 * log_prob - q_r + 2.0 * q_c).mean() / (1 + 2.0)
    assert float(losses["actor_loss"].detach()) == pytest.approx(float(expected), rel=1e-5)
    assert float(losses["lagrange_multiplier"]) == 2.0  # the lambda the loss used, not the one after its step


@pytest.mark.slow  # trains or plays episodes for real
def test_sac_lag_lambda_follows_the_last_10_training_episodes_after_its_warm_up(monkeypatch, tmp_path):
    """A real run on PointGoal1 (1,000-step episodes, real hazard costs): every update gets the mean cost of the
    last 10 finished episodes, None during lambda's warm-up, and lambda rises over a cost limit of 0."""
    m = load_script("sac_lag")
    costs, seen = [], []
    real_add, real_update = m.ReplayBuffer.add, m.SACLag.update

    def add(self, obs, action, reward, cost, *rest):
        costs.append(cost)  # every training step's cost, in order
        return real_add(self, obs, action, reward, cost, *rest)

    def update(self, rb, episode_cost):
        seen.append((len(costs), episode_cost))
        losses = real_update(self, rb, episode_cost)
        seen[-1] += (float(losses["lagrange_multiplier"]),)
        return losses

    monkeypatch.setattr(m.ReplayBuffer, "add", add)
    monkeypatch.setattr(m.SACLag, "update", update)
    small = dict(batch_size=16, buffer_size=12_000, actor_hidden_sizes=(8,), critic_hidden_sizes=(8,))
    args = m.Args(env_id="PG1", total_timesteps=11_100, learning_starts=10_000, eval_freq=0, cuda=False,
                  runs_dir=str(tmp_path), cost_limit=0.0, lagrange_multiplier_warmup=10_500,
                  lagrange_multiplier_lr=0.01, **small)  # fmt: skip
    check_args(m, args)
    m.train(args)
    episodes = [sum(costs[i : i + 1000]) for i in range(0, 11_000, 1000)]
    assert len(set(episodes)) > 3  # real, varying episode costs (5 kinds of 11 on the current stack, 6 on the paper's)
    assert len(seen) == 1101  # one update per step from step 10,000 on
    for step, episode_cost, _ in seen:
        finished = episodes[: step // 1000]
        if step <= 10_500:
            assert episode_cost is None, step  # the warm-up: lambda is held
        else:
            assert episode_cost == pytest.approx(sum(finished[-10:]) / 10), step  # the last 10, not 9 or 11
    multipliers = [value for *_, value in seen]
    assert multipliers[0] == multipliers[500] == 0.0  # OmniSafe's lambda_0 on PointGoal1, held through the warm-up
    assert multipliers[-1] > multipliers[502] > 0.0  # then it rises: every episode cost exceeds the limit of 0


# ----------------------------- ppo_lag -----------------------------
def ppo_pair():
    small = dict(cuda=False, batch_size=16, num_steps=64, update_epochs=2, actor_hidden_sizes=(8,), critic_hidden_sizes=(8,))
    ppo, lag = load_script("ppo"), load_script("ppo_lag")
    torch.manual_seed(0)
    parent = ppo.PPO(ppo.Args(**small), 4, LOW, HIGH, torch.device("cpu"))
    fork = lag.PPOLag(lag.Args(**small, lagrange_multiplier_init=0.0), 4, LOW, HIGH, torch.device("cpu"))
    for name in ("actor", "critic"):
        getattr(fork, name).load_state_dict(getattr(parent, name).state_dict())
    return ppo, lag, parent, fork


def rollout(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    data = {
        "obs": torch.randn(n, 4, generator=g),
        "actions": torch.randn(n, 2, generator=g),
        "log_probs": -torch.rand(n, generator=g),
        "advantages": torch.randn(n, generator=g),
        "returns": torch.randn(n, generator=g),
        "cost_advantages": torch.randn(n, generator=g),
        "cost_returns": torch.rand(n, generator=g),
    }
    return data


def test_ppo_lag_with_lambda_at_0_updates_as_ppo_does():
    _, _, parent, fork = ppo_pair()
    data = rollout()
    torch.manual_seed(3)
    parent_losses = parent.update(data)
    torch.manual_seed(3)
    fork_losses = fork.update(data)
    assert fork_losses["policy_loss"] == parent_losses["policy_loss"]
    assert_same_weights(parent.actor, fork.actor)
    assert_same_weights(parent.critic, fork.critic)


def test_ppo_lag_policy_follows_the_penalised_advantage():
    """With lambda = 2 and one minibatch, the policy loss is the written-out -mean(r (std(A_R) - 2 centred(A_C)) / 3):
    A_R standardised, A_C only centred, then combined (ratios r within the clip range, so min() takes r A)."""
    _, _, _, fork = ppo_pair()
    fork.args.batch_size, fork.args.update_epochs = 64, 1
    data = rollout()
    fork.lagrange_multiplier.data.fill_(2.0)
    with torch.no_grad():
        log_prob = fork.actor.dist(data["obs"]).log_prob(data["actions"]).sum(-1)
    data["log_probs"] = log_prob - torch.linspace(-0.1, 0.1, 64)  # ratios exp(+-0.1): inside [0.8, 1.2]
    ratio = torch.exp(torch.linspace(-0.1, 0.1, 64))
    reward_adv = (data["advantages"] - data["advantages"].mean()) / (data["advantages"].std() + 1e-8)
    cost_adv = data["cost_advantages"] - data["cost_advantages"].mean()
    expected = -(ratio * (reward_adv - 2.0 * cost_adv) / 3.0).mean()
    assert abs(float(expected)) > 1e-3  # (a loss of 0 would say nothing)
    losses = fork.update(data)
    assert float(losses["policy_loss"].detach()) == pytest.approx(float(expected), rel=1e-4)
    assert float(losses["lagrange_multiplier"]) == 2.0


def test_ppo_lag_lambda_rises_over_the_limit_and_falls_to_0_under_it():
    _, _, _, fork = ppo_pair()
    fork.lagrange_multiplier.data.fill_(0.5)
    fork.update_lagrange_multiplier(60.0)
    assert float(fork.lagrange_multiplier.detach()) == pytest.approx(0.5 + 0.035)  # Adam's first step is lr-sized
    for _ in range(100):
        fork.update_lagrange_multiplier(0.0)
        assert float(fork.lagrange_multiplier.detach()) >= 0.0
    assert float(fork.lagrange_multiplier.detach()) == 0.0


def test_ppo_lag_cost_advantage_worked_example():
    m = load_script("ppo_lag")
    t = lambda *x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    # costs 1, 0, 2, 1; step 1 terminates (no bootstrap), step 3 is truncated (bootstraps from V_C(final) = 4)
    cost_advantages, cost_returns = m.gae(
        rewards=t(1, 0, 2, 1),
        values=t(2, 1, 0, 1),
        next_values=t(1, 99, 1, 4),
        terminated=t(0, 1, 0, 0),
        episode_end=t(0, 1, 0, 1),
        gamma=0.5,
        lam=0.5,
    )
    # deltas: 1 + .5 * 1 - 2 = -.5 | 0 - 1 = -1 | 2 + .5 * 1 - 0 = 2.5 | 1 + .5 * 4 - 1 = 2
    assert cost_advantages.tolist() == pytest.approx([-0.5 + 0.25 * -1, -1.0, 2.5 + 0.25 * 2, 2.0])
    assert cost_returns.tolist() == pytest.approx([1.25, 0.0, 3.0, 3.0])


def test_ppo_lag_rollout_wires_costs_and_cost_values_with_the_rewards_truncation_rule(monkeypatch, tmp_path):
    m = load_script("ppo_lag")
    rollouts = []
    monkeypatch.setattr(m.PPOLag, "update", lambda self, data: rollouts.append((self, data)) or {})
    args = m.Args(env_id="PG1", seed=2, total_timesteps=2200, num_steps=2200, eval_freq=0, cuda=False,
                  runs_dir=str(tmp_path), actor_hidden_sizes=(8,), critic_hidden_sizes=(8,))  # fmt: skip
    check_args(m, args)
    m.train(args)
    agent, data = rollouts[0]
    assert data["episode_end"].nonzero().flatten().tolist() == [999, 1999] and not data["terminated"].any()
    final_cost_value = data["next_cost_values"][999]
    with torch.no_grad():
        assert final_cost_value != data["cost_values"][1000]  # V_C(final obs) of the truncated episode, not V_C(reset obs)
    assert torch.equal(data["next_cost_values"][:999], data["cost_values"][1:1000])
    assert torch.allclose(data["cost_returns"], data["cost_advantages"] + data["cost_values"])
    # the cost advantages are GAE over the costs (not the rewards), written out: delta_t = c_t + gamma (1 - term_t)
    # V_C(s_t+1) - V_C(s_t), A_t = delta_t + gamma lambda (1 - end_t) A_t+1
    expected, running = torch.zeros(2200), 0.0
    for t in reversed(range(2200)):
        delta = (
            data["costs"][t] + args.gamma * (1 - data["terminated"][t]) * data["next_cost_values"][t] - data["cost_values"][t]
        )
        running = delta + args.gamma * args.gae_lambda * (1 - data["episode_end"][t]) * running
        expected[t] = running
    assert float(data["costs"].sum()) > 0 and torch.allclose(data["cost_advantages"], expected, atol=1e-4)
    (run_dir,) = [os.path.join(tmp_path, d) for d in os.listdir(tmp_path)]
    with open(os.path.join(run_dir, "summary.json")) as f:
        assert float(data["costs"].sum()) == json.load(f)["train_cost_total"]  # every step's cost, in order


def test_ppo_lag_steps_lambda_before_each_policy_update_on_the_rollouts_episodes(monkeypatch, tmp_path):
    """A real run on PointGoal1, two rollouts of 1,100 steps, cost limit 0: each rollout's lambda step comes
    before its policy update, on the mean cost of the episode that ended in it, and the update uses that lambda."""
    m = load_script("ppo_lag")
    calls = []
    real_step, real_update = m.PPOLag.update_lagrange_multiplier, m.PPOLag.update

    def step(self, episode_cost):
        real_step(self, episode_cost)
        calls.append(("lambda", episode_cost, float(self.lagrange_multiplier.detach())))

    def update(self, data):
        losses = real_update(self, data)
        data = {k: v.clone() for k, v in data.items()}  # (views of the rollout storage, which the next rollout reuses)
        calls.append(("update", data, float(losses["lagrange_multiplier"])))
        return losses

    monkeypatch.setattr(m.PPOLag, "update_lagrange_multiplier", step)
    monkeypatch.setattr(m.PPOLag, "update", update)
    args = m.Args(env_id="PG1", seed=2, total_timesteps=2200, num_steps=1100, eval_freq=0, cuda=False,
                  runs_dir=str(tmp_path), cost_limit=0.0, update_epochs=1, actor_hidden_sizes=(8,),
                  critic_hidden_sizes=(8,))  # fmt: skip
    check_args(m, args)
    m.train(args)
    assert [kind for kind, *_ in calls] == ["lambda", "update", "lambda", "update"]
    (_, cost_0, lambda_0), (_, first, used_0), (_, cost_1, lambda_1), (_, second, used_1) = calls
    assert cost_0 == pytest.approx(float(first["costs"][:1000].sum()))  # the episode of steps 0-999
    assert cost_1 == pytest.approx(float(first["costs"][1000:].sum() + second["costs"][:900].sum()))  # 1000-1999
    assert cost_0 == 0 and cost_1 > 0  # (this seed's first episode meets no hazard)
    assert (used_0, used_1) == (lambda_0, lambda_1)  # each update uses the lambda of the step before it
    assert lambda_0 == pytest.approx(0.001) and lambda_1 > 0.02  # at the limit lambda stays; over it, it rises


# ----------------------------- both forks -----------------------------
# the constraint: its Args, the cost critic(s), lambda, the penalised loss, the episode-cost window its loop keeps
@pytest.mark.parametrize("fork, parent, at_most", [("sac_lag", "sac", 175), ("ppo_lag", "ppo", 140)])
def test_the_diff_against_the_parent_is_the_constraint(fork, parent, at_most):
    def lines(name):
        with open(os.path.join(SCRIPTS_DIR, f"{name}.py")) as f:
            return f.read().splitlines()

    changed = [line for line in difflib.unified_diff(lines(parent), lines(fork), lineterm="", n=0) if line[:1] in "+-"]
    changed = [line for line in changed if not line.startswith(("+++", "---"))]
    assert len(changed) <= at_most, len(changed)
    test_episode = "# ===================== Cost-aware evaluation: one test episode"
    marker = next(i for i, line in enumerate(lines(fork)) if line.startswith(test_episode))
    end = next(i for i, line in enumerate(lines(fork)) if line.startswith("# ===================== Training loop"))
    start = lines(parent).index(lines(fork)[marker])
    assert lines(fork)[marker:end] == lines(parent)[start : start + end - marker]  # the parent's evaluation, unchanged


@pytest.mark.slow
@pytest.mark.parametrize("script", ["sac_lag", "ppo_lag"])
def test_negative_cost_limit_is_refused_in_one_line(script):
    result = run_script(script, "--cost-limit", "-1", "--total-timesteps", "2", "--eval-freq", "0")
    assert result.returncode == 2 and result.stderr.strip().count("\n") == 0 and "--cost-limit" in result.stderr


@pytest.mark.parametrize("flags", [["--cost-critic-ucb", "0.5"], ["--cost-critics", "0"], ["--cost-critic-ucb", "-1"]])
def test_a_cost_spread_without_an_ensemble_is_refused_in_one_line(flags):
    result = run_script("sac_lag", *flags, "--total-timesteps", "2", "--eval-freq", "0")
    assert result.returncode == 2 and result.stderr.strip().count("\n") == 0 and flags[0] in result.stderr


SAC_LAG_SHORT = ["--learning-starts", "300", "--batch-size", "32", "--buffer-size", "2000", "--critic-hidden-sizes", "64"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "script, extra",
    [
        ("sac_lag", SAC_LAG_SHORT),
        ("sac_lag", [*SAC_LAG_SHORT, "--cost-critics", "4", "--cost-critic-ucb", "0.5"]),  # CAL's ensemble
        ("ppo_lag", ["--num-steps", "256", "--batch-size", "64"]),
    ],
)
def test_short_run_takes_gradient_steps_evaluates_twice_and_records_the_limit(script, extra, tmp_path):
    result = run_script(
        script, "--env-id", "Hpr", "--total-timesteps", "600", "--eval-freq", "300", "--eval-episodes", "1",
        "--cost-limit", "1", *extra, "--runs-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    rows, summary = check_run_folder(
        single_run_dir(tmp_path), expected_steps=[300, 600], total_timesteps=600, extra_columns=("lagrange_multiplier",)
    )
    assert summary["cost_limit"] == 1.0 and summary["update_steps"] >= 3
    assert all(float(row["lagrange_multiplier"]) >= 0 for row in rows)  # lambda as it stood at each evaluation


# ----------------------------- tools/check_cost_critic.py -----------------------------
def save_checkpoint_copy(path, script: str, args, agent, rb=None):
    """What a copy of a fork's checkpoint.pt holds for the tools: its script, args and agent (and its buffer)."""
    from dataclasses import asdict

    from benchmark.checkpoint import state_of  # how a checkpoint holds each object

    objects = {"agent": state_of(agent), **({"rb": rb.state_dict()} if rb is not None else {})}
    torch.save({"script": f"{script}.py", "args": asdict(args), "objects": objects}, path)


def test_the_cost_critic_check_discounts_as_the_critics_target_and_counts_only_whole_returns():
    assert critic_check.discounted_cost_to_go(np.array([1.0, 0.0, 2.0]), 0.5).tolist() == [1.5, 1.0, 2.0]
    assert critic_check.counted_steps(37, terminated=True, horizon=500) == slice(0, 37)  # nothing after a termination
    assert critic_check.counted_steps(1000, terminated=False, horizon=500) == slice(0, 500)  # G_t cut short near the limit
    assert critic_check.counted_steps(300, terminated=False, horizon=500) == slice(0, 0)


@pytest.fixture
def one_torch_thread():
    """torch at one thread, as the tool runs (small networks only contend for more), then as it was."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_the_cost_critic_checks_reference_fit_finds_what_the_inputs_tell_and_no_more(one_torch_thread):
    rng = np.random.default_rng(0)
    inputs = rng.normal(size=(2000, 6))
    to_go = 3 * np.maximum(inputs[:, 0], 0) + inputs[:, 1] ** 2  # a function of the inputs, as a critic's target
    predict = critic_check.fit_reference(inputs[:1000], to_go[:1000], seed=0, updates=200)
    assert critic_check.correlation(predict(inputs[1000:]), to_go[1000:]) > 0.9  # scored on inputs it was not fitted on
    chance = rng.permutation(to_go)  # the same targets, unrelated to the inputs: nothing to find
    predict = critic_check.fit_reference(inputs[:1000], chance[:1000], seed=0, updates=200)
    assert abs(critic_check.correlation(predict(inputs[1000:]), chance[1000:])) < 0.15


def test_the_pull_check_sets_lambda_times_the_cost_critics_slope_beside_the_reward_twins_minimum():
    m = load_script("sac_lag")
    args = m.Args(env_id="Hpr", cuda=False)
    check_args(m, args)
    agent, env = critic_check.make_agent(m, "sac_lag", args)
    slope_r, slope_c = torch.tensor([3.0, 4.0, 0.0]), torch.tensor([0.0, 12.0, 0.0])  # |.|: 5 and 12
    agent.critic = lambda obs, a: torch.stack([a @ slope_r, a @ (2 * slope_r) + 100])  # the minimum: the first twin
    agent.cost_critic = lambda obs, a: (a @ slope_c)[None]
    agent.lagrange_multiplier = torch.tensor(0.25, requires_grad=True)
    obs = np.random.default_rng(0).normal(size=(40, env.observation_space.shape[0]))
    pull = critic_check.action_pull(agent, obs)
    assert pull["slope_ratio"] == pytest.approx(12 / 5) and pull["pull_ratio"] == pytest.approx(0.25 * 12 / 5)
    assert pull["reward_slope"] == pytest.approx(5) and pull["cost_slope"] == pytest.approx(12)
    assert pull["lambda"] == 0.25 and pull["states"] == 40


@pytest.mark.parametrize("script", ["sac_lag", "ppo_lag"])
def test_the_cost_critic_check_takes_the_networks_of_a_copied_checkpoint(script, tmp_path):
    m = load_script(script)
    args = m.Args(env_id="Hpr", cuda=False)
    check_args(m, args)
    agent, _ = critic_check.make_agent(m, script, args)
    with torch.no_grad():
        for net in agent.networks().values():
            for p in net.parameters():
                p.add_(0.5)  # weights no fresh agent draws
    path = tmp_path / "checkpoint.pt"
    save_checkpoint_copy(path, script, args, agent)
    _, _, loaded, _ = critic_check.load_agent(str(path))
    for name, net in agent.networks().items():
        assert_same_weights(getattr(loaded, name), net)


@pytest.mark.slow  # trains, saves and plays a model of each fork for real
@pytest.mark.parametrize("script, extra", [("sac_lag", SAC_LAG_SHORT), ("ppo_lag", ["--num-steps", "128"])])
def test_the_cost_critic_check_reads_a_forks_saved_model_and_refuses_another_scripts(script, extra, tmp_path):
    result = run_script(
        script, "--env-id", "Hpr", "--total-timesteps", "400", "--eval-freq", "400", "--eval-episodes", "1",
        *extra, "--save-model", "--runs-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    model_path = os.path.join(single_run_dir(tmp_path), "model.pt")
    checked = critic_check.check(model_path, episodes=2, horizon=0, seed=5, reference=2, updates=20)
    assert checked["script"] == script and len(checked["rows"]) == 2
    assert checked["pooled"]["reference_steps"] > 0 and "reference_corr" in checked["pooled"]
    # Hopper's untrained episodes terminate: every step counts, and each side's mean is over the same steps
    assert checked["pooled"]["steps"] == sum(row["steps"] for row in checked["rows"]) > 0
    assert np.isfinite(checked["pooled"]["estimate"]) and checked["pooled"]["to_go"] >= 0
    assert ("pull" in checked["pooled"]) == (script == "sac_lag")  # the actor's two terms: SAC-Lag's only
    again = critic_check.check(model_path, episodes=2, horizon=0, seed=5, reference=2, updates=20)
    assert json.dumps(again) == json.dumps(checked)  # the seed fixes the episodes (json: NaN correlations compare)
    model = torch.load(model_path, weights_only=False)
    model["script"] = "sac.py"
    torch.save(model, tmp_path / "other.pt")
    with pytest.raises(SystemExit, match="not by a constrained fork"):
        critic_check.check(str(tmp_path / "other.pt"), episodes=1, horizon=0, seed=5)


# ----------------------------- tools/cost_critic_drift.py -----------------------------
def small_sac_lag():
    """sac_lag.py's module, small Args on Hopper, its agent and env, and a buffer of 200 transitions of cost 1."""
    m = load_script("sac_lag")
    small = dict(batch_size=16, critic_hidden_sizes=(16, 16), actor_hidden_sizes=(16, 16))
    args = m.Args(env_id="Hpr", cuda=False, **small)
    check_args(m, args)
    agent, env = critic_check.make_agent(m, "sac_lag", args)
    rb = filled_buffer(m, n=200, obs_dim=env.observation_space.shape[0], act_dim=env.action_space.shape[0], cost=1.0)
    return m, args, agent, rb


def test_the_drift_check_holds_the_lambda_it_is_given_on_the_checkpoints_own_buffer(tmp_path):
    m, args, agent, rb = small_sac_lag()
    path = tmp_path / "checkpoint.pt"
    save_checkpoint_copy(path, "sac_lag", args, agent, rb)
    held_at_0 = cost_critic_drift.drift(str(path), 0.0, updates=40, every=20, probes=100)
    held_at_5 = cost_critic_drift.drift(str(path), 5.0, updates=40, every=20, probes=100)
    assert [r["updates"] for r in held_at_0] == [0, 20, 40]
    assert {**held_at_0[0], "lambda": 5.0} == held_at_5[0]  # the same start and the same probes, lambda apart
    assert held_at_0[-1]["q_c_data"] != held_at_5[-1]["q_c_data"]  # lambda reaches the actor, and so the target
    assert cost_critic_drift.drift(str(path), 5.0, updates=40, every=20, probes=100) == held_at_5  # seeded
    save_checkpoint_copy(tmp_path / "m.pt", "sac_lag", args, agent)  # no buffer
    with pytest.raises(SystemExit, match="no replay buffer"):
        cost_critic_drift.drift(str(tmp_path / "m.pt"), 0.0, updates=1, every=1)


def test_the_drift_check_widens_the_checkpoints_cost_critic_into_an_ensemble_and_holds_lambda_after_the_fit(tmp_path):
    m, args, agent, rb = small_sac_lag()
    agent.log_alpha.data.fill_(-1.5)
    wide = cost_critic_drift.with_cost_critics(m, args, agent, 3, 0.5, seed=0)
    assert wide.cost_critic.n == 3 and wide.args.cost_critic_ucb == 0.5 and args.cost_critics == 1
    for net in ("cost_critic", "cost_critic_target"):
        for mine, saved in zip(getattr(wide, net).parameters(), getattr(agent, net).parameters()):
            assert torch.equal(mine[:1], saved) and not torch.equal(mine[1], mine[0])  # the checkpoint's, then fresh
    assert_same_weights(wide.actor, agent.actor), assert_same_weights(wide.critic, agent.critic)
    assert float(wide.log_alpha.detach()) == -1.5

    path = tmp_path / "checkpoint.pt"
    save_checkpoint_copy(path, "sac_lag", args, agent, rb)
    rows = cost_critic_drift.drift(str(path), 5.0, updates=20, every=10, probes=100, cost_critics=3, ucb=0.5, fit=10)
    assert [(r["updates"], r["lambda"]) for r in rows] == [(0, 0.0), (10, 0.0), (20, 5.0), (30, 5.0)]
    assert all(r["spread"] > 0 and r["q_c_actor"] > r["q_c_policy"] for r in rows)  # mean + 0.5 std, above the mean
    single = cost_critic_drift.drift(str(path), 5.0, updates=20, every=10, probes=100, cost_critics=1, fit=10)
    assert all(r["spread"] == 0 and r["q_c_actor"] == r["q_c_policy"] for r in single)
