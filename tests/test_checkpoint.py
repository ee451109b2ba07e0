"""Checkpoints and resume: a run stopped (SIGKILL between two checkpoints, Ctrl-C, SIGTERM) and continued by the same
command gives what the same run gives uninterrupted: eval.csv columns 1-9, summary.json's non-timing fields and
model.pt's weights, byte for byte, for all ten scripts."""

import glob
import json
import os
import re
import signal
import sys
import time

import pytest
import torch
from conftest import ALL_SCRIPTS, is_off_policy, non_timing_columns, read_json, run_script, start_script

from benchmark.stacks import stack_of

TIMING = {"wall_time_s", "sps"}
# One script of each family on navigation (episodes of 1,000 steps, so a checkpoint at step 1,000 falls at an
# episode's end, and the env has a fast path, so --no-fast-env changes the env code a resume rebuilds); the others on
# Hopper, whose untrained episodes end early, anywhere, and cost a fraction to play. A family's scripts share their
# training loop (tests/test_scripts.py), so the loop's cases are covered once per family; what differs by script,
# the state a checkpoint holds, is checked for all ten.
NAVIGATION = ("sac", "ppo")
# total steps, evaluation every, checkpoint every, the two stops, learning starts, buffer (smaller than the run:
# the ring wraps after the second stop), on-policy rollout length (checkpoints land at rollout ends)
PLAN = {
    "SafetyPointGoal1": dict(total=1200, eval_freq=400, every=500, stops=(500, 1000), starts=300, buffer=1100, rollout=250),
    "SafetyHopperVelocity": dict(total=600, eval_freq=200, every=200, stops=(200, 400), starts=100, buffer=500, rollout=100),
}


def env_of(script: str) -> str:
    return "SafetyPointGoal1" if script in NAVIGATION else "SafetyHopperVelocity"


def short_run(script: str, runs_dir) -> list:
    plan = PLAN[env_of(script)]
    args = ["--env-id", env_of(script), "--seed", "3", "--total-timesteps", str(plan["total"])]
    args += ["--eval-freq", str(plan["eval_freq"]), "--eval-episodes", "1", "--save-model", "--threads", "1"]
    args += ["--runs-dir", str(runs_dir), "--checkpoint-every", str(plan["every"])]
    args += ["--actor-hidden-sizes", "32", "--critic-hidden-sizes", "32"]  # what a resume restores, at a tenth the cost
    if is_off_policy(script):
        args += ["--learning-starts", str(plan["starts"]), "--batch-size", "32", "--buffer-size", str(plan["buffer"])]
        if script in ("redq", "droq"):
            args += ["--utd-ratio", "2"]
    else:
        args += ["--num-steps", str(plan["rollout"]), "--batch-size", "25"]
    if script == "sac_lag":
        args += ["--lagrange-multiplier-warmup", "0"]
    return args


def shares_its_reference(script: str) -> pytest.MarkDecorator:
    """The tests of one script share its uninterrupted run: under `-n auto` they go to one worker (pytest.ini:
    --dist loadgroup), which makes it once."""
    return pytest.mark.xdist_group(f"checkpoint_{script}")


BY_SCRIPT = [pytest.param(script, marks=shares_its_reference(script)) for script in ALL_SCRIPTS]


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
    p = start_script(script, *args)
    deadline = time.time() + timeout
    while checkpoint_step(runs_dir) < step:
        assert p.poll() is None, p.communicate()
        assert time.time() < deadline, "no checkpoint in time"
        time.sleep(0.02)
    p.send_signal(sig)
    _, p.stderr_text = p.communicate(timeout=timeout)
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


