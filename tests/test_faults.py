"""Faults during a run end with one clear line and a consistent run folder: a full disk, a failing stage,
SIGTERM, a stuck evaluation worker, two runs started in the same second, a diverged run, an impossible
Slurm request."""

import errno
import glob
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from conftest import (
    ROOT,
    SCRIPTS_DIR,
    RecorderStub,
    SlowActorRecipe,
    check_args,
    evaluation_workers_of,
    load_package,
    load_script,
    read_eval_csv,
)

H = load_package()

SMALL = [
    "--env-id",
    "Hpr",
    "--learning-starts",
    "100",
    "--batch-size",
    "32",
    "--buffer-size",
    "5000",
    "--actor-hidden-sizes",
    "32",
    "--critic-hidden-sizes",
    "32",
    "--eval-episodes",
    "1",
    "--eval-workers",
    "1",
]


def run_main(m, monkeypatch, capsys, *argv):
    monkeypatch.setattr(sys, "argv", ["sac", "--no-cuda", *argv])
    with pytest.raises(SystemExit) as exit_info:
        m.main()
    return exit_info.value.code, capsys.readouterr().err.strip().splitlines()


def test_a_full_disk_ends_in_one_line_and_keeps_the_rows_written(monkeypatch, capsys, tmp_path):
    m = load_script("sac")
    real_write_eval, calls = m.Recorder.write_eval, []

    def write_eval(self, *a):
        calls.append(1)
        if len(calls) == 3:  # the third evaluation's write finds the disk full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write_eval(self, *a)

    monkeypatch.setattr(m.Recorder, "write_eval", write_eval)
    code, err = run_main(
        m,
        monkeypatch,
        capsys,
        *SMALL,
        "--total-timesteps",
        "600",
        "--eval-freq",
        "150",
        "--eval-mode",
        "inline",
        "--runs-dir",
        str(tmp_path),
    )
    assert code == 1 and len(err) == 1, err
    assert "No space left on device" in err[0] and "training failed" in err[0] and str(tmp_path) in err[0]
    run_dir = glob.glob(str(tmp_path / "*"))[0]
    _, rows = read_eval_csv(run_dir)
    assert [r["global_step"] for r in rows] == ["150", "300"]  # whole rows, none cut off
    assert not os.path.exists(os.path.join(run_dir, "summary.json"))
    assert "OSError" in open(os.path.join(run_dir, "error.log")).read()


