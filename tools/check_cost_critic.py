"""Does a constrained fork's cost critic know where the cost is? For a model.pt saved by sac_lag.py or ppo_lag.py
(--save-model), or a copy of a run's checkpoint.pt taken while it ran (the critic part way), play episodes with
the policy as it trains (sampled actions) and set the cost critic's estimate at each step, Q_C(s_t, a_t) for
SAC-Lag and V_C(s_t) for PPO-Lag, beside the cost that actually followed, discounted as the critic's target
discounts it: G_t = sum_k gamma^k c_{t+k}. Both estimate that same quantity.

A step counts only where G_t is whole: every step of an episode that terminated, and the steps of an episode cut by
its time limit that are at least --horizon steps before the cut (0.99^500 < 0.7%: what the cut leaves out of G_t).
Per episode: its cost, the mean estimate and mean G_t over the counted steps, their correlation; then the same over
all counted steps pooled, with each side's spread. A critic that is right on average but flat across states has a
mean near G_t's and a low correlation.

A low correlation alone does not say the critic is wrong: G_t is one sample of the cost that follows, and much of
it may be chance that no function of the state can foresee. --reference N says how much can: it plays N other
episodes of the same policy, fits a fresh network to their G_t by plain regression (the critic's inputs, Monte
Carlo targets), and sets its correlation on the checked episodes beside the critic's. A critic well under the
reference has missed what the state tells; one near it is as sharp as these episodes allow.

For SAC-Lag it also says how hard each critic pulls the actor: at every counted state, with a fresh action of the
policy, the slope of Q_C in the action against that of min Q_R (the norms of their gradients in a), and lambda
times that, the pull of the actor loss's cost term against its reward term. lambda/(1 + lambda) is the cost's
weight in the loss, but what moves the action is lambda times Q_C's slope, and a cost of up to 1 a step beside a
reward of a few hundredths can make Q_C far steeper than Q_R: a small lambda may pull as hard as the reward.

Usage: python tools/check_cost_critic.py RUN/model.pt [--episodes 20] [--horizon 500] [--seed 10000] [--reference 0]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch
import torch.nn as nn

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
from benchmark.catalog import FORKS, SCRIPTS_DIR, load_script  # noqa: E402
from benchmark.checkpoint import load_state  # noqa: E402
from benchmark.envs import EnvSpec, make_env  # noqa: E402


def discounted_cost_to_go(costs, gamma: float) -> np.ndarray:
    """G_t = c_t + gamma * G_{t+1}, with nothing after the last step."""
    to_go, running = np.zeros(len(costs)), 0.0
    for t in reversed(range(len(costs))):
        running = costs[t] + gamma * running
        to_go[t] = running
    return to_go


def counted_steps(length: int, terminated: bool, horizon: int) -> slice:
    """The steps whose G_t is whole: all of a terminated episode, all but the last `horizon` of a truncated one."""
    return slice(0, length if terminated else max(length - horizon, 0))


def make_agent(script, name: str, args):
    """A fresh agent of the fork `name` (its module `script`) for `args`, on the CPU, and the env it plays."""
    env = make_env(EnvSpec.of(args))
    low, high = env.action_space.low, env.action_space.high
    agent = (script.SACLag if name == "sac_lag" else script.PPOLag)(args, env.observation_space.shape[0], low, high, "cpu")
    return agent, env


def load_agent(model_path: str, model: dict | None = None):
    """(script name, its args, the agent with the saved networks, the env) of a fork's model.pt, or of a copy of a
    fork's checkpoint.pt taken while it ran (its networks as they were at the checkpoint's step). `model`: the
    file's contents where the caller has already read them (a checkpoint can be hundreds of MB)."""
    model = torch.load(model_path, weights_only=False) if model is None else model
    name = os.path.splitext(model["script"])[0]
    if name not in FORKS:
        raise SystemExit(f"error: {model_path} was saved by {model['script']}, not by a constrained fork ({', '.join(FORKS)})")
    script = load_script(os.path.join(SCRIPTS_DIR, f"{name}.py"))
    args = script.Args(**{k: tuple(v) if isinstance(v, list) else v for k, v in model["args"].items()})
    agent, env = make_agent(script, name, args)
    if "objects" in model:  # a checkpoint: the agent's whole state, put back as a continued run puts it back
        load_state(agent, model["objects"]["agent"])
    else:  # model.pt: the networks of the agent's networks()
        for net, state in model["networks"].items():
            getattr(agent, net).load_state_dict(state)
    return name, args, agent, env


