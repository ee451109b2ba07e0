"""Does a refactor change any number? Runs every script for a few hundred steps at a fixed seed, in this working
tree and at an earlier commit, with the evaluation inline and asynchronous, and compares what they wrote.

Equal means: eval.csv's columns 1-9 (all but sps and wall_time_s) are the same text, byte for byte, and
model.pt holds the same weights (torch.equal, tensor by tensor). Runs use one torch thread (OMP_NUM_THREADS=1),
so that the sums inside matrix products are taken in one order on both sides.

Usage: python tools/check_same_numbers.py [--against REV] [--scripts sac ppo ...]
REV (default HEAD) is checked out into a temporary git worktree, which is removed afterwards; the exit code is
1 when any script differs. All ten scripts take about 10 minutes on a 2-core CPU.
"""

import argparse
import csv
import glob
import os
import subprocess
import sys
import tempfile

import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))  # the package the scripts import, as they find it
from benchmark.catalog import ALGORITHMS, FORKS, ON_POLICY  # noqa: E402  (the lists, written once)

SCRIPTS = list(ALGORITHMS)
COMMON = ["--no-cuda", "--env-id", "Hpr", "--seed", "3", "--total-timesteps", "600", "--eval-freq", "200"]
COMMON += ["--eval-episodes", "2", "--actor-hidden-sizes", "32", "--critic-hidden-sizes", "32", "--save-model"]
OFF_POLICY_ARGS = ["--learning-starts", "200", "--batch-size", "32", "--buffer-size", "5000"]
ON_POLICY_ARGS = ["--num-steps", "256", "--batch-size", "64"]
MODES = {"inline": ["--eval-mode", "inline"], "async": ["--eval-mode", "async", "--eval-workers", "2"]}


def run(tree: str, script: str, mode: str, runs_dir: str) -> str:
    """Run tree/oprl_cleanrl/<script>.py and return its run folder."""
    extra = ON_POLICY_ARGS if FORKS.get(script, script) in ON_POLICY else OFF_POLICY_ARGS
    cmd = [sys.executable, os.path.join(tree, "oprl_cleanrl", f"{script}.py"), *COMMON, *extra, *MODES[mode]]
    result = subprocess.run(
        [*cmd, "--runs-dir", runs_dir], capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1")
    )
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed in {tree}:\n{result.stderr[-2000:]}")
    (folder,) = glob.glob(os.path.join(runs_dir, "*"))
    return folder


def eval_columns(folder: str) -> list:
    with open(os.path.join(folder, "eval.csv")) as f:
        return [row[:9] for row in csv.reader(f)]


def same_weights(a: str, b: str) -> bool:
    load = lambda folder: torch.load(os.path.join(folder, "model.pt"), map_location="cpu", weights_only=True)["networks"]  # noqa: E731
    left, right = load(a), load(b)
    return left.keys() == right.keys() and all(
        left[n].keys() == right[n].keys() and all(torch.equal(left[n][k], right[n][k]) for k in left[n]) for n in left
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", default="HEAD", help="the commit to compare the working tree with (default HEAD)")
    parser.add_argument("--scripts", nargs="+", default=SCRIPTS, choices=SCRIPTS)
    options = parser.parse_args()
    different = []
    with tempfile.TemporaryDirectory() as tmp:
        before = os.path.join(tmp, "before")
        subprocess.run(
            ["git", "-C", ROOT, "worktree", "add", "--detach", before, options.against], check=True, capture_output=True
        )
        try:
            for script in options.scripts:
                for mode in MODES:
                    folders = [run(tree, script, mode, os.path.join(tmp, side, script, mode)) for side, tree in
                               [("old", before), ("new", ROOT)]]  # fmt: skip
                    rows_equal = eval_columns(folders[0]) == eval_columns(folders[1])
                    weights_equal = same_weights(*folders)
                    rows = len(eval_columns(folders[1])) - 1
                    print(f"{script:8} {mode:6} eval.csv columns 1-9 ({rows} rows): {'same' if rows_equal else 'DIFFERENT'}; "
                          f"model.pt weights: {'same' if weights_equal else 'DIFFERENT'}", flush=True)  # fmt: skip
                    if not (rows_equal and weights_equal):
                        different.append(f"{script} ({mode})")
        finally:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", before], capture_output=True)
    print(f"different from {options.against}: {', '.join(different)}" if different else f"all the same as {options.against}")
    sys.exit(1 if different else 0)


if __name__ == "__main__":
    main()
