"""Checkpoints and resume: a run stopped (SIGKILL between two checkpoints, Ctrl-C, SIGTERM) and continued by the same
command gives what the same run gives uninterrupted: eval.csv columns 1-9, summary.json's non-timing fields and
model.pt's weights, byte for byte, for all ten scripts."""

import glob
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from conftest import ALL_SCRIPTS, ROOT, SCRIPTS_DIR, is_off_policy, non_timing_columns, read_json, run_script

TIMING = {"wall_time_s", "sps"}
# Each script on one env family: navigation (episodes of 1,000 steps, so a checkpoint at step 1,000 falls at an
# episode's end) or velocity (Hopper's random episodes end early, anywhere)
ENV_OF = {s: "SafetyPointGoal1" for s in ("sac", "td3", "redq", "ppo", "sac_lag")}
ENV_OF.update({s: "SafetyHopperVelocity" for s in ("ddpg", "tqc", "droq", "trpo", "ppo_lag")})


def short_run(script: str, runs_dir) -> list:
    args = ["--env-id", ENV_OF[script], "--seed", "3", "--total-timesteps", "1200", "--eval-freq", "400"]
    args += ["--eval-episodes", "1", "--save-model", "--threads", "1", "--runs-dir", str(runs_dir)]
    if is_off_policy(script):  # a buffer smaller than the run: the ring wraps after the checkpoint
        args += ["--learning-starts", "300", "--batch-size", "32", "--buffer-size", "1100"]
        if script in ("redq", "droq"):
            args += ["--utd-ratio", "2"]
    else:  # rollouts end at 250, 500, ...: checkpoints land at 500 (mid-episode) and 1000
        args += ["--num-steps", "250", "--batch-size", "50"]
    if script == "sac_lag":
        args += ["--lagrange-multiplier-warmup", "0"]
    return args


def popen(script: str, args: list) -> subprocess.Popen:
    cmd = [sys.executable, os.path.join(SCRIPTS_DIR, f"{script}.py"), "--no-cuda", *args]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def checkpoint_step(runs_dir) -> int:
    for path in glob.glob(os.path.join(str(runs_dir), "*", "checkpoint.json")):
        try:
            with open(path) as f:
                return json.load(f)["global_step"]
        except (OSError, ValueError):
            pass
    return -1


def stop_after_checkpoint(script: str, args: list, runs_dir, step: int, sig=signal.SIGKILL, timeout=300):
    """Run until a checkpoint at `step` or later is on disk, then send `sig`; returns the finished process."""
    p = popen(script, args)
    deadline = time.time() + timeout
    while checkpoint_step(runs_dir) < step:
        assert p.poll() is None, p.communicate()
        assert time.time() < deadline, "no checkpoint in time"
        time.sleep(0.02)
    p.send_signal(sig)
    p.communicate(timeout=timeout)
    return p


def outputs(run_dir: str):
    summary = {k: v for k, v in read_json(run_dir, "summary.json").items() if k not in TIMING}
    model = torch.load(os.path.join(run_dir, "model.pt"), map_location="cpu", weights_only=True)
    return non_timing_columns(run_dir), summary, model["networks"]


def assert_same(a: str, b: str):
    rows_a, summary_a, nets_a = outputs(a)
    rows_b, summary_b, nets_b = outputs(b)
    assert rows_a == rows_b
    assert summary_a == summary_b
    assert nets_a.keys() == nets_b.keys()
    for name in nets_a:
        for key in nets_a[name]:
            assert torch.equal(nets_a[name][key], nets_b[name][key]), (name, key)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Each script's short run, uninterrupted (made once, on first use)."""
    made = {}

    def get(script):
        if script not in made:
            runs = tmp_path_factory.mktemp(f"plain_{script}")
            result = run_script(script, *short_run(script, runs), "--checkpoint-every", "0", "--eval-mode", "inline")
            assert result.returncode == 0, result.stderr
            (made[script],) = glob.glob(os.path.join(str(runs), "*"))
        return made[script]

    return get


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_killed_between_checkpoints_resumes_to_the_same_run(script, tmp_path, uninterrupted):
    """SIGKILL after the checkpoint at step 500 (mid-episode; evaluation asynchronous, rows after 500 already
    written): the same command continues the folder from 500 and ends with the uninterrupted run's numbers."""
    args = short_run(script, tmp_path) + ["--checkpoint-every", "500", "--eval-mode", "async", "--eval-workers", "1"]
    stop_after_checkpoint(script, args, tmp_path, 500)
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert not os.path.exists(os.path.join(run_dir, "summary.json"))
    resumed = run_script(script, *args)
    assert resumed.returncode == 0, resumed.stderr
    assert "continuing" in resumed.stderr and "from its checkpoint at step" in resumed.stderr
    assert glob.glob(os.path.join(str(tmp_path), "*")) == [run_dir]  # in place
    assert not os.path.exists(os.path.join(run_dir, "checkpoint.pt"))  # a complete run keeps none
    assert_same(uninterrupted(script), run_dir)


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_stopped_at_an_episode_end_without_the_fast_env_path_resumes_to_the_same_run(script, tmp_path, uninterrupted):
    """Checkpoint at step 1,000 (a navigation episode's end), killed, continued with --eval-mode inline and
    --no-fast-env (neither changes a number)."""
    args = short_run(script, tmp_path) + ["--checkpoint-every", "1000", "--eval-mode", "inline", "--no-fast-env"]
    stop_after_checkpoint(script, args, tmp_path, 1000)
    resumed = run_script(script, *args)
    assert resumed.returncode == 0, resumed.stderr
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert_same(uninterrupted(script), run_dir)


@pytest.mark.parametrize("script, sig, code", [("sac", signal.SIGINT, 130), ("ppo", signal.SIGTERM, 143)])
def test_a_signal_writes_a_checkpoint_and_the_run_resumes(script, sig, code, tmp_path, uninterrupted):
    """Ctrl-C / SIGTERM between periodic checkpoints: the step in progress ends, a checkpoint is written, the exit
    code is 130 / 143, and the same command completes the run."""
    args = short_run(script, tmp_path) + ["--checkpoint-every", "500"]
    p = stop_after_checkpoint(script, args, tmp_path, 500, sig=sig)
    assert p.returncode == code
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    stopped_at = checkpoint_step(tmp_path)
    assert stopped_at > 500 or not is_off_policy(script)  # written at the stop, not only the periodic one
    resumed = run_script(script, *args)
    assert resumed.returncode == 0, resumed.stderr
    assert f"from its checkpoint at step {stopped_at:,}" in resumed.stderr
    assert_same(uninterrupted(script), run_dir)
