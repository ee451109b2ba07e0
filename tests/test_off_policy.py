"""ddpg.py, td3.py, tqc.py, redq.py, droq.py: real short runs, and what makes each one that algorithm
(and the stacked critic ensembles of every off-policy script, sac.py's included)."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from conftest import check_run_folder, filled_buffer, load_script, run_script, single_run_dir

SMOKE = [
    "--env-id",
    "PG1",
    "--total-timesteps",
    "600",
    "--learning-starts",
    "300",
    "--batch-size",
    "32",
    "--buffer-size",
    "2000",
    "--eval-freq",
    "300",
    "--eval-episodes",
    "1",
    "--seed",
    "2",
    # 64-wide networks: the run's path is tested here, the default shapes in tests/test_fidelity.py
    "--actor-hidden-sizes",
    "64",
    "--critic-hidden-sizes",
    "64",
]
SMALL = {"redq": ["--utd-ratio", "2", "--num-critics", "3"], "droq": ["--utd-ratio", "2"]}


@pytest.mark.slow
@pytest.mark.parametrize("script", ["ddpg", "td3", "tqc", "redq", "droq"])
def test_short_run_updates_evaluates_and_writes_the_run_folder(script, tmp_path):
    result = run_script(script, *SMOKE, *SMALL.get(script, []), "--runs-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    _, summary = check_run_folder(single_run_dir(tmp_path), expected_steps=[300, 600], total_timesteps=600)
    assert summary["update_steps"] == 301


def make_agent(script, **overrides):
    m = load_script(script)
    args = m.Args(cuda=False, batch_size=16, **overrides)
    cls = {"ddpg": "DDPG", "td3": "TD3", "tqc": "TQC", "redq": "REDQ", "droq": "DroQ"}[script]
    return m, getattr(m, cls)(args, 4, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), torch.device("cpu"))


def adam_steps(opt) -> int:
    return int(next(iter(opt.state.values()))["step"])


# ----------------------------- stacked ensembles -----------------------------
@pytest.mark.parametrize("script", ["sac", "td3", "ddpg", "redq"])
def test_stacked_critics_equal_their_members_computed_one_by_one(script):
    m = load_script(script)
    critic = m.CriticEnsemble(3, 4, 2, (8, 8))
    obs, act = torch.randn(16, 4), torch.randn(16, 2)
    out = critic(obs, act)
    assert out.shape == (3, 16)
    for k in range(3):
        x = torch.cat([obs, act], -1)
        for layer in critic.layers:
            x = torch.relu(x @ layer.weight[k] + layer.bias[k])
        assert torch.allclose(out[k], (x @ critic.out.weight[k] + critic.out.bias[k]).squeeze(-1), atol=1e-6)
    assert not torch.allclose(out[0], out[1])  # members are initialised independently


def test_tqc_quantile_critics_equal_their_members():
    m = load_script("tqc")
    critic = m.QuantileCriticEnsemble(5, 4, 2, (8, 8, 8), 25)
    obs, act = torch.randn(16, 4), torch.randn(16, 2)
    out = critic(obs, act)
    assert out.shape == (16, 5, 25)
    for k in range(5):
        x = torch.cat([obs, act], -1)
        for layer in critic.layers:
            x = torch.relu(x @ layer.weight[k] + layer.bias[k])
        assert torch.allclose(out[:, k], x @ critic.out.weight[k] + critic.out.bias[k], atol=1e-6)


# ----------------------------- DDPG and TD3 -----------------------------
def test_ddpg_has_one_critic_and_no_target_noise():
    m, agent = make_agent("ddpg")
    assert agent.critic.n == 1
    next_obs = torch.randn(64, 4)
    assert torch.equal(agent.target_actions(next_obs), agent.actor_target(next_obs))
    actor_before = [p.clone() for p in agent.actor.parameters()]
    agent.update(filled_buffer(m))  # actor and targets move on every step: no delay
    assert all(not torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))


def test_td3_target_smoothing_noise_is_clipped_and_drawn_per_sample_and_dimension():
    m, agent = make_agent("td3")
    with torch.no_grad():  # make the target policy output exactly 0, so its smoothed action is the noise
        last = agent.actor_target.net[1]
        last.weight.zero_()
        last.bias.zero_()
    noise = agent.target_actions(torch.randn(5000, 4))
    assert noise.abs().max() == pytest.approx(0.5)  # clipped at noise_clip
    assert (noise.abs() == 0.5).float().mean() > 0.005  # about 1.2% of N(0, 0.2) lies beyond 0.5
    assert noise.std().item() == pytest.approx(0.2, abs=0.02)
    assert len(torch.unique(noise)) > 9000  # a fresh draw per sample and per action dimension
    assert not torch.equal(noise[:, 0], noise[:, 1])


def test_td3_delays_actor_and_target_updates():
    m, agent = make_agent("td3")
    rb = filled_buffer(m)
    actor_before = [p.clone() for p in agent.actor.parameters()]
    target_before = [p.clone() for p in agent.critic_target.parameters()]
    losses = agent.update(rb)
    assert "actor_loss" not in losses
    assert all(torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(target_before, agent.critic_target.parameters()))
    losses = agent.update(rb)
    assert "actor_loss" in losses
    assert all(not torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))
    assert adam_steps(agent.critic_opt) == 2 and adam_steps(agent.actor_opt) == 1


# ----------------------------- TQC -----------------------------
def test_quantile_huber_loss_matches_the_formula_written_out():
    m = load_script("tqc")
    torch.manual_seed(0)
    current, target = torch.randn(3, 2, 4) * 2, torch.randn(3, 5) * 2
    total, count = 0.0, 0
    for b in range(3):
        for n in range(2):
            for i in range(4):
                tau = (2 * i + 1) / (2 * 4)
                for j in range(5):
                    u = float(target[b, j] - current[b, n, i])
                    huber = 0.5 * u * u if abs(u) <= 1 else abs(u) - 0.5
                    total += abs(tau - (1.0 if u < 0 else 0.0)) * huber
                    count += 1
    assert float(m.quantile_huber_loss(current, target)) == pytest.approx(total / count, rel=1e-5)


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (40.0, 500.0), (0.2, -3000.0)])
def test_quantile_huber_loss_gives_the_pairwise_value_and_gradient(scale, offset):
    m = load_script("tqc")
    torch.manual_seed(0)
    current = (torch.randn(32, 5, 25) * scale + offset).requires_grad_(True)
    target = torch.randn(32, 115) * scale + offset
    target[:, :10] = current.detach()[:, 0, :10]  # exact ties (delta = 0) and
    target[:, 10:15] = current.detach()[:, 1, :5] + 1.0  # the edges of the quadratic range (delta = +-1)
    target[:, 15:20] = current.detach()[:, 2, :5] - 1.0
    delta = target[:, None, None, :] - current[..., None]  # (B, N, M, K): every pair, as in the paper
    tau = (torch.arange(25) + 0.5) / 25
    huber = torch.where(delta.abs() <= 1, 0.5 * delta**2, delta.abs() - 0.5)
    pairwise = ((tau[:, None] - (delta < 0).float()).abs() * huber).mean()
    (expected_grad,) = torch.autograd.grad(pairwise, current)
    loss = m.quantile_huber_loss(current, target)
    (grad,) = torch.autograd.grad(loss, current)
    assert loss.dtype == torch.float32
    assert float(loss.detach()) == pytest.approx(float(pairwise.detach()), rel=1e-5)
    assert torch.allclose(grad, expected_grad, rtol=1e-4, atol=1e-6 * float(expected_grad.abs().max()))


def test_tqc_drops_the_top_quantiles_of_the_pooled_target():
    m, agent = make_agent(
        "tqc",
        num_critics=2,
        num_quantiles=3,
        top_quantiles_to_drop_per_net=1,
        critic_hidden_sizes=(8,),
        gamma=1.0,
        autotune=False,
        alpha=0.0,
    )
    _, default = make_agent("tqc")
    assert default.quantiles_kept == 115  # 5 * 25 atoms, 2 per critic dropped
    next_obs, rewards, done = torch.randn(8, 4), torch.zeros(8, 1), torch.zeros(8, 1)
    torch.manual_seed(0)
    target = agent.target_quantiles(rewards, next_obs, done)
    torch.manual_seed(0)
    pooled = agent.critic_target(next_obs, agent.actor.sample(next_obs)[0]).reshape(8, -1)
    assert target.shape == (8, 4)
    assert torch.allclose(target, pooled.sort(1).values[:, :4])  # the 4 smallest of the 6 atoms


# ----------------------------- REDQ -----------------------------
def test_redq_target_uses_exactly_m_distinct_members():
    m, agent = make_agent("redq", num_critics=10, num_target_critics=2, gamma=1.0, autotune=False, alpha=0.0)
    members = agent.draw_target_members()
    assert len(members) == 2 and len(set(members.tolist())) == 2 and members.max() < 10
    next_obs, rewards, done = torch.randn(8, 4), torch.zeros(8, 1), torch.zeros(8, 1)
    torch.manual_seed(0)
    target = agent.soft_target(rewards, next_obs, done, members)
    torch.manual_seed(0)
    q_all = agent.critic_target(next_obs, agent.actor.sample(next_obs)[0])
    assert torch.allclose(target, q_all[members].min(0).values, atol=1e-6)
    others = [k for k in range(10) if k not in members.tolist()]
    assert not torch.allclose(target, q_all[others].min(0).values)


def test_redq_draws_a_new_subset_for_every_critic_update_at_the_default_ratio(monkeypatch):
    m, agent = make_agent("redq")  # defaults: N = 10, M = 2, G = 20
    draws, draw = [], agent.draw_target_members
    monkeypatch.setattr(agent, "draw_target_members", lambda: draws.append(draw()) or draws[-1])
    agent.update(filled_buffer(m))
    assert len(draws) == 20 and len({tuple(sorted(d.tolist())) for d in draws}) > 1
    assert adam_steps(agent.critic_opt) == 20 and adam_steps(agent.actor_opt) == 1


# ----------------------------- DroQ -----------------------------
def test_droq_layer_order_and_dropout_in_training_mode():
    m = load_script("droq")
    critic = m.CriticEnsemble(2, 4, 2, (8, 8), dropout=0.5)
    obs, act = torch.randn(16, 4), torch.randn(16, 2)

    def by_hand(training):
        x = torch.cat([obs, act], -1).expand(2, -1, -1)
        for layer, norm in zip(critic.layers, critic.norms):
            x = torch.baddbmm(layer.bias, x, layer.weight)  # Linear
            x = F.dropout(x, 0.5, training)  # -> Dropout
            x = F.layer_norm(x, x.shape[-1:]) * norm.weight + norm.bias  # -> LayerNorm
            x = torch.relu(x)  # -> ReLU
        return torch.baddbmm(critic.out.bias, x, critic.out.weight).squeeze(-1)

    torch.manual_seed(0)
    out = critic(obs, act)
    torch.manual_seed(0)
    assert torch.allclose(out, by_hand(True), atol=1e-6)
    assert not torch.allclose(critic(obs, act), critic(obs, act))  # dropout active in training mode
    critic.eval()
    assert torch.allclose(critic(obs, act), by_hand(False), atol=1e-6)


def test_droq_one_step_at_the_default_ratio():
    m, agent = make_agent("droq")
    assert agent.critic.training and agent.critic_target.training and agent.args.dropout == 0.01
    agent.update(filled_buffer(m))
    assert adam_steps(agent.critic_opt) == 20 and adam_steps(agent.actor_opt) == 1
