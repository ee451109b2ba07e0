"""Speed benchmark: environment steps per second of every script, and the update time of each off-policy agent.

    python benchmark_speed.py                      # all eight scripts on PointGoal1 and Hopper, then the table
    python benchmark_speed.py --algos sac td3 --envs PG1 --steps 4000

For every script and env it runs two real training runs (with the script's defaults, `--learning-starts` aside),
one with evaluation off (`--eval-freq 0`) and one with the paper's evaluation (every 2,000 steps, 10 test
episodes, asynchronous), and reads their steps per second from summary.json. For every off-policy script it then
times `update()` alone, at the script's default batch size, on a replay buffer of random transitions (the
median of `--update-repeats` calls after a warm-up). It measures and asserts nothing: a timing means something
only on a quiet machine (check `uptime` and `ps` first), so it prints the load average beside the numbers.
"""

import argparse
import glob
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

from benchmark_resume import load_script  # the scripts import without side effects (and put harness on the path)

ROOT = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = ["ddpg", "td3", "sac", "tqc", "redq", "droq", "ppo", "trpo"]
ON_POLICY = {"ppo", "trpo"}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import torch

    return f"{cpu}, {len(os.sched_getaffinity(0))} cores, torch {torch.__version__}, load average {os.getloadavg()[0]:.2f}"


def steps_per_second(script: str, env_id: str, steps: int, learning_starts: int, evaluate: bool) -> float:
    """SPS of one real run (its summary.json: steps / wall time, warm-up and evaluation waits included)."""
    with tempfile.TemporaryDirectory() as runs_dir:
        cmd = [sys.executable, os.path.join(ROOT, "oprl_cleanrl", f"{script}.py"), "--env-id", env_id,
               "--total-timesteps", str(steps), "--runs-dir", runs_dir, "--seed", "1"]  # fmt: skip
        cmd += ["--eval-freq", "2000", "--eval-episodes", "10"] if evaluate else ["--eval-freq", "0"]
        if script not in ON_POLICY:
            cmd += ["--learning-starts", str(learning_starts)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed:\n{run.stderr[-2000:]}")
        (summary,) = glob.glob(os.path.join(runs_dir, "*", "summary.json"))
        with open(summary) as f:
            return json.load(f)["sps"]


def update_ms(script: str, env_id: str, repeats: int) -> float:
    """Median wall time of one agent.update() at the script's defaults (a REDQ or DroQ update is G critic steps)."""
    import numpy as np
    import torch

    from harness.args import check_args
    from harness.envs import make_env
    from harness.machine import choose_threads

    m = load_script(os.path.join(ROOT, "oprl_cleanrl", f"{script}.py"))
    args = m.Args(env_id=env_id, cuda=False)
    check_args(args, m.check_algorithm_args)
    torch.set_num_threads(choose_threads(args))
    env = make_env(args.env_id, 1)
    obs_dim, low, high = env.observation_space.shape[0], env.action_space.low, env.action_space.high
    env.close()
    agent_class = next(v for k, v in vars(m).items() if k.upper() == script.upper() and isinstance(v, type))
    agent = agent_class(args, obs_dim, low, high, torch.device("cpu"))
    rb = m.ReplayBuffer(10_000, obs_dim, len(low), torch.device("cpu"), 0)
    rng = np.random.default_rng(0)
    for _ in range(10_000):
        obs = rng.standard_normal(obs_dim)
        rb.add(obs, rng.uniform(low, high), rng.standard_normal(), 0.0, obs, False)
    for _ in range(10):  # warm-up: allocator, kernels
        agent.update(rb)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        losses = agent.update(rb)
        float(next(iter(losses.values())).detach())  # wait for the result
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", nargs="+", default=SCRIPTS, choices=SCRIPTS)
    parser.add_argument("--envs", nargs="+", default=["SafetyPointGoal1-v0", "SafetyHopperVelocity-v1"])
    parser.add_argument("--steps", type=int, default=4000, help="environment steps per run (default 4000)")
    parser.add_argument("--learning-starts", type=int, default=1000, help="off-policy warm-up steps (default 1000)")
    parser.add_argument("--update-repeats", type=int, default=50, help="timed update() calls (default 50)")
    parser.add_argument("--out", help="also write the table to this Markdown file")
    opts = parser.parse_args()
    if opts.steps < 1 or opts.learning_starts < 0 or opts.update_repeats < 1:
        parser.error("--steps and --update-repeats must be >= 1 and --learning-starts >= 0")

    lines = [
        f"Machine: {machine()}. Runs of {opts.steps} steps (off-policy: {opts.learning_starts} random warm-up "
        "steps, then one update() per step), the scripts' other defaults; SPS = steps / wall time.",
        "",
        "| script | env | SPS, no evaluation | SPS, paper's evaluation | update() ms at default batch |",
        "| --- | --- | --- | --- | --- |",
    ]
    for script in opts.algos:
        for env_id in opts.envs:
            plain = steps_per_second(script, env_id, opts.steps, opts.learning_starts, evaluate=False)
            evaluated = steps_per_second(script, env_id, opts.steps, opts.learning_starts, evaluate=True)
            update = "" if script in ON_POLICY else f"{update_ms(script, env_id, opts.update_repeats):.1f}"
            lines.append(f"| {script} | {env_id} | {plain:.0f} | {evaluated:.0f} | {update} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print("\n" + text)
    if opts.out:
        with open(opts.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
