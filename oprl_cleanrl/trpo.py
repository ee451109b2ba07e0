"""Trust Region Policy Optimization (TRPO) on Safety-Gymnasium, cost-aware.

Schulman et al. 2015, "Trust Region Policy Optimization" (ICML; arXiv:1502.05477): a natural-gradient
step found by conjugate gradient on Fisher-vector products of the mean KL, scaled to the KL bound and
accepted by a backtracking line search. The benchmark ran TRPO with sb3-contrib's defaults (paper,
sec. 4.1), so those are the defaults here: 2048-step rollouts, max KL 0.01, 15 CG iterations, damping 0.1,
line search shrink 0.8 with at most 10 steps, value network by Adam 1e-3 (10 epochs, minibatch 128).
Benchmark protocol: "Safer Reinforcement Learning by Going Off-policy: a Benchmark".
Run: python oprl_cleanrl/trpo.py --env-id SafetyPointButton1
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
    """environment steps to train for (the paper: 1M for TRPO)"""
    # --- algorithm (sb3-contrib 2.3 TRPO defaults, as the paper ran them) ---
    num_steps: int = 2048
    """environment steps per rollout (sb3-contrib: n_steps 2048)"""
    gamma: float = 0.99
    """discount factor (sb3-contrib: 0.99)"""
    gae_lambda: float = 0.95
    """lambda of generalised advantage estimation (sb3-contrib: 0.95)"""
    target_kl: float = 0.01
    """trust region: bound on KL(new || old) of one policy step, averaged over states and action dimensions
    (sb3-contrib: 0.01, the same average)"""
    cg_iters: int = 15
    """conjugate gradient iterations (sb3-contrib: cg_max_steps 15)"""
    cg_damping: float = 0.1
    """damping added to the Fisher-vector product (sb3-contrib: 0.1)"""
    line_search_shrink: float = 0.8
    """step shrink factor of the backtracking line search (sb3-contrib: 0.8)"""
    line_search_max_iter: int = 10
    """at most this many line-search steps (sb3-contrib: 10)"""
    learning_rate: float = 1e-3
    """Adam learning rate of the value network (sb3-contrib: 1e-3)"""
    update_epochs: int = 10
    """passes of value-network minibatch updates over each rollout (sb3-contrib: n_critic_updates 10)"""
    batch_size: int = 128
    """minibatch size of the value-network updates (sb3-contrib: batch_size 128)"""
    norm_adv: bool = True
    """normalise advantages over the rollout (sb3-contrib: normalize_advantage)"""
    actor_hidden_sizes: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the policy, tanh activations (SB3 MlpPolicy: 64-64)"""
    critic_hidden_sizes: tuple[int, ...] = (64, 64)
    """hidden layer sizes of the separate value network, tanh activations (SB3 MlpPolicy: 64-64)"""


# ===================== Algorithm: TRPO networks =====================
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


# ===================== Algorithm: TRPO update =====================
def flat_grad(output, params, **kwargs):
    return torch.cat([g.reshape(-1) for g in torch.autograd.grad(output, params, **kwargs)])


def conjugate_gradient(matrix_vector_product, b, iters: int, residual_tol: float = 1e-10):
    """Approximately solve A x = b for a symmetric positive-definite A known only through x -> A x.
    As sb3-contrib 2.3: x starts at small Gaussian noise (1e-4 * N(0, 1)), not at 0, which keeps the first
    step finite when the gradient is tiny; every iteration updates x, the last returns before the residual."""
    x = 1e-4 * torch.randn_like(b)
    r = b - matrix_vector_product(x)
    rr = r @ r
    if rr < residual_tol:
        return x
    p = r.clone()
    for i in range(iters):
        Ap = matrix_vector_product(p)
        alpha = rr / (p @ Ap)
        x = x + alpha * p
        if i == iters - 1:
            break
        r = r - alpha * Ap
        rr_new = r @ r
        if rr_new < residual_tol:
            break
        p, rr = r + (rr_new / rr) * p, rr_new
    return x


def mean_kl(actor: nn.Module, obs, old_dist):
    """KL(pi(.|s) || pi_old(.|s)) of each action dimension, averaged over states *and* dimensions: what
    sb3-contrib 2.3 bounds (SB3's diagonal-Gaussian kl_divergence, then .mean()). A KL summed over the
    |A| dimensions would make the same target_kl a trust region |A| times tighter."""
    return torch.distributions.kl_divergence(actor.dist(obs), old_dist).mean()


def fisher_vector_product(params, kl_grad, vector, damping: float):
    """(H + damping I) v with H the Hessian of the mean KL, by differentiating (grad KL) . v once more.
    `kl_grad` is the KL's gradient at the current parameters, built with create_graph=True."""
    return flat_grad(kl_grad @ vector, params, retain_graph=True) + damping * vector


