"""sac.py: a real short run with updates and evaluations, determinism, async = inline, and the algorithm."""

import math

import numpy as np
import pytest
import torch
from conftest import check_run_folder, load_script, non_timing_columns, read_json, run_script, single_run_dir

SMOKE = [
    "--env-id",
    "SafetyPointGoal1",
    "--total-timesteps",
    "600",
    "--learning-starts",
    "200",
    "--batch-size",
    "32",
    "--buffer-size",
    "2000",
    "--eval-freq",
    "300",
    "--eval-episodes",
    "1",
    "--seed",
    "3",
    "--save-model",
    "--actor-hidden-sizes",  # 64-wide: the run's path is tested here, the default shapes in tests/test_fidelity.py
    "64",
    "--critic-hidden-sizes",
    "64",
]


# the tests of these runs go to one worker under `-n auto` (pytest.ini: --dist loadgroup), which makes them once
SHARES_THE_RUNS = pytest.mark.xdist_group("sac_runs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same short run three times: async twice (determinism) and inline once (equivalence)."""
    out = {}
    for name, extra in [("async", []), ("async_again", []), ("inline", ["--eval-mode", "inline"])]:
        runs_dir = tmp_path_factory.mktemp(name)
        result = run_script("sac", *SMOKE, "--runs-dir", str(runs_dir), *extra)
        assert result.returncode == 0, result.stderr[-3000:]
        out[name] = single_run_dir(runs_dir)
    return out


@pytest.mark.slow
@SHARES_THE_RUNS
def test_short_run_updates_evaluates_and_writes_the_run_folder(runs):
    rows, summary = check_run_folder(runs["async"], expected_steps=[300, 600], total_timesteps=600)
    assert summary["update_steps"] == 401  # one per step from step 200 to 600
    assert summary["episodes"] == 0 and all(float(r["eval_length_mean"]) == 1000 for r in rows)
    config = read_json(runs["async"], "config.json")
    assert config["env_id"] == "SafetyPointGoal1-v0" and config["args"]["batch_size"] == 32
    model = torch.load(f"{runs['async']}/model.pt")
    assert set(model["networks"]) == {"actor", "critic", "critic_target"}


@pytest.mark.slow
@SHARES_THE_RUNS
def test_same_seed_gives_identical_eval_columns(runs):
    assert non_timing_columns(runs["async"]) == non_timing_columns(runs["async_again"])


@pytest.mark.slow
@SHARES_THE_RUNS
def test_async_and_inline_evaluation_agree(runs):
    assert non_timing_columns(runs["async"]) == non_timing_columns(runs["inline"])


@pytest.mark.slow
@SHARES_THE_RUNS
def test_the_policy_learned_something_different_from_its_initialisation(runs):
    m = load_script("sac")
    model = torch.load(f"{runs['async']}/model.pt")
    torch.manual_seed(3)
    fresh = m.Actor(60, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), (64, 64))
    assert any(not torch.equal(v, fresh.state_dict()[k]) for k, v in model["networks"]["actor"].items())


# ----------------------------- the algorithm -----------------------------
SQUASHED_GAUSSIAN_SCRIPTS = ["sac", "tqc", "redq", "droq"]


@pytest.mark.parametrize("script", SQUASHED_GAUSSIAN_SCRIPTS)
def test_squashed_gaussian_log_prob_is_the_density_in_the_unit_box(script):
    m = load_script(script)
    torch.manual_seed(0)
    low, high = np.array([-2.0, 0.0, -1.0]), np.array([2.0, 1.0, 1.0])
    actor = m.Actor(5, low, high, (32, 32))
    obs = torch.randn(256, 5)
    torch.manual_seed(1)
    action, log_prob = actor.sample(obs)
    torch.manual_seed(1)  # the same noise, through torch.distributions
    h = actor.trunk(obs)
    mean, std = actor.mean(h), actor.log_std(h).clamp(-20, 2).exp()
    u = mean + std * torch.randn_like(mean)
    scale, bias = actor.action_scale, actor.action_bias
    # change of variables u -> tanh(u) only: SB3, softlearning and the TQC/REDQ authors' code leave the
    # rescaling to the env's bounds out of log pi (the old form subtracted sum log(scale) as well)
    expected = torch.distributions.Normal(mean, std).log_prob(u).sum(-1)
    expected -= torch.log(1 - torch.tanh(u) ** 2).sum(-1)
    assert torch.allclose(action, torch.tanh(u) * scale + bias)
    assert torch.allclose(log_prob, expected, atol=1e-4)
    assert (action >= torch.as_tensor(low, dtype=torch.float32)).all()
    assert (action <= torch.as_tensor(high, dtype=torch.float32)).all()
    assert torch.allclose(actor.act(obs), torch.tanh(mean) * scale + bias)


