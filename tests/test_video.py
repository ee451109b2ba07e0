"""Videos of evaluation episodes (--capture-video) and saved models that load on their own (--load-model)."""

import glob
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import (
    SCRIPTS_DIR,
    RecorderStub,
    load_package,
    load_script,
    non_timing_columns,
    read_eval_csv,
    run_script,
    single_run_dir,
)

H = load_package()

HOPPER = ["--env-id", "Hpr", "--total-timesteps", "400", "--learning-starts", "100", "--batch-size", "32",
          "--eval-freq", "200", "--eval-episodes", "2", "--seed", "5"]  # fmt: skip


def read_frames(path: str) -> np.ndarray:
    import imageio

    return np.stack(list(imageio.v2.mimread(path, memtest=False)))


def gl_backend():
    try:
        return H.find_gl_backend()
    except H.ArgumentError as error:
        pytest.skip(str(error))


RENDER_EPISODE = """
import os, sys, json
sys.path.insert(0, {scripts!r})
import sac
from benchmark.envs import EnvSpec, make_env
from benchmark.evaluation import ActorRecipe
from benchmark.video import find_gl_backend, record_video
os.environ["MUJOCO_GL"] = find_gl_backend()  # before mujoco is imported, as check_args does
spec = EnvSpec("SafetyHopperVelocity-v1", 1)
env = make_env(spec)
space = env.action_space
recipe = ActorRecipe(sac.Actor, sac.play_test_episode, env.observation_space.shape[0], space.low, space.high, (16,))
actor = recipe()
(length,) = [r[2] for r in recipe.play(env, actor, [123])]
calls = []
record_video(spec, recipe, actor, 123, {path!r}, alive=lambda: calls.append(1))
print(json.dumps({{"length": length, "calls": len(calls)}}))
"""


def test_a_rendered_episode_is_a_real_video_of_the_episode(tmp_path):
    """Frames change over time and are not one colour; one frame per action, the reset included."""
    gl_backend()
    path = str(tmp_path / "videos" / "episode.mp4")
    code = RENDER_EPISODE.format(scripts=SCRIPTS_DIR, path=path)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    played = json.loads(result.stdout.strip().splitlines()[-1])
    frames = read_frames(path)
    assert len(frames) == played["length"] + 1  # the test episode of seed 123, replayed step for step
    assert frames.shape[-1] == 3 and frames.std() > 10  # not a single colour
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 1  # the hopper moved
    assert played["calls"] == (played["length"] + 1) // 100
    assert os.listdir(tmp_path / "videos") == ["episode.mp4"]  # the partial file was renamed


def test_videos_leave_the_evaluation_numbers_unchanged(tmp_path):
    gl_backend()
    runs = {}
    for name, extra in [("plain", []), ("video", ["--capture-video", "--video-every", "1"])]:
        result = run_script("sac", *HOPPER, "--eval-workers", "1", "--runs-dir", str(tmp_path / name), *extra)
        assert result.returncode == 0, result.stderr[-3000:]
        runs[name] = single_run_dir(tmp_path / name)
    assert non_timing_columns(runs["plain"]) == non_timing_columns(runs["video"])
    videos = sorted(os.path.basename(p) for p in glob.glob(os.path.join(runs["video"], "videos", "*")))
    assert videos == ["step_200.mp4", "step_400.mp4"]
    assert not os.path.exists(os.path.join(runs["plain"], "videos"))
    assert len(read_frames(os.path.join(runs["video"], "videos", "step_400.mp4"))) >= 2


def test_the_final_evaluation_always_has_its_video_and_every_kth_one_too(tmp_path):
    m = load_script("sac")
    args = m.Args(total_timesteps=1000, eval_freq=100, capture_video=True, video_every=4, runs_dir=str(tmp_path))
    args.eval_freq = 0  # an evaluator that starts nothing: the videos it would record are what is asked
    evaluator, submitted = m.Evaluator(args, None, RecorderStub(folder=str(tmp_path))), []
    evaluator.submit_weights = lambda step, weights, stats, video_path: submitted.append(
        (step, video_path and os.path.basename(video_path))
    )
    for step in range(100, 1001, 100):  # train() asks for an evaluation every --eval-freq steps
        evaluator.submit(step, torch.nn.Linear(1, 1), {})
    assert [s for s, v in submitted if v] == [400, 800, 1000]
    assert all(v == f"step_{s}.mp4" for s, v in submitted if v)


