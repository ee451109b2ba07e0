"""What feeds the update: the training action each script draws and hands the env, what the replay buffer stores
and which rows a minibatch may hold, what the rollout stores, the update schedule, and the counters behind the
paper's metrics (episodes, the evaluation schedule, the test seeds). Real scripts, real envs, in this process."""

import numpy as np
import pytest
import torch
from conftest import ALL_SCRIPTS, check_args, is_off_policy, load_script, read_eval_csv, read_json

OFF = [s for s in ALL_SCRIPTS if is_off_policy(s)]
ON = [s for s in ALL_SCRIPTS if not is_off_policy(s)]
SQUASHED = [s for s in OFF if s not in ("ddpg", "td3")]


def agent_class(m):
    """The script's agent: the class with an explore() method."""
    (cls,) = [v for v in vars(m).values() if isinstance(v, type) and v.__module__ == m.__name__ and "explore" in vars(v)]
    return cls


class Recorder:
    """Wraps the training env (the first one train() makes): each action it is handed, each transition it returns,
    each episode's end, and every underlying env step."""

    def __init__(self, env):
        self.env, self.actions, self.transitions, self.env_steps, self.episode_ends = env, [], [], 0, 0
        self.action_space, self.observation_space = env.action_space, env.observation_space
        self.obs, self.clock = None, []  # the env steps taken after each action
        inner_step = env.env.step

        def count(action):
            self.env_steps += 1
            return inner_step(action)

        env.env.step = count

    def reset(self, seed=None):
        self.obs, info = self.env.reset(seed=seed)
        return self.obs, info

    def step(self, action):
        self.actions.append(np.array(action, copy=True))
        next_obs, reward, cost, terminated, truncated, info = self.env.step(action)
        self.clock.append(self.env_steps)
        self.transitions.append((self.obs.copy(), reward, cost, next_obs.copy(), terminated, truncated))
        self.episode_ends += bool(terminated or truncated)
        self.obs = next_obs
        return next_obs, reward, cost, terminated, truncated, info

    def state_dict(self):
        return self.env.state_dict()

    def close(self):
        self.env.close()


def recorded_run(script, monkeypatch, tmp_path, **overrides):
    """train() for real with its training env, explore() and update() recorded."""
    m = load_script(script)
    record = {"envs": [], "explored": [], "updates": [], "rollouts": [], "buffers": []}
    real_make_env = m.make_env

    def make_env(*a, **k):
        env = real_make_env(*a, **k)
        record["envs"].append(Recorder(env) if not record["envs"] else env)
        return record["envs"][-1]

    cls = agent_class(m)
    real_explore, real_update = cls.explore, cls.update

    def explore(self, obs):
        out = real_explore(self, obs)
        record["explored"].append(out[0][0].clone() if isinstance(out, tuple) else out[0].clone())
        return out

    def update(self, data, *rest):
        record["updates"].append(record["envs"][0].env_steps)
        if isinstance(data, dict):  # on-policy: the rollout as the update sees it
            record["rollouts"].append({k: v.clone() for k, v in data.items()})
        return real_update(self, data, *rest)

    monkeypatch.setattr(m, "make_env", make_env)
    monkeypatch.setattr(cls, "explore", explore)
    monkeypatch.setattr(cls, "update", update)
    if is_off_policy(script):
        real_buffer = m.ReplayBuffer

        class Buffer(real_buffer):
            def __init__(self, *a):
                super().__init__(*a)
                record["buffers"].append(self)

        monkeypatch.setattr(m, "ReplayBuffer", Buffer)
        small = dict(learning_starts=150, batch_size=32, buffer_size=1000)
        small.update(actor_hidden_sizes=(32, 32), critic_hidden_sizes=(32, 32))  # the data path, not the networks
        if script in ("redq", "droq"):
            small["utd_ratio"] = 1
    else:
        small = dict(num_steps=128, batch_size=32)
    settings = dict(env_id="SafetyHopperVelocity", seed=4, total_timesteps=400, eval_freq=0, cuda=False, threads=1)
    args = m.Args(runs_dir=str(tmp_path), **{**settings, **small, **overrides})
    check_args(m, args)
    run_dir = m.train(args)
    return m, args, record, run_dir


@pytest.mark.parametrize("script", OFF)
def test_off_policy_warm_up_acts_uniformly_from_its_own_stream_then_the_policy_acts(script, monkeypatch, tmp_path):
    """The first --learning-starts actions are uniform in the bounds, drawn from default_rng(seed) in order; from
    then on every action the env gets is explore()'s, unchanged; updates start at that step and come one per step."""
    m, args, record, _ = recorded_run(script, monkeypatch, tmp_path)
    env = record["envs"][0]
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(args.seed)
    uniform = [rng.uniform(low, high) for _ in range(args.learning_starts)]
    assert all(np.array_equal(a, u) for a, u in zip(env.actions[: args.learning_starts], uniform))
    policy_actions = env.actions[args.learning_starts :]
    assert len(policy_actions) == len(record["explored"]) == args.total_timesteps - args.learning_starts
    assert all(np.array_equal(a, e.numpy()) for a, e in zip(policy_actions, record["explored"]))
    # one update after every env step from step learning_starts on (the step count includes that step)
    assert record["updates"] == list(range(args.learning_starts, args.total_timesteps + 1))


