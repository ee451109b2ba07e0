"""inflight/next_ablation_run.py: which of the ablation slice's runs run_ablation.sh starts next as a core frees."""

import importlib.util
import io
import json
import os
import sys
import time

import pytest
from conftest import ROOT

from benchmark.machine import cpu_and_simd

spec = importlib.util.spec_from_file_location("next_ablation_run", os.path.join(ROOT, "inflight", "next_ablation_run.py"))
chooser = importlib.util.module_from_spec(spec)
spec.loader.exec_module(chooser)


def command(algo: str, exp: str, seed: int) -> str:
    """A line of `benchmark.sh ablation-slice --dry-run`, as the chooser reads it."""
    return (f"python oprl_cleanrl/{algo}.py --env-id SafetyPointButton1-v0 --seed {seed} --exp-name {algo}__{exp} "
            "--total-timesteps 100000 --runs-dir runs --eval-freq 5000")  # fmt: skip


def complete_run(runs_dir, algo: str, exp: str, seed: int, wall_s: float, cpu: dict):
    folder = runs_dir / f"SafetyPointButton1-v0__{algo}__{exp}__{seed}__1"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"args": {"exp_name": f"{algo}__{exp}"}, "machine": cpu}))
    (folder / "summary.json").write_text(json.dumps({"wall_time_s": wall_s}))


@pytest.fixture
def choose(monkeypatch, capsys):
    """The command the chooser prints, given the dry run's lines, the minutes left and the commands running."""

    def chosen(runs_dir, lines: list, minutes_left: float = None, running: tuple = ()) -> str:
        argv = ["next_ablation_run.py", "--runs-dir", str(runs_dir)]
        if minutes_left is not None:
            argv += ["--until", str(time.time() + minutes_left * 60)]
        for c in running:
            argv += ["--running", c]
        monkeypatch.setattr(sys, "argv", argv)
        monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(lines)))
        capsys.readouterr()
        chooser.main()
        return capsys.readouterr().out.strip()

    return chosen


def test_the_chooser_prefers_a_continuing_run_then_the_longest_that_fits_else_the_shortest(tmp_path, choose):
    here = cpu_and_simd()
    runs = tmp_path / "runs"
    # measured on this CPU: TD3's default 10 min, its 3x512 critic 50; a run made on another CPU does not count
    complete_run(runs, "td3", "ablation=default", 0, 600, here)
    complete_run(runs, "td3", "critic=3x512", 0, 3000, here)
    complete_run(runs, "td3", "critic=1x256", 0, 60_000, {**here, "cpu": "another CPU"})
    big, small, repeat = (
        command("td3", "critic=3x512", 1),
        command("td3", "critic=1x256", 1),
        command("td3", "action_repeat=8", 1),
    )
    lines = ["benchmark.sh: preset ablation-slice: 72 runs, 3 already complete, 3 to run", big, small, repeat]
    # no end: the longest (3x512: 50 min measured; 1x256: the default's 10 min, its measurement elsewhere ignored)
    assert choose(runs, lines) == big
    assert choose(runs, lines, minutes_left=60) == big
    # 3x512 no longer fits in 30 minutes: the longest that does (1x256's 10 against repeat 8's 0.35 x 10)
    assert choose(runs, lines, minutes_left=30) == small
    # a run that continues a checkpoint comes first among those that fit, however short
    continuing = [*lines, f"benchmark.sh: continues {runs}/SafetyPointButton1-v0__td3__action_repeat=8__1__2 from step 50000"]
    assert choose(runs, continuing, minutes_left=60) == repeat
    # none fits: the shortest, so that little is in flight when the session ends
    assert choose(runs, lines, minutes_left=1) == repeat
    # a 3x512 run halfway through needs 25 of its 50 minutes, so it fits in 30 and, continuing, comes first
    halfway = [*lines, f"benchmark.sh: continues {runs}/SafetyPointButton1-v0__td3__critic=3x512__1__2 from step 50000"]
    assert choose(runs, halfway, minutes_left=30) == big
    # a configuration already running is not started twice; nothing left to start prints nothing
    assert choose(runs, lines, running=(big,)) == small
    assert choose(runs, lines, running=(big, small, repeat)) == ""
