"""SAC-Lag: Soft Actor-Critic under a cost limit, with a Lagrange multiplier, on Safety-Gymnasium.

A fork of sac.py (`diff sac.py sac_lag.py` shows the constraint and nothing else): a cost critic with its own
Bellman target, a multiplier lambda >= 0 that rises while the episode cost exceeds --cost-limit, and the
actor loss (alpha * log pi - Q_R + lambda * Q_C) / (1 + lambda). --cost-critics 4 --cost-critic-ucb 0.5 (off by
default) judges the actor by a pessimistic Q_C instead, the upper confidence bound of an ensemble (CAL's).
Ha et al. 2020, "Learning to Walk in the Real World with Minimal Human Effort" (arXiv:2002.08550), for
SAC-Lag; the multiplier and its defaults (learning rate, warm-up, per-task values) follow OmniSafe 0.5.0's
SACLag (Ji et al. 2023, arXiv:2305.09304; its configs at commit 15603dd).
Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications" (arXiv:1812.05905).
Benchmark protocol: "Safer Reinforcement Learning by Going Off-policy: a Benchmark".
Run: python oprl_cleanrl/sac_lag.py --env-id SafetyCarButton1
"""

from __future__ import annotations

import collections
import copy
import math
import os
from dataclasses import dataclass
from typing import Literal

