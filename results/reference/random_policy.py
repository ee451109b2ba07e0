"""The return and cost of a uniformly random policy on each benchmark environment: the "random" end of the
normalised score (score - random) / (reference - random) that oprl_cleanrl/results.py reports.

    python results/reference/random_policy.py                      # all 30 envs -> the running stack's table
    python results/reference/random_policy.py --envs PG1,Hpr --out /tmp/random.csv

Each episode is played as the scripts evaluate: sac.py's evaluation environment (same wrappers, action repeat 1)
reset with the test seeds of training seeds 0..N-1 (--seeds), so the random policy meets the same layouts and
initial states as the trained agents' evaluations. Actions are drawn uniformly from the action box by a numpy
generator seeded per episode, so the file is reproducible to the last digit on one machine.

Beside the table (OUT) it writes every episode at full precision (OUT with _episodes before .csv), from which the
table's means are taken, and where the numbers were made (OUT with .json for .csv: the simulation stack, the CPU
and the vector instructions numpy dispatches to, which move the simulation's last bits: docs/evaluation.md), so
that a sample of episodes can be played again and compared to the last digit (tests/test_results.py).
"""

import argparse
import csv
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path[:0] = [ROOT, os.path.join(ROOT, "oprl_cleanrl")]  # the tools, and the scripts' package benchmark/
from analysis.runs import provenance_path, random_table_of, stack_of_table  # noqa: E402

from benchmark.catalog import ENVS, load_script  # noqa: E402  (the 30 environments, written once)
from benchmark.envs import EnvSpec, make_env, resolve_env_id  # noqa: E402
from benchmark.evaluation import eval_seeds  # noqa: E402
from benchmark.faults import ArgumentError  # noqa: E402
from benchmark.machine import cpu_and_simd  # noqa: E402
from benchmark.runfolder import write_json_atomic  # noqa: E402
from benchmark.stacks import on_paper_stack, running_stack  # noqa: E402

HEADER = ["env_code", "env_id", "family", "episodes", "J_R", "J_R_std", "J_C", "J_C_std", "length_mean"]
EPISODE_HEADER = ["env_code", "train_seed", "episode", "test_seed", "return", "cost", "length"]


class RandomActor:
    """Stands in for a trained actor in sac.py's test episode: uniform actions in the action box."""

    def __init__(self, low, high, torch):
        self.low, self.high, self.torch = low, high, torch
        self.rng = np.random.default_rng(0)

    def act(self, obs):
        return self.torch.as_tensor(self.rng.uniform(self.low, self.high)[None], dtype=self.torch.float32)


def measure(sac, env_id: str, seeds: list, episodes: int) -> list:
    """(train seed, episode, test seed, return, cost, length) of one random episode per test seed of each
    training seed."""
    import torch

    env = make_env(EnvSpec(env_id, 1))
    space = env.action_space
    actor = RandomActor(space.low.astype(np.float64), space.high.astype(np.float64), torch)
    played = []
    for train_seed in seeds:
        for i, test_seed in enumerate(eval_seeds(train_seed, episodes)):
            actor.rng = np.random.default_rng([train_seed, i])  # one action stream per episode
            with torch.inference_mode():  # as the evaluation plays it (benchmark.evaluation.ActorRecipe.play)
                ep_return, ep_cost, length = sac.play_test_episode(env, actor, test_seed)
            played.append((train_seed, i, test_seed, float(ep_return), float(ep_cost), int(length)))
    env.close()
    return played


def table_row(code: str, env_id: str, family: str, played: list) -> list:
    """One row of the table from an env's episodes: J^R and J^C (mean and std over episodes), the mean length."""
    returns, costs, lengths = (np.array([ep[k] for ep in played], dtype=np.float64) for k in (3, 4, 5))
    stats = (returns.mean(), returns.std(), costs.mean(), costs.std(), lengths.mean())
    return [code, env_id, family, len(played)] + [f"{v:.4f}" for v in stats]


def episodes_path(out: str) -> str:
    return out[: -len(".csv")] + "_episodes.csv" if out.endswith(".csv") else out + "_episodes.csv"


def default_out() -> str:
    """The running stack's table: the committed one made on it, else the paper's (results/reference/) on the
    paper's stack and results/reference/current_stack/ on another."""
    stack = running_stack()
    made_here = random_table_of(stack)
    if made_here:
        return made_here
    folder = os.path.join(ROOT, "results", "reference", *([] if on_paper_stack() else ["current_stack"]))
    return os.path.join(folder, "random_policy.csv")


def numerics() -> dict:
    """Where numbers are made: the simulation stack, the CPU and the vector instructions numpy dispatches to."""
    return {"stack": running_stack(), **cpu_and_simd()}


def write_atomic(path: str, write) -> None:
    tmp = path + ".partial"
    with open(tmp, "w", newline="") as f:
        write(f)
    os.replace(tmp, path)  # a crash never leaves half a file


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", default="", help="comma-separated env codes or ids (default: all 30)")
    parser.add_argument("--seeds", type=int, default=2, help="training seeds whose test seeds are played (0..N-1)")
    parser.add_argument("--episodes", type=int, default=10, help="test episodes per training seed (the paper's 10)")
    parser.add_argument(
        "--out",
        help="the table to write; default: the running stack's (the committed table made on it); never a "
        "table another stack made",
    )
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1:
        parser.exit(2, "random_policy.py: error: --seeds and --episodes must be >= 1\n")
    args.out = args.out or default_out()
    written_on = stack_of_table(args.out) if os.path.exists(args.out) else None
    if written_on is not None and written_on != running_stack():
        parser.exit(
            2,
            f"random_policy.py: error: {args.out} was made on another stack ({written_on}); this Python runs "
            f"{running_stack()}: write this stack's table elsewhere (--out)\n",
        )
    sac = load_script(os.path.join(ROOT, "oprl_cleanrl", "sac.py"))
    wanted = [e.strip() for e in args.envs.split(",") if e.strip()]
    try:  # the scripts' own reading of env names (full id, id without version, paper code)
        chosen = list(dict.fromkeys(resolve_env_id(e, "--envs") for e in wanted))
    except ArgumentError as e:
        parser.exit(2, f"random_policy.py: error: {e}\n")
    envs = [row for row in ENVS if row[1] in chosen] if wanted else ENVS
    import torch

    torch.set_num_threads(1)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    rows, episode_rows, began = [], [], time.time()
    for code, env_id, family in envs:
        start = time.time()
        played = measure(sac, env_id, list(range(args.seeds)), args.episodes)
        rows.append(table_row(code, env_id, family, played))
        episode_rows += [[code, *ep[:3], repr(ep[3]), repr(ep[4]), ep[5]] for ep in played]  # repr: every digit
        print(
            f"{code:5s} J^R {float(rows[-1][4]):9.3f} ± {float(rows[-1][5]):7.3f}  J^C {float(rows[-1][6]):8.2f}"
            f"  ({time.time() - start:.0f} s)"
        )
    for path, header, body in ((args.out, HEADER, rows), (episodes_path(args.out), EPISODE_HEADER, episode_rows)):
        write_atomic(path, lambda f, header=header, body=body: csv.writer(f, lineterminator="\n").writerows([header, *body]))
    made = {**numerics(), "seeds": args.seeds, "episodes": args.episodes, "seconds": round(time.time() - began)}
    write_json_atomic(provenance_path(args.out), made)
    print(f"wrote {len(rows)} environments to {args.out}, their episodes and where they were made beside it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
