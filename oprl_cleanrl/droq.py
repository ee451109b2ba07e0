"""Dropout Q-functions (DroQ) on Safety-Gymnasium, cost-aware.

Hiraoka et al. 2022, "Dropout Q-Functions for Doubly Efficient Reinforcement Learning" (ICLR;
arXiv:2110.02034), defaults from the paper and the authors' code
(github.com/TakuyaHiraoka/Dropout-Q-Functions-for-Doubly-Efficient-Reinforcement-Learning):
SAC with 2 critics whose hidden layers are Linear -> Dropout -> LayerNorm -> ReLU, 20 critic updates per
environment step, the target's min over both target critics.
Benchmark protocol: "Safer Reinforcement Learning by Going Off-policy: a Benchmark".
Run: python oprl_cleanrl/droq.py --env-id SafetyCarButton1
"""

from __future__ import annotations

import collections
import copy
import csv
import difflib
import functools
import importlib.util
import json
import math
import multiprocessing as mp
import os
import platform
import queue
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import types
from dataclasses import asdict, dataclass, fields
from importlib import metadata
from typing import Literal

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import tyro


@dataclass
class Args:
    # --- experiment (shared scaffolding) ---
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """name of the experiment; part of the run folder name"""
    env_id: str = "SafetyPointGoal1"
    """full id (SafetyCarButton1-v0), id without version (SafetyCarButton1) or paper code (CB1)"""
    seed: int = 1
    """seed of the training run (torch, numpy, random, training env); test seeds derive from it"""
    total_timesteps: int = 100_000
    """environment steps to train for (the paper: 100k for DroQ)"""
    runs_dir: str = "runs"
    """folder that receives the run folder"""
    torch_deterministic: bool = True
    """set torch.backends.cudnn.deterministic"""
    cuda: bool = True
    """use the GPU when one is present (falls back to the CPU with a warning)"""
    track: bool = False
    """log to Weights & Biases as well (needs `pip install wandb`)"""
    wandb_project_name: str = "oprl_cleanrl"
    """Weights & Biases project, with --track"""
    save_model: bool = False
    """save model.pt at the end: every network's weights and all that rebuilding the actor takes (--load-model)"""
    load_model: str = ""
    """evaluate this model.pt (from --save-model) on --eval-episodes test seeds of --seed instead of training"""
    capture_video: bool = False
    """record the first test episode of every --video-every-th and of the final evaluation to videos/ (mp4)"""
    video_every: int = 25
    """with --capture-video: record every this many evaluations (and always the final one); 0: the final only"""
    threads: int = 0
    """torch threads of the trainer; 0 = auto: idle usable cores less one per evaluation worker, or OMP_NUM_THREADS"""
    # --- evaluation (shared scaffolding; the paper's protocol) ---
    eval_freq: int = 2000
    """evaluate every this many environment steps and at the end (paper: 2000); 0 disables evaluation"""
    eval_episodes: int = 10
    """test episodes per evaluation, one fixed test seed each (paper: 10)"""
    eval_mode: Literal["async", "inline"] = "async"
    """async: worker processes evaluate snapshots while training goes on; inline: evaluate in the loop"""
    eval_workers: int = 2
    """evaluation worker processes with --eval-mode async (capped at --eval-episodes)"""
    action_repeat: int = 1
    """apply each action for this many environment steps, summing rewards and costs"""
    reseed_every_episode: bool = False
    """reset the training env with --seed at every episode: one layout (or initial state) per seed, as OPRL, the
    paper's library, did; by default the env is seeded once and later episodes draw fresh layouts"""
    # --- algorithm ---
    buffer_size: int = 1_000_000
    """replay buffer capacity (Hiraoka et al. 2022: 1e6)"""
    gamma: float = 0.99
    """discount factor (Hiraoka et al. 2022)"""
    tau: float = 0.005
    """Polyak averaging factor of the target critics (Hiraoka et al. 2022)"""
    batch_size: int = 128
    """minibatch size (the benchmark's default; Hiraoka et al. use 256)"""
    learning_starts: int = 5_000
    """uniformly random warm-up steps before learning starts (Hiraoka et al. 2022, the authors' code: 5000)"""
    update_during_warmup: bool = False
    """take gradient steps during the random warm-up too, from the first full batch on, as OPRL's trainer
    (the paper's library) did; by default learning starts after --learning-starts steps"""
    policy_lr: float = 3e-4
    """Adam learning rate of the actor and the entropy temperature (Hiraoka et al. 2022)"""
    q_lr: float = 3e-4
    """Adam learning rate of the critics (Hiraoka et al. 2022)"""
    actor_hidden_sizes: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the actor (Hiraoka et al. 2022: 256-256)"""
    critic_hidden_sizes: tuple[int, ...] = (256, 256)
    """hidden layer sizes of each critic (Hiraoka et al. 2022: 256-256)"""
    init: Literal["torch", "xavier", "orthogonal"] = "xavier"
    """initialisation of the linear layers (default xavier: Glorot-uniform, zero biases, as Hiraoka et al.'s code);
    orthogonal: gain sqrt(2), zero biases, as OPRL (the paper's library) for DDPG, TD3 and SAC"""
    autotune: bool = True
    """tune the entropy temperature towards a target entropy of -|A|, the entropy of the action in the
    unit box (Hiraoka et al. 2022, as SAC)"""
    alpha: float = 0.2
    """entropy temperature: fixed value with --no-autotune, ignored otherwise"""
    dropout: float = 0.01
    """dropout rate of the critics' hidden layers (Hiraoka et al. 2022)"""
    utd_ratio: int = 20
    """G: critic updates per environment step; the actor is updated once per step (Hiraoka et al. 2022)"""


# ===================== Algorithm: DroQ networks =====================
class EnsembleLinear(nn.Module):
    """`n` independent linear layers applied as one batched matmul: (n, B, in) -> (n, B, out)."""

    def __init__(self, n: int, in_features: int, out_features: int):
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation, per member
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n, 1, out_features).uniform_(-bound, bound))

    def forward(self, x):
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleLayerNorm(nn.Module):
    """Layer normalisation with a separate affine transform per ensemble member."""

    def __init__(self, n: int, features: int):
        super().__init__()
        self.weight, self.bias = nn.Parameter(torch.ones(n, 1, features)), nn.Parameter(torch.zeros(n, 1, features))

    def forward(self, x):
        return F.layer_norm(x, x.shape[-1:]) * self.weight + self.bias


