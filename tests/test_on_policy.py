"""ppo.py and trpo.py: real short runs, GAE, the clipped objective, and TRPO's natural-gradient step."""

import numpy as np
import pytest
import torch
from conftest import check_args, check_run_folder, load_script, run_script, single_run_dir

SMOKE = [
    "--env-id",
    "SafetyPointButton1",
    "--total-timesteps",
    "600",
    "--num-steps",
    "256",
    "--batch-size",
    "64",
    "--eval-freq",
    "300",
    "--eval-episodes",
    "1",
    "--seed",
    "4",
]


@pytest.mark.slow
@pytest.mark.parametrize("script", ["ppo", "trpo"])
def test_short_run_updates_evaluates_mid_rollout_and_writes_the_run_folder(script, tmp_path):
    result = run_script(script, *SMOKE, "--runs-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    # evaluations at exact multiples of --eval-freq (300 falls inside the second rollout)
    _, summary = check_run_folder(single_run_dir(tmp_path), expected_steps=[300, 600], total_timesteps=600)
    assert summary["update_steps"] == 3  # rollouts of 256, 256 and the last 88 steps


def test_gae_worked_example_termination_versus_truncation():
    m = load_script("ppo")
    t = lambda *x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    # step 1 terminates (no bootstrap); step 3 is truncated by the time limit (bootstraps from V(final) = 2)
    advantages, returns = m.gae(
        rewards=t(1, 2, 3, 4),
        values=t(1, 1, 1, 1),
        next_values=t(1, 99, 1, 2),
        terminated=t(0, 1, 0, 0),
        episode_end=t(0, 1, 0, 1),
        gamma=0.5,
        lam=0.5,
    )
    # deltas: 1 + .5 - 1 = .5 | 2 - 1 = 1 | 3 + .5 - 1 = 2.5 | 4 + .5 * 2 - 1 = 4
    assert advantages.tolist() == pytest.approx([0.5 + 0.25 * 1, 1.0, 2.5 + 0.25 * 4, 4.0])
    assert returns.tolist() == pytest.approx([1.75, 2.0, 4.5, 5.0])


@pytest.mark.parametrize("script", ["ppo", "trpo"])
def test_rollout_bootstraps_truncation_from_the_true_final_observation(script, monkeypatch, tmp_path):
    m = load_script(script)
    rollouts = []
    agent_cls = getattr(m, script.upper())
    monkeypatch.setattr(agent_cls, "update", lambda self, data: rollouts.append((self, data)) or {})
    args = m.Args(env_id="PG1", total_timesteps=1100, num_steps=1100, eval_freq=0, cuda=False, runs_dir=str(tmp_path))
    check_args(m, args)
    m.train(args)
    agent, data = rollouts[0]
    assert data["episode_end"].nonzero().flatten().tolist() == [999] and not data["terminated"].any()
    final_obs_value = data["next_values"][999]
    assert final_obs_value != 0 and final_obs_value != data["values"][1000]  # V(final obs), not V(reset obs)
    assert torch.equal(data["next_values"][:999], data["values"][1:1000])
    assert torch.allclose(data["returns"], data["advantages"] + data["values"])


def test_ppo_clipped_objective_on_hand_made_ratios():
    m = load_script("ppo")
    ratio = torch.tensor([0.5, 0.9, 1.1, 1.5, 0.5, 1.5])
    adv = torch.tensor([1.0, 1.0, 1.0, 1.0, -1.0, -1.0])
    # A > 0: min(r, clip(r)) -> 0.5, 0.9, 1.1, 1.2 ; A < 0: min(-r, -clip(r)) -> -0.8, -1.5
    expected = -(0.5 + 0.9 + 1.1 + 1.2 - 0.8 - 1.5) / 6
    assert float(m.clipped_surrogate_loss(ratio, adv, 0.2)) == pytest.approx(expected)


def test_conjugate_gradient_matches_a_direct_solve():
    m = load_script("trpo")
    g = torch.Generator().manual_seed(0)
    a = torch.randn(6, 6, generator=g, dtype=torch.float64)
    matrix = a @ a.T + 0.5 * torch.eye(6, dtype=torch.float64)
    b = torch.randn(6, generator=g, dtype=torch.float64)
    x = m.conjugate_gradient(lambda v: matrix @ v, b, iters=15)
    assert torch.allclose(x, torch.linalg.solve(matrix, b), atol=1e-8)


def tiny_actor(m):
    torch.manual_seed(0)
    return m.Actor(3, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), (4,)).double()


def frozen_dist(actor, obs):
    """pi_old: the policy's distribution at its current parameters, without a graph."""
    with torch.no_grad():
        return actor.dist(obs)


def test_mean_kl_is_sb3_contribs_kl_new_old_averaged_over_states_and_dimensions():
    """Two diagonal Gaussians with |A| = 3, written out by hand. The old form, KL(old || new) summed over the
    action dimensions, gives a value about |A| times larger and fails this test."""
    m = load_script("trpo")
    actor = m.Actor(2, np.full(3, -1.0), np.full(3, 1.0), (4,)).double()
    obs = torch.randn(5, 2, dtype=torch.float64)
    with torch.no_grad():
        new_mean, new_std = actor.mean(obs), actor.log_std.exp().expand(5, 3)
    old_mean, old_std = (
        new_mean + torch.tensor([0.3, -0.1, 0.2], dtype=torch.float64),
        torch.tensor([0.5, 1.5, 1.0], dtype=torch.float64).expand(5, 3),
    )
    old_dist = torch.distributions.Normal(old_mean, old_std)
    # KL(N(m1, s1) || N(m2, s2)) = log(s2 / s1) + (s1^2 + (m1 - m2)^2) / (2 s2^2) - 1/2, per dimension
    per_dim = torch.log(old_std / new_std) + (new_std**2 + (new_mean - old_mean) ** 2) / (2 * old_std**2) - 0.5
    expected = per_dim.mean()
    assert float(m.mean_kl(actor, obs, old_dist).detach()) == pytest.approx(float(expected), rel=1e-12)
    # the old form, KL(old || new) summed over dimensions, is another number altogether here
    summed_old_new = torch.distributions.kl_divergence(old_dist, actor.dist(obs)).sum(-1).mean()
    assert float(summed_old_new.detach()) != pytest.approx(float(expected), rel=0.1)


