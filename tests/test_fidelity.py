"""The switches that reproduce what the paper's library (OPRL) did where it differs from the algorithms'
authors: network initialisation, TQC's dropped atoms and sampled evaluation, and training resets."""

import json
import os

import numpy as np
import pytest
import torch
from conftest import ALL_SCRIPTS, OFF_POLICY, check_args, load_package, load_script

H = load_package()

AGENTS = {"sac": "SAC", "ddpg": "DDPG", "td3": "TD3", "tqc": "TQC", "redq": "REDQ", "droq": "DroQ"}
AUTHORS_INIT = {"ddpg": "torch", "td3": "torch", "sac": "torch", "tqc": "torch", "redq": "xavier", "droq": "xavier"}


def agent_of(script, **overrides):
    m = load_script(script)
    args = m.Args(cuda=False, batch_size=16, critic_hidden_sizes=(16, 8), actor_hidden_sizes=(16, 8), **overrides)
    return m, getattr(m, AGENTS[script])(args, 6, np.full(2, -1.0), np.full(2, 1.0), torch.device("cpu"))


def linear_members(module, m):
    """(weight matrix, bias) of every member of every linear layer, stacked members one by one."""
    out = []
    for layer in module.modules():
        if isinstance(layer, torch.nn.Linear):
            out.append((layer.weight.detach(), layer.bias.detach()))
        elif isinstance(layer, m.EnsembleLinear):
            out += [(w.detach(), b.detach()) for w, b in zip(layer.weight, layer.bias)]
    return out


# (actor, critic) hidden layers of each script's defaults, as its Args docstrings cite them (the short runs of the
# other tests use smaller networks; these are what a user's run gets)
AUTHORS_SHAPES = {s: ((256, 256), (256, 256)) for s in ("sac", "td3", "ddpg", "redq", "droq", "sac_lag")}
AUTHORS_SHAPES |= {"tqc": ((256, 256), (512, 512, 512))} | {s: ((64, 64), (64, 64)) for s in ("ppo", "trpo", "ppo_lag")}


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_default_networks_have_the_authors_shapes(script):
    m = load_script(script)
    args = m.Args()
    assert (args.actor_hidden_sizes, args.critic_hidden_sizes) == AUTHORS_SHAPES[script]
    if script in AGENTS:  # and the agent builds them: every hidden layer of the stacked critics that wide
        agent = getattr(m, AGENTS[script])(args, 6, np.full(2, -1.0), np.full(2, 1.0), torch.device("cpu"))
        assert tuple(layer.weight.shape[-1] for layer in agent.critic.layers) == AUTHORS_SHAPES[script][1]


@pytest.mark.parametrize("script", OFF_POLICY)
def test_default_initialisation_is_the_authors(script):
    m, agent = agent_of(script)
    assert m.Args().init == AUTHORS_INIT[script]
    members = linear_members(agent.critic, m) + linear_members(agent.actor, m)
    biases_zero = all(torch.count_nonzero(b) == 0 for _, b in members)
    assert biases_zero == (AUTHORS_INIT[script] == "xavier")  # nn.Linear's default draws non-zero biases


@pytest.mark.parametrize("script", OFF_POLICY)
@pytest.mark.parametrize("scheme", ["xavier", "orthogonal"])
def test_initialisation_schemes_reach_every_layer_and_every_member(script, scheme):
    m, agent = agent_of(script, init=scheme)
    members = linear_members(agent.critic, m) + linear_members(agent.actor, m)
    assert len(members) >= 6
    for w, b in members:
        assert torch.count_nonzero(b) == 0
        if scheme == "orthogonal":  # orthonormal rows or columns, scaled by the gain sqrt(2)
            small = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
            assert torch.allclose(small, 2 * torch.eye(len(small)), atol=1e-5)
        else:
            fan_in, fan_out = w.shape
            assert w.abs().max() <= (6 / (fan_in + fan_out)) ** 0.5 + 1e-7
    # the target networks start as copies of the re-initialised online networks
    for online, target in zip(agent.critic.parameters(), agent.critic_target.parameters()):
        assert torch.equal(online, target)
    if hasattr(agent, "actor_target"):
        for online, target in zip(agent.actor.parameters(), agent.actor_target.parameters()):
            assert torch.equal(online, target)
    # stacked members stay independent
    first = [layer for layer in agent.critic.modules() if isinstance(layer, m.EnsembleLinear)][0]
    if first.weight.shape[0] > 1:
        assert not torch.equal(first.weight[0], first.weight[1])


