"""benchmark.sh: presets, resume, failures, dry runs, and the Slurm path against a real Slurm."""

import glob
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT

BENCH = os.path.join(ROOT, "benchmark.sh")


BENCH_ENV = dict(os.environ, PYTHON=sys.executable)  # benchmark.sh runs the scripts with this test's Python


def bench(*args, timeout=600):
    return subprocess.run([BENCH, *args], capture_output=True, text=True, timeout=timeout, env=BENCH_ENV, cwd=ROOT)


def summaries(runs_dir):
    return sorted(glob.glob(os.path.join(str(runs_dir), "*", "summary.json")))


def test_smoke_end_to_end_in_parallel_then_resume(tmp_path):
    runs = tmp_path / "runs"
    first = bench("smoke", "--algos", "sac,ppo", "--envs", "Hpr,PG1", "--jobs", "2", "--runs-dir", str(runs))
    assert first.returncode == 0, first.stdout + first.stderr
    assert "finished 4, skipped 0, failed 0" in first.stdout
    done = summaries(runs)
    assert len(done) == 4
    names = {os.path.basename(os.path.dirname(p)).rsplit("__", 1)[0] for p in done}
    assert names == {f"{e}__{a}__0" for e in ("SafetyHopperVelocity-v1", "SafetyPointGoal1-v0") for a in ("sac", "ppo")}
    assert len(glob.glob(str(runs / "logs" / "*.log"))) == 4

    again = bench("smoke", "--algos", "sac,ppo", "--envs", "Hpr,PG1", "--jobs", "2", "--runs-dir", str(runs))
    assert again.returncode == 0 and "finished 0, skipped 4, failed 0" in again.stdout

    removed = next(p for p in done if "SafetyHopperVelocity-v1__ppo__0" in p)
    os.remove(removed)  # that run now counts as unfinished
    third = bench("smoke", "--algos", "sac,ppo", "--envs", "Hpr,PG1", "--jobs", "2", "--runs-dir", str(runs))
    assert third.returncode == 0 and "finished 1, skipped 3, failed 0" in third.stdout
    assert len(glob.glob(str(runs / "SafetyHopperVelocity-v1__ppo__0__*"))) == 2  # a fresh folder beside the old
    assert len(summaries(runs)) == 4


def test_resume_counts_a_run_as_done_only_with_the_same_settings(tmp_path):
    runs = tmp_path / "runs"
    first = bench("smoke", "--algos", "sac", "--envs", "Hpr", "--seeds", "1", "--runs-dir", str(runs))
    assert first.returncode == 0 and "finished 1, skipped 0" in first.stdout, first.stdout + first.stderr

    def todo(*args):
        result = bench("smoke", "--algos", "sac", "--seeds", "1", "--runs-dir", str(runs), "--dry-run", *args)
        assert result.returncode == 0, result.stderr
        return [line for line in result.stdout.splitlines() if ".py " in line]

    assert todo("--envs", "Hpr") == []
    assert todo("--envs", "SafetyHopperVelocity-v1") == []  # another spelling of the same env
    assert todo("--envs", "Hpr", "--seeds", "00,0") == []  # seeds are integers: 00 is seed 0, counted once
    assert todo("--envs", "Hpr", "--", "--eval-workers", "2") == []  # scheduling does not change results
    assert len(todo("--envs", "Hpr", "--steps", "5000")) == 1  # a 300-step run is not a 5000-step run
    assert len(todo("--envs", "Hpr", "--", "--gamma", "0.5")) == 1
    assert len(todo("--envs", "Hpr", "--", "--eval-episodes", "2")) == 1
    # a recorded configuration that differs (here: edited by hand) is not the same run either
    config_path = glob.glob(str(runs / "*" / "config.json"))[0]
    config = json.load(open(config_path))
    config["args"]["tau"] = 0.5
    json.dump(config, open(config_path, "w"))
    assert len(todo("--envs", "Hpr")) == 1


def test_a_retry_keeps_the_failed_attempts_log(tmp_path):
    for _ in range(2):
        result = bench(
            "smoke", "--algos", "sac", "--envs", "Hpr", "--seeds", "1", "--runs-dir", str(tmp_path), "--", "--gamma", "7"
        )
        assert result.returncode == 1
        time.sleep(1.1)  # the kept log is named by its attempt's time, to the second
    logs = sorted(glob.glob(str(tmp_path / "logs" / "*.log")))
    assert len(logs) == 2 and all("--gamma" in open(log).read() for log in logs)