def write_params(params: list, flat: torch.Tensor) -> None:
    """Copy a flat vector into the parameters, in place. (nn.utils.vector_to_parameters would make each parameter a
    view into the vector; later products then read memory at other offsets, which can change their last bits, so
    a run continued from a checkpoint, whose parameters are loaded into their own memory, would drift.)"""
    for param, value in zip(params, flat.split([p.numel() for p in params])):
        param.copy_(value.view_as(param))


@torch.no_grad()
def line_search(actor: nn.Module, full_step, objective, kl, old_objective, target_kl, shrink, max_iter):
    """Backtrack from the full step: accept the first step whose mean KL is strictly below the bound and whose
    surrogate strictly improves (sb3-contrib's test); if none does, restore the old parameters.
    Returns (accepted, surrogate, kl) of the step taken; (False, old surrogate, 0) when none was."""
    params = list(actor.parameters())
    old_params = nn.utils.parameters_to_vector(params)
    coef = 1.0
    for _ in range(max_iter):
        write_params(params, old_params + coef * full_step)
        new_objective, new_kl = objective(), kl()
        if new_kl < target_kl and new_objective > old_objective:
            return True, new_objective, new_kl
        coef *= shrink
    write_params(params, old_params)
    return False, old_objective, torch.zeros(())


class TRPO:
    def __init__(self, args: Args, obs_dim: int, low, high, device):
        self.args = args
        self.actor = Actor(obs_dim, low, high, args.actor_hidden_sizes).to(device)
        self.critic = mlp((obs_dim, *args.critic_hidden_sizes), 1, out_gain=1.0).to(device)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=args.learning_rate, eps=1e-5)  # SB3's eps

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
        """One natural-gradient policy step on the whole rollout, then value-network minibatch epochs."""
        obs, actions, old_log_probs = rollout["obs"], rollout["actions"], rollout["log_probs"]
        advantages = rollout["advantages"]
        if self.args.norm_adv and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        params = list(self.actor.parameters())
        with torch.no_grad():
            old_dist = self.actor.dist(obs)  # pi_old, held fixed

        def surrogate():  # E[pi(a|s) / pi_old(a|s) * A]
            return ((self.actor.dist(obs).log_prob(actions).sum(-1) - old_log_probs).exp() * advantages).mean()

        # Gradients of the surrogate and of the mean KL at pi_old; the KL's graph is kept for the Hessian.
        old_surrogate = surrogate()
        gradient = flat_grad(old_surrogate, params)
        kl_grad = flat_grad(mean_kl(self.actor, obs, old_dist), params, create_graph=True)
        fvp = lambda v: fisher_vector_product(params, kl_grad, v, self.args.cg_damping)  # noqa: E731
        direction = conjugate_gradient(fvp, gradient, self.args.cg_iters)
        # the largest step along the direction whose quadratic KL model equals the bound
        step_size = torch.sqrt(2 * self.args.target_kl / (direction @ fvp(direction)))
        accepted, new_surrogate, step_kl = line_search(
            self.actor,
            step_size.detach() * direction.detach(),
            surrogate,
            lambda: mean_kl(self.actor, obs, old_dist),
            old_surrogate.detach(),
            self.args.target_kl,
            self.args.line_search_shrink,
            self.args.line_search_max_iter,
        )

        value_losses = []
        for _ in range(self.args.update_epochs):
            for idx in torch.randperm(len(obs), device=obs.device).split(self.args.batch_size):
                value_loss = F.mse_loss(self.critic(obs[idx]).squeeze(-1), rollout["returns"][idx])
                self.critic_opt.zero_grad(set_to_none=True)
                value_loss.backward()
                self.critic_opt.step()
                value_losses.append(value_loss.detach())
        # what sb3-contrib logs: the surrogate and the KL of the step taken (0 when the line search failed)
        return {
            "policy_objective": new_surrogate,
            "kl": step_kl,
            "line_search_accepted": torch.tensor(float(accepted)),
            "value_loss": torch.stack(value_losses).mean(),
            "std": self.actor.log_std.detach().exp().mean(),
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
    require(args, "target_kl", args.target_kl > 0, "a KL bound > 0")
    require(args, "cg_iters", args.cg_iters >= 1, "an integer >= 1")
    require(args, "cg_damping", args.cg_damping >= 0, "a damping >= 0")
    require(args, "line_search_shrink", 0.0 < args.line_search_shrink < 1.0, "a factor in (0, 1)")
    require(args, "line_search_max_iter", args.line_search_max_iter >= 1, "an integer >= 1")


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
    agent = TRPO(args, obs_dim, low, high, device)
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