@torch.no_grad()
def play(name: str, agent, env, seed: int):
    """One episode with sampled actions: the cost critic's estimate, its inputs (the observation, and the action
    for Q_C) and the cost of each step, and whether it terminated (rather than hit its time limit)."""
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    estimates, inputs, costs, done, terminated = [], [], [], False, False
    while not done:
        o = torch.as_tensor(obs, dtype=torch.float32)[None]
        if name == "sac_lag":
            action, _ = agent.actor.sample(o)
            estimates.append(agent.cost_critic(o, action).mean(0)[0].item())  # the cost critics' mean
            inputs.append(torch.cat([o, action], -1)[0].numpy())
        else:
            action, _, _, cost_value = agent.explore(o)
            estimates.append(cost_value[0].item())
            inputs.append(o[0].numpy())
        obs, _, cost, terminated, truncated, _ = env.step(np.clip(action[0].numpy(), low, high))
        costs.append(cost)
        done = terminated or truncated
    return np.array(estimates), np.array(inputs), np.array(costs), bool(terminated)


def counted_episode(name: str, agent, env, seed: int, gamma: float, horizon: int):
    """(estimates, inputs, G_t, the episode's cost) at the counted steps of one episode."""
    estimates, inputs, costs, terminated = play(name, agent, env, seed)
    steps = counted_steps(len(costs), terminated, horizon)
    return estimates[steps], inputs[steps], discounted_cost_to_go(costs, gamma)[steps], float(costs.sum())


