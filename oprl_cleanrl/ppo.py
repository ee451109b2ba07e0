"""Proximal Policy Optimization (PPO, clipped surrogate) on Safety-Gymnasium, cost-aware.

Schulman et al. 2017, "Proximal Policy Optimization Algorithms" (arXiv:1707.06347). The benchmark ran PPO
with Stable-Baselines3's defaults (paper, sec. 4.1), so those are the defaults here: 2048-step rollouts,
10 epochs of minibatch 64, GAE(0.95), clip 0.2, 64-64 tanh networks, Adam 3e-4.
Benchmark protocol: "Safer Reinforcement Learning by Going Off-policy: a Benchmark".
Run: python oprl_cleanrl/ppo.py --env-id SafetyPointButton1
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from benchmark import cli
from benchmark.args import CommonArgs
from benchmark.checkpoint import Checkpoint
from benchmark.envs import EnvSpec, make_env
from benchmark.evaluation import ActorRecipe, Evaluator
from benchmark.faults import require, require_common_algorithm_fields, require_memory
from benchmark.machine import setup_torch
from benchmark.recorder import Recorder


@dataclass
class Args(CommonArgs):
    # --- experiment (the other common fields: benchmark/args.py) ---
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """name of the experiment; part of the run folder name"""
    total_timesteps: int = 1_000_000
    """environment steps to train for (the paper: 1M for PPO)"""
    # --- algorithm (Stable-Baselines3 2.3 PPO defaults, as the paper ran them) ---
    num_steps: int = 2048
    """environment steps per rollout (SB3: n_steps 2048)"""
    gamma: float = 0.99
    """discount factor (SB3: 0.99)"""
    gae_lambda: float = 0.95
    """lambda of generalised advantage estimation (SB3: 0.95)"""
    learning_rate: float = 3e-4
    """Adam learning rate of policy and value network (SB3: 3e-4)"""
    update_epochs: int = 10
    """passes over each rollout (SB3: n_epochs 10)"""
    batch_size: int = 64
    """minibatch size (SB3: batch_size 64)"""
    clip_coef: float = 0.2
    """epsilon of the clipped surrogate objective (Schulman et al. 2017; SB3: 0.2)"""
    ent_coef: float = 0.0
    """entropy bonus coefficient (SB3: 0.0)"""
    vf_coef: float = 0.5
    """value loss coefficient (SB3: 0.5)"""
    max_grad_norm: float = 0.5
    """global gradient-norm clip (SB3: 0.5)"""
    norm_adv: bool = True
    """normalise advantages within each minibatch (SB3: normalize_advantage)"""
    actor_hidden_sizes: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the policy, tanh activations (SB3 MlpPolicy: 64-64)"""
    critic_hidden_sizes: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the separate value network, tanh activations (SB3 MlpPolicy: 64-64)"""


# ===================== Algorithm: PPO networks =====================
def mlp(sizes, out_features: int, out_gain: float) -> nn.Sequential:
    """Tanh MLP with SB3's orthogonal initialisation: gain sqrt(2) inside, `out_gain` at the output."""
    layers = []
    for i, o in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(i, o), nn.Tanh()]
    layers.append(nn.Linear(sizes[-1], out_features))
    for layer in layers:
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, out_gain if layer is layers[-1] else math.sqrt(2))
            nn.init.zeros_(layer.bias)
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Gaussian policy with a state-independent log standard deviation; actions are clipped to the bounds
    only when sent to the environment (the log-probability is that of the unclipped sample, as in SB3)."""

    def __init__(self, obs_dim: int, low, high, hidden: tuple[int, ...]):
        super().__init__()
        self.mean = mlp((obs_dim, *hidden), len(low), out_gain=0.01)
        self.log_std = nn.Parameter(torch.zeros(len(low)))  # SB3: log_std_init 0
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))

    def dist(self, obs) -> torch.distributions.Normal:
        # no argument validation: it costs more than the policy itself at batch size 1 in the rollout loop
        return torch.distributions.Normal(self.mean(obs), self.log_std.exp(), validate_args=False)

    def act(self, obs):
        """Deterministic action for evaluation: the mean, clipped to the bounds."""
        return self.mean(obs).clamp(self.low, self.high)


def gae(rewards, values, next_values, terminated, episode_end, gamma: float, lam: float):
    """Generalised advantage estimation over a rollout of T steps (arrays of shape (T,)).
    `next_values[t]` is V of the true next observation, the final one when an episode ended at t:
    termination cuts the bootstrap, while truncation keeps it; either ends the advantage recursion."""
    advantages = torch.zeros_like(rewards)
    running = torch.zeros(())
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * next_values[t] * (1 - terminated[t]) - values[t]
        running = delta + gamma * lam * (1 - episode_end[t]) * running
        advantages[t] = running
    return advantages, advantages + values


# ===================== Algorithm: PPO update =====================
def clipped_surrogate_loss(ratio, advantages, clip_coef: float):
    """Negative clipped surrogate objective: -E[min(r A, clip(r, 1 - eps, 1 + eps) A)]."""
    return -torch.min(ratio * advantages, ratio.clamp(1 - clip_coef, 1 + clip_coef) * advantages).mean()


class PPO:
    def __init__(self, args: Args, obs_dim: int, low, high, device):
        self.args = args
        self.actor = Actor(obs_dim, low, high, args.actor_hidden_sizes).to(device)
        self.critic = mlp((obs_dim, *args.critic_hidden_sizes), 1, out_gain=1.0).to(device)
        params = list(self.actor.parameters()) + list(self.critic.parameters())
        self.opt = torch.optim.Adam(params, lr=args.learning_rate, eps=1e-5)  # SB3's Adam epsilon

    @torch.no_grad()
    def explore(self, obs):
        """Training action (unclipped sample), its log-probability and the state's value."""
        dist = self.actor.dist(obs)
        action = dist.sample()
        return action, dist.log_prob(action).sum(-1), self.critic(obs).squeeze(-1)

    @torch.no_grad()
    def value(self, obs):
        return self.critic(obs).squeeze(-1)

    def update(self, rollout: dict):
        """`update_epochs` passes of minibatch steps on the clipped surrogate and the value loss."""
        n = len(rollout["obs"])
        for _ in range(self.args.update_epochs):
            for idx in torch.randperm(n, device=rollout["obs"].device).split(self.args.batch_size):
                obs, advantages = rollout["obs"][idx], rollout["advantages"][idx]
                if self.args.norm_adv and len(idx) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                dist = self.actor.dist(obs)
                log_prob = dist.log_prob(rollout["actions"][idx]).sum(-1)
                ratio = (log_prob - rollout["log_probs"][idx]).exp()
                policy_loss = clipped_surrogate_loss(ratio, advantages, self.args.clip_coef)
                value_loss = F.mse_loss(self.critic(obs).squeeze(-1), rollout["returns"][idx])
                entropy = dist.entropy().sum(-1).mean()
                loss = policy_loss + self.args.vf_coef * value_loss - self.args.ent_coef * entropy
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(self.opt.param_groups[0]["params"], self.args.max_grad_norm)
                self.opt.step()
        return {
            "policy_loss": policy_loss,
            "value_loss": value_loss,
            "entropy": entropy,
            "clip_fraction": ((ratio - 1).abs() > self.args.clip_coef).float().mean(),
        }

    def networks(self) -> dict:
        """The networks saved to model.pt, by name."""
        return {"actor": self.actor, "critic": self.critic}


