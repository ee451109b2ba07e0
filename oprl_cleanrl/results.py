"""Turn run folders into the paper's tables and figures, side by side with the paper's numbers.

    python oprl_cleanrl/results.py RUNS_DIR... --out results/NAME

Reads only the run-folder files (config.json, eval.csv, summary.json; see README.md) and writes into --out:
Table 1 (Markdown, CSV, LaTeX), the paper comparison, learning and cost curves, the on- vs off-policy cost
comparison, the ablation plots, per-environment mean ± std with n, the normalised return
(J^R - random) / (paper's best - random) aggregated over environments with rliable (IQM, mean, median and
optimality gap with stratified-bootstrap CIs, performance profiles, probability of improvement, IQM over
steps), and a README.md saying what was made from which runs, at what scale, on which machine.
"""

import argparse
import os
import shutil
import sys
import tempfile

from analysis.report import report
from analysis.runs import PAPER_TABLE, load_runs, mixed_stacks, random_table_of, stack_of_table

from benchmark.envs import resolve_env_id
from benchmark.faults import ArgumentError


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs_dirs", nargs="+", metavar="RUNS_DIR", help="folders holding run folders")
    parser.add_argument("--out", required=True, help="output folder, e.g. results/NAME")
    parser.add_argument("--include-incomplete", action="store_true", help="also use runs without summary.json")
    parser.add_argument("--paper", default=PAPER_TABLE, help="the paper's Table 1 as CSV")
    parser.add_argument(
        "--random",
        help="the random policy's J^R per environment as CSV; default: the committed table made on the runs' simulation "
        "stack (results/reference/, each table's .json names its stack); another stack's table only when named here",
    )
    parser.add_argument(
        "--pivot-base",
        choices=("paper", "untrained"),
        default="paper",
        help="on/off pivots: the paper's rule (10/50/100%% of the smallest final return), or measured from the best "
        "untrained return (random policy, first evaluations)",
    )
    parser.add_argument("--bootstrap-reps", type=int, default=2000, help="bootstrap resamples for the CIs")
    parser.add_argument(
        "--envs", help="only these environments, comma-separated, any id form (SafetyPointGoal1-v0, PG1); default: all"
    )
    args = parser.parse_args(argv)
    try:
        envs = {resolve_env_id(e.strip(), "--envs") for e in args.envs.split(",")} if args.envs is not None else None
    except ArgumentError as e:
        parser.exit(2, f"results.py: error: {e}\n")
    missing = [d for d in args.runs_dirs if not os.path.isdir(d)]
    if missing:
        parser.exit(2, f"results.py: error: no such folder: {', '.join(missing)}\n")
    if args.bootstrap_reps < 1:
        parser.exit(2, f"results.py: error: --bootstrap-reps must be >= 1, got {args.bootstrap_reps}\n")
    for option, path in (("--paper", args.paper), ("--random", args.random)):
        if path is not None and not os.path.isfile(path):
            parser.exit(2, f"results.py: error: {option} {path}: no such file\n")
    parent = os.path.abspath(args.out)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or (os.path.abspath(args.out) == parent and not os.path.isdir(args.out)):
        parser.exit(2, f"results.py: error: --out {args.out}: {parent} is a file, not a folder\n")
    runs, skipped = load_runs(args.runs_dirs, args.include_incomplete)
    if envs is not None:
        runs = [r for r in runs if r.env_id in envs]
    if not runs:
        parser.exit(
            2,
            f"results.py: error: no usable run folders under {', '.join(args.runs_dirs)}"
            + (f" for --envs {args.envs}" if envs is not None else "")
            + f" ({len(skipped)} skipped)\n",
        )
    mixed = mixed_stacks(runs)
    if mixed:
        parser.exit(2, f"results.py: error: {mixed}\n")
    if args.random is None:  # each stack's runs are normalised by the random policy of the same physics
        args.random = random_table_of(runs[0].stack)
        if args.random is None:
            parser.exit(
                2,
                f"results.py: error: no committed random-policy table was made on the runs' stack ({runs[0].stack}): "
                "make one with results/reference/random_policy.py on that stack, or name a table with --random\n",
            )
    elif (table_stack := stack_of_table(args.random)) not in (None, runs[0].stack):
        print(f"results.py: --random {args.random} was made on another stack ({table_stack})", file=sys.stderr)
    # Everything is written into a scratch folder beside --out and moved in only once all of it was made,
    # so a failure half-way leaves --out as it was.
    os.makedirs(args.out, exist_ok=True)
    scratch = tempfile.mkdtemp(prefix=".results-", dir=os.path.dirname(os.path.abspath(args.out)))
    try:
        report(args, argv, runs, skipped, scratch)
        for name in sorted(os.listdir(scratch)):
            os.replace(os.path.join(scratch, name), os.path.join(args.out, name))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"wrote {len(os.listdir(args.out))} files for {len(runs)} runs ({len(skipped)} skipped) to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