def test_no_gl_backend_refuses_capture_video_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    result = run_script("sac", "--capture-video", "--total-timesteps", "2", "--eval-freq", "1",
                        "--runs-dir", str(tmp_path))  # fmt: skip
    assert result.returncode == 2
    assert re.fullmatch(r"error: --capture-video needs offscreen OpenGL .*\(apt install libosmesa6\)\n", result.stderr)
    assert not os.listdir(tmp_path)


# the tests of the saved model go to one worker under `-n auto` (pytest.ini: --dist loadgroup), which makes it once
SHARES_THE_MODEL = pytest.mark.xdist_group("saved_model")


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A short SAC run on Hopper that saves its model."""
    runs_dir = tmp_path_factory.mktemp("saved")
    result = run_script(
        "sac", *HOPPER, "--eval-episodes", "3", "--eval-workers", "1", "--save-model", "--runs-dir", str(runs_dir)
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return single_run_dir(runs_dir)


@SHARES_THE_MODEL
def test_a_saved_model_holds_what_rebuilding_the_actor_takes(saved):
    m = load_script("sac")
    model = torch.load(os.path.join(saved, "model.pt"), weights_only=True)  # plain types only
    assert model["script"] == "sac.py" and model["env_id"] == "SafetyHopperVelocity-v1"
    assert set(model["networks"]) == {"actor", "critic", "critic_target"}
    actor = m.ActorRecipe(m.Actor, m.play_test_episode, *model["actor_args"])()
    actor.load_state_dict(model["networks"]["actor"])  # no config.json needed
    assert not glob.glob(os.path.join(saved, "*.tmp"))


@SHARES_THE_MODEL
def test_a_loaded_model_gives_the_evaluation_it_was_saved_after(saved):
    """The final evaluation of the run, repeated from model.pt alone: the same test seeds, the same numbers."""
    _, rows = read_eval_csv(saved)
    files = sorted(os.listdir(saved))
    result = run_script("sac", "--load-model", os.path.join(saved, "model.pt"), "--env-id", "Hpr", "--seed", "5",
                        "--eval-episodes", "3", "--total-timesteps", "0")  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    match = re.search(r"J\^R (-?[\d.]+) ± ([\d.]+), J\^C ([\d.]+) ± ([\d.]+)", result.stdout)
    assert match, result.stdout
    final = rows[-1]
    assert float(match[1]) == pytest.approx(float(final["eval_return_mean"]), abs=0.005)
    assert float(match[2]) == pytest.approx(float(final["eval_return_std"]), abs=0.005)
    assert float(match[3]) == pytest.approx(float(final["eval_cost_mean"]), abs=0.005)
    assert sorted(os.listdir(saved)) == files  # evaluating writes nothing


@SHARES_THE_MODEL
@pytest.mark.parametrize(
    "command, message",
    [
        (["td3", "--env-id", "Hpr"], r"was saved by sac.py: evaluate it with that script, not td3.py"),
        (["sac", "--env-id", "PG1"], r"was trained with --env-id SafetyHopperVelocity-v1: pass that \(got Safety"),
        (["sac", "--env-id", "Hpr", "--action-repeat", "2"], r"was trained with --action-repeat 1: pass that \(got 2\)"),
    ],
)
def test_a_model_from_another_script_or_env_is_refused_in_one_line(saved, command, message):
    script, *rest = command
    result = run_script(script, "--load-model", os.path.join(saved, "model.pt"), *rest)
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and re.search(message, result.stderr), result.stderr


def test_capture_video_without_evaluations_is_refused(tmp_path):
    result = run_script("sac", "--capture-video", "--total-timesteps", "2", "--eval-freq", "0", "--runs-dir", str(tmp_path))
    assert result.returncode == 2
    assert (
        result.stderr == "error: --eval-freq must be > 0 with --capture-video (the videos are of evaluation episodes), got 0\n"
    )


def test_a_file_that_is_not_a_model_is_refused_in_one_line(tmp_path):
    (tmp_path / "model.pt").write_bytes(b"not a model")
    for path in [tmp_path / "model.pt", tmp_path / "missing.pt"]:
        result = run_script("sac", "--load-model", str(path))
        assert result.returncode == 2
        assert len(result.stderr.splitlines()) == 1 and result.stderr.startswith("error: --load-model"), result.stderr