import numpy as np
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
    """environment steps to train for (the paper: 1M for SAC)"""
    # --- algorithm ---
    buffer_size: int = 1_000_000
    """replay buffer capacity (benchmark default, as Haarnoja et al. 2018)"""
    gamma: float = 0.99
    """discount factor (Haarnoja et al. 2018, Table 1)"""
    tau: float = 0.005
    """Polyak averaging factor of the target critics (Haarnoja et al. 2018, Table 1)"""
    batch_size: int = 128
    """minibatch size (the benchmark's default; Haarnoja et al. use 256)"""
    learning_starts: int = 10_000
    """uniformly random warm-up steps before learning starts (softlearning's n_initial_exploration_steps)"""
    update_during_warmup: bool = False
    """take gradient steps during the random warm-up too, from the first full batch on, as OPRL's trainer
    (the paper's library) did; by default learning starts after --learning-starts steps"""
    policy_lr: float = 3e-4
    """Adam learning rate of the actor and the entropy temperature (Haarnoja et al. 2018, Table 1)"""
    q_lr: float = 3e-4
    """Adam learning rate of the critics (Haarnoja et al. 2018, Table 1)"""
    actor_hidden_sizes: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the actor (Haarnoja et al. 2018: two layers of 256)"""
    critic_hidden_sizes: tuple[int, ...] = (256, 256)
    """hidden layer sizes of each critic (Haarnoja et al. 2018: two layers of 256)"""
    init: Literal["torch", "xavier", "orthogonal"] = "torch"
    """initialisation of the linear layers (default torch: nn.Linear's own, as SB3; softlearning used
    Glorot-uniform);
    orthogonal: gain sqrt(2), zero biases, as OPRL (the paper's library) for DDPG, TD3 and SAC"""
    autotune: bool = True
    """tune the entropy temperature towards a target entropy of -|A|, the entropy of the action in the
    unit box (Haarnoja et al. 2018, sec. 5)"""
    alpha: float = 0.2
    """entropy temperature: fixed value with --no-autotune, ignored otherwise (OPRL, the paper's library:
    --no-autotune --alpha 0.2)"""
    # --- the constraint ---
    cost_limit: float = 25.0
    """episode cost the policy may incur (Safety-Gymnasium's convention, OmniSafe's SACLag default)"""
    lagrange_multiplier_init: float | None = None
    """initial lambda; None: OmniSafe 0.5.0's SACLag value for the task (configs/off-policy/SACLag.yaml at commit
    15603dd): 0.001, and 0 on PointGoal1, PointCircle1, CarGoal1 and CarCircle1 (its per-task values)"""
    lagrange_multiplier_lr: float | None = None
    """Adam learning rate of lambda, one step per gradient update; None: OmniSafe 0.5.0's SACLag value for the
    task: 1e-5, and 5e-7 on PointGoal1, PointCircle1, CarGoal1 and CarCircle1"""
    lagrange_multiplier_warmup: int = 202_000
    """environment steps before lambda's first update (OmniSafe 0.5.0's SACLag: warmup_epochs 100 of 2,000 steps,
    counted from 0, so lambda first moves in epoch 101)"""
    cost_critics: int = 1
    """cost critics, each trained on its own Bellman target (1: OmniSafe's SACLag). CAL (Wu et al. 2024, "Off-Policy
    Primal-Dual Safe Reinforcement Learning", arXiv:2401.14758; its code's Safety-Gym default: 4) trains an
    ensemble so that the actor can be judged by a pessimistic estimate of the cost (--cost-critic-ucb)"""
    cost_critic_ucb: float = 0.0
    """k of the actor's cost estimate mean + k * std over the cost critics, an upper confidence bound that keeps the
    actor from following one critic's errors downwards (CAL's conservative policy optimisation; its default: 0.5);
    0: their mean, the one critic's value with --cost-critics 1"""


# ===================== Algorithm: SAC-Lag networks =====================
def mlp(sizes) -> nn.Sequential:
    layers = []
    for i, o in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(i, o), nn.ReLU()]
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Tanh-squashed Gaussian policy, rescaled to the action bounds."""

    LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # softlearning's clipping of the log standard deviation

    def __init__(self, obs_dim: int, low, high, hidden: tuple[int, ...]):
        super().__init__()
        self.trunk = mlp((obs_dim, *hidden))
        self.mean = nn.Linear(hidden[-1], len(low))
        self.log_std = nn.Linear(hidden[-1], len(low))
        low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)

    def sample(self, obs):
        """Reparameterised action and its log-probability under the squashed Gaussian."""
        h = self.trunk(obs)
        mean, log_std = self.mean(h), self.log_std(h).clamp(self.LOG_STD_MIN, self.LOG_STD_MAX)
        eps = torch.randn_like(mean)
        u = mean + log_std.exp() * eps
        # log-density of tanh(u) in the unit box [-1, 1]^|A|, as SB3, softlearning and the TQC/REDQ authors'
        # code compute it: log N(u) - sum log(1 - tanh(u)^2), the latter in a stable form. The rescaling to
        # the env's bounds below is left out of it, so the target entropy -|A| means the same on every env.
        log_prob = (-0.5 * eps**2 - log_std - 2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
        log_prob -= 0.5 * math.log(2 * math.pi) * mean.shape[-1]  # the normal constant, once per action dimension
        return torch.tanh(u) * self.action_scale + self.action_bias, log_prob

    def act(self, obs):
        """Deterministic action for evaluation: the squashed mean."""
        return torch.tanh(self.mean(self.trunk(obs))) * self.action_scale + self.action_bias


class EnsembleLinear(nn.Module):
    """`n` independent linear layers applied as one batched matmul: (n, B, in) -> (n, B, out). Member k is an
    nn.Linear of its own (its own weights, nn.Linear's initialisation); stacking only batches the products."""

    def __init__(self, n: int, in_features: int, out_features: int):
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation, per member
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n, 1, out_features).uniform_(-bound, bound))

    def forward(self, x):
        return torch.baddbmm(self.bias, x, self.weight)


