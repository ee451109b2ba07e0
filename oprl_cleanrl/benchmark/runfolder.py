"""The run-folder contract that the scripts write and benchmark/resume.py and results.py read: the eval.csv
header, the fields that do not change what a run computes, and atomic writes. Light: no torch."""

from __future__ import annotations

import fcntl
import glob
import json
import os

from benchmark.faults import ArgumentError

EVAL_HEADER = [
    "global_step",
    "episodes",
    "eval_return_mean",
    "eval_return_std",
    "eval_cost_mean",
    "eval_cost_std",
    "eval_length_mean",
    "train_cost_total",
    "cost_rate",
    "sps",
    "wall_time_s",
]


def write_json_atomic(path: str, data: dict):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, allow_nan=False)  # bare NaN is not JSON: finite numbers or null only
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


# Fields that do not change what a run computes: where the run is written, how evaluation is scheduled, logging,
# saving the model, videos, the device request, and the env's fast path (the same numbers, bit for bit). Two
# runs that agree on every other field (and the script) are the same run: benchmark.sh resumes by this rule and
# results.py groups by it.
NOT_SETTINGS = {
    "runs_dir",
    "eval_mode",
    "eval_workers",
    "track",
    "wandb_project_name",
    "save_model",
    "cuda",
    "torch_deterministic",
    "threads",
    "capture_video",
    "video_every",
    "fast_env",
    "checkpoint_every",
    "checkpoint_minutes",
    "resume",
    "resume_from",
}

# Fields a script gained after runs of it were made, each with the value that reproduces those runs: a config.json
# without one ran as that value runs, so it is the same run as one that records it. A new field keeps the code's
# numbers at its default (tests/test_results.py checks each value here against the script's default, and that no
# committed run lacks a field not named here).
ADDED_LATER = {"sac_lag": {"cost_critics": 1, "cost_critic_ucb": 0.0}}

CHECKPOINT = "checkpoint.pt"  # a run folder holding it and no summary.json is a run in progress
CHECKPOINT_STATE = "checkpoint.json"  # beside it: its step, read without loading it (benchmark.sh --dry-run)
LOCK = "run.lock"  # held (flock) by the process writing the run folder


def result_fields(args: dict, script: str = "") -> dict:
    """The fields that change what a run computes, as JSON records them (tuples become lists); given the script
    (sac_lag or sac_lag.py), an older run's args gain the fields the script added later, at the run's values."""
    args = {**ADDED_LATER.get(os.path.splitext(script)[0], {}), **args}
    return json.loads(json.dumps({k: v for k, v in args.items() if k not in NOT_SETTINGS}))


def run_folders(runs_dir: str, env_id: str, exp_name: str, seed: int) -> list:
    """The folders of one env, experiment and seed, oldest first (by the start time in their names)."""
    pattern = os.path.join(glob.escape(runs_dir), f"{env_id}__{exp_name}__{seed}__*")
    stamp = lambda folder: int(folder.rsplit("__", 1)[1]) if folder.rsplit("__", 1)[1].isdigit() else -1  # noqa: E731
    return sorted(glob.glob(pattern), key=lambda folder: (stamp(folder), folder))


def same_run(folder: str, script: str, fields: dict) -> bool:
    """Whether the folder's config.json records this script and these result fields."""
    try:
        with open(os.path.join(folder, "config.json")) as f:
            config = json.load(f)
        return config.get("script") == script and result_fields(config.get("args", {}), script) == fields
    except (OSError, ValueError, AttributeError, TypeError):
        return False  # an unreadable folder is no run of these settings


def lock(folder: str):
    """Hold the run folder for this process (released when it exits); refused while another holds it."""
    f = open(os.path.join(folder, LOCK), "a")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ArgumentError(f"run folder {folder} is being written by another process (it holds {LOCK})") from None
    return f


def locked(folder: str) -> bool:
    """Whether a live process holds the run folder (its lock goes with the process, however it ends)."""
    try:
        with open(os.path.join(folder, LOCK), "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(f, fcntl.LOCK_UN)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False


def resumable(folder: str) -> bool:
    has = lambda name: os.path.isfile(os.path.join(folder, name))  # noqa: E731
    return has(CHECKPOINT) and not has("summary.json") and not locked(folder)