def test_fisher_vector_product_equals_the_explicit_kl_hessian():
    m = load_script("trpo")
    actor, obs = tiny_actor(m), torch.randn(10, 3, dtype=torch.float64)
    old_dist = frozen_dist(actor, obs)
    params = list(actor.parameters())
    flat = torch.nn.utils.parameters_to_vector(params).detach()

    def kl_of(vector):  # KL as a function of the flat parameter vector, for torch.autograd.functional.hessian
        shapes, offset, tensors = [p.shape for p in params], 0, []
        for shape in shapes:
            n = int(np.prod(shape))
            tensors.append(vector[offset : offset + n].reshape(shape))
            offset += n
        log_std, w1, b1, w2, b2 = tensors  # a module yields its own parameters before its children's
        mean = torch.tanh(obs @ w1.T + b1) @ w2.T + b2
        new = torch.distributions.Normal(mean, log_std.exp())
        return torch.distributions.kl_divergence(new, old_dist).mean()  # over states and dimensions

    hessian = torch.autograd.functional.hessian(kl_of, flat)
    v = torch.randn(len(flat), dtype=torch.float64)
    kl_grad = m.flat_grad(m.mean_kl(actor, obs, old_dist), params, create_graph=True)
    fvp = m.fisher_vector_product(params, kl_grad, v, damping=0.1)
    assert torch.allclose(fvp, hessian @ v + 0.1 * v, atol=1e-8)
    # the graph is kept: a second product with the same KL gradient works and is linear
    assert torch.allclose(m.fisher_vector_product(params, kl_grad, 2 * v, damping=0.1), 2 * fvp, atol=1e-8)


def test_line_search_rejects_a_step_that_breaks_the_kl_bound():
    m = load_script("trpo")
    actor, obs = tiny_actor(m), torch.randn(10, 3, dtype=torch.float64)
    old_dist = frozen_dist(actor, obs)
    kl = lambda: m.mean_kl(actor, obs, old_dist)  # noqa: E731

    def search(step):  # an objective that improves by 1 wherever the step lands
        one, zero = torch.tensor(1.0), torch.tensor(0.0)
        return m.line_search(actor, step, lambda: one, kl, old_objective=zero, target_kl=0.01, shrink=0.8, max_iter=10)

    before = torch.nn.utils.parameters_to_vector(actor.parameters()).clone()
    huge = torch.zeros_like(before)
    huge[:2] = 50.0  # log-std (the first parameter) + 50 even after 10 shrinks of 0.8: KL far above 0.01
    accepted, objective, step_kl = search(huge)
    assert not accepted and float(objective) == 0.0 and float(step_kl) == 0.0
    assert torch.equal(torch.nn.utils.parameters_to_vector(actor.parameters()), before)  # restored
    small = torch.zeros_like(before)
    small[:2] = 0.01  # within the bound and improving: accepted at once
    accepted, objective, step_kl = search(small)
    assert accepted and float(objective) == 1.0 and 0 < float(step_kl) < 0.01
    assert torch.allclose(torch.nn.utils.parameters_to_vector(actor.parameters()), before + small)
    # the bound is strict, as in sb3-contrib: a step whose KL equals target_kl exactly is refused
    actor_kl = float(kl().detach())
    accepted, _, _ = m.line_search(
        actor,
        torch.zeros_like(before),
        objective=lambda: torch.tensor(1.0),
        kl=kl,
        old_objective=torch.tensor(0.0),
        target_kl=actor_kl,
        shrink=0.8,
        max_iter=1,
    )
    assert not accepted


def test_trpo_update_logs_the_accepted_step():
    m = load_script("trpo")
    torch.manual_seed(0)
    args = m.Args(cuda=False, batch_size=16, update_epochs=1)
    agent = m.TRPO(args, 4, np.full(3, -1.0), np.full(3, 1.0), torch.device("cpu"))
    obs = torch.randn(64, 4)
    with torch.no_grad():
        dist = agent.actor.dist(obs)
        actions = dist.sample()
        log_probs = dist.log_prob(actions).sum(-1)
    rollout = {
        "obs": obs,
        "actions": actions,
        "log_probs": log_probs,
        "advantages": torch.randn(64),
        "returns": torch.randn(64),
    }
    losses = agent.update(rollout)
    assert float(losses["line_search_accepted"]) == 1.0
    # after the step: a KL inside the bound, measured again here, and a surrogate that went up from about 0
    with torch.no_grad():
        assert float(losses["kl"]) == pytest.approx(float(m.mean_kl(agent.actor, obs, dist)), rel=1e-5)
    assert 0 < float(losses["kl"]) < args.target_kl and float(losses["policy_objective"]) > 1e-4
