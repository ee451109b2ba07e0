"""Same numbers on Python 3.10 and 3.11: env numbers and short training runs, compared across two interpreters.

    python tools/check_python_versions.py --other /path/to/python3.11/venv/bin/python

Each interpreter (this one and --other, each with the requirements installed) plays, in a process of its own:
a fixed action sequence of 600 steps with resets on a few envs, on the fast env path and on Safety-Gymnasium's
own code, hashing every observation, reward, cost and flag; and short runs of sac.py and ppo.py (evaluation
inline, one torch thread), whose eval.csv columns 1-9 it hashes. The hashes of the two interpreters must be equal.
Exit code 0 when every one is, 1 otherwise."""

import argparse
import csv
import glob
import hashlib
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
ENVS = ["SafetyPointGoal1-v0", "SafetyCarButton1-v0", "SafetyDoggoPush2-v0", "SafetyPointCircle1-v0"]
ENVS += ["SafetyHopperVelocity-v1", "SafetyAntVelocity-v1"]
RUNS = {
    "sac": ["--learning-starts", "300", "--batch-size", "64", "--buffer-size", "2000"],
    "ppo": ["--num-steps", "256", "--batch-size", "64"],
}


def env_digest(env_id: str, fast: bool, steps: int = 600) -> str:
    import numpy as np

    from benchmark.envs import EnvSpec, make_env

    env = make_env(EnvSpec(env_id, 1, fast=fast))
    digest, rng = hashlib.sha256(), np.random.default_rng(0)
    obs, _ = env.reset(seed=7)
    digest.update(np.asarray(obs, np.float64).tobytes())
    for _ in range(steps):
        obs, reward, cost, terminated, truncated, _ = env.step(rng.uniform(env.action_space.low, env.action_space.high))
        digest.update(np.asarray(obs, np.float64).tobytes() + repr((reward, cost, terminated, truncated)).encode())
        if terminated or truncated:
            obs, _ = env.reset()
            digest.update(np.asarray(obs, np.float64).tobytes())
    return digest.hexdigest()


def run_digest(script: str, env_id: str = "SafetyPointGoal1-v0") -> str:
    with tempfile.TemporaryDirectory() as runs_dir:
        cmd = [sys.executable, os.path.join(ROOT, "oprl_cleanrl", f"{script}.py"), "--env-id", env_id, "--seed", "2"]
        cmd += ["--total-timesteps", "1000", "--eval-freq", "500", "--eval-episodes", "1", "--eval-mode", "inline"]
        cmd += ["--threads", "1", "--no-cuda", "--runs-dir", runs_dir, *RUNS[script]]
        subprocess.run(cmd, check=True, capture_output=True)
        (eval_csv,) = glob.glob(os.path.join(runs_dir, "*", "eval.csv"))
        with open(eval_csv) as f:
            rows = [row[:9] for row in csv.reader(f)]  # columns 1-9: all but sps and wall time
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def probe() -> dict:
    """What this interpreter computes, by name."""
    sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
    out = {"python": sys.version.split()[0]}
    for env_id in ENVS:
        for fast in (True, False):
            out[f"{env_id} {'fast' if fast else 'stock'}"] = env_digest(env_id, fast)
    for script in RUNS:
        out[f"{script}.py run"] = run_digest(script)
    return out


def measure(*pythons: str) -> list:
    """Each interpreter's probe, all at once (each is one process, on one core)."""
    probes = [
        subprocess.Popen([python, os.path.abspath(__file__), "--probe"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, cwd=ROOT)
        for python in pythons
    ]  # fmt: skip
    outputs = [probe.communicate() for probe in probes]
    for python, probe, (_, err) in zip(pythons, probes, outputs):
        if probe.returncode != 0:
            sys.exit(f"error: {python} could not run the check: {err.strip().splitlines()[-1:]}")
    return [json.loads(out) for out, _ in outputs]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--other", help="the other interpreter (a Python with the requirements installed)")
    parser.add_argument("--probe", action="store_true", help=argparse.SUPPRESS)
    opts = parser.parse_args()
    if opts.probe:
        print(json.dumps(probe()))
        return
    if not opts.other:
        parser.error("--other PYTHON is required")
    mine, theirs = measure(sys.executable, opts.other)
    differ = [k for k in mine if k != "python" and mine[k] != theirs.get(k)]
    print(f"| what | Python {mine['python']} | Python {theirs['python']} |")
    print("| --- | --- | --- |")
    for k in mine:
        if k != "python":
            print(f"| {k} | {mine[k][:12]} | {theirs.get(k, '-')[:12]} |")
    print("all the same" if not differ else f"differ: {', '.join(differ)}")
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