def test_tqc_drops_in_total_what_oprl_dropped():
    _, default = agent_of("tqc")
    assert default.quantiles_kept == 125 - 10  # Kuznetsov et al.: d = 2 per critic, 5 critics
    _, oprl = agent_of("tqc", top_quantiles_to_drop_total=2)
    assert oprl.quantiles_kept == 123
    m = load_script("tqc")
    with pytest.raises(H.ArgumentError, match="--top-quantiles-to-drop-total"):
        check_args(m, m.Args(top_quantiles_to_drop_total=125))


def test_tqc_eval_sample_evaluates_a_policy_sample():
    m = load_script("tqc")
    torch.manual_seed(0)
    mean_actor = m.Actor(6, np.full(2, -1.0), np.full(2, 1.0), (16,))
    sampling = m.Actor(6, np.full(2, -1.0), np.full(2, 1.0), (16,), eval_sample=True)
    sampling.load_state_dict(mean_actor.state_dict())
    obs = torch.randn(32, 6)
    assert torch.equal(mean_actor.act(obs), mean_actor.act(obs))
    torch.manual_seed(1)
    sampled = sampling.act(obs)
    torch.manual_seed(1)
    assert torch.allclose(sampled, sampling.sample(obs)[0])
    assert not torch.allclose(sampled, mean_actor.act(obs))


class ResetRecorder:
    """The real environment, with the seed of every reset() recorded."""

    def __init__(self, env, seeds):
        self.env, self.seeds = env, seeds
        self.action_space, self.observation_space = env.action_space, env.observation_space

    def reset(self, seed=None):
        self.seeds.append(seed)
        return self.env.reset(seed=seed)

    def step(self, action):
        return self.env.step(action)

    def close(self):
        self.env.close()


@pytest.mark.parametrize("script", ["sac", "ppo"])
@pytest.mark.parametrize("reseed", [False, True])
def test_training_resets_are_seeded_once_or_every_episode(script, reseed, monkeypatch, tmp_path):
    m = load_script(script)
    seeds = []
    real_make_env = m.make_env
    monkeypatch.setattr(m, "make_env", lambda *a, **k: ResetRecorder(real_make_env(*a, **k), seeds))
    extra = {"learning_starts": 400, "batch_size": 32} if script == "sac" else {"num_steps": 200, "batch_size": 50}
    args = m.Args(
        env_id="Hpr",
        seed=7,
        total_timesteps=400,
        eval_freq=0,
        cuda=False,
        runs_dir=str(tmp_path),
        reseed_every_episode=reseed,
        **extra,
    )
    check_args(m, args)
    m.train(args)
    assert len(seeds) >= 3  # random actions topple the hopper within a few dozen steps
    assert seeds[0] == 7
    assert seeds[1:] == ([7] * (len(seeds) - 1) if reseed else [None] * (len(seeds) - 1))


@pytest.mark.parametrize("during_warmup", [False, True])
def test_updates_start_after_the_warm_up_or_with_the_first_batch(during_warmup, tmp_path):
    m = load_script("td3")
    args = m.Args(
        env_id="PG1",
        seed=1,
        total_timesteps=200,
        learning_starts=150,
        batch_size=32,
        buffer_size=500,
        eval_freq=0,
        cuda=False,
        runs_dir=str(tmp_path),
        update_during_warmup=during_warmup,
    )
    check_args(m, args)
    summary = json.load(open(os.path.join(m.train(args), "summary.json")))
    # OPRL's trainer steps from the step where the buffer first holds a batch; ours after the warm-up
    assert summary["update_steps"] == (200 - 32 + 1 if during_warmup else 200 - 150 + 1)