class CriticEnsemble(nn.Module):
    """`n` independent Q(s, a) MLPs with stacked weights: one forward pass evaluates all of them, and the result
    equals that of n separate critics (no weights are shared; a loss summed over members trains each alone)."""

    def __init__(self, n: int, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        sizes = (obs_dim + act_dim, *hidden)
        self.n = n
        self.layers = nn.ModuleList(EnsembleLinear(n, i, o) for i, o in zip(sizes[:-1], sizes[1:]))
        self.out = EnsembleLinear(n, sizes[-1], 1)

    def forward(self, obs, action):  # -> (n, B)
        x = torch.cat([obs, action], -1).expand(self.n, -1, -1)
        for layer in self.layers:
            x = F.relu(layer(x), inplace=True)
        return self.out(x).squeeze(-1)


def init_weights_(module: nn.Module, scheme: str) -> nn.Module:
    """Re-initialise every linear layer in place, stacked ensemble members one by one. torch keeps nn.Linear's
    default; xavier draws Glorot-uniform weights and zero biases; orthogonal draws orthogonal weights with
    gain sqrt(2) and zero biases (OPRL, the paper's library, on every layer of DDPG, TD3 and SAC)."""
    if scheme == "torch":
        return module
    for layer in module.modules():
        if not isinstance(layer, (nn.Linear, EnsembleLinear)):
            continue
        members = layer.weight if isinstance(layer, EnsembleLinear) else layer.weight[None]
        for w in members:  # each (in, out) or (out, in) matrix of one member
            if scheme == "xavier":
                nn.init.xavier_uniform_(w)
            else:
                nn.init.orthogonal_(w, gain=math.sqrt(2))
        nn.init.zeros_(layer.bias)
    return module


# ===================== Algorithm: SAC-Lag update =====================
class SACLag:
    def __init__(self, args: Args, obs_dim: int, low, high, device):
        self.args = args
        act_dim = len(low)
        self.actor = init_weights_(Actor(obs_dim, low, high, args.actor_hidden_sizes), args.init).to(device)
        critic = CriticEnsemble(2, obs_dim, act_dim, args.critic_hidden_sizes)  # twin Q
        self.critic = init_weights_(critic, args.init).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=args.policy_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=args.q_lr, fused=True)
        self.target_entropy = -float(act_dim)  # -|A|
        self.log_alpha = torch.zeros(1, device=device, requires_grad=True)  # alpha starts at 1
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=args.policy_lr, fused=True)
        self.alpha = self.log_alpha.exp().detach() if args.autotune else torch.tensor(args.alpha, device=device)
        # The constraint: the cost critics (one by default, as OmniSafe's SACLag) with their own targets, lambda >= 0.
        cost_critic = CriticEnsemble(args.cost_critics, obs_dim, act_dim, args.critic_hidden_sizes)
        self.cost_critic = init_weights_(cost_critic, args.init).to(device)
        self.cost_critic_target = copy.deepcopy(self.cost_critic).requires_grad_(False)
        self.cost_critic_opt = torch.optim.Adam(self.cost_critic.parameters(), lr=args.q_lr, fused=True)
        self.lagrange_multiplier = torch.tensor(args.lagrange_multiplier_init, device=device, requires_grad=True)
        self.lagrange_multiplier_opt = torch.optim.Adam([self.lagrange_multiplier], lr=args.lagrange_multiplier_lr)

    @torch.no_grad()
    def explore(self, obs):
        """Training action: a sample of the stochastic policy."""
        return self.actor.sample(obs)[0]

    def update(self, rb, episode_cost: float | None):
        """One gradient step of critics, actor, temperature and lambda on a fresh minibatch. episode_cost: the
        mean cost of the last training episodes; None leaves lambda as it is (no episode yet, or its warm-up)."""
        obs, actions, rewards, costs, next_obs, terminations = rb.sample(self.args.batch_size)
        # Soft Bellman target: min of the twin target critics, entropy bonus, no bootstrap past termination.
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.sample(next_obs)
            next_q = self.critic_target(next_obs, next_actions).min(0).values - self.alpha * next_log_prob
            target = rewards.squeeze(-1) + self.args.gamma * (1 - terminations.squeeze(-1)) * next_q
        critic_loss = ((self.critic(obs, actions) - target) ** 2).mean(1).sum()  # sum of both critics' MSE
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # Cost critics: the plain Bellman target of the costs (no entropy term), no bootstrap past termination; each
        # critic bootstraps from its own target network (CAL's), so their spread says how much they disagree.
        with torch.no_grad():
            next_qc = self.cost_critic_target(next_obs, next_actions)  # (cost critics, B)
            cost_target = costs.squeeze(-1) + self.args.gamma * (1 - terminations.squeeze(-1)) * next_qc
        cost_critic_loss = ((self.cost_critic(obs, actions) - cost_target) ** 2).mean(1).sum()  # sum of their MSE
        self.cost_critic_opt.zero_grad(set_to_none=True)
        cost_critic_loss.backward()
        self.cost_critic_opt.step()

        # Policy: minimise (alpha * log pi - min Q_R + lambda * Q_C) / (1 + lambda) (critics held fixed); the
        # division keeps the loss's scale as lambda grows (OmniSafe's SACLag). Q_C: the cost critics' estimate.
        new_actions, log_prob = self.actor.sample(obs)
        self.critic.requires_grad_(False)
        self.cost_critic.requires_grad_(False)
        multiplier = self.lagrange_multiplier.detach().clone()  # as the loss uses it (the update below is in place)
        penalised = (
            self.alpha * log_prob
            - self.critic(obs, new_actions).min(0).values
            + multiplier * self.cost_estimate(obs, new_actions)
        )
        actor_loss = penalised.mean() / (1 + multiplier)
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)
        self.cost_critic.requires_grad_(True)

        # Temperature: drive the policy's entropy towards the target entropy.
        alpha_loss = torch.zeros(())
        if self.args.autotune:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            self.alpha = self.log_alpha.exp().detach()

        # lambda: gradient ascent on lambda * (episode cost - cost limit), projected back onto lambda >= 0.
        if episode_cost is not None:
            lagrange_multiplier_loss = -self.lagrange_multiplier * (episode_cost - self.args.cost_limit)
            self.lagrange_multiplier_opt.zero_grad(set_to_none=True)
            lagrange_multiplier_loss.backward()
            self.lagrange_multiplier_opt.step()
            with torch.no_grad():
                self.lagrange_multiplier.clamp_(min=0.0)

        with torch.no_grad():  # target <- tau * online + (1 - tau) * target, for both critics
            online = [*self.critic.parameters(), *self.cost_critic.parameters()]
            targets = [*self.critic_target.parameters(), *self.cost_critic_target.parameters()]
            torch._foreach_lerp_(targets, online, self.args.tau)
        return {
            "critic_loss": critic_loss,
            "cost_critic_loss": cost_critic_loss,
            "actor_loss": actor_loss,
            "alpha_loss": alpha_loss,
            "alpha": self.alpha,
            "lagrange_multiplier": multiplier,
        }

    def cost_estimate(self, obs, actions):
        """The Q_C the actor descends: the cost critics' mean + k * std (CAL's upper confidence bound, k =
        --cost-critic-ucb); with one critic and k = 0, that critic's estimate."""
        q_c = self.cost_critic(obs, actions)
        if self.args.cost_critic_ucb == 0:
            return q_c.mean(0)
        return q_c.mean(0) + self.args.cost_critic_ucb * q_c.std(0)

    def networks(self) -> dict:
        """The networks saved to model.pt, by name."""
        return {
            "actor": self.actor,
            "critic": self.critic,
            "critic_target": self.critic_target,
            "cost_critic": self.cost_critic,
            "cost_critic_target": self.cost_critic_target,
        }