# ===================== Algorithm: argument checks =====================
def check_algorithm_args(args: Args) -> None:
    """The fields this script declares; check_args calls it after the CommonArgs checks."""
    require_common_algorithm_fields(args)
    for name in ("num_steps", "update_epochs"):
        require(args, name, getattr(args, name) >= 1, "an integer >= 1")
    require(args, "batch_size", args.batch_size <= args.num_steps, f"at most --num-steps ({args.num_steps})")
    require(args, "gae_lambda", 0.0 <= args.gae_lambda <= 1.0, "in [0, 1]")
    require(args, "clip_coef", args.clip_coef > 0, "a clipping range > 0")
    require(args, "max_grad_norm", args.max_grad_norm > 0, "a gradient norm > 0")
    for name in ("vf_coef", "ent_coef"):
        require(args, name, getattr(args, name) >= 0, "a loss weight >= 0")


# ===================== Cost-aware evaluation: one test episode =====================
def play_test_episode(env, actor: Actor, seed: int) -> tuple[float, float, int]:
    """One episode of the paper's protocol, as the evaluation workers play it: reset with the test seed, act
    with the deterministic policy, sum the undiscounted rewards (J^R) and costs (J^C), count the env steps."""
    obs, _ = env.reset(seed=seed)
    ep_return = ep_cost = 0.0
    length, done = 0, False
    while not done:
        action = actor.act(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
        obs, reward, cost, terminated, truncated, info = env.step(action)
        ep_return += reward
        ep_cost += cost
        length += info["env_steps"]
        done = terminated or truncated
    return ep_return, ep_cost, length


# ===================== Training loop =====================
def train(args: Args) -> str:
    """Train one agent; returns the run folder."""
    device = setup_torch(args)
    env = make_env(EnvSpec.of(args))
    obs_dim, low, high = env.observation_space.shape[0], env.action_space.low, env.action_space.high
    agent = PPO(args, obs_dim, low, high, device)
    # rollout storage: one row per step of a rollout, preallocated on the device
    shapes = dict(
        obs=(obs_dim,), actions=(len(low),), log_probs=(), rewards=(), values=(), next_values=(), terminated=(), episode_end=()
    )
    floats_per_step = sum(math.prod(shape) for shape in shapes.values())  # an observation, an action, scalars
    require_memory(4 * args.num_steps * floats_per_step, "--num-steps", args.num_steps)  # float32
    rollout = {k: torch.zeros((args.num_steps, *shape), device=device) for k, shape in shapes.items()}
    # the actor under test, as a picklable recipe: evaluation workers, videos and --load-model rebuild it
    actor_recipe = ActorRecipe(Actor, play_test_episode, obs_dim, low, high, args.actor_hidden_sizes)
    recorder = Recorder(args)  # the run folder: config.json now, eval.csv as evaluations end, summary.json last
    evaluator = Evaluator(args, actor_recipe, recorder)
    # a checkpoint is taken between rollouts: none is half-collected
    checkpoint = Checkpoint(args, recorder, evaluator=evaluator, agent=agent, env=env)
    obs, _ = env.reset(seed=args.seed)  # seeded once: later episodes draw fresh layouts, unless reseeded
    global_step = 0  # environment steps so far: the clock of training, evaluation and J^CR
    next_eval = args.eval_freq
    obs_t = torch.as_tensor(obs, dtype=torch.float32, device=device)
    if checkpoint.resuming:  # the same command again after a stop: continue where the checkpoint left off
        loop = checkpoint.restore()
        obs_t, global_step, next_eval = loop["obs"].to(device), loop["global_step"], loop["next_eval"]
    try:
        while global_step < args.total_timesteps:
            # ---- collect a rollout with the current (fixed) policy; every step counts towards J^CR ----
            steps = 0
            while steps < args.num_steps and global_step < args.total_timesteps:
                action, log_prob, value = agent.explore(obs_t[None])
                clipped = action[0].clamp(agent.actor.low, agent.actor.high).cpu().numpy()
                next_obs, reward, cost, terminated, truncated, info = env.step(clipped)
                global_step += info["env_steps"]  # one action: --action-repeat env steps (fewer at an episode end)
                recorder.record_step(global_step, reward, cost, episode_over=terminated or truncated)
                transition = dict(
                    obs=obs_t,
                    actions=action[0],
                    log_probs=log_prob[0],
                    values=value[0],
                    rewards=reward,
                    terminated=float(terminated),
                    episode_end=float(terminated or truncated),
                )
                for key, v in transition.items():
                    rollout[key][steps] = v
                next_obs_t = torch.as_tensor(next_obs, dtype=torch.float32, device=device)
                if terminated or truncated:
                    # truncation bootstraps from the value of the true final observation
                    rollout["next_values"][steps] = 0.0 if terminated else agent.value(next_obs_t[None])[0]
                    next_obs, _ = env.reset(seed=args.seed if args.reseed_every_episode else None)
                    evaluator.poll()  # write the evaluations that finished meanwhile
                    next_obs_t = torch.as_tensor(next_obs, dtype=torch.float32, device=device)
                obs_t = next_obs_t
                steps += 1
                # evaluate every --eval-freq steps and once at the end (the paper's protocol)
                if args.eval_freq and (global_step >= next_eval or global_step >= args.total_timesteps):
                    evaluator.submit(global_step, agent.actor, recorder.train_stats())
                    next_eval = (global_step // args.eval_freq + 1) * args.eval_freq

            # ---- advantages and returns, then the policy update ----
            data = {k: v[:steps] for k, v in rollout.items()}
            ended = data["episode_end"].bool()
            following = torch.cat([data["values"][1:], agent.value(obs_t[None])])  # V(s_{t+1}) within episodes
            data["next_values"] = torch.where(ended, data["next_values"], following)
            inputs = {k: data[k] for k in ("rewards", "values", "next_values", "terminated", "episode_end")}
            data["advantages"], data["returns"] = gae(**inputs, gamma=args.gamma, lam=args.gae_lambda)
            recorder.record_update(agent.update(data))
            if checkpoint.due(global_step):  # every --checkpoint-minutes, at the end, and on Ctrl-C / SIGTERM
                checkpoint.save(obs=obs_t, global_step=global_step, next_eval=next_eval)
        evaluator.finish()  # the run ends only after its last evaluation is written
        recorder.finish(agent.networks(), actor_recipe)
    finally:
        evaluator.close()
        recorder.close()
        env.close()
    return recorder.dir


def main():
    cli.main(Args, train, check_algorithm_args, Actor, play_test_episode)


if __name__ == "__main__":
    main()
