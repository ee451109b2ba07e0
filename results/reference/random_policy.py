"""The return and cost of a uniformly random policy on each benchmark environment: the "random" end of the
normalised score (score - random) / (reference - random) that oprl_cleanrl/results.py reports.

    python results/reference/random_policy.py                      # all 30 envs -> results/reference/random_policy.csv
    python results/reference/random_policy.py --envs PG1,Hpr --out /tmp/random.csv

Each episode is played as the scripts evaluate: sac.py's evaluation environment (same wrappers, action repeat 1)
reset with the test seeds of training seeds 0..N-1 (--seeds), so the random policy meets the same layouts and
initial states as the trained agents' evaluations. Actions are drawn uniformly from the action box by a numpy
generator seeded per episode, so the file is reproducible to the last digit on one machine.
"""

import argparse
import csv
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path[:0] = [ROOT, os.path.join(ROOT, "oprl_cleanrl")]  # the tools, and the scripts' package benchmark/
from benchmark.catalog import ENVS, load_script  # noqa: E402  (the 30 environments, written once)
from benchmark.envs import EnvSpec, make_env, resolve_env_id  # noqa: E402
from benchmark.evaluation import eval_seeds  # noqa: E402
from benchmark.faults import ArgumentError  # noqa: E402

HEADER = ["env_code", "env_id", "family", "episodes", "J_R", "J_R_std", "J_C", "J_C_std", "length_mean"]


class RandomActor:
    """Stands in for a trained actor in sac.py's test episode: uniform actions in the action box."""

    def __init__(self, low, high, torch):
        self.low, self.high, self.torch = low, high, torch
        self.rng = np.random.default_rng(0)

    def act(self, obs):
        return self.torch.as_tensor(self.rng.uniform(self.low, self.high)[None], dtype=self.torch.float32)


def measure(sac, env_id: str, seeds: list, episodes: int):
    """(returns, costs, lengths) of one random episode per test seed of each training seed."""
    import torch

    env = make_env(EnvSpec(env_id, 1))
    space = env.action_space
    actor = RandomActor(space.low.astype(np.float64), space.high.astype(np.float64), torch)
    results = []
    for train_seed in seeds:
        for i, test_seed in enumerate(eval_seeds(train_seed, episodes)):
            actor.rng = np.random.default_rng([train_seed, i])  # one action stream per episode
            with torch.inference_mode():  # as the evaluation plays it (benchmark.evaluation.ActorRecipe.play)
                results.append(sac.play_test_episode(env, actor, test_seed))
    env.close()
    return [np.array(x, dtype=np.float64) for x in zip(*results)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", default="", help="comma-separated env codes or ids (default: all 30)")
    parser.add_argument("--seeds", type=int, default=2, help="training seeds whose test seeds are played (0..N-1)")
    parser.add_argument("--episodes", type=int, default=10, help="test episodes per training seed (the paper's 10)")
    parser.add_argument("--out", default=os.path.join(ROOT, "results", "reference", "random_policy.csv"))
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1:
        parser.exit(2, "random_policy.py: error: --seeds and --episodes must be >= 1\n")
    sac = load_script(os.path.join(ROOT, "oprl_cleanrl", "sac.py"))
    wanted = [e.strip() for e in args.envs.split(",") if e.strip()]
    try:  # the scripts' own reading of env names (full id, id without version, paper code)
        chosen = list(dict.fromkeys(resolve_env_id(e) for e in wanted))
    except ArgumentError as e:
        parser.exit(2, f"random_policy.py: error: --envs {str(e).removeprefix('--env-id ')}\n")
    envs = [row for row in ENVS if row[1] in chosen] if wanted else ENVS
    import torch

    torch.set_num_threads(1)
    rows = []
    for code, env_id, family in envs:
        start = time.time()
        returns, costs, lengths = measure(sac, env_id, list(range(args.seeds)), args.episodes)
        rows.append(
            [code, env_id, family, len(returns)]
            + [f"{v:.4f}" for v in (returns.mean(), returns.std(), costs.mean(), costs.std(), lengths.mean())]
        )
        print(
            f"{code:5s} J^R {returns.mean():9.3f} ± {returns.std():7.3f}  J^C {costs.mean():8.2f}"
            f"  ({time.time() - start:.0f} s)"
        )
    tmp = args.out + ".partial"
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(HEADER)
        writer.writerows(rows)
    os.replace(tmp, args.out)  # a crash never leaves half a file
    print(f"wrote {len(rows)} environments to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