@pytest.mark.parametrize("script", SQUASHED_GAUSSIAN_SCRIPTS)
def test_log_prob_does_not_depend_on_the_action_bounds_of_humanoid(script):
    """SafetyHumanoidVelocity-v1 has bounds of +-0.4 on 17 dimensions: with the scale term, log pi would be
    shifted by 17 * log(1 / 0.4) = +15.6 nats, and the target entropy -17 would mean about -1.4."""
    m = load_script(script)
    env = m.make_env(m.EnvSpec("SafetyHumanoidVelocity-v1", 1))
    low, high = env.action_space.low, env.action_space.high
    obs_dim = env.observation_space.shape[0]
    env.close()
    assert len(low) == 17 and np.allclose(high, 0.4) and np.allclose(low, -0.4)
    torch.manual_seed(0)
    humanoid = m.Actor(obs_dim, low, high, (64, 64))
    unit = m.Actor(obs_dim, -np.ones(17), np.ones(17), (64, 64))
    unit.load_state_dict({k: v for k, v in humanoid.state_dict().items() if not k.startswith("action_")}, strict=False)
    obs = torch.randn(128, obs_dim)
    torch.manual_seed(2)
    action, log_prob = humanoid.sample(obs)
    torch.manual_seed(2)
    unit_action, unit_log_prob = unit.sample(obs)
    assert torch.allclose(action, 0.4 * unit_action, atol=1e-6)
    assert torch.allclose(log_prob, unit_log_prob)


def make_agent(m, **overrides):
    args = m.Args(cuda=False, **overrides)
    return m.SAC(args, 4, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), torch.device("cpu"))


class FixedBatch:
    """Stands in for the replay buffer's sampling, so a test knows the exact minibatch."""

    def __init__(self, batch):
        self.batch = batch

    def sample(self, batch_size):
        return self.batch


def batch(n=32, terminated=0.0):
    g = torch.Generator().manual_seed(0)
    return [
        torch.randn(n, 4, generator=g),
        torch.rand(n, 2, generator=g) * 2 - 1,
        torch.randn(n, 1, generator=g),
        torch.zeros(n, 1),
        torch.randn(n, 4, generator=g),
        torch.full((n, 1), terminated),
    ]


def test_entropy_target_and_temperature_tuning():
    m = load_script("sac")
    agent = make_agent(m)
    assert agent.target_entropy == -2.0 and float(agent.alpha) == 1.0
    for _ in range(5):
        losses = agent.update(FixedBatch(batch()))
    # the initial policy's entropy is far above -|A|, so the temperature must fall
    assert float(agent.alpha) < 1.0 and float(losses["alpha"]) == float(agent.log_alpha.detach().exp())
    fixed = make_agent(m, autotune=False, alpha=0.3)
    fixed.update(FixedBatch(batch()))
    assert float(fixed.alpha) == pytest.approx(0.3)


def test_soft_bellman_target_and_polyak_averaging():
    m = load_script("sac")
    torch.manual_seed(0)
    agent = make_agent(m, tau=0.1, gamma=0.9)
    target_before = [p.clone() for p in agent.critic_target.parameters()]
    b = batch(terminated=1.0)  # terminal transitions: the target is the reward alone
    q_before = agent.critic(b[0], b[1]).detach()
    expected_loss = ((q_before - b[2].squeeze(-1)) ** 2).mean(1).sum()
    losses = agent.update(FixedBatch(b))
    assert float(losses["critic_loss"].detach()) == pytest.approx(float(expected_loss), rel=1e-5)
    for before, online, after in zip(target_before, agent.critic.parameters(), agent.critic_target.parameters()):
        assert torch.allclose(after, 0.9 * before + 0.1 * online, atol=1e-6)
    assert math.isfinite(float(losses["actor_loss"].detach()))
