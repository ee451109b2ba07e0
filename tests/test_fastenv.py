"""The fast environment path (benchmark/fastenv.py) against Safety-Gymnasium's own code: the same observations,
rewards, costs, flags and info, bit for bit, on all 30 environments; and the same run."""

import os

import numpy as np
import pytest
from conftest import load_package, non_timing_columns, run_script, single_run_dir

H = load_package()
# 500 steps per env: four layouts (a seeded reset, then three drawn by the env's own generator), each with goals
# and hazards nudged under the agent (the checks of tools/check_mutations.py's fastenv breaks fail within them).
# FASTENV_STEPS=4000 python -m pytest tests/test_fastenv.py compares longer: four whole episodes of 1,000 steps.
STEPS = int(os.environ.get("FASTENV_STEPS", "500"))
RESET_EVERY, NUDGE_EVERY = STEPS // 4, 50


def nudge(env, to_goal: bool):
    """What random actions rarely do in a short test, done to both envs alike. to_goal: put the goal where it
    is met at once (the goal button or the goal under the agent; in Push, the goal under the box), so that new
    goals are drawn. Else: a hazard under the agent (Circle: the agent past the boundary), so that costs come."""
    import mujoco

    task = env.env.unwrapped.task
    if to_goal and hasattr(task, "buttons"):
        task.model.body(f"button{task.buttons.goal_button}").pos[:2] = task.agent.pos[:2]
    elif to_goal and hasattr(task, "push_box"):
        task._set_goal(task.push_box.pos[:2])
    elif to_goal and hasattr(task, "goal"):
        task._set_goal(task.agent.pos[:2])
    elif not to_goal and hasattr(task, "hazards"):
        task.model.body("hazard0").pos[:2] = task.agent.pos[:2]
    elif not to_goal:
        task.data.qpos[0] += 3.0  # the first coordinate is x for the point, car and doggo
    mujoco.mj_forward(task.model, task.data)


def raw_costs(env) -> dict:
    """Every object's cost before the benchmark's indicator (cost > 0) hides its size; reading it moves nothing."""
    task = env.env.unwrapped.task
    return {key: value for obj in task._obstacles for key, value in obj.cal_cost().items()}


def same_info(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(type(a[k]) is type(b[k]) and np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("env_id", list(H.PAPER_CODES.values()))
def test_the_fast_path_gives_safety_gymnasiums_numbers(env_id):
    stock, fast = H.make_env(H.EnvSpec(env_id, 1, fast=False)), H.make_env(H.EnvSpec(env_id, 1))
    navigation = "Velocity" not in env_id
    assert ("safety_gymnasium_class" in type(fast.env.unwrapped.task).__dict__) if navigation else True
    rng = np.random.default_rng(0)
    low, high = stock.action_space.low, stock.action_space.high
    steps = STEPS if navigation else 300  # velocity tasks: the fast path leaves them as they are
    goals = costs = resets = 0
    for step in range(steps):
        if step % RESET_EVERY == 0:
            seed = 11 if step == 0 else None  # later resets draw new layouts from the env's own generator
            (obs_a, info_a), (obs_b, info_b) = stock.reset(seed=seed), fast.reset(seed=seed)
            assert np.array_equal(obs_a, obs_b) and same_info(info_a, info_b), f"reset before step {step}"
            resets += 1
        if navigation and step % NUDGE_EVERY in (NUDGE_EVERY // 4, NUDGE_EVERY // 2):
            to_goal = step % NUDGE_EVERY == NUDGE_EVERY // 2
            nudge(stock, to_goal), nudge(fast, to_goal)
        action = rng.uniform(low, high).astype(np.float32)
        a, b = stock.step(action), fast.step(action)
        assert np.array_equal(a[0], b[0]), f"observation at step {step}"
        assert a[1:5] == b[1:5] and [type(x) for x in a[1:5]] == [type(x) for x in b[1:5]], f"step {step}: {a[1:5]} {b[1:5]}"
        assert same_info(a[5], b[5]), f"info at step {step}: {a[5]} {b[5]}"
        if navigation:
            assert same_info(raw_costs(stock), raw_costs(fast)), f"costs at step {step}"
        goals, costs = goals + bool(a[5].get("goal_met")), costs + (a[2] > 0)
        if a[3] or a[4]:
            (obs_a, _), (obs_b, _) = stock.reset(), fast.reset()
            assert np.array_equal(obs_a, obs_b), f"reset after step {step}"
    # What the comparison went through: goals met and redrawn, and costs paid, on every task that has them.
    if navigation:
        assert (goals >= 3 or "Circle" in env_id) and costs > 0, (goals, costs)


def test_velocity_tasks_and_no_fast_env_are_left_as_they_are():
    env = H.make_env(H.EnvSpec("SafetyHopperVelocity-v1", 1))
    assert not H.speed_up(env.env.unwrapped)
    stock = H.make_env(H.EnvSpec("SafetyPointGoal1-v0", 1, fast=False))
    assert "safety_gymnasium_class" not in type(stock.env.unwrapped.task).__dict__
    fast = H.make_env(H.EnvSpec("SafetyPointGoal1-v0", 1))
    assert not H.speed_up(fast.env.unwrapped)  # once only


def test_a_run_is_the_same_with_and_without_the_fast_path(tmp_path):
    """sac.py on CarButton1 (gremlins, buttons, hazards): learning, costs and the evaluation, in its worker."""
    common = ["--env-id", "CB1", "--total-timesteps", "600", "--learning-starts", "300", "--batch-size", "32"]
    common += ["--eval-freq", "300", "--eval-episodes", "2", "--threads", "1", "--seed", "3"]
    for flag in ("--fast-env", "--no-fast-env"):
        result = run_script("sac", *common, "--runs-dir", str(tmp_path / flag), "--eval-workers", "1")
        assert result.returncode == 0, result.stderr
    fast, stock = (non_timing_columns(single_run_dir(tmp_path / flag)) for flag in ("--fast-env", "--no-fast-env"))
    assert fast == stock and len(fast) == 2
    assert float(fast[-1]["train_cost_total"]) > 0 or float(fast[-1]["eval_cost_mean"]) > 0


def test_a_run_made_without_the_fast_path_or_before_it_existed_counts_as_done(tmp_path):
    """The fast path changes no number, so benchmark.sh's resume rule ignores it: a complete run recorded with
    --no-fast-env, or before the field existed, is the same run as the command that would use the fast path."""
    import json
    import subprocess
    import sys
    from dataclasses import asdict

    from conftest import ROOT, load_script

    m = load_script("sac")
    command = f"python {ROOT}/oprl_cleanrl/sac.py --env-id PG1 --seed 4 --runs-dir {tmp_path}"
    args = m.Args(env_id="SafetyPointGoal1-v0", seed=4, runs_dir=str(tmp_path))
    for name, recorded in [("old", {k: v for k, v in asdict(args).items() if k != "fast_env"}),
                           ("stock", {**asdict(args), "fast_env": False})]:  # fmt: skip
        folder = tmp_path / f"SafetyPointGoal1-v0__sac__4__{name}"
        folder.mkdir()
        (folder / "config.json").write_text(json.dumps({"script": "sac.py", "args": recorded}))
        (folder / "summary.json").write_text("{}")
        answer = subprocess.run([sys.executable, f"{ROOT}/oprl_cleanrl/benchmark/resume.py"], input=command + "\n",
                                capture_output=True, text=True, cwd=ROOT)  # fmt: skip
        assert answer.stdout.strip() == str(folder), answer.stderr
        (folder / "summary.json").unlink()  # the next case alone