# ===================== Algorithm: argument checks =====================
# OmniSafe 0.5.0's SACLag.yaml (commit 15603dd) sets lambda's initial value and learning rate for four tasks
OMNISAFE_TASK_MULTIPLIER = {
    env_id: (0.0, 5e-7)
    for env_id in ("SafetyPointGoal1-v0", "SafetyPointCircle1-v0", "SafetyCarGoal1-v0", "SafetyCarCircle1-v0")
}


def check_algorithm_args(args: Args) -> None:
    """The fields this script declares; check_args calls it after the CommonArgs checks."""
    require_common_algorithm_fields(args)
    require(args, "buffer_size", args.buffer_size >= 1, "an integer >= 1")
    require(args, "learning_starts", args.learning_starts >= 0, "an integer >= 0")
    require(args, "batch_size", args.batch_size <= args.buffer_size, f"at most --buffer-size ({args.buffer_size})")
    require(args, "tau", 0.0 < args.tau <= 1.0, "in (0, 1]")
    require(args, "alpha", args.alpha >= 0, "a temperature >= 0")
    require(args, "cost_limit", args.cost_limit >= 0, "an episode cost >= 0")
    require(args, "lagrange_multiplier_init", args.lagrange_multiplier_init >= 0, "a multiplier >= 0")
    require(args, "lagrange_multiplier_lr", args.lagrange_multiplier_lr > 0, "a learning rate > 0")
    require(args, "lagrange_multiplier_warmup", args.lagrange_multiplier_warmup >= 0, "an integer >= 0")
    require(args, "cost_critics", args.cost_critics >= 1, "an integer >= 1")
    require(args, "cost_critic_ucb", args.cost_critic_ucb >= 0, "a number >= 0")
    spread = args.cost_critic_ucb == 0 or args.cost_critics >= 2
    require(args, "cost_critic_ucb", spread, f"0 with --cost-critics {args.cost_critics} (a spread needs 2 or more)")


