"""The thread policy: the trainer's torch threads come from the cores this process may use that are idle,
less one per evaluation worker; --threads and OMP_NUM_THREADS override it; benchmark.sh gives each job a share."""

import os
import subprocess
import sys

import pytest
import torch
from conftest import ROOT, check_args, load_package, load_script

H = load_package()


def test_auto_threads_leave_busy_cores_and_evaluation_workers_alone(monkeypatch):
    import benchmark.machine

    m = load_script("sac")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    for idle, kwargs, expected in [
        (4.0, dict(eval_freq=0), 4),  # an idle 4-core machine, no evaluation: all four
        (3.1, dict(eval_freq=0), 3),  # one core busy with someone else's work
        (4.0, dict(eval_mode="async", eval_workers=2), 2),  # two cores for the evaluation workers
        (4.0, dict(eval_mode="inline", eval_workers=2), 4),  # inline evaluation has no workers
        (1.2, dict(eval_mode="async", eval_workers=2), 1),  # never fewer than one
        (8.0, dict(eval_freq=0), 4),  # never more than the cores this process may use
    ]:
        monkeypatch.setattr(benchmark.machine, "idle_cores", lambda idle=idle: idle)
        assert H.choose_threads(m.Args(**kwargs)) == expected, (idle, kwargs)
    assert H.choose_threads(m.Args(threads=3)) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert H.choose_threads(m.Args(eval_freq=0)) == 2
    assert H.choose_threads(m.Args(threads=1)) == 1  # the flag beats the environment


def test_idle_cores_sees_a_busy_process():
    cores = os.cpu_count()
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        import time

        time.sleep(0.5)
        assert H.idle_cores(0.5) <= cores - 0.6
    finally:
        busy.kill()
    assert 0 <= H.idle_cores(0.1) <= cores + 1e-6


def test_the_run_uses_the_threads_chosen(tmp_path):
    m = load_script("sac")
    before = torch.get_num_threads()
    try:
        args = m.Args(
            env_id="Hpr", total_timesteps=50, learning_starts=50, eval_freq=0, threads=1, cuda=False, runs_dir=str(tmp_path)
        )
        check_args(m, args)
        m.train(args)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("jobs", [1, 2, 8])
def test_benchmark_jobs_share_the_cores(jobs, tmp_path):
    env = dict(os.environ, PYTHON=sys.executable)
    result = subprocess.run(
        [
            os.path.join(ROOT, "benchmark.sh"),
            "mini",
            "--dry-run",
            "--jobs",
            str(jobs),
            "--runs-dir",
            str(tmp_path),
            "--algos",
            "sac",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert result.returncode == 0, result.stderr
    share = max(1, len(os.sched_getaffinity(0)) // jobs)  # what nproc prints
    expected = (
        f"--eval-workers 2 --threads {share - 2}"
        if share >= 3
        else "--eval-workers 1 --threads 1"
        if share == 2
        else "--eval-mode inline --threads 1"
    )
    lines = [line for line in result.stdout.splitlines() if ".py " in line]
    assert lines and all(expected in line for line in lines)