@pytest.mark.parametrize("script", BY_SCRIPT)
def test_killed_twice_between_checkpoints_resumes_to_the_same_run(script, tmp_path, uninterrupted):
    """SIGKILL after the first checkpoint (mid-episode; evaluation asynchronous, its snapshot pending or its row
    written): the same command continues the folder from there. Killed again after the second (on navigation an
    episode's end) while it ran with --eval-mode inline and --no-fast-env (neither is a setting: a resume may change
    them, and neither changes a number), and continued once more: the folder ends with the uninterrupted run's
    numbers. One run for both stops: each resume is checked by the end's equality."""
    first_stop, second_stop = PLAN[env_of(script)]["stops"]
    args = short_run(script, tmp_path)
    first, second = args + ["--eval-mode", "async", "--eval-workers", "1"], args + ["--eval-mode", "inline", "--no-fast-env"]
    stop_after_checkpoint(script, first, tmp_path, first_stop)
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert not os.path.exists(os.path.join(run_dir, "summary.json"))
    p = stop_after_checkpoint(script, second, tmp_path, second_stop)
    assert "continuing" in p.stderr_text and f"from its checkpoint at step {first_stop}" in p.stderr_text
    resumed = run_script(script, *second)
    assert resumed.returncode == 0, resumed.stderr
    assert f"from its checkpoint at step {second_stop:,}" in resumed.stderr
    assert glob.glob(os.path.join(str(tmp_path), "*")) == [run_dir]  # in place
    assert not os.path.exists(os.path.join(run_dir, "checkpoint.pt"))  # a complete run keeps none
    assert_same(uninterrupted(script), run_dir)


@pytest.mark.parametrize(
    "script, sig, code",
    [
        pytest.param("sac", signal.SIGINT, 130, marks=shares_its_reference("sac")),
        pytest.param("ppo", signal.SIGTERM, 143, marks=shares_its_reference("ppo")),
    ],
)
def test_a_signal_writes_a_checkpoint_and_the_run_resumes(script, sig, code, tmp_path, uninterrupted):
    """Ctrl-C / SIGTERM between periodic checkpoints: the step in progress ends, a checkpoint is written, the exit
    code is 130 / 143, and the same command completes the run."""
    args = short_run(script, tmp_path)  # navigation: checkpoints every 500 steps
    p = stop_after_checkpoint(script, args, tmp_path, 500, sig=sig)
    assert p.returncode == code
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    stopped_at = checkpoint_step(tmp_path)
    assert stopped_at > 500 or not is_off_policy(script)  # written at the stop, not only the periodic one
    resumed = run_script(script, *args)
    assert resumed.returncode == 0, resumed.stderr
    assert f"from its checkpoint at step {stopped_at:,}" in resumed.stderr
    assert_same(uninterrupted(script), run_dir)


# Two envs with a contact at the reset, where Safety-Gymnasium's first world used to start elsewhere than every
# later one (tests/test_same_numbers.py): a resume builds new envs, so it replayed and evaluated on "first" worlds.
CONTACT_ENVS = ["SafetyCarButton1", "SafetyDoggoPush1"]


def contact_run(script: str, env: str, runs_dir) -> list:
    """Seed 0 (CarButton1's training episodes and both envs' test episode show the drift), every episode reseeded
    (each reset is a later one in the uninterrupted run, a new env's first in a resumed one), evaluations at 400,
    800 and 1,200; sac learns from step 900, so that its updates before and after the second stop read the
    replayed episode."""
    args = ["--env-id", env, "--seed", "0", "--total-timesteps", "1200", "--eval-freq", "400", "--eval-episodes", "1"]
    args += ["--reseed-every-episode", "--save-model", "--threads", "1", "--runs-dir", str(runs_dir)]
    args += ["--actor-hidden-sizes", "32", "--critic-hidden-sizes", "32"]
    if is_off_policy(script):
        return args + ["--learning-starts", "900", "--batch-size", "32", "--buffer-size", "2000"]
    return args + ["--num-steps", "100", "--batch-size", "50"]  # updates at 1,100 and 1,200 learn from episode 2


