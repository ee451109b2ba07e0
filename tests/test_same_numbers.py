"""Same numbers, whatever came before: a reset forgets what its env played, so a trajectory is a function of its
seed and actions alone, and an evaluation one of its weights and test seeds alone, inline or in any worker.

Safety-Gymnasium 1.0.0 builds a navigation env's first world by another path than every later one (one
mj_forward instead of two, so another solver warm start); where a contact is active at the reset, the first
episode of a seed drifted from every later one (benchmark/envs.py, forward_after_first_build). The envs and
seeds below showed it before the fix: CarButton1 and CarPush1 by 1e-13 within 100 steps, DoggoPush1 by 25."""

import glob
import json
import os
import sys

import numpy as np
import pytest
from conftest import ROOT, load_package, load_script, non_timing_columns, paper_stack, run_script

sys.path.insert(0, os.path.join(ROOT, "tools"))
from check_resets import CASES, check  # noqa: E402  (the audit's own cases, on fewer seeds and steps)

H = load_package()
# (env, a training seed whose first episode showed the drift, the test seed that showed it)
AFFECTED = [("SafetyCarButton1-v0", 0), ("SafetyCarPush1-v0", 0), ("SafetyDoggoPush1-v0", 1)]


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "stock"])
@pytest.mark.parametrize("env_id, seed", AFFECTED)
def test_a_reset_forgets_what_its_env_played_before(env_id, seed, fast):
    """reset(seed) and the same actions: the same trajectory, bit for bit, on a new env, after seeded and
    unseeded episodes, and in a new env that replays the episode as a resume does."""
    assert check(env_id, fast, [seed], steps=100, streams=[0]) == dict.fromkeys(CASES, 0.0)


def test_an_evaluation_is_the_same_on_a_new_env_and_on_one_that_has_played():
    """ActorRecipe.play on DoggoPush1's test seed of training seed 0 (47 apart within 300 steps before the fix): a
    new env and one that played before give the same (return, cost, length)."""
    env_id = "SafetyDoggoPush1-v0"
    m = load_script("sac")
    seeds = H.eval_seeds(0, 1)
    new = H.make_env(H.EnvSpec(env_id, 1))
    obs_dim, low, high = new.observation_space.shape[0], new.action_space.low, new.action_space.high
    recipe = m.ActorRecipe(m.Actor, m.play_test_episode, obs_dim, low, high, (16,))
    actor = recipe()
    first = recipe.play(new, actor, seeds)
    played = H.make_env(H.EnvSpec(env_id, 1))
    played.reset(seed=7)
    for _ in range(50):
        played.step(high)
    assert recipe.play(played, actor, seeds) == first
    assert recipe.play(new, actor, seeds) == first


@pytest.fixture(scope="module")
def untrained_runs(tmp_path_factory):
    """sac on CarButton1 with an actor that never learns (--learning-starts past the run's end): inline, with one
    async worker (which plays the second snapshot on an env that has played the first) and with two (which take
    the snapshots in whatever order they come free)."""
    runs = {}
    for mode, extra in {"inline": ["--eval-mode", "inline"], "1 worker": ["--eval-workers", "1"],
                        "2 workers": ["--eval-workers", "2"]}.items():  # fmt: skip
        runs_dir = tmp_path_factory.mktemp(mode.replace(" ", "_"))
        result = run_script(
            "sac", "--env-id", "CB1", "--seed", "0", "--total-timesteps", "400", "--eval-freq", "200",
            "--eval-episodes", "2", "--learning-starts", "10000", "--actor-hidden-sizes", "16", "--threads", "1",
            "--runs-dir", str(runs_dir), *extra,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr[-3000:]
        (runs[mode],) = glob.glob(os.path.join(str(runs_dir), "*"))
    return runs


EVAL_COLUMNS = ["eval_return_mean", "eval_return_std", "eval_cost_mean", "eval_cost_std", "eval_length_mean"]


@pytest.mark.xdist_group("untrained_runs")
def test_the_same_weights_give_the_same_row_at_every_evaluation(untrained_runs):
    """One actor, two evaluations: the first (a new env, or a worker's first snapshot) and the later ones (an env
    that has played) give the same test episodes."""
    for mode, run_dir in untrained_runs.items():
        rows = non_timing_columns(run_dir)
        assert len(rows) == 2
        assert all([r[c] for c in EVAL_COLUMNS] == [rows[0][c] for c in EVAL_COLUMNS] for r in rows), mode


@pytest.mark.xdist_group("untrained_runs")
def test_the_rows_are_the_same_inline_and_with_one_or_two_workers(untrained_runs):
    rows = {mode: non_timing_columns(run_dir) for mode, run_dir in untrained_runs.items()}
    assert rows["1 worker"] == rows["inline"] and rows["2 workers"] == rows["inline"]
    assert np.isfinite([float(r["eval_return_mean"]) for r in rows["inline"]]).all()


# the ablation slice's TD3 default, seed 0, made on an AMD EPYC without AVX-512 (its config.json says)
COMMITTED_TD3 = "SafetyPointButton1-v0__td3__ablation=default__0__*"


@paper_stack
def test_a_committed_training_run_replays_its_first_learned_evaluation_digit_for_digit(tmp_path):
    """The committed run's own command to step 15,000 (10,000 random steps, then 5,000 with TD3's updates) gives its
    eval.csv's first three rows to the last digit, the third after learning: a change that moves the numbers of
    training (the env, the buffer, the updates, the evaluation) fails here, not only the random policy's. Shown on
    AMD EPYCs with and without AVX-512 (docs/install.md); on a CPU of another model, rows that differ skip, naming
    both, since torch's kernels there are not measured."""
    (committed,) = glob.glob(os.path.join(ROOT, "results", "ablation", "runs", COMMITTED_TD3))
    with open(os.path.join(committed, "config.json")) as f:
        config = json.load(f)
    args = config["command"][1:]  # its flags, as benchmark.sh gave them
    for flag, value in {"--total-timesteps": "15000", "--runs-dir": str(tmp_path), "--checkpoint-every": "0"}.items():
        args[args.index(flag) + 1] = value
    result = run_script("td3", *args, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    (run,) = glob.glob(os.path.join(str(tmp_path), "*"))
    replayed, theirs = non_timing_columns(run), non_timing_columns(committed)[:3]
    assert [r["global_step"] for r in replayed] == ["5000", "10000", "15000"]
    here = H.cpu_and_simd()["cpu"]
    if replayed != theirs and here != config["machine"]["cpu"]:
        pytest.skip(f"on this {here} the run's numbers differ from those its {config['machine']['cpu']} made")
    assert replayed == theirs
