"""The run-folder contract that the scripts write and benchmark_resume.py and results.py read: the eval.csv
header, the fields that do not change what a run computes, and atomic writes. Light: no torch."""

from __future__ import annotations

import json
import os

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
IGNORED = {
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
}