@pytest.fixture(scope="module")
def uninterrupted_on_contacts(tmp_path_factory):
    made = {}

    def get(script, env):
        if (script, env) not in made:
            runs = tmp_path_factory.mktemp(f"plain_{script}_{env}")
            result = run_script(script, *contact_run(script, env, runs), "--checkpoint-every", "0", "--eval-mode", "inline")
            assert result.returncode == 0, result.stderr
            (made[script, env],) = glob.glob(os.path.join(str(runs), "*"))
        return made[script, env]

    return get


@pytest.mark.parametrize(
    "script, env, sig",
    [pytest.param("sac", env, signal.SIGKILL, marks=pytest.mark.xdist_group("contacts_sac")) for env in CONTACT_ENVS]
    + [pytest.param("ppo", env, signal.SIGTERM, marks=pytest.mark.xdist_group("contacts_ppo")) for env in CONTACT_ENVS],
)
def test_a_resume_is_exact_on_envs_with_contacts_at_the_reset(script, env, sig, tmp_path, uninterrupted_on_contacts):
    """Against the uninterrupted run (inline), one run stopped twice: inline after the checkpoint at 550 (ppo: 500,
    a rollout's end) and continued asynchronously, where a new worker plays the evaluation at 800 (the uninterrupted
    run's env had played the one at 400); stopped again after the checkpoint at 1,100 (ppo: 1,000, episode 2's
    start) and continued inline: the replayed start of episode 2 (a later reset uninterrupted, a new env's first
    here) and the evaluation at 1,200 on a new env. The rows and the weights are the uninterrupted run's."""
    every, stops = (550, (550, 1100)) if is_off_policy(script) else (500, (500, 1000))
    args = contact_run(script, env, tmp_path) + ["--checkpoint-every", str(every)]
    stop_after_checkpoint(script, args + ["--eval-mode", "inline"], tmp_path, stops[0], sig=sig)
    stop_after_checkpoint(script, args + ["--eval-mode", "async", "--eval-workers", "1"], tmp_path, stops[1], sig=sig)
    resumed = run_script(script, *args, "--eval-mode", "inline")
    assert resumed.returncode == 0, resumed.stderr
    assert checkpoint_step_of(resumed.stderr) >= stops[1]
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert_same(uninterrupted_on_contacts(script, env), run_dir)


def checkpoint_step_of(stderr: str) -> int:
    """The step a resumed run says it continues from."""
    return int(re.search(r"from its checkpoint at step ([\d,]+)", stderr).group(1).replace(",", ""))


def run_in_process(script: str, monkeypatch, capsys, *argv) -> tuple:
    """main() as the command line runs it, in this process: (exit code, stderr lines)."""
    from conftest import load_script

    m = load_script(script)
    monkeypatch.setattr(sys, "argv", [script, "--no-cuda", *argv])
    try:
        m.main()
        code = 0
    except SystemExit as e:
        code = e.code
    captured = capsys.readouterr()
    return code, (captured.out + captured.err).strip().splitlines()


@shares_its_reference("sac")
def test_a_full_disk_during_a_checkpoint_keeps_the_previous_one_and_every_row(monkeypatch, capsys, tmp_path, uninterrupted):
    """The second checkpoint's write fails half-way (ENOSPC): the run says so in one line and goes on, the first
    checkpoint stays whole (loaded back before the third is written), no temporary file is left, and the run's
    numbers are those of the same run with no fault."""
    import errno

    import benchmark.checkpoint as checkpoint

    real_save, calls, seen = checkpoint.torch.save, [], []

    def save(state, f):
        if "loop" not in state:  # model.pt
            return real_save(state, f)
        calls.append(state["loop"]["global_step"])
        if len(calls) in (2, 4):  # the second and the last (at the loop's end)
            f.write(b"\0" * 1000)  # part of it reached the disk
            raise OSError(errno.ENOSPC, "No space left on device")
        if len(calls) == 3:
            (path,) = glob.glob(os.path.join(str(tmp_path), "*", "checkpoint.pt"))
            seen.append(torch.load(path, map_location="cpu", weights_only=False)["loop"]["global_step"])
        return real_save(state, f)

    monkeypatch.setattr(checkpoint.torch, "save", save)
    args = short_run("sac", tmp_path) + ["--checkpoint-every", "300", "--eval-mode", "inline"]
    code, err = run_in_process("sac", monkeypatch, capsys, *args)
    assert code == 0, err
    assert calls == [300, 600, 900, 1200] and seen == [300]
    assert [line for line in err if "checkpoint not written" in line] == [
        f"step {step}: checkpoint not written (No space left on device); the previous one is kept" for step in (600, 1200)
    ]
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert not os.path.exists(os.path.join(run_dir, "checkpoint.pt")) and not glob.glob(os.path.join(run_dir, "*.tmp"))
    assert_same(uninterrupted("sac"), run_dir)


