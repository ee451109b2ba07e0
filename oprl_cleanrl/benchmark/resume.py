"""Which benchmark runs are already complete: the one rule that benchmark.sh applies, to local runs and in
every Slurm array task.

A command counts as done when a folder {runs_dir}/{env_id}__{exp_name}__{seed}__*/ holds summary.json and its
config.json records the same script and the same value of every field that changes what is computed as the
command would run, after the script's own parsing and checks (so `--env-id CB1` and `SafetyCarButton1-v0`,
or `--seed 08` and `--seed 8`, are the same run). A run recorded before a field existed is not the same run.
Fields that do not change the numbers are ignored (NOT_SETTINGS, from oprl_cleanrl/benchmark/runfolder.py): where the
run is written, how evaluation is scheduled, logging, saving the model, videos, and the device request.

A command that still has to run continues, in place, the newest incomplete folder of the same run that holds a
checkpoint (the scripts' own rule, benchmark/checkpoint.py), or starts a fresh one.

Usage: python oprl_cleanrl/benchmark/resume.py < commands
One command a line (`python path/to/algo.py --flag value ...`, shell-quoted); prints one line per command, in
order: the folder of a matching complete run; or, when the command still has to run, "-" (also when its
arguments are invalid: running it then reports the error), followed by " continues FOLDER from step N" when it
will continue a checkpoint.
"""

import contextlib
import glob
import io
import json
import os
import shlex
import sys
from dataclasses import asdict

SCRIPTS_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # oprl_cleanrl/
sys.path.insert(0, SCRIPTS_DIR)  # the scripts' package of machinery, benchmark/, as a script finds it
from benchmark.args import check_args, resolve_args  # noqa: E402
from benchmark.catalog import load_script  # noqa: E402
from benchmark.runfolder import CHECKPOINT, CHECKPOINT_STATE, result_fields, resumable, run_folders, same_run  # noqa: E402


def intended_run(command: str, scripts: dict):
    """(script file name, runs dir, result fields) of the run a command would make, or None if it is invalid."""
    import tyro

    words = shlex.split(command)
    script = next((w for w in words if w.endswith(".py")), None)
    if script is None or not os.path.exists(script):
        return None
    if script not in scripts:
        scripts[script] = load_script(script)
    m = scripts[script]
    argv = words[words.index(script) + 1 :]
    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            args = tyro.cli(m.Args, args=argv)
            resolve_args(args, getattr(m, "resolve_defaults", None))  # as the script's main() does
            check_args(args, m.check_algorithm_args)
    except (SystemExit, ValueError):
        return None
    return os.path.basename(script), args.runs_dir, result_fields(asdict(args))


def matching_run(script: str, runs_dir: str, fields: dict):
    """The first complete run folder whose recorded configuration is the same run, or None."""
    for folder in run_folders(runs_dir, fields["env_id"], fields["exp_name"], fields["seed"]):
        if os.path.isfile(os.path.join(folder, "summary.json")) and same_run(folder, script, fields):
            return folder
    return None


def continued_run(script: str, runs_dir: str, fields: dict) -> str:
    """ " continues FOLDER from step N" for the run folder the command would continue from its checkpoint, or ""."""
    for folder in reversed(run_folders(runs_dir, fields["env_id"], fields["exp_name"], fields["seed"])):
        if resumable(folder) and same_run(folder, script, fields):
            try:
                with open(os.path.join(folder, CHECKPOINT_STATE)) as f:
                    step = json.load(f)["global_step"]
            except (OSError, ValueError, KeyError):
                step = "?"
            return f" continues {folder} from step {step}"
    return ""


def named_runs_dir(command: str) -> str:
    """The runs folder a command names (its last --runs-dir, or the scripts' default), read without parsing."""
    runs_dir, words = "runs", shlex.split(command)
    for i, word in enumerate(words):
        if word in ("--runs-dir", "--runs_dir") and i + 1 < len(words):
            runs_dir = words[i + 1]
        elif word.startswith(("--runs-dir=", "--runs_dir=")):
            runs_dir = word.split("=", 1)[1]
    return runs_dir


def main():
    scripts, holds_runs = {}, {}  # runs folder -> whether it holds any complete run or any checkpoint
    for line in sys.stdin:
        if not line.strip():
            continue
        runs_dir = named_runs_dir(line.strip())
        if runs_dir not in holds_runs:
            found = [glob.glob(os.path.join(glob.escape(runs_dir), "*", name)) for name in ("summary.json", CHECKPOINT)]
            holds_runs[runs_dir] = any(found)
        if not holds_runs[runs_dir]:  # nothing there to skip or continue: no need to parse the command (tyro: ~6 ms)
            print("-", flush=True)
            continue
        intended = intended_run(line.strip(), scripts)
        folder = matching_run(*intended) if intended else None
        print(folder or "-" + (continued_run(*intended) if intended else ""), flush=True)


if __name__ == "__main__":
    main()
