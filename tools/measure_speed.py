"""Speed benchmark: environment steps per second of every script, and the update time of each off-policy agent.

    python tools/measure_speed.py                      # all eight scripts on PointGoal1 and Hopper, then the table
    python tools/measure_speed.py --algos sac td3 --envs PG1 --steps 4000
    python tools/measure_speed.py --fast-env           # the env alone, stock against benchmark/fastenv.py, all 30 envs
    python tools/measure_speed.py --checkpoint         # a full checkpoint's size, write and load time per env family

For every script and env it runs two real training runs (with the script's defaults, `--learning-starts` aside),
one with evaluation off (`--eval-freq 0`) and one with the paper's evaluation (every 2,000 steps, 10 test
episodes, asynchronous), and reads their steps per second from summary.json. For every off-policy script it then
times `update()` alone, at the script's default batch size, on a replay buffer of random transitions (the
median of `--update-repeats` calls after a warm-up). It measures and asserts nothing: a timing means something
only on a quiet machine (check `uptime` and `ps` first), so it prints the load average beside the numbers.

With --fast-env it measures the env path instead: for each env (default all 30), random-action steps per second
of Safety-Gymnasium's own code (`--no-fast-env`) and of the fast path, in one process, back to back, in
alternating order for --rounds rounds (the median of each side), with resets every 1,000 steps as in episodes;
beside them the time spent inside MuJoCo's mj_step and mj_forward (the floor no Python path can go below);
then the whole-run effect: sac.py with the paper's evaluation on CarButton1 and PointGoal1, with and without
the fast path.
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

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))  # the scripts' package, benchmark/, as a script finds it
from benchmark.catalog import OFF_POLICY, ON_POLICY, load_script  # noqa: E402  (the lists, written once)

SCRIPTS = [*OFF_POLICY, *ON_POLICY]


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import torch

    return f"{cpu}, {len(os.sched_getaffinity(0))} cores, torch {torch.__version__}, load average {os.getloadavg()[0]:.2f}"


def steps_per_second(script: str, env_id: str, steps: int, learning_starts: int, evaluate: bool, extra=()) -> float:
    """SPS of one real run (its summary.json: steps / wall time, warm-up and evaluation waits included)."""
    with tempfile.TemporaryDirectory() as runs_dir:
        cmd = [sys.executable, os.path.join(ROOT, "oprl_cleanrl", f"{script}.py"), "--env-id", env_id,
               "--total-timesteps", str(steps), "--runs-dir", runs_dir, "--seed", "1"]  # fmt: skip
        cmd += ["--eval-freq", "2000", "--eval-episodes", "10"] if evaluate else ["--eval-freq", "0"]
        if script not in ON_POLICY:
            cmd += ["--learning-starts", str(learning_starts)]
        cmd += list(extra)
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

    from benchmark.args import check_args, resolve_args
    from benchmark.envs import EnvSpec, make_env
    from benchmark.machine import choose_threads

    m = load_script(os.path.join(ROOT, "oprl_cleanrl", f"{script}.py"))
    args = m.Args(env_id=env_id, cuda=False)
    resolve_args(args, getattr(m, "resolve_defaults", None))  # as the script's main() does
    check_args(args, m.check_algorithm_args)
    torch.set_num_threads(choose_threads(args))
    env = make_env(EnvSpec(args.env_id, 1))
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


def env_steps_per_second(env, actions, resets_every=1000) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for i, action in enumerate(actions):
        _, _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated or (i + 1) % resets_every == 0:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


class PhysicsClock:
    """Times every mj_step and mj_forward call while active (they are looked up on the module at each call)."""

    def __enter__(self):
        import mujoco

        self.mujoco, self.real, self.seconds = mujoco, {n: getattr(mujoco, n) for n in ("mj_step", "mj_forward")}, 0.0

        def timed(call):
            def run(*args, **kwargs):
                start = time.perf_counter()
                try:
                    return call(*args, **kwargs)
                finally:
                    self.seconds += time.perf_counter() - start

            return run

        for name, call in self.real.items():
            setattr(mujoco, name, timed(call))
        return self

    def __exit__(self, *exc):
        for name, call in self.real.items():
            setattr(self.mujoco, name, call)


def fast_env_tables(envs: list, steps: int, rounds: int, run_steps: int) -> list:
    import numpy as np

    from benchmark.envs import PAPER_CODES, EnvSpec, make_env, resolve_env_id

    envs = [resolve_env_id(e) for e in envs] if envs else list(PAPER_CODES.values())
    lines = [
        f"Machine: {machine()}. Random actions, {steps} steps per measurement with a reset every 1,000, "
        f"median of {rounds} rounds per side (stock and fast alternate, one process); physics: the time inside "
        "mj_step and mj_forward during the fast measurement, per step (resets included).",
        "",
        "| env | stock steps/s | fast steps/s | speed-up | physics ms/step | physics share of a fast step |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for env_id in envs:
        stock, fast = make_env(EnvSpec(env_id, 1, fast=False)), make_env(EnvSpec(env_id, 1))
        rng = np.random.default_rng(0)
        actions = rng.uniform(stock.action_space.low, stock.action_space.high, (steps, *stock.action_space.shape))
        env_steps_per_second(stock, actions[:200]), env_steps_per_second(fast, actions[:200])  # warm-up
        timings = {"stock": [], "fast": []}
        for r in range(rounds):
            for side in ("stock", "fast") if r % 2 == 0 else ("fast", "stock"):
                timings[side].append(env_steps_per_second(stock if side == "stock" else fast, actions))
        sps_stock, sps_fast = (statistics.median(timings[s]) for s in ("stock", "fast"))
        with PhysicsClock() as clock:
            start = time.perf_counter()
            env_steps_per_second(fast, actions)
            total = time.perf_counter() - start
        physics, share = 1000 * clock.seconds / len(actions), clock.seconds / total
        lines.append(
            f"| {env_id} | {sps_stock:.0f} | {sps_fast:.0f} | {sps_fast / sps_stock:.2f}x | {physics:.3f} | {share:.0%} |"
        )
        print(lines[-1], flush=True)
        stock.close(), fast.close()
    if not run_steps:
        return lines
    lines += [
        "",
        f"Whole runs: sac.py, {run_steps} steps (1,000 random warm-up), the paper's evaluation (every 2,000 steps, "
        "10 test episodes, 2 asynchronous workers); SPS = steps / wall time.",
        "",
        "| env | SPS --no-fast-env | SPS fast | speed-up |",
        "| --- | --- | --- | --- |",
    ]
    for env_id in ("SafetyCarButton1-v0", "SafetyPointGoal1-v0"):
        before = steps_per_second("sac", env_id, run_steps, 1000, evaluate=True, extra=["--no-fast-env"])
        after = steps_per_second("sac", env_id, run_steps, 1000, evaluate=True)
        lines.append(f"| {env_id} | {before:.0f} | {after:.0f} | {after / before:.2f}x |")
        print(lines[-1], flush=True)
    return lines


def checkpoint_costs(envs: list, buffer_rows: int) -> list:
    """Size, write time (fsync included) and load time of a full SAC checkpoint per env: the real Checkpoint of
    benchmark/checkpoint.py on a replay buffer holding `buffer_rows` random transitions, and its share of the 30
    minutes between two checkpoints at the scripts' defaults."""
    import numpy as np
    import tyro

    from benchmark.checkpoint import Checkpoint, check_checkpoint
    from benchmark.envs import EnvSpec, make_env, resolve_env_id
    from benchmark.recorder import Recorder

    sac = load_script(os.path.join(ROOT, "oprl_cleanrl", "sac.py"))
    lines = [
        f"Machine: {machine()}. SAC with a full replay buffer of {buffer_rows:,} transitions (float32).",
        "",
        "| env | obs dim | checkpoint size | write s (fsync) | load s | write / 30 min |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for env_id in envs:
        with tempfile.TemporaryDirectory(dir=ROOT) as runs_dir:
            cli = ["--env-id", env_id, "--runs-dir", runs_dir, "--eval-freq", "0", "--buffer-size", str(buffer_rows)]
            args = tyro.cli(sac.Args, args=[*cli, "--checkpoint-every", "1", "--no-resume"])
            args.env_id = resolve_env_id(args.env_id)
            env = make_env(EnvSpec(args.env_id, 1))
            obs_dim, low, high = env.observation_space.shape[0], env.action_space.low, env.action_space.high
            agent = sac.SAC(args, obs_dim, low, high, "cpu")
            rb = sac.ReplayBuffer(buffer_rows, obs_dim, len(low), "cpu", 0)
            rb.data[:] = np.random.default_rng(0).standard_normal(rb.data.shape, dtype=np.float32)
            rb.size = buffer_rows
            recorder = Recorder(args)
            checkpoint = Checkpoint(args, recorder, agent=agent, rb=rb, env=env, action_rng=np.random.default_rng(0))
            obs, _ = env.reset(seed=0)
            for _ in range(500):  # mid-episode: the env's state is its reset and 500 actions
                obs, *_ = env.step(env.action_space.sample())
            start = time.time()
            checkpoint.save(obs=obs, global_step=1, next_eval=0)
            write_s = time.time() - start
            size = os.path.getsize(checkpoint.path)
            recorder.close()
            recorder.lock.close()
            resumed = tyro.cli(sac.Args, args=[*cli, "--resume-from", recorder.dir])
            resumed.env_id = args.env_id
            start = time.time()
            check_checkpoint(resumed, os.path.join(ROOT, "oprl_cleanrl", "sac.py"))  # torch.load of the file
            recorder2 = Recorder(resumed)
            restore = Checkpoint(resumed, recorder2, agent=agent, rb=rb, env=env, action_rng=np.random.default_rng(0))
            restore.restore()
            load_s = time.time() - start
            recorder2.close()
            lines.append(
                f"| {env_id} | {obs_dim} | {size / 2**20:,.0f} MiB | {write_s:.2f} | {load_s:.2f} | {write_s / 1800:.2%} |"
            )
            print(lines[-1], flush=True)
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", nargs="+", default=SCRIPTS, choices=SCRIPTS)
    parser.add_argument("--envs", nargs="+", default=["SafetyPointGoal1-v0", "SafetyHopperVelocity-v1"])
    parser.add_argument("--steps", type=int, default=4000, help="environment steps per run (default 4000)")
    parser.add_argument("--learning-starts", type=int, default=1000, help="off-policy warm-up steps (default 1000)")
    parser.add_argument("--update-repeats", type=int, default=50, help="timed update() calls (default 50)")
    parser.add_argument("--out", help="also write the table to this Markdown file")
    parser.add_argument("--fast-env", action="store_true", help="measure the env path, stock against fast (see above)")
    parser.add_argument("--env-steps", type=int, default=3000, help="--fast-env: steps per measurement (default 3000)")
    parser.add_argument("--rounds", type=int, default=3, help="--fast-env: measurements per side (default 3)")
    parser.add_argument("--run-steps", type=int, default=4000, help="--fast-env: steps of the whole runs (0: none)")
    parser.add_argument("--checkpoint", action="store_true", help="measure checkpoints' size, write and load times")
    parser.add_argument("--buffer-rows", type=int, default=1_000_000, help="--checkpoint: transitions held (1M)")
    opts = parser.parse_args()
    if opts.steps < 1 or opts.learning_starts < 0 or opts.update_repeats < 1 or opts.env_steps < 1 or opts.rounds < 1:
        parser.error("--steps, --update-repeats, --env-steps and --rounds must be >= 1 and --learning-starts >= 0")
    if opts.run_steps != 0 and opts.run_steps <= 1000:
        parser.error("--run-steps must be 0 (no whole runs) or more than the 1,000 warm-up steps")
    if opts.checkpoint:
        envs = opts.envs if "--envs" in sys.argv else ["SafetyPointGoal1-v0", "SafetyDoggoGoal1-v0"]
        envs += [] if "--envs" in sys.argv else ["SafetyHopperVelocity-v1", "SafetyHumanoidVelocity-v1"]
        lines = checkpoint_costs(envs, opts.buffer_rows)
        print("\n" + "\n".join(lines))
        if opts.out:
            with open(opts.out, "w") as f:
                f.write("\n".join(lines) + "\n")
        return
    if opts.fast_env:
        envs = [] if "--envs" not in sys.argv else opts.envs
        lines = fast_env_tables(envs, opts.env_steps, opts.rounds, opts.run_steps)
        text = "\n".join(lines) + "\n"
        print("\n" + text)
        if opts.out:
            with open(opts.out, "w") as f:
                f.write(text)
        return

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