@shares_its_reference("sac")
def test_checkpoints_are_written_by_wall_time_and_move_no_number(monkeypatch, capsys, tmp_path, uninterrupted):
    """--checkpoint-minutes 2.2 on a clock that advances a second each time it is read (once a step by the loop's
    check, once after each write): a checkpoint every 132 steps, counted from the last one written, and one at the
    loop's end; the run's numbers are those of the same run with none."""
    import benchmark.checkpoint as checkpoint

    real_save, written = checkpoint.torch.save, []
    clock = iter(range(10**6))
    monkeypatch.setattr(checkpoint.time, "monotonic", lambda: float(next(clock)))

    def save(state, f):
        if "loop" in state:  # not model.pt
            written.append(state["loop"]["global_step"])
        return real_save(state, f)

    monkeypatch.setattr(checkpoint.torch, "save", save)
    args = short_run("sac", tmp_path) + ["--checkpoint-every", "0", "--checkpoint-minutes", "2.2", "--eval-mode", "inline"]
    code, err = run_in_process("sac", monkeypatch, capsys, *args)
    assert code == 0, err
    assert written == [*range(132, 1200, 132), 1200]
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    assert not os.path.exists(os.path.join(run_dir, "checkpoint.pt"))
    assert_same(uninterrupted("sac"), run_dir)


@pytest.fixture
def stopped_run(tmp_path):
    """A SAC run on Hopper killed after its checkpoint at step 200: (its arguments, its folder)."""
    args = short_run("ddpg", tmp_path)[2:]  # the off-policy arguments, on Hopper
    args = ["--env-id", "Hpr", *args, "--eval-mode", "inline"]
    stop_after_checkpoint("sac", args, tmp_path, 200)
    (run_dir,) = glob.glob(os.path.join(str(tmp_path), "*"))
    return args, run_dir


def folder_bytes(run_dir: str) -> dict:
    out = {}
    for path in sorted(glob.glob(os.path.join(run_dir, "*"))):
        with open(path, "rb") as f:
            out[os.path.basename(path)] = f.read()
    return out