def tmpfs(path, size):
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    os.makedirs(path, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", path], capture_output=True).returncode == 0


def test_a_really_full_disk_gives_one_line_not_tensorboards_tracebacks(tmp_path):
    disk = str(tmp_path / "disk")
    if not tmpfs(disk, "48k"):
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        cmd = [
            sys.executable,
            os.path.join(SCRIPTS_DIR, "sac.py"),
            "--no-cuda",
            *SMALL,
            "--total-timesteps",
            "3000",
            "--eval-freq",
            "100",
            "--runs-dir",
            disk,
        ]
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert result.returncode == 1
        err = result.stderr.strip().splitlines()
        assert len(err) == 1 and "No space left on device" in err[0] and "Traceback" not in result.stderr, err
        _, rows = read_eval_csv(glob.glob(os.path.join(disk, "*"))[0])
        assert rows and all(len(r) == 11 and None not in r.values() for r in rows)
    finally:
        subprocess.run(["umount", disk])


def test_a_failing_stage_is_named(monkeypatch, capsys, tmp_path):
    m = load_script("sac")

    def update(self, rb):
        raise RuntimeError("mat1 and mat2 shapes cannot be multiplied\n(the rest of torch's text)")

    monkeypatch.setattr(m.SAC, "update", update)
    code, err = run_main(
        m, monkeypatch, capsys, *SMALL, "--total-timesteps", "300", "--eval-freq", "0", "--runs-dir", str(tmp_path)
    )
    assert code == 1 and len(err) == 1
    assert err[0].startswith("error: training failed: mat1 and mat2 shapes cannot be multiplied (run folder")


@pytest.mark.parametrize("script, group", [("sac", False), ("ppo", False), ("ppo", True)])
def test_sigterm_stops_the_run_like_ctrl_c(script, group, tmp_path):
    """SIGTERM to the trainer, or to its whole process group (its evaluation workers too, as `timeout`, `kill -TERM
    -PGID` or a scheduler send it): a checkpoint, exit 143, two lines, no worker left. PPO checkpoints only at a
    rollout's end, so a worker that died at the signal would end the run in an error first."""
    extra = ["--learning-starts", "200", "--batch-size", "32"] if script == "sac" else ["--num-steps", "256"]
    cmd = [
        sys.executable,
        os.path.join(SCRIPTS_DIR, f"{script}.py"),
        "--no-cuda",
        "--runs-dir",
        str(tmp_path),
        "--total-timesteps",
        "100000",
        "--eval-freq",
        "200",
        "--eval-episodes",
        "2",
        *extra,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline, workers = time.time() + 300, []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.5)
        workers = evaluation_workers_of(proc.pid)
    assert len(workers) == 2, "the evaluation workers did not start"
    time.sleep(5)
    if group:
        os.killpg(proc.pid, signal.SIGTERM)  # its own session: the group is the trainer and its workers
    else:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()  # what it does at the signal, how it ended: no traceback, no leaked semaphore
    assert len(lines) == 2 and lines[0].startswith("SIGTERM: writing a checkpoint at the end of this step"), err
    assert re.fullmatch(r"terminated \(SIGTERM\): the run folder holds a checkpoint at step [\d,]+; .*", lines[1]), err
    time.sleep(1)
    assert not [w for w in workers if os.path.exists(f"/proc/{w}") and open(f"/proc/{w}/stat").read().split()[2] != "Z"]
    assert not glob.glob(str(tmp_path / "*" / "summary.json"))


def test_a_stuck_worker_fails_the_run_and_pending_snapshots_stay_bounded(monkeypatch):
    m = load_script("sac")
    args = m.Args(env_id="SafetyHopperVelocity-v1", eval_episodes=2, eval_workers=2)
    make_actor = m.ActorRecipe(m.Actor, m.play_test_episode, 11, -np.ones(3), np.ones(3), (16,))
    written = []
    evaluator = H.Evaluator(args, make_actor, RecorderStub(on_row=lambda step, *a: written.append(step)))
    actor, most_pending = make_actor(), 0
    try:
        evaluator.submit(1, actor, {})
        evaluator.poll(block=True)  # however long the workers' start and this evaluation took on this machine
        assert written == [1]
        monkeypatch.setattr(H.Evaluator, "MIN_TIMEOUT_S", 3.0)
        evaluator.longest_s = 1.0  # the limit: 10 s
        for p in evaluator.workers:  # (one stopped worker can hold the shared queue's lock: stop them all)
            os.kill(p.pid, signal.SIGSTOP)
        start = time.time()
        with pytest.raises(
            RuntimeError,
            match=r"sent nothing for 1[0-9] s while [1-4] evaluation\(s\) were pending: a worker stopped or is stuck",
        ):
            for step in range(2, 100):  # training goes on submitting; past MAX_PENDING, submit waits
                evaluator.submit(step, actor, {})
                most_pending = max(most_pending, len(evaluator.pending))
                evaluator.poll()
        assert time.time() - start < 60
        assert most_pending <= evaluator.MAX_PENDING  # memory stays bounded while evaluation is stuck
    finally:
        for p in evaluator.workers:
            os.kill(p.pid, signal.SIGCONT)
        evaluator.close()
    assert not any(p.is_alive() for p in evaluator.workers)


def test_a_checkpoint_keeps_each_pending_snapshot_as_it_was_submitted(monkeypatch):
    """A checkpoint step is an evaluation step: the trainer saves the pending snapshot just after it submitted it,
    while the queue may still be sending it to a worker. What the checkpoint saves is the actor at its step, every
    time, in tensors no other thread touches. (It was not: the queue's feeder thread moved the snapshot's tensors
    into shared memory while torch.save read them, a few times in a hundred, and a resumed run evaluated freed
    memory: an eval.csv row of -inf.)"""
    m = load_script("sac")
    args = m.Args(env_id="SafetyPointGoal1-v0", eval_episodes=1, eval_workers=1)
    make_actor = m.ActorRecipe(m.Actor, m.play_test_episode, 60, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), (256, 256))
    monkeypatch.setattr(H.Evaluator, "MAX_PENDING", 10**6)  # submit never waits for the worker
    evaluator, actor, changed = H.Evaluator(args, make_actor, RecorderStub()), make_actor(), []
    try:
        evaluator.submit(0, actor, {})
        while not evaluator.busy:  # the worker has taken the snapshot: the queue has sent it
            evaluator.poll()
            time.sleep(0.01)
        ((_, _, kept_first, _),) = evaluator.state_dict()["pending"]  # (step, train stats, weights, video path)
        assert not any(weight.is_shared() for weight in kept_first.values())
        for step in range(1, 300):
            with torch.no_grad():
                for weight in actor.parameters():
                    weight.normal_()
            submitted = {k: v.clone() for k, v in actor.state_dict().items()}
            evaluator.submit(step, actor, {})
            saved = io.BytesIO()
            torch.save(evaluator.state_dict()["pending"][-1][2], saved)  # what Checkpoint.save writes of it
            saved.seek(0)
            kept = torch.load(saved, weights_only=True)
            if not all(torch.equal(kept[k], submitted[k]) for k in submitted):
                changed.append(step)
    finally:
        evaluator.close()
    assert changed == []


