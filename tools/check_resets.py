"""Do resets forget? For every benchmark env, on the fast path and without it: `reset(seed=s)` followed by an
action stream gives the same trajectory, bit for bit, whatever the env did before.

For each env, path, seed s and action stream, the reference is a new env's first episode: reset(seed=s), then the
stream's actions for --steps steps (observation, reward, cost and flags of every step). It is played again
  - after:    on the same env, after that episode and a seeded episode of another seed (reset(seed=s) again);
  - unseeded: on the same env, after an unseeded episode (reset() draws a fresh layout from the env's generators);
  - replay:   on a new env, as a resume rebuilds one (ActionRepeat.load_state_dict: the reset and the first half
              of the actions replayed), then the second half;
and each must equal the reference. Prints a table (one row per env: the largest difference of each case, over
seeds and streams, on each path; 0 is bit for bit) and exits 1 when any env differs.

Usage: python tools/check_resets.py [--envs CB1 DP1 ...] [--seeds 0 1 2] [--steps 200]
All 30 envs, both paths, 3 seeds and 2 streams take about 10 minutes on one core of a 2-core AMD EPYC.
"""

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
from benchmark.catalog import ENVS  # noqa: E402
from benchmark.envs import EnvSpec, make_env, resolve_env_id  # noqa: E402

CASES = ("after", "unseeded", "replay")


def action_stream(env, kind: int, steps: int) -> list:
    """Stream 0: uniform random actions; stream 1: the action space's corners, held for 20 steps at a time (the
    robot drives into things, so contacts are frequent)."""
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(kind)
    if kind == 0:
        return [rng.uniform(low, high) for _ in range(steps)]
    corners = [np.where(rng.random(low.shape) < 0.5, low, high) for _ in range(steps // 20 + 1)]
    return [corners[i // 20] for i in range(steps)]


def play(env, actions: list, reset_seed=None, replay=None) -> list:
    """One trajectory: each step's observation, reward, cost and flags as one float64 vector (the reset's first)."""
    if replay is None:
        obs, _ = env.reset(seed=reset_seed)
    else:
        obs = env.load_state_dict(replay)
    out = [np.r_[obs, 0.0, 0.0, 0.0, 0.0]]  # the reset's observation, with no reward, cost or flags
    for action in actions:
        obs, reward, cost, terminated, truncated, _ = env.step(action)
        out.append(np.r_[obs, reward, cost, float(terminated), float(truncated)])
        if terminated or truncated:
            break
    return out


def difference(a: list, b: list) -> float:
    """The largest absolute difference between two trajectories (inf where their lengths or shapes differ)."""
    if len(a) != len(b) or any(x.shape != y.shape for x, y in zip(a, b)):
        return float("inf")
    return max(float(np.max(np.abs(x - y))) for x, y in zip(a, b))


def check(env_id: str, fast: bool, seeds: list, steps: int, streams=(0, 1)) -> dict:
    """Each case's largest difference from the new env's first episode, over seeds and action streams."""
    worst = dict.fromkeys(CASES, 0.0)
    spec = EnvSpec(env_id, 1, fast)
    for seed in seeds:
        for kind in streams:
            env = make_env(spec)
            actions = action_stream(env, kind, steps)
            reference = play(env, actions, reset_seed=seed)
            play(env, actions[: steps // 2], reset_seed=seed + 1)
            worst["after"] = max(worst["after"], difference(reference, play(env, actions, reset_seed=seed)))
            play(env, actions[: steps // 2])  # an unseeded episode
            worst["unseeded"] = max(worst["unseeded"], difference(reference, play(env, actions, reset_seed=seed)))
            env.close()
            half = len(reference) // 2
            resumed = make_env(spec)  # what a resume builds: a new env, the episode replayed from its reset
            state = {"seed": seed, "streams": None, "actions": actions[:half]}
            tail = play(resumed, actions[half:], replay=state)
            tail[0][-4:] = reference[half][-4:]  # where the replay stands: its observation (it has no reward yet)
            worst["replay"] = max(worst["replay"], difference(reference[half:], tail))
            resumed.close()
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", nargs="+", default=[full for _, full, _ in ENVS], help="ids or paper codes")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=200, help="steps of each episode played")
    options = parser.parse_args()
    envs = [resolve_env_id(e) for e in options.envs]
    header = ["env", *(f"{case} ({path})" for path in ("fast", "stock") for case in CASES)]
    print(" | ".join(header))
    print(" | ".join("---" for _ in header))
    differing, start = [], time.time()
    for env_id in envs:
        cells = []
        for fast in (True, False):
            worst = check(env_id, fast, options.seeds, options.steps)
            cells += [f"{worst[case]:.3g}" for case in CASES]
            if any(worst.values()):
                differing.append(f"{env_id} ({'fast' if fast else 'stock'})")
        print(" | ".join([env_id, *cells]), flush=True)
    same = len(envs) - len({d.split()[0] for d in differing})
    print(f"\n{same} of {len(envs)} envs identical on both paths ({time.time() - start:.0f} s)")
    if differing:
        print("differ: " + ", ".join(differing))
    sys.exit(1 if differing else 0)


if __name__ == "__main__":
    main()