def test_a_damaged_checkpoint_is_refused_in_one_line_and_nothing_changes(stopped_run, tmp_path):
    args, run_dir = stopped_run
    path = os.path.join(run_dir, "checkpoint.pt")
    os.truncate(path, os.path.getsize(path) // 2)  # cut off, as by a copy that did not finish
    before = folder_bytes(run_dir)
    result = run_script("sac", *args)
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    # torch.load's error class for a cut file differs between torch releases (RuntimeError, OSError): any one
    assert re.fullmatch(
        rf"error: checkpoint {re.escape(str(path))} is unreadable \(\w+Error: truncated or "
        r"damaged\); nothing was changed: delete it to continue from scratch, or --no-resume for a fresh run folder",
        line,
    ), line
    assert folder_bytes(run_dir) == before and glob.glob(os.path.join(str(tmp_path), "*")) == [run_dir]


def test_a_checkpoint_of_other_settings_or_other_code_is_refused(stopped_run, tmp_path):
    args, run_dir = stopped_run
    before = folder_bytes(run_dir)
    other = run_script("sac", *args, "--gamma", "0.9", "--resume-from", run_dir)
    assert other.returncode == 2
    assert other.stderr.strip().splitlines() == [
        f"error: checkpoint {run_dir}/checkpoint.pt was written with other settings (--gamma); nothing was changed"
    ]
    # a checkpoint that another version of sac.py wrote: its script's digest differs from this file's
    path = os.path.join(run_dir, "checkpoint.pt")
    saved = torch.load(path, map_location="cpu", weights_only=False)

    def refused_after_saving(message):  # write the edited checkpoint; the same command refuses it, changing nothing
        torch.save(saved, path)
        before["checkpoint.pt"] = open(path, "rb").read()
        result = run_script("sac", *args)
        assert result.returncode == 2
        assert result.stderr.strip().splitlines() == [message]
        assert folder_bytes(run_dir) == before and glob.glob(os.path.join(str(tmp_path), "*")) == [run_dir]

    saved["script_sha256"], saved["git_commit"] = "0" * 64, "abc1234"
    refused_after_saving(
        f"error: checkpoint {path} was written by another version of sac.py (commit abc1234): continue it with that "
        "code (e.g. git worktree add), or --no-resume for a fresh run folder"
    )
    saved["format"] = 1  # a checkpoint of the layout before the Recorder and the Evaluator were parts of their own
    refused_after_saving(
        f"error: checkpoint {path} has layout 1, this code reads layout 2: continue it with the code that wrote it "
        "(commit abc1234, e.g. git worktree add), or --no-resume for a fresh run folder"
    )


def test_a_checkpoint_begun_on_another_simulation_stack_is_refused(stopped_run, tmp_path):
    """A run's physics is its stack's: a checkpoint whose run folder records another MuJoCo and NumPy is not
    continued here (one line naming both stacks, nothing changed)."""
    args, run_dir = stopped_run
    config_path = os.path.join(run_dir, "config.json")
    config = read_json(run_dir, "config.json")
    here = stack_of(config["packages"])
    config["packages"].update(mujoco="3.17.0", numpy="2.5.5", gymnasium="0.29.1")
    with open(config_path, "w") as f:
        json.dump(config, f)
    before = folder_bytes(run_dir)
    result = run_script("sac", *args)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"error: checkpoint {run_dir}/checkpoint.pt was written on the stack mujoco 3.17.0, numpy 2.5.5, gymnasium "
        f"0.29.1, safety-gymnasium 1.0.0, this Python runs {here}: other physics; continue it on its own stack, or "
        "--no-resume for a fresh run folder"
    ]
    assert folder_bytes(run_dir) == before and glob.glob(os.path.join(str(tmp_path), "*")) == [run_dir]


def test_config_json_names_the_cpu_and_each_continued_segments_machine(stopped_run):
    """Where a run was made: config.json's machine names the CPU and numpy's SIMD set; each continue adds its step,
    Python and machine, and keeps the first segment's record as it was."""
    args, run_dir = stopped_run
    first = read_json(run_dir, "config.json")
    assert first["machine"]["cpu"] and "SSE2" in first["machine"]["numpy_simd"] and "continued" not in first
    step = checkpoint_step(os.path.dirname(run_dir))
    resumed = run_script("sac", *args)
    assert resumed.returncode == 0, resumed.stderr
    config = read_json(run_dir, "config.json")
    assert {k: v for k, v in config.items() if k != "continued"} == first
    (segment,) = config["continued"]
    assert segment["from_step"] == step and segment["python"] == sys.version.split()[0]
    assert segment["machine"]["cpu"] == first["machine"]["cpu"]
    assert segment["machine"]["numpy_simd"] == first["machine"]["numpy_simd"]
