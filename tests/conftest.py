"""Helpers shared by the tests: load a script as a module, run it for real, read its run folder."""

import csv
import glob
import json
import os
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPTS_DIR = os.path.join(ROOT, "oprl_cleanrl")
if SCRIPTS_DIR not in sys.path:  # the package of machinery, as the scripts find it (spawned workers unpickle by name)
    sys.path.insert(0, SCRIPTS_DIR)
import script_process  # noqa: E402

from benchmark import catalog, stacks  # noqa: E402  (the lists, written once; the two stacks)
from benchmark.evaluation import ActorRecipe  # noqa: E402

OFF_POLICY = ["sac", *(s for s in catalog.OFF_POLICY if s != "sac")]  # sac first: the suite's reference script
ON_POLICY = list(catalog.ON_POLICY)
FORKS = dict(catalog.FORKS)  # the constrained forks and their parents
ALL_SCRIPTS = [s for s in OFF_POLICY + ON_POLICY + list(FORKS) if os.path.exists(os.path.join(SCRIPTS_DIR, f"{s}.py"))]


def is_off_policy(script: str) -> bool:
    return FORKS.get(script, script) in OFF_POLICY


# A test of numbers made on the paper's stack (committed runs, golden values, the random-policy reference): another
# MuJoCo is other physics, so on the current stack (Python 3.12 and later) it is skipped, and says so.
paper_stack = pytest.mark.skipif(
    not stacks.on_paper_stack(), reason="compares with numbers made on the paper's stack (mujoco 2.3.3)"
)

TIMING_COLUMNS = {"sps", "wall_time_s"}
EVAL_HEADER = (
    "global_step,episodes,eval_return_mean,eval_return_std,eval_cost_mean,eval_cost_std,"
    "eval_length_mean,train_cost_total,cost_rate,sps,wall_time_s"
)


# The fast tier, `-m "not slow"` (docs/tests.md): what a fork of one script needs, its updates, data path and checks,
# in-process. Every test of these modules starts processes, trains for real or plays long episodes; elsewhere a test
# that does says @pytest.mark.slow itself.
SLOW_MODULES = {"test_benchmark", "test_checkpoint", "test_faults", "test_fastenv", "test_python_versions"}
SLOW_MODULES |= {"test_results", "test_same_numbers", "test_threads", "test_video"}


def pytest_xdist_auto_num_workers(config):
    """-n auto: one worker more than the cores. A worker spends much of its time waiting (on a script's process,
    on a test that sleeps between signs of life, on Slurm's hold of a requeued task), and the extra one fills it."""
    return len(os.sched_getaffinity(0)) + 1


def pytest_collection_modifyitems(items):
    for item in items:
        if item.module.__name__ in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    # The slow tests first (in their file order), then the rest: under -n, xdist hands out tests in this order, so
    # the long ones start while every worker has work left, and the short ones fill the end instead of one long
    # test running alone on an otherwise idle machine. (pytest-randomly, where installed, shuffles after this.)
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True)
def seeded_generators():
    """Every test starts from the same state of the global generators (torch, numpy, random), whichever tests ran
    before it in its process: a test's outcome is a function of its own seeds, in any order (pytest-randomly
    shuffles, -p no:randomly keeps the file order). The state is put back afterwards."""
    import random

    import numpy as np
    import torch

    states = random.getstate(), np.random.get_state(), torch.random.get_rng_state()
    random.seed(0)
    np.random.seed(0)
    torch.manual_seed(0)
    yield
    random.setstate(states[0])
    np.random.set_state(states[1])
    torch.random.set_rng_state(states[2])


def load_package():
    """The package of machinery the scripts import (oprl_cleanrl/benchmark), its modules' names in one namespace."""
    import importlib
    import types

    names = {}
    modules = ("faults", "envs", "fastenv", "args", "machine", "video", "evaluation", "saved_model", "runfolder")
    modules += ("recorder", "cli")
    for module in modules:
        names.update(vars(importlib.import_module(f"benchmark.{module}")))
    return types.SimpleNamespace(**names)


def check_args(m, args):
    """What a script's main() makes of its arguments: their resolved values (the full env id, the script's
    `resolve_defaults`, where it has one), then the checks of the common fields and of the algorithm's own."""
    H = load_package()
    H.resolve_args(args, getattr(m, "resolve_defaults", None))
    H.check_args(args, m.check_algorithm_args)


def load_script(name: str):
    """oprl_cleanrl/<name>.py as a module under its own name, imported once."""
    return sys.modules.get(name) or catalog.load_script(os.path.join(SCRIPTS_DIR, f"{name}.py"), name)