def test_an_evaluation_longer_than_the_limit_completes_and_a_stopped_worker_is_still_caught(monkeypatch):
    """The limit is on the silence between signs of life (one per test episode), not on a snapshot's length: a
    snapshot that takes twice the limit is written, and a worker stopped in the middle of one is caught. The
    limit is derived from this machine's own episode time, so the test holds on a slow CPU as on a fast one.
    On Hopper, whose untrained episodes end within tens of steps: what is timed is the waiting, not the play."""
    m = load_script("sac")
    args = m.Args(env_id="SafetyHopperVelocity-v1", eval_episodes=3, eval_workers=1)
    make_actor = SlowActorRecipe("sac", 11, -np.ones(3), np.ones(3), (16,))
    written, lines = {}, []
    evaluator = H.Evaluator(
        args, make_actor, RecorderStub(on_row=lambda step, stats, episodes: written.update({step: episodes}), say=lines.append)
    )
    actor = make_actor()
    try:
        evaluator.submit(1, actor, {})
        evaluator.poll(block=True)  # no delay; the worker's start, however long it takes on this machine
        start = time.time()
        evaluator.submit(2, actor, {})
        evaluator.poll(block=True)
        episode_s = (time.time() - start) / args.eval_episodes  # one test episode, at this machine's speed
        assert written.keys() == {1, 2} and written[2] == written[1]  # the same weights, the same test episodes
        lengths = [length for _, _, length in written[1]]
        assert min(lengths) > 2 / 3 * max(lengths), lengths  # so that three delayed episodes outlast the limit
        # The limit (floor) and the delay from the measured episode time e: each delayed episode takes at most
        # e' + 2e + 1 s (e' its own play, under whatever load the machine has then), half the floor 4e + 2 plus e':
        # silent for less than the limit while e' < 2e + 1; and each at least 2/3 of 2e + 1 s of delay, so three of
        # them outlast it whatever e' is: the machine's load, rising or falling between the measurement and the
        # snapshot, does not decide the outcome.
        floor = 4 * episode_s + 2.0
        monkeypatch.setattr(H.Evaluator, "MIN_TIMEOUT_S", floor)
        evaluator.longest_s = 0.0  # the limit is the floor
        actor.delay.fill_((2 * episode_s + 1.0) / max(lengths))  # per step: the longest episode is delayed 2e + 1 s
        start = time.time()
        evaluator.submit(3, actor, {})
        evaluator.poll(block=True)
        took = time.time() - start
        assert took > floor, (took, floor)  # one snapshot outlasted the floor ...
        assert written[3] == written[1]  # ... and was written (the delay does not change the actions)
        evaluator.submit(4, actor, {})
        while not evaluator.busy:  # the worker has taken the snapshot
            evaluator.poll()
            time.sleep(0.1)
        os.kill(evaluator.workers[0].pid, signal.SIGSTOP)
        start = time.time()
        with pytest.raises(
            RuntimeError, match=r"evaluation worker 0 sent nothing for \d+ s while 1 evaluation\(s\) were pending"
        ):
            evaluator.poll(block=True)
        assert time.time() - start < evaluator.timeout_s + 10
        assert 4 not in written
    finally:
        for p in evaluator.workers:
            os.kill(p.pid, signal.SIGCONT)
        evaluator.close()
    assert not any(p.is_alive() for p in evaluator.workers)