@pytest.mark.parametrize("script", ["sac", "ddpg"])
def test_update_during_warmup_starts_at_the_first_full_batch(script, monkeypatch, tmp_path):
    _, args, record, _ = recorded_run(script, monkeypatch, tmp_path, update_during_warmup=True)
    assert record["updates"] == list(range(args.batch_size, args.total_timesteps + 1))


@pytest.mark.parametrize("script", ["ddpg", "td3"])
def test_exploration_noise_is_gaussian_scaled_to_the_action_range_and_clipped(script):
    """explore(obs) = clip(mu(obs) + sigma * (high - low) / 2 * N(0, I), low, high), on bounds that are not [-1, 1]."""
    m = load_script(script)
    low, high = np.array([-2.0, 0.0, -0.5]), np.array([2.0, 10.0, 0.5])
    args = m.Args(exploration_noise=0.5, cuda=False)
    torch.manual_seed(7)  # the actor's weights and the observations
    agent = agent_class(m)(args, 5, low, high, torch.device("cpu"))
    obs = torch.randn(256, 5)
    torch.manual_seed(11)
    action = agent.explore(obs)
    torch.manual_seed(11)
    scale = torch.as_tensor((high - low) / 2, dtype=torch.float32)
    expected = agent.actor(obs).detach() + torch.randn(256, 3) * 0.5 * scale
    expected = torch.maximum(torch.minimum(expected, torch.as_tensor(high).float()), torch.as_tensor(low).float())
    assert torch.equal(action, expected)
    # sigma = 0.5 half-ranges: about 4% of the 768 components fall outside, so clipping is exercised at both bounds
    assert (action == torch.as_tensor(high).float()).any() and (action == torch.as_tensor(low).float()).any()


@pytest.mark.parametrize("script", SQUASHED)
def test_the_soft_scripts_explore_with_a_reparameterised_squashed_sample(script):
    """explore(obs) = tanh(mu + sigma * eps) * scale + bias with eps ~ N(0, I): a sample, not the mean."""
    m = load_script(script)
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 10.0])
    args = m.Args(cuda=False)
    check_args(m, args)  # resolves the defaults that depend on the task (SAC-Lag's lambda)
    agent = agent_class(m)(args, 5, low, high, torch.device("cpu"))
    actor, obs = agent.actor, torch.randn(64, 5)
    torch.manual_seed(3)
    action = agent.explore(obs)
    torch.manual_seed(3)
    h = actor.trunk(obs)
    mean, log_std = actor.mean(h), actor.log_std(h).clamp(actor.LOG_STD_MIN, actor.LOG_STD_MAX)
    expected = torch.tanh(mean + log_std.exp() * torch.randn_like(mean)) * actor.action_scale + actor.action_bias
    assert torch.allclose(action, expected, atol=1e-6)
    assert not torch.allclose(action, actor.act(obs), atol=1e-3)
    assert (action >= torch.as_tensor(low)).all() and (action <= torch.as_tensor(high)).all()


@pytest.mark.parametrize("script", ON)
def test_on_policy_stores_the_unclipped_sample_and_hands_the_env_its_clip(script, monkeypatch, tmp_path):
    """The rollout keeps the Gaussian sample (its log-probability is of that sample); only the env's copy is
    clipped to the bounds. Every rollout field is the step's own, across a time-limit truncation (PointCircle1's
    episodes end at 500 steps) that is no termination."""
    m, args, record, _ = recorded_run(script, monkeypatch, tmp_path, env_id="SafetyPointCircle1", total_timesteps=600)
    env = record["envs"][0]
    low, high = torch.as_tensor(env.action_space.low), torch.as_tensor(env.action_space.high)
    explored = torch.stack(record["explored"])
    sent = torch.as_tensor(np.stack(env.actions), dtype=explored.dtype)
    assert torch.equal(sent, explored.clamp(low, high))
    assert ((explored < low) | (explored > high)).any()  # some samples fall outside: the clip is not a no-op
    stored = torch.cat([r["actions"] for r in record["rollouts"]])
    assert torch.equal(stored, explored)
    rewards = torch.cat([r["rewards"] for r in record["rollouts"]])
    obs = torch.cat([r["obs"] for r in record["rollouts"]])
    terminated = torch.cat([r["terminated"] for r in record["rollouts"]])
    ends = torch.cat([r["episode_end"] for r in record["rollouts"]])
    t = env.transitions
    assert torch.equal(obs, torch.as_tensor(np.stack([x[0] for x in t]), dtype=torch.float32))
    assert torch.equal(rewards, torch.tensor([x[1] for x in t], dtype=torch.float32))
    assert terminated.tolist() == [float(x[4]) for x in t]
    assert ends.tolist() == [float(x[4] or x[5]) for x in t]
    assert any(x[5] and not x[4] for x in t)  # the truncation at step 500
    assert [len(r["actions"]) for r in record["rollouts"]] == [128, 128, 128, 128, 88]  # 600 steps: the last short


