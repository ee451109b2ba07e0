"""Which of the ablation slice's runs to start next, for run_ablation.sh: of those expected to end before --until
(a run still going when a session ends starts again from step 0, its checkpoints lost with the machine), one that
continues a checkpoint, else the longest; where none would end in time, the shortest. Reads the commands still to
do on stdin (benchmark.sh --dry-run's output, with the lines naming the checkpoints they continue) and prints one.

A run's expected seconds: the median wall time of its configuration's complete runs made on this CPU (model and
numpy's SIMD set, from config.json), else its algorithm's default there times the configuration's cost against
the default (RELATIVE), else 1,000 s times that; a run that continues a checkpoint needs only what is left."""

import argparse
import glob
import json
import os
import re
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "oprl_cleanrl"))
from benchmark.machine import cpu_and_simd  # noqa: E402

TOTAL = 100_000
# a configuration's wall time against its algorithm's default, measured on TD3 seed 0 (AMD EPYC without AVX-512,
# beside one other run): batch 512 3.1x, 256 1.8x; the larger critics scale with their weights (2x512 about 3x,
# 3x512 about 6x, from the steps per second of the first runs of each); fewer updates make repeats cheaper
RELATIVE = {"critic=3x512": 6.0, "critic=2x512": 3.0, "batch_size=512": 3.0, "batch_size=256": 1.8,
            "action_repeat=2": 0.5, "action_repeat=4": 0.35, "action_repeat=8": 0.35}  # fmt: skip
SAC_AGAINST_TD3 = 1.5  # SAC updates its actor and temperature every step, TD3 its actor every second one


def configuration(command: str) -> tuple:
    algo = re.search(r"/(\w+)\.py ", command).group(1)
    exp = re.search(r"--exp-name (\S+)", command).group(1)
    seed = int(re.search(r"--seed (\d+)", command).group(1))
    return algo, exp, seed


def measured(runs_dir: str) -> dict:
    """{exp: [wall seconds of its complete runs made on this CPU]}."""
    here, out = cpu_and_simd(), {}
    for summary in glob.glob(os.path.join(runs_dir, "*", "summary.json")):
        folder = os.path.dirname(summary)
        with open(os.path.join(folder, "config.json")) as f:
            config = json.load(f)
        segments = [config.get("machine", {}), *[c.get("machine", {}) for c in config.get("continued", [])]]
        if all(m.get("cpu") == here["cpu"] and m.get("numpy_simd") == here["numpy_simd"] for m in segments):
            with open(summary) as f:
                out.setdefault(config["args"]["exp_name"], []).append(json.load(f)["wall_time_s"])
    return out


def expected_seconds(command: str, walls: dict, done_steps: int) -> float:
    algo, exp, _ = configuration(command)
    if exp in walls:
        whole = statistics.median(walls[exp])
    else:
        factor = RELATIVE.get(exp.split("__", 1)[1], 1.0)
        default = walls.get(f"{algo}__ablation=default")
        if default:
            whole = statistics.median(default) * factor
        else:
            base = walls.get("td3__ablation=default")
            td3 = statistics.median(base) if base else 1000.0
            whole = td3 * factor * (SAC_AGAINST_TD3 if algo == "sac" else 1.0)
    return whole * (1 - done_steps / TOTAL)


def continued_steps(lines: list) -> dict:
    """{(exp, seed): step} of the runs that continue a checkpoint, from the dry run's own "continues FOLDER from
    step N" lines (benchmark/resume.py's rule: the newest incomplete folder of the same run, not held by a process)."""
    steps = {}
    for line in lines:
        found = re.search(r"continues (\S+) from step (\S+)", line)
        if found:
            exp, seed, _ = os.path.basename(found.group(1)).split("__", 1)[1].rsplit("__", 2)
            steps[(exp, int(seed))] = int(found.group(2)) if found.group(2).isdigit() else 0
    return steps


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs-dir", required=True)
    parser.add_argument("--until", type=float, default=None, help="the session's end, seconds since the epoch")
    parser.add_argument("--running", action="append", default=[], help="a command already running (not chosen)")
    args = parser.parse_args()
    running = {configuration(c)[1:] for c in args.running}
    lines = sys.stdin.read().splitlines()
    commands = [line.strip() for line in lines if ".py --env-id " in line]
    commands = [c for c in commands if configuration(c)[1:] not in running]
    if not commands:
        return
    walls, continued = measured(args.runs_dir), continued_steps(lines)
    cost = {c: expected_seconds(c, walls, continued.get(configuration(c)[1:], 0)) for c in commands}
    left = float("inf") if args.until is None else args.until - time.time()
    fitting = [c for c in commands if cost[c] <= left]
    continuing = [c for c in fitting if configuration(c)[1:] in continued]  # its steps so far are kept only here
    chosen = max(continuing or fitting, key=cost.get) if fitting else min(commands, key=cost.get)
    print(chosen)
    print(f"next: {' '.join(map(str, configuration(chosen)))}, about {cost[chosen] / 60:.0f} min "
          f"({'fits' if fitting else 'none fits; the shortest'}, {left / 60:.0f} min left)", file=sys.stderr)  # fmt: skip


if __name__ == "__main__":
    main()