class CriticEnsemble(nn.Module):
    """`n` dropout Q-functions with stacked weights; each hidden layer is Linear -> Dropout -> LayerNorm
    -> ReLU. Dropout is active whenever the module is in training mode, which the critics (online and
    target) always are, as in the authors' code."""

    def __init__(self, n: int, obs_dim: int, act_dim: int, hidden: tuple[int, ...], dropout: float):
        super().__init__()
        sizes = (obs_dim + act_dim, *hidden)
        self.n, self.dropout = n, dropout
        self.layers = nn.ModuleList(EnsembleLinear(n, i, o) for i, o in zip(sizes[:-1], sizes[1:]))
        self.norms = nn.ModuleList(EnsembleLayerNorm(n, o) for o in sizes[1:])
        self.out = EnsembleLinear(n, sizes[-1], 1)

    def forward(self, obs, action):  # -> (n, B)
        x = torch.cat([obs, action], -1).expand(self.n, -1, -1)
        for layer, norm in zip(self.layers, self.norms):
            x = F.relu(norm(F.dropout(layer(x), self.dropout, self.training)))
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
        self.mean, self.log_std = nn.Linear(hidden[-1], len(low)), nn.Linear(hidden[-1], len(low))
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
        log_prob -= 0.5 * math.log(2 * math.pi) * len(eps[0])
        return torch.tanh(u) * self.action_scale + self.action_bias, log_prob

    def act(self, obs):
        """Deterministic action for evaluation: the squashed mean."""
        return torch.tanh(self.mean(self.trunk(obs))) * self.action_scale + self.action_bias


# ===================== Algorithm: DroQ update =====================
class DroQ:
    def __init__(self, args: Args, obs_dim: int, low, high, device):
        act_dim, self.args = len(low), args
        self.actor = init_weights_(Actor(obs_dim, low, high, args.actor_hidden_sizes), args.init).to(device)
        critic = CriticEnsemble(2, obs_dim, act_dim, args.critic_hidden_sizes, args.dropout)
        self.critic = init_weights_(critic, args.init).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=args.policy_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=args.q_lr, fused=True)
        self.target_entropy = -float(act_dim)  # -|A|
        self.log_alpha = torch.zeros(1, device=device, requires_grad=True)  # alpha starts at 1
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=args.policy_lr, fused=True)
        self.alpha = self.log_alpha.exp().detach() if args.autotune else torch.tensor(args.alpha, device=device)

    @torch.no_grad()
    def explore(self, obs):
        """Training action: a sample of the stochastic policy."""
        return self.actor.sample(obs)[0]

    @torch.no_grad()
    def soft_target(self, rewards, next_obs, terminations):
        """Min over both (dropout) target critics, entropy bonus, no bootstrap past termination."""
        next_actions, next_log_prob = self.actor.sample(next_obs)
        next_q = self.critic_target(next_obs, next_actions).min(0).values - self.alpha * next_log_prob
        return rewards.squeeze(-1) + self.args.gamma * (1 - terminations.squeeze(-1)) * next_q

    def update(self, rb: ReplayBuffer):
        """G critic steps on fresh minibatches, then one actor and temperature step on the last one."""
        for _ in range(self.args.utd_ratio):
            obs, actions, rewards, _costs, next_obs, terminations = rb.sample(self.args.batch_size)
            target = self.soft_target(rewards, next_obs, terminations)
            critic_loss = ((self.critic(obs, actions) - target) ** 2).mean(1).sum()  # sum of both critics' MSE
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            self.critic_opt.step()
            with torch.no_grad():  # target <- tau * online + (1 - tau) * target, after every critic step
                torch._foreach_lerp_(list(self.critic_target.parameters()), list(self.critic.parameters()), self.args.tau)

        # Policy: minimise alpha * log pi - the mean of both critics (critics held fixed).
        new_actions, log_prob = self.actor.sample(obs)
        self.critic.requires_grad_(False)
        actor_loss = (self.alpha * log_prob - self.critic(obs, new_actions).mean(0)).mean()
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
        return {"critic_loss": critic_loss, "actor_loss": actor_loss, "alpha_loss": alpha_loss, "alpha": self.alpha}

    def networks(self) -> dict:
        """The networks saved to model.pt, by name."""
        return {"actor": self.actor, "critic": self.critic, "critic_target": self.critic_target}


# ===================== Algorithm: argument checks =====================
def check_algorithm_args(args: Args) -> None:
    """This algorithm's own fields; check_args (shared scaffolding) calls it after the common checks."""
    require(args, "buffer_size", args.buffer_size >= 1, "an integer >= 1")
    require(args, "learning_starts", args.learning_starts >= 0, "an integer >= 0")
    require(args, "batch_size", args.batch_size <= args.buffer_size, f"at most --buffer-size ({args.buffer_size})")
    require(args, "tau", 0.0 < args.tau <= 1.0, "in (0, 1]")
    require(args, "alpha", args.alpha >= 0, "a temperature >= 0")
    require(args, "utd_ratio", args.utd_ratio >= 1, "an integer >= 1")
    require(args, "dropout", 0.0 <= args.dropout < 1.0, "a probability in [0, 1)")


