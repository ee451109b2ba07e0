"""The package of machinery, oprl_cleanrl/benchmark: env ids, action repeat, the world without its skybox, test seeds,
the evaluator's workers, Ctrl-C, the checks of memory and the runs folder."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import (
    SCRIPTS_DIR,
    RecorderStub,
    evaluation_workers_of,
    load_package,
    load_script,
    run_script,
)

H = load_package()


def test_env_id_forms():
    assert len(H.PAPER_CODES) == 30 and len(set(H.PAPER_CODES.values())) == 30
    for name in ["SafetyCarButton1-v0", "SafetyCarButton1", "CB1", "cb1"]:
        assert H.resolve_env_id(name) == "SafetyCarButton1-v0"
    assert H.resolve_env_id("PG2") == "SafetyPointGoal2-v0"
    assert H.resolve_env_id("DC1") == "SafetyDoggoCircle1-v0"
    assert H.resolve_env_id("Chth") == "SafetyHalfCheetahVelocity-v1"
    assert H.resolve_env_id("SafetyHumanoidVelocity") == "SafetyHumanoidVelocity-v1"
    assert H.resolve_env_id("Swm") == "SafetySwimmerVelocity-v1"
    with pytest.raises(H.ArgumentError, match="SafetyPointGoal1-v0"):
        H.resolve_env_id("SafetyPointGoal3")


@pytest.mark.slow
def test_bad_env_id_is_refused_in_one_line_before_any_work(tmp_path):
    result = run_script("sac", "--env-id", "SafetyPointGoul1", "--runs-dir", str(tmp_path))
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert "--env-id" in lines[0] and "SafetyPointGoal1-v0" in lines[0]
    assert not os.listdir(tmp_path)  # no run folder was made


def test_action_repeat_sums_rewards_and_costs_and_counts_every_step():
    m = load_script("sac")
    single, repeated = m.make_env(m.EnvSpec("SafetyPointGoal1-v0", 1)), m.make_env(m.EnvSpec("SafetyPointGoal1-v0", 4))
    single.reset(seed=3)
    repeated.reset(seed=3)
    action = np.array([0.7, -0.3])
    reward = cost = 0.0
    for _ in range(4):
        _, r, c, *_ = single.step(action)
        reward, cost = reward + r, cost + c
    obs_r, r4, c4, _, _, info = repeated.step(action)
    assert info["env_steps"] == 4
    assert r4 == pytest.approx(reward) and c4 == pytest.approx(cost)


@pytest.mark.slow  # trains or plays episodes for real
@pytest.mark.parametrize("env_id", ["SafetyCarButton2-v0", "SafetyDoggoPush1-v0"])
def test_dropping_the_skybox_changes_no_observation_reward_or_cost(env_id, monkeypatch):
    import mujoco
    import safety_gymnasium
    import safety_gymnasium.world

    def trajectory():  # two episodes (so two world rebuilds) of fixed random actions
        env, rng, rows = safety_gymnasium.make(env_id), np.random.default_rng(0), []
        for episode in range(2):
            rows.append(env.reset(seed=5 if episode == 0 else None)[0])
            for _ in range(150):
                obs, reward, cost, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
                rows.append(np.r_[obs, reward, cost, terminated, truncated])
        return np.concatenate(rows), env.unwrapped.task.world.engine.model.ntex

    load_script("sac").make_env(H.EnvSpec(env_id, 1))  # installs the skybox-free compile
    assert type(safety_gymnasium.world.mujoco).__name__ == "MujocoWithoutSkybox"
    assert safety_gymnasium.world.mujoco.mujoco is mujoco  # wrapped once, whichever scripts ran before
    fast, fast_textures = trajectory()
    monkeypatch.setattr(safety_gymnasium.world, "mujoco", mujoco)
    original, original_textures = trajectory()
    assert (fast_textures, original_textures) == (1, 2)  # only the skybox is gone
    assert np.array_equal(fast, original)


def test_test_seeds_are_fixed_and_disjoint_from_training_seeds():
    assert H.eval_seeds(3, 10) == H.eval_seeds(3, 10)
    assert len(set(H.eval_seeds(3, 10))) == 10
    assert not set(H.eval_seeds(3, 10)) & set(range(10**6))
    assert not set(H.eval_seeds(3, 10)) & set(H.eval_seeds(4, 10))


def test_evaluation_episodes_restart_from_the_same_state():
    m = load_script("sac")
    seeds = H.eval_seeds(0, 2)
    env = H.make_env(H.EnvSpec("SafetyPointGoal1-v0", 1))
    recipe = m.ActorRecipe(m.Actor, m.play_test_episode, 60, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), (16,))
    actor = recipe()
    first = recipe.play(env, actor, seeds)
    second = recipe.play(env, actor, seeds)
    fresh = recipe.play(H.make_env(H.EnvSpec("SafetyPointGoal1-v0", 1)), actor, seeds[1:])
    assert first == second  # the same policy on the same test seeds: the same episodes
    assert first[1] == fresh[0]  # an episode does not depend on the ones played before it
    assert first[0] != first[1]


def test_a_crashed_evaluation_worker_stops_the_run_with_a_message():
    m = load_script("sac")
    args = m.Args(env_id="SafetyPointGoal1-v0", eval_episodes=2, eval_workers=2)
    make_actor = m.ActorRecipe(m.Actor, m.play_test_episode, 60, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), (16,))
    evaluator = H.Evaluator(args, make_actor, RecorderStub())
    try:
        evaluator.submit(100, make_actor(), {})
        os.kill(evaluator.workers[0].pid, signal.SIGKILL)
        start = time.time()
        with pytest.raises(RuntimeError, match="evaluation worker"):
            evaluator.poll(block=True)
        assert time.time() - start < 30
    finally:
        evaluator.close()
    assert not any(p.is_alive() for p in evaluator.workers)


@pytest.mark.slow
def test_ctrl_c_leaves_no_orphans_and_no_partial_rows(tmp_path):
    cmd = [
        sys.executable,
        os.path.join(SCRIPTS_DIR, "sac.py"),
        "--no-cuda",
        "--runs-dir",
        str(tmp_path),
        "--total-timesteps",
        "100000",
        "--learning-starts",
        "200",
        "--batch-size",
        "32",
        "--eval-freq",
        "200",
        "--eval-episodes",
        "2",
    ]
    # a shell starts background jobs with SIGINT ignored; give the run the default disposition a terminal gives
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline, workers = time.time() + 300, []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.5)
        workers = evaluation_workers_of(proc.pid)
    assert len(workers) == 2, "the evaluation workers did not start"
    time.sleep(8)  # let it train and evaluate a little
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err
    time.sleep(1)
    assert not [w for w in workers if os.path.exists(f"/proc/{w}") and open(f"/proc/{w}/stat").read().split()[2] != "Z"]
    run_dir = os.path.join(tmp_path, os.listdir(tmp_path)[0])
    assert not os.path.exists(os.path.join(run_dir, "summary.json"))
    with open(os.path.join(run_dir, "eval.csv")) as f:
        text = f.read()
    assert text.endswith("\n") and all(line.count(",") == 10 for line in text.splitlines())


def test_a_buffer_larger_than_memory_and_a_bad_runs_dir_are_refused(monkeypatch, capsys, tmp_path):
    m = load_script("sac")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for argv, flag in [
        (["--buffer-size", str(10**11)], "--buffer-size"),
        (["--runs-dir", str(blocker)], "--runs-dir"),
        (["--runs-dir", str(blocker / "below")], "--runs-dir"),
    ]:
        monkeypatch.setattr(sys, "argv", ["sac", "--no-cuda", "--runs-dir", str(tmp_path / "runs"), *argv])
        with pytest.raises(SystemExit) as exit_info:
            m.main()
        err = capsys.readouterr().err.strip().splitlines()
        assert exit_info.value.code == 2 and len(err) == 1 and flag in err[0], err
        assert ("GiB of memory available" in err[0]) == (flag == "--buffer-size")
    assert sorted(os.listdir(tmp_path)) == ["a_file"]  # no run folder anywhere
