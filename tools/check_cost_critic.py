"""Does a constrained fork's cost critic know where the cost is? For a model.pt saved by sac_lag.py or ppo_lag.py
(--save-model), play episodes with the policy as it trains (sampled actions) and set the cost critic's estimate at
each step, Q_C(s_t, a_t) for SAC-Lag and V_C(s_t) for PPO-Lag, beside the cost that actually followed, discounted
as the critic's target discounts it: G_t = sum_k gamma^k c_{t+k}. Both estimate that same quantity.

A step counts only where G_t is whole: every step of an episode that terminated, and the steps of an episode cut by
its time limit that are at least --horizon steps before the cut (0.99^500 < 0.7%: what the cut leaves out of G_t).
Per episode: its cost, the mean estimate and mean G_t over the counted steps, their correlation; then the same over
all counted steps pooled, with each side's spread. A critic that is right on average but flat across states has a
mean near G_t's and a low correlation: its advantages then carry little of where the cost comes from.

Usage: python tools/check_cost_critic.py RUN/model.pt [--episodes 20] [--horizon 500] [--seed 10000]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
from benchmark.catalog import FORKS, SCRIPTS_DIR, load_script  # noqa: E402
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


def load_agent(model_path: str):
    """(script name, its args, the agent with the saved networks, the env) of a fork's model.pt."""
    model = torch.load(model_path, weights_only=False)
    name = os.path.splitext(model["script"])[0]
    if name not in FORKS:
        raise SystemExit(f"error: {model_path} was saved by {model['script']}, not by a constrained fork ({', '.join(FORKS)})")
    script = load_script(os.path.join(SCRIPTS_DIR, f"{name}.py"))
    args = script.Args(**{k: tuple(v) if isinstance(v, list) else v for k, v in model["args"].items()})
    env = make_env(EnvSpec.of(args))
    low, high = env.action_space.low, env.action_space.high
    agent = (script.SACLag if name == "sac_lag" else script.PPOLag)(args, env.observation_space.shape[0], low, high, "cpu")
    for net, state in model["networks"].items():
        getattr(agent, net).load_state_dict(state)
    return name, args, agent, env


@torch.no_grad()
def play(name: str, agent, env, seed: int):
    """One episode with sampled actions: the cost critic's estimate and the cost of each step, and whether it
    terminated (rather than hit its time limit)."""
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    estimates, costs, done, terminated = [], [], False, False
    while not done:
        o = torch.as_tensor(obs, dtype=torch.float32)[None]
        if name == "sac_lag":
            action, _ = agent.actor.sample(o)
            estimates.append(agent.cost_critic(o, action)[0, 0].item())
        else:
            action, _, _, cost_value = agent.explore(o)
            estimates.append(cost_value[0].item())
        obs, _, cost, terminated, truncated, _ = env.step(np.clip(action[0].numpy(), low, high))
        costs.append(cost)
        done = terminated or truncated
    return np.array(estimates), np.array(costs), bool(terminated)


def correlation(a, b) -> float:
    return float(np.corrcoef(a, b)[0, 1]) if len(a) > 1 and np.std(a) > 0 and np.std(b) > 0 else float("nan")


def check(model_path: str, episodes: int, horizon: int, seed: int) -> dict:
    name, args, agent, env = load_agent(model_path)
    torch.manual_seed(seed)  # the sampled actions
    rows, pooled_estimates, pooled_to_go = [], [], []
    for i in range(episodes):
        estimates, costs, terminated = play(name, agent, env, seed + i)
        steps = counted_steps(len(costs), terminated, horizon)
        est, to_go = estimates[steps], discounted_cost_to_go(costs, args.gamma)[steps]
        pooled_estimates += list(est)
        pooled_to_go += list(to_go)
        rows.append(
            {
                "episode": i,
                "cost": float(costs.sum()),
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
    return {"script": name, "env_id": args.env_id, "gamma": args.gamma, "rows": rows, "pooled": pooled}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="a model.pt saved by sac_lag.py or ppo_lag.py with --save-model")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--horizon", type=int, default=500, help="steps before a time limit whose G_t is not counted")
    parser.add_argument("--seed", type=int, default=10_000, help="the first episode's reset seed and the actions' seed")
    opts = parser.parse_args()
    if not os.path.isfile(opts.model):
        parser.error(f"no such file: {opts.model}")
    if opts.episodes < 1 or opts.horizon < 0:
        parser.error("--episodes must be at least 1 and --horizon at least 0")
    result = check(opts.model, opts.episodes, opts.horizon, opts.seed)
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


if __name__ == "__main__":
    main()