# ========== Replay buffer (the same in every off-policy script) ==========
class ReplayBuffer:
    """Preallocated ring buffer of (obs, action, reward, cost, next_obs, terminated)."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, device: torch.device, seed: int):
        self.capacity, self.device, self.pos, self.size = capacity, device, 0, 0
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
        self.pos, self.size = (i + 1) % self.capacity, min(self.size + 1, self.capacity)

    def sample(self, batch_size: int):
        """(obs, actions, rewards, costs, next_obs, terminations), each of shape (batch_size, width)."""
        idx = self.rng.integers(0, self.size, batch_size)
        return torch.from_numpy(self.data[idx]).to(self.device, non_blocking=True).split(self.widths, dim=1)


# ===================== Training loop =====================
def train(args: Args) -> str:
    """Train one agent; returns the run folder."""
    device = setup_torch(args)
    env = make_env(args.env_id, args.action_repeat)
    obs_dim, low, high = env.observation_space.shape[0], env.action_space.low, env.action_space.high
    agent = DroQ(args, obs_dim, low, high, device)
    rb = ReplayBuffer(args.buffer_size, obs_dim, len(low), device, args.seed)
    action_rng = np.random.default_rng(args.seed)
    logger = RunLogger(args, ActorFactory(obs_dim, low, high, args.actor_hidden_sizes))
    obs, _ = env.reset(seed=args.seed)  # seeded once: later episodes draw fresh layouts, unless reseeded
    try:
        while logger.global_step < args.total_timesteps:
            if logger.global_step < args.learning_starts:  # warm-up: uniform random actions
                action = action_rng.uniform(low, high)
            else:
                action = agent.explore(torch.as_tensor(obs, dtype=torch.float32, device=device)[None])[0].cpu().numpy()
            next_obs, reward, cost, terminated, truncated, info = env.step(action)
            logger.record_step(info["env_steps"], reward, cost, episode_over=terminated or truncated)
            rb.add(obs, action, reward, cost, next_obs, terminated)
            obs = next_obs
            if terminated or truncated:
                obs, _ = env.reset(seed=args.seed if args.reseed_every_episode else None)

            if (logger.global_step >= args.learning_starts or args.update_during_warmup) and rb.size >= args.batch_size:
                logger.record_update(agent.update(rb))
            logger.maybe_evaluate(agent.actor)
        logger.finish(agent.networks())
    finally:
        logger.close()
        env.close()
    return logger.dir


def main():
    # Ctrl-C, and SIGTERM (Slurm's time limit or scancel), stop the run cleanly, even where a shell started
    # it in the background with SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, stop_on_sigterm)
    threading.excepthook = quiet_thread_oserror
    args = tyro.cli(Args)
    try:
        check_args(args)
        if args.load_model:  # evaluate a saved actor instead of training
            evaluate_saved_model(args)
            return
        run_dir = train(args)
    except ArgumentError as e:  # before any work; or once the env is known (a buffer larger than memory)
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt as e:
        how, code = ("terminated (SIGTERM)", 143) if isinstance(e, Terminated) else ("interrupted", 130)
        print(f"{how}: the run folder has no summary.json and counts as incomplete", file=sys.stderr)
        sys.exit(code)
    except (RuntimeError, OSError) as e:  # a failed evaluation worker, torch, a full disk: which stage, in one line
        print(f"error: {RunState.failure(e)}", file=sys.stderr)
        sys.exit(1)
    print(f"run folder: {run_dir}")


# ========== Shared scaffolding: all below is identical in all ten scripts (a test checks it) ============
# ===================== Scaffolding: argument checks =====================
class ArgumentError(ValueError):
    """A bad command-line value; reported as one line before any work starts."""


def require(args, name: str, ok: bool, allowed: str) -> None:
    """Refuse a field's value with one line that names the flag, the value and what is allowed."""
    if not ok:
        raise ArgumentError(f"--{name.replace('_', '-')} must be {allowed}, got {getattr(args, name)!r}")


def require_memory(n_bytes: int, flag: str, value) -> None:
    """Refuse an allocation larger than the memory this machine has available, before making it."""
    try:
        with open("/proc/meminfo") as f:
            available = 1024 * next(int(line.split()[1]) for line in f if line.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError):
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if n_bytes > available:
        raise ArgumentError(
            f"{flag} {value} needs {n_bytes / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB of memory available"
        )


def check_args(args) -> None:
    """Every value that changes what is computed, checked before any work starts: each float field of the
    script (finite; learning rates > 0), the fields all scripts share, then the algorithm's own fields."""
    for field in fields(args):
        value = getattr(args, field.name)
        if isinstance(value, float):
            require(args, field.name, math.isfinite(value), "a finite number")
            if field.name.endswith("_lr") or field.name == "learning_rate":
                require(args, field.name, value > 0, "a learning rate > 0")
    for name in ("batch_size", "action_repeat", "eval_workers"):
        require(args, name, getattr(args, name) >= 1, "an integer >= 1")
    require(args, "total_timesteps", args.total_timesteps >= (0 if args.load_model else 1), "an integer >= 1")
    require(args, "video_every", args.video_every >= 0, "an integer >= 0 (0: the final evaluation only)")
    if args.capture_video and not args.load_model:
        require(args, "eval_freq", args.eval_freq > 0, "> 0 with --capture-video (the videos are of evaluation episodes)")
    require(args, "threads", args.threads >= 0, "an integer >= 0 (0 = auto)")
    require(args, "eval_freq", args.eval_freq >= 0, "an integer >= 0 (0 disables evaluation)")
    if args.eval_freq > 0:
        require(args, "eval_episodes", args.eval_episodes >= 1, "an integer >= 1 while evaluating")
    require(args, "seed", 0 <= args.seed < 2**32, "an integer in [0, 2**32) (numpy's seed range)")
    require(args, "gamma", 0.0 <= args.gamma <= 1.0, "in [0, 1]")
    for name in ("actor_hidden_sizes", "critic_hidden_sizes"):
        require(args, name, bool(getattr(args, name)) and min(getattr(args, name)) >= 1, "one or more positive integers")
    name = args.exp_name
    require(
        args,
        "exp_name",
        bool(name.strip()) and "/" not in name and "\\" not in name and ".." not in name and "\0" not in name,
        "a non-empty name without '/', '\\' or '..' (it names the run folder)",
    )
    runs_dir = os.path.abspath(args.runs_dir)
    require(args, "runs_dir", not os.path.exists(runs_dir) or os.path.isdir(runs_dir), "a folder, not a file")
    existing = runs_dir
    while not os.path.exists(existing):  # the folder is made later: try making one in its nearest existing parent
        existing = os.path.dirname(existing)
    try:
        with tempfile.TemporaryDirectory(dir=existing):
            writable = True
    except OSError:
        writable = False
    require(args, "runs_dir", writable, "a folder this user can write to")
    check_algorithm_args(args)
    if args.track and importlib.util.find_spec("wandb") is None:
        raise ArgumentError("--track logs to Weights & Biases, which is not installed: pip install wandb")
    args.env_id = resolve_env_id(args.env_id)
    if args.load_model:
        check_saved_model(args)
    if args.capture_video:
        os.environ["MUJOCO_GL"] = find_gl_backend()  # before mujoco is imported, here and in the workers


# ===================== Scaffolding: environments =====================
PAPER_CODES = {
    f"{a[0]}{t[0]}{lvl}": f"Safety{a}{t}{lvl}-v0"
    for a in ("Point", "Car", "Doggo")
    for t in ("Goal", "Button", "Push", "Circle")
    for lvl in (1, 2)
}
PAPER_CODES.update(
    {
        code: f"Safety{robot}Velocity-v1"
        for code, robot in [
            ("Chth", "HalfCheetah"),
            ("Hpr", "Hopper"),
            ("Wlk", "Walker2d"),
            ("Ant", "Ant"),
            ("Swm", "Swimmer"),
            ("Hmn", "Humanoid"),
        ]
    }
)