def test_a_failing_run_gives_a_non_zero_exit_and_names_its_log(tmp_path):
    result = bench("smoke", "--algos", "sac", "--envs", "Hpr", "--runs-dir", str(tmp_path), "--", "--gamma", "7")
    assert result.returncode == 1
    assert "finished 0, skipped 0, failed 1" in result.stdout
    log = re.search(r"failed run log: (\S+)", result.stdout).group(1)
    assert "--gamma" in open(log).read()


@pytest.mark.parametrize(
    "preset, expected",
    [
        ("paper", 6 * 30 * 10),
        ("onoff", 3 * 4 * 10),
        ("slice", 3 * 4 * 3),
        ("lag", 4 * 4 * 10),
        ("ablation", 3 * 12 * 4),
        ("ablation-slice", 2 * 12 * 3),
        ("table1-slice", 6 * 1 * 3),
        ("mini", 4 * 2 * 2),
        ("smoke", 2 * 2),
        ("paper-code", 6 * 30 * 10),
    ],
)
def test_dry_run_prints_each_presets_commands(preset, expected, tmp_path):
    result = bench(preset, "--dry-run", "--runs-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == expected
    assert not os.listdir(tmp_path)  # nothing ran
    if preset == "paper":
        for algo, steps in [("redq", 100000), ("droq", 100000), ("sac", 1000000), ("ddpg", 1000000)]:
            mine = [line for line in lines if f"/{algo}.py" in line]
            assert len(mine) == 300 and all(f"--total-timesteps {steps} " in line for line in mine)
        assert len({re.search(r"--env-id (\S+)", line).group(1) for line in lines}) == 30
        assert {re.search(r"--seed (\d+)", line).group(1) for line in lines} == {str(s) for s in range(10)}
    if preset == "ablation":
        assert all("--env-id SafetyPointButton1-v0" in line for line in lines)
        assert sum("--exp-name sac__batch_size=64 " in line and "--batch-size 64" in line for line in lines) == 4
        assert sum("--exp-name tqc__critic=1x256 " in line and "--critic-hidden-sizes 256 " in line for line in lines) == 4
        assert sum("__action_repeat=8 " in line for line in lines) == 12
        # each algorithm's default configuration runs once per seed, not once per panel
        assert sum("__ablation=default " in line for line in lines) == 12
        for line in lines:
            if "__ablation=default " in line:
                assert not re.search(r"--(batch-size|buffer-size|action-repeat|critic-hidden-sizes) ", line)
        assert not any(
            f"{a}__batch_size=128 " in line or f"{a}__buffer_size=1000000 " in line or f"{a}__action_repeat=1 " in line
            for line in lines
            for a in ("td3", "sac", "tqc")
        )
        assert not any("sac__critic=2x256 " in line or "tqc__critic=3x512 " in line for line in lines)
        assert sum("tqc__critic=2x256 " in line for line in lines) == 4  # not TQC's default (3x512)
    if preset == "ablation-slice":  # the paper's task, at 100k steps: buffer levels that differ at this length
        assert {re.search(r"/(\w+)\.py", line).group(1) for line in lines} == {"td3", "sac"}
        assert all("--env-id SafetyPointButton1-v0 " in line and "--total-timesteps 100000 " in line for line in lines)
        assert all("--eval-freq 5000 --eval-episodes 5 --checkpoint-every 10000" in line for line in lines)
        assert {re.search(r"--seed (\d+)", line).group(1) for line in lines} == {"0", "1", "2"}
        buffers = {re.search(r"--buffer-size (\d+)", line).group(1) for line in lines if "--buffer-size" in line}
        assert buffers == {"10000", "30000"}  # the default 1e6 holds all 100,000 transitions, as 1e5 would
        names = {re.search(r"--exp-name (\S+)", line).group(1).split("__", 1)[1] for line in lines}
        assert len(names) == 12 and "critic=3x512" in names and "critic=2x256" not in names
    if preset == "table1-slice":  # Table 1's six on PointCircle1, 100k steps, the paper's protocol, the dearest first
        algos = [re.search(r"/(\w+)\.py", line).group(1) for line in lines]
        assert algos == [a for a in ("redq", "droq", "tqc", "ddpg", "td3", "sac") for _ in range(3)]
        assert all("--env-id SafetyPointCircle1-v0 " in line and "--total-timesteps 100000 " in line for line in lines)
        own_defaults = r"--(eval-freq|eval-episodes|checkpoint-every|learning-starts|batch-size) "
        assert not any(re.search(own_defaults, line) for line in lines)
        assert [re.search(r"--seed (\d+)", line).group(1) for line in lines] == ["0", "1", "2"] * 6
    if preset == "onoff":
        assert {re.search(r"/(\w+)\.py", line).group(1) for line in lines} == {"sac", "ppo", "trpo"}
        for line in lines:  # section 4.1 ran SAC with SB3 2.3's defaults
            assert ("--batch-size 256 --learning-starts 100" in line) == ("/sac.py" in line)
    if preset == "slice":  # results/slice: onoff's settings on its four tasks, 3 seeds, 300k steps, a coarser protocol
        envs = {re.search(r"--env-id (\S+)", line).group(1) for line in lines}
        assert envs == {f"SafetyPoint{task}1-v0" for task in ("Goal", "Button", "Push", "Circle")}
        assert all("--total-timesteps 300000 " in line and "--eval-freq 5000 --eval-episodes 5" in line for line in lines)
        for line in lines:
            assert ("--batch-size 256 --learning-starts 100" in line) == ("/sac.py" in line)
    if preset == "lag":  # each fork beside its parent, with the parent's settings
        assert {re.search(r"/(\w+)\.py", line).group(1) for line in lines} == {"sac", "sac_lag", "ppo", "ppo_lag"}
        for line in lines:
            assert ("--batch-size 256 --learning-starts 100" in line) == ("/sac" in line)
            assert "--total-timesteps 1000000 " in line
    if preset == "paper-code":
        flags = {
            "ddpg": "--reseed-every-episode --update-during-warmup --init orthogonal",
            "sac": "--reseed-every-episode --update-during-warmup --init orthogonal --no-autotune --alpha 0.2",
            "tqc": "--reseed-every-episode --update-during-warmup --top-quantiles-to-drop-total 2 --eval-sample",
        }
        for line in lines:
            algo = re.search(r"/(\w+)\.py", line).group(1)
            assert f"--exp-name {algo}_oprl " in line
            if algo in flags:
                assert line.rstrip().endswith(flags[algo]), line
            if algo in ("redq", "droq"):
                assert "--reseed-every-episode" not in line and "--init" not in line


def test_repeated_selections_give_each_run_once(tmp_path):
    result = bench(
        "paper",
        "--dry-run",
        "--algos",
        "sac,sac",
        "--envs",
        "pg1,PG1,SafetyPointGoal1-v0",
        "--seeds",
        "3,3,03",
        "--runs-dir",
        str(tmp_path),
    )
    lines = [line for line in result.stdout.splitlines() if ".py " in line]
    assert result.returncode == 0 and len(lines) == 1 and "--seed 3 " in lines[0]


def test_options_select_and_override(tmp_path):
    result = bench(
        "paper",
        "--dry-run",
        "--algos",
        "td3",
        "--envs",
        "CB1,SafetyAntVelocity",
        "--seeds",
        "3,7",
        "--steps",
        "5000",
        "--runs-dir",
        str(tmp_path),
        "--",
        "--eval-episodes",
        "3",
    )
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 4
    assert all("--total-timesteps 5000 " in line and line.rstrip().endswith("--eval-episodes 3") for line in lines)
    assert {re.search(r"--env-id (\S+)", line).group(1) for line in lines} == {"SafetyCarButton1-v0", "SafetyAntVelocity-v1"}


def test_the_ablation_slice_runs_tqc_only_when_asked_with_its_own_default_critic(tmp_path):
    result = bench("ablation-slice", "--algos", "tqc", "--dry-run", "--runs-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 36 and all("/tqc.py " in line for line in lines)
    names = {re.search(r"--exp-name (\S+)", line).group(1) for line in lines}
    assert "tqc__critic=2x256" in names and "tqc__critic=3x512" not in names  # 3x512 is TQC's default


def test_ablation_factors_narrow_the_grid_and_keep_the_default_run(tmp_path):
    result = bench(
        "ablation",
        "--algos",
        "sac",
        "--factors",
        "action_repeat,batch_size",
        "--seeds",
        "1",
        "--dry-run",
        "--runs-dir",
        str(tmp_path),
    )
    assert result.returncode == 0, result.stderr
    names = [re.search(r"--exp-name (\S+)", line).group(1) for line in result.stdout.strip().splitlines()]
    assert names == ["sac__ablation=default"] + [f"sac__batch_size={v}" for v in (64, 256, 512)] + [
        f"sac__action_repeat={v}" for v in (2, 4, 8)
    ]  # the factors in the preset's order, whatever order --factors names them in


@pytest.mark.parametrize(
    "args, message",
    [
        (["nonsense"], "unknown preset"),
        (["paper", "--algos", "sac,a2c"], "unknown algorithm"),
        (["onoff", "--algos", "tqc"], "not part of preset"),
        (["paper", "--envs", "PG3"], "unknown environment"),
        (["paper", "--frobnicate"], "unknown option"),
        (["paper", "--jobs", "0"], "--jobs"),
        (["paper", "--seeds", "1,x"], "--seeds"),
        (["paper", "--seeds", "0"], "seed 0 alone: --seeds 0,"),
        (["mini", "--factors", "batch_size"], "--factors applies to the ablation presets only"),
        (["ablation-slice", "--algos", "ppo"], "algorithm 'ppo' is not part of preset 'ablation-slice' (td3 sac tqc)"),
        (["ablation", "--factors", "batch_size,gamma"], "unknown ablation factor 'gamma'"),
    ],
)
def test_bad_input_is_refused_before_anything_starts(args, message, tmp_path):
    result = bench(*args, "--runs-dir", str(tmp_path))
    assert result.returncode == 2 and message in result.stderr
    assert not os.listdir(tmp_path)


@pytest.mark.skipif(shutil.which("shellcheck") is None, reason="shellcheck is not installed")
def test_shell_scripts_pass_shellcheck():
    result = subprocess.run(
        ["shellcheck", BENCH, *(os.path.join(ROOT, p) for p in (".ci/run", ".ci/start_slurm.sh", "inflight/run_table1.sh"))],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout


def wait_for_job(job_id: str, timeout: float = 300):
    deadline = time.time() + timeout
    while time.time() < deadline:
        queue = subprocess.run(["squeue", "-h", "-j", job_id], capture_output=True, text=True).stdout
        if not queue.strip():
            return
        time.sleep(2)
    raise AssertionError(f"Slurm job {job_id} did not finish in {timeout} s")


@pytest.mark.skipif(shutil.which("sbatch") is None, reason="sbatch is not installed (.ci/run installs Slurm)")
def test_slurm_job_array_runs_the_missing_runs_and_resumes(tmp_path):
    runs = tmp_path / "runs"
    args = [
        "smoke",
        "--slurm",
        "--algos",
        "sac",
        "--envs",
        "Hpr",
        "--seeds",
        "2",
        "--runs-dir",
        str(runs),
        "--cpus-per-task",
        "1",
    ]
    dry = bench(*args, "--dry-run")
    assert dry.returncode == 0 and "sbatch --parsable" in dry.stdout and not summaries(runs)
    script = re.search(r"and (\S+\.sbatch)", dry.stdout).group(1)
    assert "#SBATCH --array=0-1" in open(script).read()

    submitted = bench(*args)
    assert submitted.returncode == 0, submitted.stderr
    job_id = re.search(r"submitted job array (\d+)", submitted.stdout).group(1)
    wait_for_job(job_id)
    done = summaries(runs)
    assert len(done) == 2, open(glob.glob(str(runs / "logs" / "*"))[0]).read()
    assert {os.path.basename(os.path.dirname(p)).rsplit("__", 1)[0] for p in done} == {
        "SafetyHopperVelocity-v1__sac__0",
        "SafetyHopperVelocity-v1__sac__1",
    }

    resubmitted = bench(*args)  # everything is complete: nothing is submitted
    assert resubmitted.returncode == 0 and "finished 0, skipped 2" in resubmitted.stdout
    # an array task whose run completed meanwhile skips it too
    task = subprocess.run(
        ["bash", script], env=dict(os.environ, SLURM_ARRAY_TASK_ID="0"), capture_output=True, text=True, timeout=180
    )
    assert task.returncode == 0 and "already complete" in task.stdout
    assert len(summaries(runs)) == 2


def test_ctrl_c_stops_the_running_jobs(tmp_path):
    runs = tmp_path / "runs"
    proc = subprocess.Popen(
        [
            BENCH,
            "smoke",
            "--algos",
            "sac",
            "--envs",
            "Hpr",
            "--seeds",
            "2",
            "--jobs",
            "2",
            "--steps",
            "1000000",
            "--runs-dir",
            str(runs),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=BENCH_ENV,
        cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline and len(glob.glob(str(runs / "*" / "eval.csv"))) < 2:
        time.sleep(0.5)
    assert len(glob.glob(str(runs / "*" / "eval.csv"))) == 2, "the runs did not start"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130 and "interrupted" in err
    time.sleep(1)
    still = subprocess.run(["pgrep", "-f", str(runs)], capture_output=True, text=True).stdout.split()
    assert not still, f"runs still alive: {still}"
    assert not summaries(runs)  # interrupted runs stay incomplete


def test_speed_benchmark_measures_real_runs_and_updates(tmp_path):
    """tools/measure_speed.py measures (it asserts nothing about speed): one row per script and env, from real runs."""
    out = tmp_path / "speed.md"
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", "measure_speed.py"), "--algos", "sac", "ppo", "--envs", "Hpr",
         "--steps", "300", "--learning-starts", "100", "--update-repeats", "3", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    rows = [
        line.split("|")[1:-1] for line in out.read_text().splitlines() if line.startswith("| sac") or line.startswith("| ppo")
    ]
    assert [r[0].strip() for r in rows] == ["sac", "ppo"]
    for script, env, plain, evaluated, update in rows:
        assert env.strip() == "Hpr" and float(plain) > 0 and float(evaluated) > 0
        assert (update.strip() == "") == (script.strip() == "ppo")  # update time of off-policy scripts only
    assert "load average" in out.read_text()


def test_speed_benchmark_measures_the_env_path_stock_against_fast(tmp_path):
    """tools/measure_speed.py --fast-env: one row per env, both sides measured, MuJoCo's time beside them."""
    out = tmp_path / "env.md"
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", "measure_speed.py"), "--fast-env", "--envs", "PB1", "Hpr",
         "--env-steps", "150", "--rounds", "1", "--run-steps", "0", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    rows = [line.split("|")[1:-1] for line in out.read_text().splitlines() if line.startswith("| Safety")]
    assert [r[0].strip() for r in rows] == ["SafetyPointButton1-v0", "SafetyHopperVelocity-v1"]
    for _, stock, fast, ratio, physics, share in rows:
        assert float(stock) > 0 and float(fast) > 0 and float(physics) > 0 and 0 < float(share.strip(" %")) <= 100
        assert float(ratio.strip(" x")) == pytest.approx(float(fast) / float(stock), rel=0.02)
    assert "Whole runs" not in out.read_text()


def checkpoint_steps(runs_dir) -> list:
    steps = []
    for path in glob.glob(os.path.join(str(runs_dir), "*", "checkpoint.json")):
        with open(path) as f:
            steps.append(json.load(f)["global_step"])
    return steps


def test_interrupted_runs_continue_from_their_checkpoints(tmp_path):
    """Ctrl-C on benchmark.sh: each run writes a checkpoint as it stops; --dry-run names the runs that continue and
    from which step, and the same command completes them in their own folders."""
    runs = tmp_path / "runs"
    args = ["smoke", "--algos", "sac", "--envs", "Hpr", "--seeds", "1", "--steps", "2000", "--runs-dir", str(runs)]
    args += ["--", "--eval-freq", "1000", "--checkpoint-every", "500"]
    args += ["--actor-hidden-sizes", "32", "--critic-hidden-sizes", "32"]  # the stop is tested, not the updates' cost
    proc = subprocess.Popen(
        [BENCH, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=BENCH_ENV,
        cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline and not checkpoint_steps(runs):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=180)
    assert proc.returncode == 130
    (folder,) = glob.glob(str(runs / "SafetyHopperVelocity-v1__sac__0__*"))
    (step,) = checkpoint_steps(runs)
    assert not summaries(runs) and 500 <= step < 2000
    dry = bench(*args[:-9], "--dry-run", *args[-9:])
    assert dry.returncode == 0 and "(1 of them continue from a checkpoint)" in dry.stderr, dry.stderr
    assert f"continues {folder} from step {step}" in dry.stderr
    again = bench(*args)
    assert again.returncode == 0 and "finished 1, skipped 0, failed 0" in again.stdout, again.stderr
    assert glob.glob(str(runs / "SafetyHopperVelocity-v1__sac__0__*")) == [folder]  # in place
    assert summaries(runs) == [os.path.join(folder, "summary.json")]
    log = open(runs / "logs" / "SafetyHopperVelocity-v1__sac__0.log").read()  # this attempt's (the first's is kept)
    assert f"from its checkpoint at step {step:,}" in log


@pytest.mark.skipif(shutil.which("sbatch") is None, reason="sbatch is not installed (.ci/run installs Slurm)")
def test_slurm_task_warned_before_its_time_limit_requeues_itself_and_completes_the_same_run(tmp_path):
    """An array task with a short --time gets Slurm's warning (USR1, --signal-before; sent here by the test with
    scancel once the run holds a checkpoint, so that the test does not depend on the machine's speed): the run
    stops at a checkpoint, the task requeues itself, and its next allocation completes the run in place, with the
    eval.csv of the same run uninterrupted."""
    runs, plain = tmp_path / "runs", tmp_path / "plain"
    grid = ["smoke", "--algos", "sac", "--envs", "Hpr", "--seeds", "1", "--steps", "2000"]
    extra = ["--", "--eval-freq", "1000", "--checkpoint-every", "500", "--threads", "1"]
    extra += ["--actor-hidden-sizes", "32", "--critic-hidden-sizes", "32"]  # the requeue is tested, not the updates
    slurm = ["--slurm", "--time", "3", "--signal-before", "60", "--cpus-per-task", "1"]
    submitted = bench(*grid, "--runs-dir", str(runs), *slurm, *extra)
    assert submitted.returncode == 0, submitted.stderr
    array = re.search(r"submitted job array (\d+)", submitted.stdout).group(1)
    (script,) = glob.glob(str(runs / "slurm" / "*.sbatch"))
    directives = open(script).read()
    assert "#SBATCH --requeue" in directives and "#SBATCH --signal=B:USR1@60" in directives
    task = f"{array}_0"
    deadline = time.time() + 300
    while not checkpoint_steps(runs):
        assert time.time() < deadline, "the run wrote no checkpoint"
        time.sleep(0.2)
    subprocess.run(["scancel", "--signal=USR1", "--batch", task], check=True)
    while "Restarts=1" not in subprocess.run(["scontrol", "show", "job", task], capture_output=True, text=True).stdout:
        assert time.time() < deadline, "the task did not requeue itself"
        time.sleep(0.5)
    # the same run uninterrupted, meanwhile: Slurm holds a requeued task for AuthInfo's cred_expire seconds (10 in
    # .ci/start_slurm.sh; 120 by default) before it starts again
    local = subprocess.Popen(
        [BENCH, *grid, "--runs-dir", str(plain), *extra],
        env=BENCH_ENV,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    wait_for_job(array, timeout=600)
    (folder,) = glob.glob(str(runs / "SafetyHopperVelocity-v1__sac__0__*"))
    assert os.path.isfile(os.path.join(folder, "summary.json"))
    out = "".join(open(p).read() for p in glob.glob(str(runs / "logs" / "slurm_*.out")))
    assert "requeueing task" in out and "continues" in out, out
    _, local_err = local.communicate(timeout=600)
    assert local.returncode == 0, local_err
    (reference,) = glob.glob(str(plain / "SafetyHopperVelocity-v1__sac__0__*"))

    def columns(run_dir):
        with open(os.path.join(run_dir, "eval.csv")) as f:
            return [line.rsplit(",", 2)[0] for line in f]  # columns 1-9: all but sps and wall time

    assert columns(folder) == columns(reference)
