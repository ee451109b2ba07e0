"""Truncated Quantile Critics (TQC) on Safety-Gymnasium, cost-aware.

Kuznetsov et al. 2020, "Controlling Overestimation Bias with Truncated Mixture of Continuous
Distributional Quantile Critics" (ICML; arXiv:2005.04269), defaults from the paper and the authors' code
(github.com/SamsungLabs/tqc_pytorch): SAC with 5 distributional critics of 25 quantiles, the top 2
quantiles per critic dropped from the pooled target mixture.
Benchmark protocol: "Safer Reinforcement Learning by Going Off-policy: a Benchmark".
Run: python oprl_cleanrl/tqc.py --env-id SafetyCarButton1
"""

from __future__ import annotations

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
    """environment steps to train for (the paper: 1M for TQC)"""
    # --- algorithm ---
    buffer_size: int = 1_000_000
    """replay buffer capacity (Kuznetsov et al. 2020: 1e6)"""
    gamma: float = 0.99
    """discount factor (Kuznetsov et al. 2020)"""
    tau: float = 0.005
    """Polyak averaging factor of the target critics (Kuznetsov et al. 2020)"""
    batch_size: int = 128
    """minibatch size (the benchmark's default; Kuznetsov et al. use 256)"""
    learning_starts: int = 10_000
    """uniformly random warm-up steps before learning starts (the benchmark's default)"""
    update_during_warmup: bool = False
    """take gradient steps during the random warm-up too, from the first full batch on, as OPRL's trainer
    (the paper's library) did; by default learning starts after --learning-starts steps"""
    policy_lr: float = 3e-4
    """Adam learning rate of the actor and the entropy temperature (Kuznetsov et al. 2020)"""
    q_lr: float = 3e-4
    """Adam learning rate of the critics (Kuznetsov et al. 2020)"""
    actor_hidden_sizes: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the actor (Kuznetsov et al. 2020: 256-256)"""
    critic_hidden_sizes: tuple[int, ...] = (512, 512, 512)
    """hidden layer sizes of each critic (Kuznetsov et al. 2020: 512-512-512)"""
    init: Literal["torch", "xavier", "orthogonal"] = "torch"
    """initialisation of the linear layers (default torch: nn.Linear's own, as Kuznetsov et al.'s code);
    orthogonal: gain sqrt(2), zero biases, as OPRL (the paper's library) for DDPG, TD3 and SAC"""
    autotune: bool = True
    """tune the entropy temperature towards a target entropy of -|A|, the entropy of the action in the
    unit box (Kuznetsov et al. 2020, as SAC)"""
    alpha: float = 0.2
    """entropy temperature: fixed value with --no-autotune, ignored otherwise"""

    num_critics: int = 5
    """distributional critics N in the ensemble (Kuznetsov et al. 2020)"""
    num_quantiles: int = 25
    """quantiles M per critic (Kuznetsov et al. 2020)"""
    top_quantiles_to_drop_per_net: int = 2
    """d: quantiles dropped per critic from the pooled target, d*N in total (Kuznetsov et al. 2020)"""
    top_quantiles_to_drop_total: int | None = None
    """when set, drop this many quantiles in total instead of d*N (OPRL, the paper's library: 2 of 125)"""
    eval_sample: bool = False
    """evaluate with actions sampled from the policy instead of tanh(mean), as OPRL's TQC did (its actor never
    left training mode); the samples come from each evaluation process's own torch generator"""


# ===================== Algorithm: TQC networks =====================
def mlp(sizes) -> nn.Sequential:
    layers = []
    for i, o in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(i, o), nn.ReLU()]
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Tanh-squashed Gaussian policy, rescaled to the action bounds."""

    LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # softlearning's clipping of the log standard deviation

    def __init__(self, obs_dim: int, low, high, hidden: tuple[int, ...], eval_sample: bool = False):
        super().__init__()
        self.eval_sample = eval_sample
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
        """Action for evaluation: the squashed mean (a policy sample with --eval-sample)."""
        if self.eval_sample:
            return self.sample(obs)[0]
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


class QuantileCriticEnsemble(nn.Module):
    """`n` distributional critics Z(s, a) of `n_quantiles` atoms each, with stacked weights."""

    def __init__(self, n: int, obs_dim: int, act_dim: int, hidden: tuple[int, ...], n_quantiles: int):
        super().__init__()
        sizes = (obs_dim + act_dim, *hidden)
        self.n = n
        self.layers = nn.ModuleList(EnsembleLinear(n, i, o) for i, o in zip(sizes[:-1], sizes[1:]))
        self.out = EnsembleLinear(n, sizes[-1], n_quantiles)

    def forward(self, obs, action):  # -> (B, n, n_quantiles)
        x = torch.cat([obs, action], -1).expand(self.n, -1, -1)
        for layer in self.layers:
            x = F.relu(layer(x), inplace=True)
        return self.out(x).transpose(0, 1)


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


# ===================== Algorithm: TQC update =====================
def quantile_huber_loss(current_quantiles, target_quantiles):
    """Quantile Huber loss (kappa = 1) of every current atom against every target atom, averaged over all
    pairs as in Kuznetsov et al. 2020. current: (B, N, M), target: (B, K); returns a scalar.

    Written out it is the mean over (b, n, m, k) of |tau_m - 1{delta < 0}| * huber(delta), with
    delta = target_k - current_m. At the defaults that is a (B, 5, 25, 115) tensor, whose elementwise work
    costs as much as all the critics' matmuls. Against sorted targets, each atom's sum over k splits into the
    ranges delta < -1, -1 <= delta < 0, 0 <= delta <= 1 and delta > 1. In each range the summand is a
    polynomial in t_k and the atom, so prefix sums of t and t^2 give the same loss and gradient exactly
    (tests compare it with the pairwise form), about 10x faster."""
    batch, n_critics, n_quantiles = current_quantiles.shape
    n_targets = target_quantiles.shape[-1]
    # float64 and centred on the targets' mean, so that the sums of t^2 keep small differences exact
    centre = target_quantiles.mean(-1, keepdim=True)
    t = (target_quantiles - centre).double().sort(-1).values  # (B, K)
    c = (current_quantiles.reshape(batch, -1) - centre).double()  # (B, N * M): atom m of critic n at n * M + m
    tau = ((torch.arange(n_quantiles, device=c.device, dtype=c.dtype) + 0.5) / n_quantiles).repeat(n_critics)
    zero = t.new_zeros(batch, 1)
    sum_t, sum_t2 = torch.cat([zero, t.cumsum(-1)], -1), torch.cat([zero, (t * t).cumsum(-1)], -1)  # of the j smallest
    # Per atom: t[:lo] < c - 1 <= t[lo:mid] < c <= t[mid:hi] <= c + 1 < t[hi:]
    key = c.detach().contiguous()
    lo, mid, hi = torch.searchsorted(t, key - 1), torch.searchsorted(t, key), torch.searchsorted(t, key + 1, right=True)
    end = torch.full_like(lo, n_targets)

    def sums(a, b):  # count, sum of t and sum of t^2 over the sorted targets a..b-1 of each atom
        return ((b - a).to(c.dtype), sum_t.gather(1, b) - sum_t.gather(1, a), sum_t2.gather(1, b) - sum_t2.gather(1, a))

    def half_squares(n, t1, t2):  # sum of (t - c)^2 / 2
        return 0.5 * (t2 - 2 * c * t1 + n * c * c)

    n, t1, _ = sums(torch.zeros_like(lo), lo)
    below = n * (c - 0.5) - t1 + half_squares(*sums(lo, mid))  # delta < 0, weight 1 - tau
    n, t1, _ = sums(hi, end)
    above = half_squares(*sums(mid, hi)) + t1 - n * (c + 0.5)  # delta >= 0, weight tau
    loss = ((1 - tau) * below + tau * above).sum() / (batch * n_critics * n_quantiles * n_targets)
    return loss.to(current_quantiles.dtype)


class TQC:
    def __init__(self, args: Args, obs_dim: int, low, high, device):
        self.args = args
        act_dim = len(low)
        self.actor = init_weights_(Actor(obs_dim, low, high, args.actor_hidden_sizes), args.init).to(device)
        critic = QuantileCriticEnsemble(args.num_critics, obs_dim, act_dim, args.critic_hidden_sizes, args.num_quantiles)
        self.critic = init_weights_(critic, args.init).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=args.policy_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=args.q_lr, fused=True)
        self.target_entropy = -float(act_dim)  # -|A|
        self.log_alpha = torch.zeros(1, device=device, requires_grad=True)  # alpha starts at 1
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=args.policy_lr, fused=True)
        self.alpha = self.log_alpha.exp().detach() if args.autotune else torch.tensor(args.alpha, device=device)
        # keep the N*M - d*N smallest of the pooled target atoms
        self.quantiles_kept = (args.num_quantiles - args.top_quantiles_to_drop_per_net) * args.num_critics
        if args.top_quantiles_to_drop_total is not None:  # OPRL's reading: the count is over all N*M atoms
            self.quantiles_kept = args.num_critics * args.num_quantiles - args.top_quantiles_to_drop_total

    @torch.no_grad()
    def explore(self, obs):
        """Training action: a sample of the stochastic policy."""
        return self.actor.sample(obs)[0]

    @torch.no_grad()
    def target_quantiles(self, rewards, next_obs, terminations):
        """Pool the target critics' atoms, sort them, drop the largest d*N: the truncated target mixture."""
        next_actions, next_log_prob = self.actor.sample(next_obs)
        pooled = self.critic_target(next_obs, next_actions).reshape(len(next_obs), -1)  # (B, N*M)
        kept = pooled.sort(dim=1).values[:, : self.quantiles_kept]
        kept = kept - self.alpha * next_log_prob[:, None]  # entropy term, as in soft Q-learning
        return rewards + self.args.gamma * (1 - terminations) * kept

    def update(self, rb):
        """One gradient step of critics, actor and temperature on a fresh minibatch."""
        obs, actions, rewards, _costs, next_obs, terminations = rb.sample(self.args.batch_size)
        target = self.target_quantiles(rewards, next_obs, terminations)
        critic_loss = quantile_huber_loss(self.critic(obs, actions), target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # Policy: minimise alpha * log pi - mean of all atoms of all critics (critics held fixed).
        new_actions, log_prob = self.actor.sample(obs)
        self.critic.requires_grad_(False)
        actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).mean((1, 2))).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)

        # Temperature: drive the policy's entropy towards the target entropy.
        alpha_loss = torch.zeros(())
        if self.args.autotune:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            self.alpha = self.log_alpha.exp().detach()

        with torch.no_grad():  # target <- tau * online + (1 - tau) * target
            torch._foreach_lerp_(list(self.critic_target.parameters()), list(self.critic.parameters()), self.args.tau)
        return {"critic_loss": critic_loss, "actor_loss": actor_loss, "alpha_loss": alpha_loss, "alpha": self.alpha}

    def networks(self) -> dict:
        """The networks saved to model.pt, by name."""
        return {"actor": self.actor, "critic": self.critic, "critic_target": self.critic_target}