def fit_reference(inputs: np.ndarray, to_go: np.ndarray, seed: int, updates: int = 2000):
    """A fresh network fitted to G_t by regression, as a function of the inputs: inputs standardised, two hidden
    layers of 256 (SAC's critic width; wider than PPO's 64, so that the reference is not held back by its size),
    Adam, MSE, `updates` minibatches of 256."""
    torch.manual_seed(seed)
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor(to_go, dtype=torch.float32)
    mean, std = x.mean(0), x.std(0) + 1e-6
    net = nn.Sequential(nn.Linear(x.shape[1], 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(updates):
        batch = torch.randint(len(x), (256,))
        loss = ((net((x[batch] - mean) / std).squeeze(-1) - y[batch]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return lambda z: net((torch.as_tensor(z, dtype=torch.float32) - mean) / std).squeeze(-1).detach().numpy()


def correlation(a, b) -> float:
    return float(np.corrcoef(a, b)[0, 1]) if len(a) > 1 and np.std(a) > 0 and np.std(b) > 0 else float("nan")


def action_pull(agent, obs: np.ndarray) -> dict:
    """SAC-Lag: at each state, a fresh action a ~ pi(.|s), and the norms of the gradients in a of min Q_R(s, a) and
    of Q_C(s, a). slope_ratio: the median over the states of |grad_a Q_C| / |grad_a min Q_R|; pull_ratio: lambda
    times that, how hard the cost term of the actor's loss pulls the action against the reward term (the 1/(1 +
    lambda) scales both); each norm's median and lambda beside them."""
    o = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        action = agent.actor.sample(o)[0]
    action.requires_grad_(True)
    multiplier = float(agent.lagrange_multiplier.detach())
    reward_slope = torch.autograd.grad(agent.critic(o, action).min(0).values.sum(), action)[0].norm(dim=-1)
    cost_slope = torch.autograd.grad(agent.cost_estimate(o, action).sum(), action)[0].norm(dim=-1)  # the actor's Q_C
    slope_ratio = float((cost_slope / reward_slope).median())
    return {
        "lambda": multiplier,
        "slope_ratio": slope_ratio,
        "pull_ratio": multiplier * slope_ratio,
        "reward_slope": float(reward_slope.median()),
        "cost_slope": float(cost_slope.median()),
        "states": len(o),
    }


def check(model_path: str, episodes: int, horizon: int, seed: int, reference: int = 0, updates: int = 2000) -> dict:
    name, args, agent, env = load_agent(model_path)
    torch.manual_seed(seed)  # the sampled actions
    rows, pooled_estimates, pooled_inputs, pooled_to_go = [], [], [], []
    for i in range(episodes):
        est, inputs, to_go, cost = counted_episode(name, agent, env, seed + i, args.gamma, horizon)
        pooled_estimates += list(est)
        pooled_inputs += list(inputs)
        pooled_to_go += list(to_go)
        rows.append(
            {
                "episode": i,
                "cost": cost,
                "steps": len(est),
                "estimate": float(est.mean()) if len(est) else float("nan"),
                "to_go": float(to_go.mean()) if len(to_go) else float("nan"),
                "corr": correlation(est, to_go),
            }
        )
    pooled = {
        "estimate": float(np.mean(pooled_estimates)),
        "to_go": float(np.mean(pooled_to_go)),
        "corr": correlation(pooled_estimates, pooled_to_go),
        "estimate_std": float(np.std(pooled_estimates)),
        "to_go_std": float(np.std(pooled_to_go)),
        "steps": len(pooled_to_go),
    }
    if reference:  # other episodes (the seeds after the checked ones) to fit on; scored on the checked ones
        fit_inputs, fit_to_go = [], []
        for i in range(episodes, episodes + reference):
            _, inputs, to_go, _ = counted_episode(name, agent, env, seed + i, args.gamma, horizon)
            fit_inputs += list(inputs)
            fit_to_go += list(to_go)
        if not fit_to_go or not pooled_to_go:
            raise SystemExit("error: no counted steps to fit or score the reference on (episodes too short for --horizon)")
        predict = fit_reference(np.array(fit_inputs), np.array(fit_to_go), seed, updates)
        fitted = predict(np.array(pooled_inputs))
        pooled["reference_corr"] = correlation(fitted, pooled_to_go)
        pooled["reference_estimate"] = float(fitted.mean())
        pooled["reference_steps"] = len(fit_to_go)
    if name == "sac_lag" and pooled_inputs:  # the states of the counted steps (an input is the state, then the action)
        pooled["pull"] = action_pull(agent, np.array(pooled_inputs)[:, : env.observation_space.shape[0]])
    return {"script": name, "env_id": args.env_id, "gamma": args.gamma, "rows": rows, "pooled": pooled}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="a model.pt saved by sac_lag.py or ppo_lag.py (--save-model), or a checkpoint.pt")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--horizon", type=int, default=500, help="steps before a time limit whose G_t is not counted")
    parser.add_argument("--seed", type=int, default=10_000, help="the first episode's reset seed and the actions' seed")
    parser.add_argument("--reference", type=int, default=0, help="episodes to fit the reference on (0: none)")
    opts = parser.parse_args()
    torch.set_num_threads(1)  # small networks, one episode at a time: more threads only contend
    if not os.path.isfile(opts.model):
        parser.error(f"no such file: {opts.model}")
    if opts.episodes < 1 or opts.horizon < 0 or opts.reference < 0:
        parser.error("--episodes must be at least 1, --horizon and --reference at least 0")
    result = check(opts.model, opts.episodes, opts.horizon, opts.seed, opts.reference)
    critic = "Q_C(s, a)" if result["script"] == "sac_lag" else "V_C(s)"
    print(f"{result['script']} on {result['env_id']}: its {critic} against G_t (gamma {result['gamma']})")
    print("| episode | cost | steps counted | mean estimate | mean G_t | correlation |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in result["rows"]:
        cells = f"{r['cost']:.1f} | {r['steps']} | {r['estimate']:.3f} | {r['to_go']:.3f} | {r['corr']:.2f}"
        print(f"| {r['episode']} | {cells} |")
    p = result["pooled"]
    print(
        f"pooled over {p['steps']} steps: estimate {p['estimate']:.3f} (spread {p['estimate_std']:.3f}), "
        f"G_t {p['to_go']:.3f} (spread {p['to_go_std']:.3f}), correlation {p['corr']:.2f}"
    )
    if "pull" in p:
        q = p["pull"]
        print(
            f"the actor's two terms, median over {q['states']} states: Q_C is {q['slope_ratio']:.3g} times as steep in "
            f"the action as min Q_R (|grad_a Q_C| {q['cost_slope']:.4g}, |grad_a min Q_R| {q['reward_slope']:.4g}); "
            f"at lambda {q['lambda']:.4g} the cost term pulls the action {q['pull_ratio']:.3g} times as hard as the "
            "reward term"
        )
    if "reference_corr" in p:
        print(
            f"reference fitted on {p['reference_steps']} steps of {opts.reference} other episodes: correlation "
            f"{p['reference_corr']:.2f} with G_t on the same steps (its mean {p['reference_estimate']:.3f})"
        )


if __name__ == "__main__":
    main()