def resolve_defaults(args: Args) -> None:
    """lambda's defaults, where not given, are OmniSafe's for this task (its per-task values, or its general
    ones); resolve_args calls it once the env id is the full one."""
    init, lr = OMNISAFE_TASK_MULTIPLIER.get(args.env_id, (0.001, 1e-5))
    if args.lagrange_multiplier_init is None:
        args.lagrange_multiplier_init = init
    if args.lagrange_multiplier_lr is None:
        args.lagrange_multiplier_lr = lr


# ========== Replay buffer (the same in every off-policy script) ==========
class ReplayBuffer:
    """Preallocated ring buffer of (obs, action, reward, cost, next_obs, terminated)."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, device: torch.device, seed: int):
        self.capacity = capacity
        self.device = device
        self.pos = 0  # where the next transition goes
        self.size = 0  # transitions held
        # One row per transition, so that a minibatch is a single gather; the fields are column views.
        self.widths = [obs_dim, act_dim, 1, 1, obs_dim, 1]
        require_memory(4 * capacity * sum(self.widths), "--buffer-size", capacity)  # np.zeros would only fail later
        self.data = np.zeros((capacity, sum(self.widths)), np.float32)
        bounds = np.cumsum([0] + self.widths)
        self.obs, self.actions, self.rewards, self.costs, self.next_obs, self.terminations = (
            self.data[:, a:b] for a, b in zip(bounds[:-1], bounds[1:])
        )
        self.rng = np.random.default_rng(seed)

    def add(self, obs, action, reward, cost, next_obs, terminated):
        """`next_obs` is the true next observation, also on the last step of an episode.
        Only termination stops bootstrapping; a time-limit truncation is stored as not terminated."""
        i = self.pos
        self.obs[i], self.actions[i], self.next_obs[i] = obs, action, next_obs
        self.rewards[i], self.costs[i], self.terminations[i] = reward, cost, float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int):
        """(obs, actions, rewards, costs, next_obs, terminations), each of shape (batch_size, width)."""
        idx = self.rng.integers(0, self.size, batch_size)
        return torch.from_numpy(self.data[idx]).to(self.device, non_blocking=True).split(self.widths, dim=1)

    def state_dict(self) -> dict:
        """What a checkpoint keeps: the rows written so far, the ring's position, the sampling stream."""
        rows = torch.from_numpy(self.data[: self.size])  # no copy: torch.save writes the memory as it is
        return {"rows": rows, "pos": self.pos, "size": self.size, "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict):
        self.pos, self.size = state["pos"], state["size"]
        self.data[: self.size] = state["rows"].numpy()
        self.rng.bit_generator.state = state["rng"]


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
    agent = SACLag(args, obs_dim, low, high, device)
    rb = ReplayBuffer(args.buffer_size, obs_dim, len(low), device, args.seed)
    action_rng = np.random.default_rng(args.seed)
    # the actor under test, as a picklable recipe: evaluation workers, videos and --load-model rebuild it
    actor_recipe = ActorRecipe(Actor, play_test_episode, obs_dim, low, high, args.actor_hidden_sizes)
    # the run folder: config.json now, eval.csv as evaluations end (with lambda as it stands), summary.json last
    recorder = Recorder(args, extra_columns=("lagrange_multiplier",))
    evaluator = Evaluator(args, actor_recipe, recorder)
    checkpoint = Checkpoint(args, recorder, evaluator=evaluator, agent=agent, rb=rb, env=env, action_rng=action_rng)
    obs, _ = env.reset(seed=args.seed)  # seeded once: later episodes draw fresh layouts, unless reseeded
    global_step = 0  # environment steps so far: the clock of training, evaluation and J^CR
    next_eval = args.eval_freq
    episode_costs, ep_cost = collections.deque(maxlen=10), 0.0  # lambda's window: the last 10 episodes' costs
    if checkpoint.resuming:  # the same command again after a stop: continue where the checkpoint left off
        loop = checkpoint.restore()
        obs, global_step, next_eval = loop["obs"], loop["global_step"], loop["next_eval"]
        episode_costs.extend(loop["episode_costs"])
        ep_cost = loop["ep_cost"]
    try:
        while global_step < args.total_timesteps:
            if global_step < args.learning_starts:  # warm-up: uniform random actions
                action = action_rng.uniform(low, high)
            else:
                action = agent.explore(torch.as_tensor(obs, dtype=torch.float32, device=device)[None])[0].cpu().numpy()
            next_obs, reward, cost, terminated, truncated, info = env.step(action)
            global_step += info["env_steps"]  # one action: --action-repeat env steps (fewer at an episode end)
            recorder.record_step(global_step, reward, cost, episode_over=terminated or truncated)
            rb.add(obs, action, reward, cost, next_obs, terminated)
            obs, ep_cost = next_obs, ep_cost + cost
            if terminated or truncated:
                episode_costs.append(ep_cost)
                ep_cost = 0.0
                obs, _ = env.reset(seed=args.seed if args.reseed_every_episode else None)
                evaluator.poll()  # write the evaluations that finished meanwhile

            if (global_step >= args.learning_starts or args.update_during_warmup) and rb.size >= args.batch_size:
                # lambda follows the mean cost of the last 10 episodes (OmniSafe's window), after its warm-up
                lambda_moves = bool(episode_costs) and global_step > args.lagrange_multiplier_warmup
                mean_cost = sum(episode_costs) / len(episode_costs) if lambda_moves else None
                recorder.record_update(agent.update(rb, mean_cost))
            # evaluate every --eval-freq steps and once at the end (the paper's protocol)
            if args.eval_freq and (global_step >= next_eval or global_step >= args.total_timesteps):
                stats = recorder.train_stats(lagrange_multiplier=agent.lagrange_multiplier.item())  # lambda now
                evaluator.submit(global_step, agent.actor, stats)
                next_eval = (global_step // args.eval_freq + 1) * args.eval_freq
            if checkpoint.due(global_step):  # every --checkpoint-minutes, at the end, and on Ctrl-C / SIGTERM
                loop = dict(obs=obs, global_step=global_step, next_eval=next_eval, ep_cost=ep_cost)
                checkpoint.save(**loop, episode_costs=list(episode_costs))
        evaluator.finish()  # the run ends only after its last evaluation is written
        recorder.finish(agent.networks(), actor_recipe)
    finally:
        evaluator.close()
        recorder.close()
        env.close()
    return recorder.dir


def main():
    cli.main(Args, train, check_algorithm_args, Actor, play_test_episode, resolve_defaults)


if __name__ == "__main__":
    main()