def test_the_evaluator_says_once_that_training_waits_and_what_the_end_waits_for():
    m = load_script("sac")
    args = m.Args(env_id="SafetyHopperVelocity-v1", eval_episodes=1, eval_workers=1)
    make_actor = SlowActorRecipe("sac", 11, -np.ones(3), np.ones(3), (16,))
    lines = []
    evaluator = H.Evaluator(args, make_actor, RecorderStub(say=lines.append))
    actor = make_actor()
    actor.delay.fill_(0.02)  # a test episode (tens of steps on Hopper) takes a fraction of a second, asleep
    try:
        for step in range(1, 3 + 2 * evaluator.MAX_PENDING):  # far faster than one worker evaluates
            evaluator.submit(step, actor, {})
            assert evaluator.status().startswith("evaluating step ")
        evaluator.finish()
        assert not evaluator.pending and evaluator.status() == ""
    finally:
        evaluator.close()
    waits = [line for line in lines if "training waits for evaluation" in line]
    assert len(waits) == 1, lines
    assert any(line.startswith("training done; waiting for") for line in lines), lines


def test_two_runs_started_in_the_same_second_get_their_own_folders(tmp_path, monkeypatch):
    m = load_script("sac")
    monkeypatch.setattr(time, "time", lambda: 1700000000.5)
    args = m.Args(runs_dir=str(tmp_path), exp_name="same", seed=4)
    check_args(m, args)
    first, second = m.Recorder(args), m.Recorder(args)
    try:
        assert first.dir != second.dir
        for folder in (first.dir, second.dir):
            assert re.fullmatch(r"SafetyPointGoal1-v0__same__4__\d+", os.path.basename(folder))
            assert os.path.exists(os.path.join(folder, "config.json"))
    finally:
        for recorder in (first, second):
            recorder.close()
            recorder.writer.close()
            recorder.csv_file.close()


def test_a_diverged_run_writes_valid_json_that_says_so(tmp_path):
    m = load_script("sac")
    args = m.Args(runs_dir=str(tmp_path))
    check_args(m, args)
    recorder = m.Recorder(args)
    recorder.write_eval(
        100,
        {"episodes": 1, "train_cost_total": 0.0, "sps": 1.0, "wall_time_s": 1.0},
        [(float("nan"), 0.0, 10), (1.0, 0.0, 10)],
    )
    recorder.write_summary({"global_step": 100, "train_cost_total": 0.0, "cost_rate": float("inf")})
    text = open(os.path.join(recorder.dir, "summary.json")).read()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text)
    assert summary["diverged"] is True and summary["cost_rate"] is None and summary["final_eval_return"] is None


@pytest.mark.skipif(shutil.which("sinfo") is None, reason="sinfo is not installed (.ci/run installs Slurm)")
def test_slurm_requests_no_node_can_satisfy_are_refused(tmp_path):
    largest = max(
        int(c) for c in subprocess.run(["sinfo", "-h", "-N", "-o", "%c"], capture_output=True, text=True).stdout.split()
    )
    env = dict(os.environ, PYTHON=sys.executable)
    result = subprocess.run(
        [
            os.path.join(ROOT, "benchmark.sh"),
            "smoke",
            "--slurm",
            "--runs-dir",
            str(tmp_path),
            "--cpus-per-task",
            str(largest + 1),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert result.returncode == 2
    assert f"--cpus-per-task {largest + 1}" in result.stderr and f"has more than {largest} CPUs" in result.stderr
    assert not glob.glob(str(tmp_path / "slurm" / "*"))  # nothing was submitted or written