@pytest.mark.parametrize("script", OFF)
def test_the_buffer_holds_each_transition_as_the_env_gave_it_and_wraps(script, monkeypatch, tmp_path):
    """Row t mod capacity holds transition t (obs, action, reward, cost, true next obs, termination) of the last
    `capacity` transitions; the ring wraps after it is full."""
    _, args, record, _ = recorded_run(script, monkeypatch, tmp_path, buffer_size=300)
    env, rb = record["envs"][0], record["buffers"][0]
    assert rb.size == 300 and rb.pos == args.total_timesteps % 300
    for t in range(args.total_timesteps - 300, args.total_timesteps):
        obs, reward, cost, next_obs, terminated, _ = env.transitions[t]
        row = t % 300
        assert np.array_equal(rb.obs[row], obs.astype(np.float32))
        assert np.array_equal(rb.actions[row], env.actions[t].astype(np.float32))
        assert rb.rewards[row, 0] == np.float32(reward) and rb.costs[row, 0] == np.float32(cost)
        assert np.array_equal(rb.next_obs[row], next_obs.astype(np.float32))
        assert rb.terminations[row, 0] == float(terminated)


@pytest.mark.parametrize("script", OFF)
def test_a_minibatch_draws_uniformly_from_the_rows_held_with_the_seeded_stream(script):
    """Before the ring is full only the rows written can be drawn, all of them alike; the draws are those of
    default_rng(seed); after it wraps every row can be."""
    m = load_script(script)
    rb = m.ReplayBuffer(50, 2, 1, torch.device("cpu"), seed=9)
    for i in range(20):
        rb.add(np.full(2, i), np.zeros(1), 0.0, 0.0, np.full(2, i), False)
    drawn = torch.cat([rb.sample(500)[0][:, 0] for _ in range(40)]).long()
    counts = torch.bincount(drawn, minlength=50)
    assert counts[20:].sum() == 0 and (counts[:20] > 0).all()
    assert counts[:20].float().std() / counts[:20].float().mean() < 0.1  # 1,000 per row expected: uniform
    replay = np.random.default_rng(9)
    rb2 = m.ReplayBuffer(50, 2, 1, torch.device("cpu"), seed=9)
    for i in range(20):
        rb2.add(np.full(2, i), np.zeros(1), 0.0, 0.0, np.full(2, i), False)
    assert rb2.sample(64)[0][:, 0].long().tolist() == replay.integers(0, 20, 64).tolist()
    for i in range(20, 70):  # wraps: rows 0-19 now hold 50-69
        rb.add(np.full(2, i), np.zeros(1), 0.0, 0.0, np.full(2, i), False)
    drawn = torch.cat([rb.sample(500)[0][:, 0] for _ in range(20)]).long()
    assert set(drawn.tolist()) == set(range(20, 70))


@pytest.mark.parametrize("script", ["sac", "td3", "ppo", "trpo"])
def test_under_action_repeat_steps_episodes_and_evaluations_count_env_steps(script, monkeypatch, tmp_path):
    """--action-repeat 3: the step count is the env steps taken (fewer at an episode's end), the episodes those
    that ended, an evaluation falls at the first step at or past each multiple of --eval-freq and once at the
    end, and each plays the run's fixed test seeds, disjoint from the training seeds."""
    from benchmark import evaluation

    seeds, real_eval_seeds = [], evaluation.eval_seeds
    monkeypatch.setattr(evaluation, "eval_seeds", lambda seed, n: seeds.append(real_eval_seeds(seed, n)) or seeds[-1])
    # 450 steps: the last multiple of 100 is passed at 402, so only the rule "once at the end" evaluates at 450
    _, args, record, run_dir = recorded_run(
        script, monkeypatch, tmp_path, action_repeat=3, eval_freq=100, eval_episodes=2, eval_mode="inline", total_timesteps=450
    )
    env = record["envs"][0]
    summary = read_json(run_dir, "summary.json")
    assert summary["global_step"] == env.env_steps == env.clock[-1] >= args.total_timesteps
    assert summary["episodes"] == env.episode_ends > 0
    steps_per_action = np.diff([0, *env.clock])
    assert steps_per_action.max() == 3 and (steps_per_action < 3).any()  # an episode ended inside a repeat
    expected, next_eval = [], 100
    for step in env.clock:
        if step >= next_eval or step >= args.total_timesteps:
            expected.append(step)
            next_eval = (step // 100 + 1) * 100
    _, rows = read_eval_csv(run_dir)
    assert [int(r["global_step"]) for r in rows] == expected
    assert seeds == [[10**6 + 4000, 10**6 + 4001]]  # training seed 4; every training seed is below 10**6