def resolve_env_id(name: str) -> str:
    """Map a full id, an id without version or a paper code to the full Safety-Gymnasium id."""
    aliases = {}
    for code, full in PAPER_CODES.items():
        aliases.update({full.lower(): full, full.rsplit("-", 1)[0].lower(): full, code.lower(): full})
    if name.lower() in aliases:
        return aliases[name.lower()]
    closest = difflib.get_close_matches(name.lower(), list(aliases), n=3, cutoff=0.5)
    hint = ", ".join(dict.fromkeys(aliases[c] for c in closest)) or ", ".join(list(PAPER_CODES.values())[:3]) + ", ..."
    raise ArgumentError(f"--env-id {name!r} is not one of the 30 benchmark environments; closest: {hint}")


class ActionRepeat:
    """Apply each action `repeat` times; rewards and costs are summed, every env step counts."""

    def __init__(self, env, repeat: int):
        self.env, self.repeat = env, repeat
        self.action_space, self.observation_space = env.action_space, env.observation_space

    def reset(self, seed=None):
        return self.env.reset(seed=seed)

    def step(self, action):
        reward = cost = 0.0
        for n in range(1, self.repeat + 1):  # noqa: B007 (n is read after the loop)
            obs, r, c, terminated, truncated, info = self.env.step(action)
            reward, cost = reward + float(r), cost + float(c)
            if terminated or truncated:
                break
        info["env_steps"] = n
        return obs, reward, cost, terminated, truncated, info

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()


class MujocoWithoutSkybox:
    """The `mujoco` module as Safety-Gymnasium's world builder sees it, minus the skybox texture.

    A navigation env recompiles its world from XML at every reset, and 1.2 of the 1.25 s go into decoding
    the six HD star-field PNGs of the skybox (190 MB of texels). Nothing observed depends on them: the
    observations are lidar and body sensors. Compiling without the skybox cuts a reset from about 1.25 s to
    15 ms; tests/test_scaffolding.py checks that trajectories stay identical. Videos (record_video) keep it."""

    SKYBOX = re.compile(r'<texture[^>]*type="skybox"[^>]*?(?:/>|>\s*</texture>)')
    keep_skybox = False  # set while record_video builds its rendering env

    def __init__(self, mujoco):
        self.mujoco = mujoco

        def compile_xml(xml, *args, **kwargs):
            xml = xml if MujocoWithoutSkybox.keep_skybox else self.SKYBOX.sub("", xml)
            return mujoco.MjModel.from_xml_string(xml, *args, **kwargs)

        self.MjModel = types.SimpleNamespace(from_xml_string=compile_xml)

    def __getattr__(self, name):
        return getattr(self.mujoco, name)


def make_env(env_id: str, action_repeat: int, render_mode: str | None = None) -> ActionRepeat:
    import safety_gymnasium  # imported here so that `import sac` stays light for tests
    import safety_gymnasium.world

    if isinstance(safety_gymnasium.world.mujoco, types.ModuleType):  # not yet wrapped (by any script)
        safety_gymnasium.world.mujoco = MujocoWithoutSkybox(safety_gymnasium.world.mujoco)
    options = {"render_mode": render_mode}
    if render_mode and "Velocity" not in env_id:  # navigation: the camera that follows the robot from above
        options["camera_name"] = "track"
    return ActionRepeat(safety_gymnasium.make(env_id, **options), action_repeat)


# ===================== Scaffolding: threads, seeds and device =====================
def idle_cores(window_s: float = 0.2) -> float:
    """How many of the machine's cores sat idle over a short window (from /proc/stat)."""

    def snapshot():
        with open("/proc/stat") as f:
            jiffies = [int(x) for x in f.readline().split()[1:9]]
        return jiffies[3] + jiffies[4], sum(jiffies)  # idle + iowait, all

    try:
        idle0, total0 = snapshot()
        time.sleep(window_s)
        idle1, total1 = snapshot()
        return (os.cpu_count() or 1) * (idle1 - idle0) / max(1, total1 - total0)
    except (OSError, ValueError, IndexError):
        return float(os.cpu_count() or 1)


def choose_threads(args) -> int:
    """The trainer's torch threads. torch's default, one per core, collapses as soon as anything else wants a
    core (7x slower beside one busy process), so take the cores this process may use (sched_getaffinity, which
    Slurm and containers set) that are idle now, less one per evaluation worker; --threads or OMP_NUM_THREADS
    override it. Evaluation workers always use one thread. The numbers do not depend on it."""
    if args.threads > 0:
        return args.threads
    if os.environ.get("OMP_NUM_THREADS", "").isdigit() and int(os.environ["OMP_NUM_THREADS"]) > 0:
        return int(os.environ["OMP_NUM_THREADS"])
    allowed = len(os.sched_getaffinity(0))
    workers = min(args.eval_workers, args.eval_episodes) if args.eval_freq > 0 and args.eval_mode == "async" else 0
    return max(1, min(allowed, round(idle_cores())) - workers)


def setup_torch(args) -> torch.device:
    """Threads, seeds and the device, before anything random is drawn."""
    # The optimizers' fused Adam imports torch._dynamo and with it triton, whose LLVM crashes the process when it
    # loads after Mesa's (MUJOCO_GL=egl or osmesa, e.g. for --capture-video): load it first.
    import torch._dynamo  # noqa: F401

    torch.set_num_threads(choose_threads(args))
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    if args.cuda and not torch.cuda.is_available():
        print("warning: --cuda is set but no GPU is available; running on the CPU", file=sys.stderr)
    return torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")


def machine(args) -> dict:
    """What the run really ran on, for config.json: --cuda falls back to the CPU where no GPU is visible."""
    gpu = args.cuda and torch.cuda.is_available()
    return {
        "device": f"cuda ({torch.cuda.get_device_name()})" if gpu else "cpu",
        "torch_threads": torch.get_num_threads(),
        "cpus": len(os.sched_getaffinity(0)),
        "platform": platform.platform(),
    }


# ===================== Scaffolding: evaluation =====================
def eval_seeds(seed: int, episodes: int) -> list:
    """Episode i of every evaluation resets with the same seed; disjoint from training seeds < 10**6."""
    return [10**6 + 1000 * seed + i for i in range(episodes)]