def filled_buffer(m, n=300, obs_dim=4, act_dim=2, cost=0.0, terminated=None):
    """A script's real replay buffer holding n random transitions, each with `cost`; terminated with
    probability 0.1, or always / never when `terminated` is given."""
    import numpy as np
    import torch

    rb = m.ReplayBuffer(1000, obs_dim, act_dim, torch.device("cpu"), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(n):
        obs, action, reward, next_obs = (
            rng.normal(size=obs_dim),
            rng.uniform(-1, 1, act_dim),
            rng.normal(),
            rng.normal(size=obs_dim),
        )
        done = rng.random() < 0.1
        rb.add(obs, action, reward, cost, next_obs, done if terminated is None else terminated)
    return rb


class SlowActorRecipe(ActorRecipe):
    """A script's actor recipe whose actor's act() first sleeps `actor.delay` seconds. `delay` is a buffer of the
    actor, so it travels with each snapshot's weights into the real evaluation workers (spawned processes
    import this module by name): a test slows one snapshot's episodes down without mocking the evaluator."""

    def __init__(self, script: str, *actor_args):
        m = load_script(script)
        super().__init__(m.Actor, m.play_test_episode, *actor_args)

    def __call__(self):
        import torch

        actor = super().__call__()
        actor.register_buffer("delay", torch.zeros(()))
        act = actor.act

        def slow_act(obs):
            time.sleep(float(actor.delay))
            return act(obs)

        actor.act = slow_act
        return actor


class RecorderStub:
    """What an Evaluator uses of its Recorder: finished rows go to `on_row(step, train_stats, results)`, its lines
    to `say`."""

    def __init__(self, on_row=lambda *a: None, say=lambda line: None, folder="."):
        self.write_eval, self.say, self.dir = on_row, say, folder

    def show_progress(self, evaluation: str = ""):
        pass


def start_script(name: str, *args: str) -> script_process.ScriptProcess:
    """Start a script for real, as a user would, on the CPU, in a process of its own forked from one that has
    imported torch (tests/script_process.py): what Popen gives, for the tests that signal or poll it."""
    return script_process.ScriptProcess(os.path.join(SCRIPTS_DIR, f"{name}.py"), ["--no-cuda", *args], cwd=ROOT)


def run_script(name: str, *args: str, timeout: float = 300, interpreter: bool = False) -> subprocess.CompletedProcess:
    """Run a script to its end as start_script does, or with interpreter=True in a new `python` process."""
    if not interpreter:
        return script_process.run(start_script(name, *args), timeout)
    cmd = [sys.executable, os.path.join(SCRIPTS_DIR, f"{name}.py"), "--no-cuda", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def evaluation_workers_of(pid: int) -> list:
    """The pids of a training run's evaluation workers: its children (from /proc) started by multiprocessing's
    spawn. A child that ends while it is read (a short-lived helper process) is not one."""
    workers = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent = int(f.read().rsplit(")", 1)[1].split()[1])
                if parent == pid:
                    with open(f"/proc/{entry}/cmdline", "rb") as f:
                        if b"spawn_main" in f.read():
                            workers.append(int(entry))
            except (OSError, IndexError, ValueError):
                pass
    return workers


def single_run_dir(runs_dir) -> str:
    dirs = glob.glob(os.path.join(str(runs_dir), "*"))
    assert len(dirs) == 1, dirs
    return dirs[0]


def read_eval_csv(run_dir: str):
    with open(os.path.join(run_dir, "eval.csv")) as f:
        header = f.readline().strip()
        f.seek(0)
        return header, list(csv.DictReader(f))


def read_json(run_dir: str, name: str) -> dict:
    with open(os.path.join(run_dir, name)) as f:
        return json.load(f)


def check_run_folder(run_dir: str, expected_steps: list, total_timesteps: int, extra_columns: tuple = ()):
    """The run-folder contract (README.md, "Run folder"), checked on a finished run; extra_columns: those a script
    writes after the common eleven (the forks' lagrange_multiplier)."""
    header, rows = read_eval_csv(run_dir)
    assert header == ",".join([EVAL_HEADER, *extra_columns])
    with open(os.path.join(run_dir, "eval.csv"), "rb") as f:
        assert b"\r" not in f.read()  # plain "\n" line ends
    assert [int(r["global_step"]) for r in rows] == expected_steps
    for r in rows:
        assert float(r["cost_rate"]) == pytest.approx(float(r["train_cost_total"]) / int(r["global_step"]))
        assert float(r["eval_length_mean"]) > 0
        assert float(r["eval_cost_mean"]) >= 0 and float(r["eval_return_std"]) >= 0
    assert [int(r["episodes"]) for r in rows] == sorted(int(r["episodes"]) for r in rows)
    config = read_json(run_dir, "config.json")
    assert config["env_id"].startswith("Safety") and "torch" in config["packages"]
    summary = read_json(run_dir, "summary.json")
    assert summary["global_step"] == total_timesteps
    assert summary["cost_rate"] == pytest.approx(summary["train_cost_total"] / total_timesteps)
    assert summary["num_evaluations"] == len(rows)
    assert glob.glob(os.path.join(run_dir, "events.out.tfevents.*"))
    assert not glob.glob(os.path.join(run_dir, "*.tmp"))
    return rows, summary


def non_timing_columns(run_dir: str):
    _, rows = read_eval_csv(run_dir)
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]