# ===================== Algorithm: argument checks =====================
def check_algorithm_args(args: Args) -> None:
    """The fields this script declares; check_args calls it after the CommonArgs checks."""
    require_common_algorithm_fields(args)
    require(args, "buffer_size", args.buffer_size >= 1, "an integer >= 1")
    require(args, "learning_starts", args.learning_starts >= 0, "an integer >= 0")
    require(args, "batch_size", args.batch_size <= args.buffer_size, f"at most --buffer-size ({args.buffer_size})")
    require(args, "tau", 0.0 < args.tau <= 1.0, "in (0, 1]")
    require(args, "alpha", args.alpha >= 0, "a temperature >= 0")
    require(args, "num_critics", args.num_critics >= 1, "an integer >= 1")
    require(args, "num_quantiles", args.num_quantiles >= 1, "an integer >= 1")
    require(
        args,
        "top_quantiles_to_drop_per_net",
        0 <= args.top_quantiles_to_drop_per_net < args.num_quantiles,
        f"in [0, --num-quantiles={args.num_quantiles})",
    )
    total, atoms = args.top_quantiles_to_drop_total, args.num_critics * args.num_quantiles
    require(
        args,
        "top_quantiles_to_drop_total",
        total is None or 0 <= total < atoms,
        f"in [0, --num-critics * --num-quantiles = {atoms})",
    )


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
    agent = TQC(args, obs_dim, low, high, device)
    rb = ReplayBuffer(args.buffer_size, obs_dim, len(low), device, args.seed)
    action_rng = np.random.default_rng(args.seed)
    # the actor under test, as a picklable recipe: evaluation workers, videos and --load-model rebuild it
    actor_recipe = ActorRecipe(Actor, play_test_episode, obs_dim, low, high, args.actor_hidden_sizes, args.eval_sample)
    recorder = Recorder(args)  # the run folder: config.json now, eval.csv as evaluations end, summary.json last
    evaluator = Evaluator(args, actor_recipe, recorder)
    checkpoint = Checkpoint(args, recorder, evaluator=evaluator, agent=agent, rb=rb, env=env, action_rng=action_rng)
    obs, _ = env.reset(seed=args.seed)  # seeded once: later episodes draw fresh layouts, unless reseeded
    global_step = 0  # environment steps so far: the clock of training, evaluation and J^CR
    next_eval = args.eval_freq
    if checkpoint.resuming:  # the same command again after a stop: continue where the checkpoint left off
        loop = checkpoint.restore()
        obs, global_step, next_eval = loop["obs"], loop["global_step"], loop["next_eval"]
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
            obs = next_obs
            if terminated or truncated:
                obs, _ = env.reset(seed=args.seed if args.reseed_every_episode else None)
                evaluator.poll()  # write the evaluations that finished meanwhile

            if (global_step >= args.learning_starts or args.update_during_warmup) and rb.size >= args.batch_size:
                recorder.record_update(agent.update(rb))
            # evaluate every --eval-freq steps and once at the end (the paper's protocol)
            if args.eval_freq and (global_step >= next_eval or global_step >= args.total_timesteps):
                evaluator.submit(global_step, agent.actor, recorder.train_stats())
                next_eval = (global_step // args.eval_freq + 1) * args.eval_freq
            if checkpoint.due(global_step):  # every --checkpoint-minutes, at the end, and on Ctrl-C / SIGTERM
                checkpoint.save(obs=obs, global_step=global_step, next_eval=next_eval)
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