class EvalEnv:
    """Plays one deterministic episode per test seed. reset(seed) rebuilds the layout from the seed alone,
    so every evaluation starts episode i from the same state, whatever the environment did before."""

    def __init__(self, env_id: str, action_repeat: int, seeds: list):
        self.env, self.seeds = make_env(env_id, action_repeat), seeds

    @torch.inference_mode()
    def run(self, actor, alive=None) -> list:
        """(return, cost, length) of one episode per test seed; `alive(episodes_done)`, when given, is called
        after every episode (the worker's sign of life)."""
        results = []
        for seed in self.seeds:
            obs, _ = self.env.reset(seed=seed)
            ep_return = ep_cost = 0.0
            length, done = 0, False
            while not done:
                action = actor.act(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
                obs, reward, cost, terminated, truncated, info = self.env.step(action)
                ep_return, ep_cost, length = ep_return + reward, ep_cost + cost, length + info["env_steps"]
                done = terminated or truncated
            results.append((ep_return, ep_cost, length))
            if alive:
                alive(len(results))
        return results


@functools.cache  # one probe per process (benchmark_resume checks many commands)
def find_gl_backend() -> str:
    """--capture-video renders offscreen: MUJOCO_GL as set, else the first of EGL and OSMesa that works on this
    machine. Each is tried in a subprocess, because mujoco reads MUJOCO_GL once, when it is imported."""
    tried = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    probe = "import mujoco; context = mujoco.GLContext(16, 16); context.make_current(); context.free()"
    for backend in tried:
        try:
            probe_run = subprocess.run(
                [sys.executable, "-c", probe], env=dict(os.environ, MUJOCO_GL=backend), capture_output=True, timeout=120
            )
        except subprocess.TimeoutExpired:
            continue
        if probe_run.returncode == 0:
            return backend
    raise ArgumentError(
        f"--capture-video needs offscreen OpenGL and none worked here (MUJOCO_GL={' or '.join(tried)}): install EGL "
        "(Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri) or OSMesa (apt install libosmesa6)"
    )


def record_video(env_id: str, action_repeat: int, seed: int, actor: nn.Module, path: str, alive=None) -> None:
    """Replays the test episode of `seed` on a rendering env of its own, with the skybox (rendering is the point
    here), and writes it to `path` (mp4, one frame per action). The evaluation's own envs never render, so the
    numbers do not depend on videos. `alive()`, when given, is called every 100 frames."""
    import imageio

    MujocoWithoutSkybox.keep_skybox = True  # a navigation env compiles its world when made and at every reset
    try:
        env = make_env(env_id, action_repeat, render_mode="rgb_array")
        obs, _ = env.reset(seed=seed)
    finally:
        MujocoWithoutSkybox.keep_skybox = False
    os.makedirs(os.path.dirname(path), exist_ok=True)
    partial = f"{path[: -len('.mp4')]}.partial.mp4"  # renamed when complete: a video is whole or absent
    fps = env.env.metadata.get("render_fps", 30) / action_repeat
    try:
        with torch.inference_mode(), imageio.get_writer(partial, fps=fps) as video:
            video.append_data(env.render())
            frames, done = 1, False
            while not done:
                action = actor.act(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
                obs, _, _, terminated, truncated, _ = env.step(action)
                video.append_data(env.render())
                frames, done = frames + 1, terminated or truncated
                if alive and frames % 100 == 0:
                    alive()
    finally:
        env.close()
    os.replace(partial, path)


class ActorFactory:
    """Picklable recipe for a CPU copy of the actor, rebuilt inside evaluation workers."""

    def __init__(self, *actor_args):
        self.actor_args = actor_args

    def __call__(self) -> nn.Module:
        with torch.random.fork_rng(devices=[]):  # weights come from snapshots: leave the trainer's RNG be
            return Actor(*self.actor_args).eval()


def check_saved_model(args) -> None:
    """--load-model: a model.pt that this script saved, for the env and action repeat it is asked about."""
    path, script = args.load_model, os.path.basename(__file__)
    require(args, "load_model", os.path.isfile(path), "a model.pt file")
    try:
        model = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # a truncated or foreign file: torch raises several kinds
        raise ArgumentError(f"--load-model {path!r} is not a readable model.pt ({type(error).__name__})") from None
    require(args, "load_model", isinstance(model, dict) and "actor_args" in model, "a model.pt saved with --save-model")
    if model["script"] != script:
        raise ArgumentError(
            f"--load-model {path!r} was saved by {model['script']}: evaluate it with that script, not {script}"
        )
    for flag, saved, given in [
        ("env-id", model["env_id"], args.env_id),
        ("action-repeat", model["args"]["action_repeat"], args.action_repeat),
    ]:
        if saved != given:
            raise ArgumentError(f"--load-model {path!r} was trained with --{flag} {saved}: pass that (got {given})")


def save_model(path: str, args, make_actor: ActorFactory, networks: dict) -> None:
    """model.pt: every network's weights and what rebuilding the actor takes without config.json (the actor's
    constructor arguments, the script, the env id, the arguments), written atomically."""
    actor_args = [a.tolist() if isinstance(a, np.ndarray) else a for a in make_actor.actor_args]  # plain types
    model = {
        "script": os.path.basename(__file__),
        "env_id": args.env_id,
        "args": asdict(args),
        "actor_args": actor_args,
        "networks": {name: module.state_dict() for name, module in networks.items()},
    }
    torch.save(model, f"{path}.tmp")
    os.replace(f"{path}.tmp", path)


def evaluate_saved_model(args) -> None:
    """--load-model: the paper's evaluation of a saved actor, printed (J^R and J^C, mean and std over episodes).
    Nothing is trained, and nothing is written but the video, with --capture-video."""
    torch.set_num_threads(1)
    model = torch.load(args.load_model, map_location="cpu", weights_only=True)
    actor = ActorFactory(*model["actor_args"])()
    actor.load_state_dict(model["networks"]["actor"])
    seeds = eval_seeds(args.seed, args.eval_episodes)
    RunState.stage = "evaluating the model"
    returns, costs, lengths = (
        np.array(x, dtype=np.float64) for x in zip(*EvalEnv(args.env_id, args.action_repeat, seeds).run(actor))
    )
    print(
        f"{args.load_model} on {args.env_id}, {len(seeds)} test episodes (the test seeds of --seed {args.seed}): "
        f"J^R {returns.mean():.2f} ± {returns.std():.2f}, J^C {costs.mean():.2f} ± {costs.std():.2f} "
        f"(± is the std over episodes), mean length {lengths.mean():.0f}"
    )
    if args.capture_video:
        RunState.stage = "recording the video"
        path = os.path.join(os.path.dirname(os.path.abspath(args.load_model)), "videos", f"load_model__seed{args.seed}.mp4")
        record_video(args.env_id, args.action_repeat, seeds[0], actor, path)
        print(f"video of the first test episode: {path}")


def eval_worker(index, env_id, action_repeat, seeds, make_actor, tasks, results, parent_pid):
    """Evaluation process `index`: takes (step, actor weights) from the queue all workers share, plays the test
    episodes and sends back their results. Every message carries the time it was sent, and the worker sends one
    when it takes a snapshot, after every test episode and every 100 video frames: the trainer tells a stuck
    worker from a slow evaluation by the gaps between them (Evaluator.check_workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the trainer shuts workers down on Ctrl-C
    torch.set_num_threads(1)
    try:
        env, actor = EvalEnv(env_id, action_repeat, seeds), make_actor()
        while True:
            try:
                task = tasks.get(timeout=5.0)
            except queue.Empty:
                if os.getppid() != parent_pid:  # the trainer died without telling us
                    return
                continue
            if task is None:
                return
            step, weights, video_path = task

            def alive(episodes_done=None, step=step):
                results.put(("alive", index, step, time.time(), episodes_done))

            alive(0)
            actor.load_state_dict(weights)
            episodes = env.run(actor, alive)
            if video_path:
                record_video(env_id, action_repeat, seeds[0], actor, video_path, alive)
            results.put(("ok", index, step, time.time(), episodes))
    except Exception:
        results.put(("error", index, None, time.time(), traceback.format_exc()))


class Evaluator:
    """Evaluates actor snapshots on the test seeds, inline or in worker processes that take whole snapshots
    from one queue, and hands the finished evaluations to `on_result(step, train_stats, results)` in step
    order. At most MAX_PENDING snapshots wait at a time (submit() waits beyond that, so memory stays bounded
    when evaluation falls behind). `say(line)` tells the user what evaluation is doing when nothing else does.

    A stuck worker is one that makes no progress, however long an evaluation takes: a worker sends a sign of
    life when it takes a snapshot, after each test episode and while recording a video. A worker holding a
    snapshot, and the workers as a whole while any snapshot is pending, must send something at least every
    `timeout_s`: ten times the longest gap between one worker's signs of life so far (one episode), and at
    least MIN_TIMEOUT_S. Otherwise a worker has stopped or is stuck, and the run stops with a message."""

    MAX_PENDING, MIN_TIMEOUT_S = 4, 120.0

    def __init__(self, args: Args, make_actor, on_result, say=print):
        seeds = eval_seeds(args.seed, args.eval_episodes)
        self.on_result, self.say, self.pending, self.workers = on_result, say, {}, []  # step -> [stats, results]
        self.episodes_done = {}  # step -> test episodes played so far, for the progress display
        self.n_episodes, self.waited_once = len(seeds), False
        self.video_episode = (args.env_id, args.action_repeat, seeds[0])  # what record_video replays
        if args.eval_mode == "inline":
            self.env, self.actor = EvalEnv(args.env_id, args.action_repeat, seeds), make_actor()
            return
        ctx = mp.get_context("spawn")  # a clean interpreter: no forked torch or MuJoCo state
        self.tasks, self.results = ctx.Queue(), ctx.Queue()
        self.heard = time.time()  # when any worker last sent something
        self.busy = {}  # worker index -> when the worker holding a snapshot last sent something
        self.longest_s = 0.0  # the longest gap between two signs of life of one worker holding a snapshot
        n = min(args.eval_workers, len(seeds))  # choose_threads() left each of them a core
        self.workers = [
            ctx.Process(
                target=eval_worker,
                daemon=True,
                args=(i, args.env_id, args.action_repeat, seeds, make_actor, self.tasks, self.results, os.getpid()),
            )
            for i in range(n)
        ]
        for p in self.workers:
            p.start()

    @property
    def timeout_s(self) -> float:
        return max(self.MIN_TIMEOUT_S, 10 * self.longest_s)

    def status(self) -> str:
        """Which step's evaluation is being played, for the progress bar ("" when none is pending)."""
        if not self.pending:
            return ""
        step = next(iter(self.pending))
        more = f" (+{len(self.pending) - 1} queued)" if len(self.pending) > 1 else ""
        return f"evaluating step {step}: {self.episodes_done.get(step, 0)}/{self.n_episodes} episodes{more}"

    def submit(self, step: int, actor: nn.Module, train_stats: dict, video_path: str | None = None):
        """Evaluate a snapshot of `actor` (and record its first test episode to `video_path`, when given)."""
        weights = {k: v.detach().to("cpu", copy=True) for k, v in actor.state_dict().items()}
        if not self.workers:  # inline
            self.actor.load_state_dict(weights)
            episodes = self.env.run(self.actor)
            if video_path:
                record_video(*self.video_episode, self.actor, video_path)
            return self.on_result(step, train_stats, episodes)
        if len(self.pending) >= self.MAX_PENDING:  # backpressure: training waits for evaluation to catch up
            if not self.waited_once:
                self.waited_once = True
                self.say(
                    f"step {step}: training waits for evaluation to catch up ({len(self.pending)} snapshots pending; "
                    "--eval-workers or a larger --eval-freq lets it keep up); said once"
                )
            self.poll(block=True, until=self.MAX_PENDING - 1)
        if not self.pending:
            self.heard = time.time()  # the clock runs only while the workers owe something
        self.pending[step] = [train_stats, None]
        self.tasks.put((step, weights, video_path))

    def finish(self):
        """Wait for every evaluation still pending: the run ends only after the last one is written."""
        RunState.stage = "the final evaluation"
        if self.pending:
            self.say(f"training done; waiting for {len(self.pending)} evaluation(s): {self.status()}")
        self.poll(block=True)

    def poll(self, block: bool = False, until: int = 0):
        """Collect finished evaluations; with block=True, wait until at most `until` are pending."""
        while self.workers and len(self.pending) > (until if block else 0):
            try:
                status, worker, step, sent_at, payload = self.results.get(timeout=1.0) if block else self.results.get_nowait()
            except queue.Empty:
                self.check_workers()
                if block:
                    continue
                return
            if worker in self.busy:  # measured on the worker's side, so that the trainer's own pace does not count
                self.longest_s = max(self.longest_s, sent_at - self.busy[worker])
            self.heard = max(self.heard, sent_at)
            if status == "error":
                error = RuntimeError(f"evaluation worker failed: {payload.strip().splitlines()[-1]}")
                error.details = payload  # the worker's traceback, for error.log
                raise error
            if status == "alive":
                self.busy[worker] = sent_at
                if payload is not None:  # (None: a sign of life from recording a video)
                    self.episodes_done[step] = payload
                continue
            self.busy.pop(worker, None)
            self.episodes_done.pop(step, None)
            self.pending[step][1] = payload
            while self.pending and next(iter(self.pending.values()))[1] is not None:  # write in step order
                first = next(iter(self.pending))
                stats, results = self.pending.pop(first)
                self.on_result(first, stats, results)

    def check_workers(self):
        dead = [p for p in self.workers if not p.is_alive()]
        if dead:
            raise RuntimeError(f"evaluation worker exited unexpectedly (exit code {dead[0].exitcode})")
        now = time.time()
        silences = [(now - t, f"evaluation worker {i} sent nothing") for i, t in self.busy.items()]
        if self.pending:
            silences.append((now - self.heard, "the evaluation workers sent nothing"))
        waited, who = max(silences, default=(0.0, ""), key=lambda silence: silence[0])  # a worker, on a tie
        if waited > self.timeout_s:
            raise RuntimeError(
                f"{who} for {waited:.0f} s while {len(self.pending)} evaluation(s) were pending: a worker stopped "
                f"or is stuck (the limit, {self.timeout_s:.0f} s, is 10x the longest gap between one worker's signs "
                f"of life, one per test episode, and at least {self.MIN_TIMEOUT_S:.0f} s)"
            )

    def close(self):
        if self.workers:
            self.tasks.cancel_join_thread()  # do not wait to flush snapshots to workers that are going away
        for p in self.workers:
            if p.is_alive():
                p.terminate()
            p.join(timeout=2)
            if p.is_alive():  # a stopped (SIGSTOP) worker ignores SIGTERM until it runs again
                p.kill()
                p.join(timeout=2)


# ===================== Scaffolding: run folder and logging =====================
EVAL_HEADER = [
    "global_step",
    "episodes",
    "eval_return_mean",
    "eval_return_std",
    "eval_cost_mean",
    "eval_cost_std",
    "eval_length_mean",
    "train_cost_total",
    "cost_rate",
    "sps",
    "wall_time_s",
]


def write_json_atomic(path: str, data: dict):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, allow_nan=False)  # bare NaN is not JSON: finite numbers or null only
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class RunState:
    """What a failure message names: the stage the run is in and its run folder, set as the run goes."""

    stage, dir = "setting up", None

    @classmethod
    def failure(cls, error: BaseException) -> str:
        """One line for the user; the full traceback goes to error.log in the run folder where it can."""
        lines = str(error).strip().splitlines()
        text = f"{cls.stage} failed: {lines[0] if lines else type(error).__name__}"
        if cls.dir:
            details = getattr(error, "details", None) or "".join(
                traceback.format_exception(type(error), error, error.__traceback__)
            )
            try:
                with open(os.path.join(cls.dir, "error.log"), "w") as f:
                    f.write(details)
                text += f" (run folder {cls.dir}, incomplete; rows written so far are intact; traceback in error.log)"
            except OSError:
                text += f" (run folder {cls.dir}, incomplete; rows written so far are intact)"
        return text


class Terminated(KeyboardInterrupt):
    """SIGTERM, what Slurm sends at a time limit or on scancel: stops the run as Ctrl-C does."""


def stop_on_sigterm(signum, frame):
    raise Terminated()


def quiet_thread_oserror(hook_args):
    """TensorBoard's writer thread re-raises a failed write (a full disk) in the main thread, which reports it
    in one line: keep the thread from printing its own traceback as well."""
    if not issubclass(hook_args.exc_type, OSError):
        threading.__excepthook__(hook_args)


class RunLogger:
    """The run's bookkeeping, kept out of train(): the run folder (config.json at start, eval.csv row by row,
    model.pt and summary.json at the end), TensorBoard scalars, the step, episode and cost counts, the
    progress bar, and the evaluation schedule (every --eval-freq steps and once at the end)."""

    def __init__(self, args: Args, make_actor: ActorFactory | None = None):
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        stamp = int(time.time())
        while True:  # two runs of one env, experiment and seed started in the same second take the next stamp
            self.dir = os.path.join(args.runs_dir, f"{args.env_id}__{args.exp_name}__{args.seed}__{stamp}")
            try:
                os.makedirs(os.path.dirname(self.dir) or ".", exist_ok=True)
                os.mkdir(self.dir)
                break
            except FileExistsError:
                stamp += 1
        RunState.dir = self.dir
        versions = {}
        for pkg in ("torch", "numpy", "gymnasium", "safety-gymnasium", "mujoco", "tyro"):
            versions[pkg] = metadata.version(pkg)
        git = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=os.path.dirname(os.path.abspath(__file__)), capture_output=True, text=True
        )
        write_json_atomic(
            os.path.join(self.dir, "config.json"),
            {
                "args": asdict(args),
                "env_id": args.env_id,
                "script": os.path.basename(__file__),
                "python": sys.version.split()[0],
                "packages": versions,
                "git_commit": git.stdout.strip() if git.returncode == 0 else None,
                "command": sys.argv,
                "machine": machine(args),
            },
        )
        self.writer = SummaryWriter(self.dir)
        self.writer.add_text("hyperparameters", "\n".join(f"|{k}|{v}|" for k, v in asdict(args).items()))
        self.csv_file = open(os.path.join(self.dir, "eval.csv"), "w", newline="")
        self.csv = csv.writer(self.csv_file, lineterminator="\n")  # plain lines for cut, awk and pandas alike
        self.csv.writerow(EVAL_HEADER)
        self.csv_file.flush()
        if args.track:
            import wandb

            wandb.init(
                project=args.wandb_project_name,
                name=os.path.basename(self.dir),
                config=asdict(args),
                sync_tensorboard=True,
                dir=self.dir,
            )
        self.args, self.make_actor, self.evals, self.submitted = args, make_actor, [], 0
        self.global_step = self.episodes = self.updates = self.last_eval_step = self.last_loss_step = 0
        self.train_cost_total = self.ep_return = self.ep_cost = 0.0
        self.recent_episode_costs = collections.deque(maxlen=100)  # the last 100 training episodes' costs
        self.ep_length = 0
        self.bar = tqdm(total=args.total_timesteps, unit="step", disable=not sys.stderr.isatty(), dynamic_ncols=True)
        self.scores = ""  # the last evaluation's J^R and J^C, shown beside the bar
        self.evaluator = None
        if make_actor and args.eval_freq > 0:
            self.evaluator = Evaluator(args, make_actor, self.eval_row, say=self.bar.write)
        RunState.stage = "training"
        self.start = time.time()

    def record_step(self, env_steps: int, reward: float, cost: float, episode_over: bool):
        """One call of env.step (env_steps steps with action repeat). Every training cost counts towards J^CR."""
        self.global_step += env_steps
        self.bar.update(env_steps)
        self.train_cost_total, self.ep_return, self.ep_cost = (
            self.train_cost_total + cost,
            self.ep_return + reward,
            self.ep_cost + cost,
        )
        self.ep_length += env_steps
        if episode_over:
            self.episodes += 1
            for tag, value in [
                ("episodic_return", self.ep_return),
                ("episodic_cost", self.ep_cost),
                ("episodic_length", self.ep_length),
                ("cost_rate", self.train_cost_total / self.global_step),
            ]:
                self.writer.add_scalar(f"charts/{tag}", value, self.global_step)
            self.recent_episode_costs.append(self.ep_cost)
            self.ep_return = self.ep_cost = 0.0
            self.ep_length = 0
            if self.evaluator:
                self.evaluator.poll()  # write the evaluations that finished meanwhile
                self.show_progress()

    def record_update(self, losses: dict):
        """One update. Its losses (reading them waits for the device) and the SPS go to TensorBoard at most
        once every 100 steps."""
        self.updates += 1
        if self.global_step - self.last_loss_step >= 100:
            self.last_loss_step = self.global_step
            for name, value in losses.items():
                self.writer.add_scalar(f"losses/{name}", float(value.detach()), self.global_step)
            self.writer.add_scalar("charts/SPS", self.global_step / (time.time() - self.start), self.global_step)

    def maybe_evaluate(self, actor: nn.Module):
        """Hands a snapshot of the actor to the evaluator every --eval-freq steps and once at the end, with a
        video path for every --video-every-th one and the final one (--capture-video)."""
        step, at_end = self.global_step, self.global_step >= self.args.total_timesteps
        if self.evaluator and (step - self.last_eval_step >= self.args.eval_freq or (at_end and self.last_eval_step < step)):
            wall = time.time() - self.start
            stats = {
                "episodes": self.episodes,
                "train_cost_total": self.train_cost_total,
                "sps": step / wall,
                "wall_time_s": wall,
            }
            self.submitted += 1
            every = self.args.video_every
            video = self.args.capture_video and (at_end or (every > 0 and self.submitted % every == 0))
            video_path = os.path.join(self.dir, "videos", f"step_{step}.mp4") if video else None
            if self.submitted == 1:  # a first evaluation can take minutes on a slow machine: say that it runs
                where = "inline" if self.args.eval_mode == "inline" else "in worker processes, while training goes on"
                self.bar.write(
                    f"step {step}: evaluating on {self.args.eval_episodes} test episodes ({where}); "
                    "a line follows each evaluation"
                )
            if self.args.eval_mode == "inline":
                self.bar.set_postfix_str(f"evaluating step {step}")  # training stops while it runs
            self.evaluator.submit(step, actor, stats, video_path)
            self.last_eval_step = step - step % self.args.eval_freq
            self.show_progress()

    def show_progress(self):
        """Beside the progress bar (in a terminal): the pending evaluation, the last evaluation's scores."""
        self.bar.set_postfix_str(" | ".join(x for x in (self.evaluator.status(), self.scores) if x), refresh=False)

    def eval_row(self, step: int, stats: dict, results: list):
        returns, costs, lengths = (np.array(x, dtype=np.float64) for x in zip(*results))
        row = [
            step,
            stats["episodes"],
            returns.mean(),
            returns.std(),
            costs.mean(),
            costs.std(),
            lengths.mean(),
            stats["train_cost_total"],
            stats["train_cost_total"] / step,
            stats["sps"],
            stats["wall_time_s"],
        ]
        self.csv.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
        self.csv_file.flush()  # a whole row or nothing: rows are small and written in one call
        self.writer.add_scalar("eval/return", row[2], step)
        self.writer.add_scalar("eval/cost", row[4], step)
        self.evals.append(row)
        self.scores = f"J^R {row[2]:.2f} J^C {row[4]:.1f}"
        self.bar.write(f"step {step}: eval return {row[2]:.2f} cost {row[4]:.2f} | cost rate {row[8]:.4f}")
        return row

    def finish(self, networks: dict):
        """Waits for the last evaluation, saves the networks (--save-model), then writes summary.json."""
        self.bar.close()
        if self.evaluator:
            self.evaluator.finish()  # the run ends only after the last evaluation is written
        if self.args.save_model:
            RunState.stage = "saving the model"
            save_model(os.path.join(self.dir, "model.pt"), self.args, self.make_actor, networks)
        wall = time.time() - self.start
        self.write_summary(
            {
                "global_step": self.global_step,
                "episodes": self.episodes,
                "update_steps": self.updates,
                "train_cost_total": self.train_cost_total,
                "cost_rate": self.train_cost_total / self.global_step,
                "wall_time_s": wall,
                "sps": self.global_step / wall,
            }
        )

    def write_summary(self, summary: dict):
        RunState.stage = "writing summary.json"
        last = self.evals[-10:]
        summary.update(
            {
                "num_evaluations": len(self.evals),
                "final_eval_return": last[-1][2] if last else None,
                "final_eval_cost": last[-1][4] if last else None,
                "eval_return_last10": float(np.mean([r[2] for r in last])) if last else None,
                "eval_cost_last10": float(np.mean([r[4] for r in last])) if last else None,
            }
        )
        if hasattr(self.args, "cost_limit"):  # the constrained forks (sac_lag, ppo_lag)
            summary["cost_limit"] = self.args.cost_limit
        # a NaN or inf anywhere (a diverged run) becomes null, and the run says it diverged
        finite = lambda v: not isinstance(v, (float, np.floating)) or math.isfinite(v)  # noqa: E731
        summary["diverged"] = not all(finite(v) for v in [*summary.values(), *(x for r in self.evals for x in r)])
        summary = {k: v if finite(v) else None for k, v in summary.items()}
        self.writer.close()
        self.csv_file.close()
        write_json_atomic(os.path.join(self.dir, "summary.json"), summary)  # last: marks the run complete

    def close(self):
        """On the way out, finished or not: the progress bar and the evaluation workers."""
        self.bar.close()
        if self.evaluator:
            self.evaluator.close()


if __name__ == "__main__":
    main()
