"""Checkpoints: all that a run needs to continue exactly where it stopped, written atomically into its run folder,
and the rule that finds the run a command continues.

A checkpoint holds the networks and optimizers, the replay buffer's filled part, every random stream (numpy's,
Python's, torch's CPU and CUDA generators, the script's own generators, the env's), the env's episode so far
(benchmark/envs.py's ActionRepeat replays it), the loop's counters, and the run folder's bookkeeping (the counts
behind J^CR, the rows of eval.csv so far, the evaluations still pending, with their actor snapshots). A resumed
run computes what the uninterrupted run would have: the same eval.csv columns 1-9, summary.json and model.pt.

Ctrl-C and SIGTERM (Slurm's warning before a time limit, scancel, a preemption) do not stop the loop where they
land: the step in progress is finished, a checkpoint written, then the run stops (130 / 143). A second signal
stops at once. A checkpoint is also written every --checkpoint-minutes of wall time (and every --checkpoint-every
env steps, where given) and when the loop ends, so a stop while the last evaluations are played loses nothing; it is
deleted once summary.json is written. The interval is in time, not steps, because one step costs 50x more in REDQ
than in TD3 and 3x more on one CPU than on another: a kill without warning loses at most --checkpoint-minutes. When
a checkpoint is written moves no number, since a resume is exact."""

from __future__ import annotations

import hashlib
import json
import os
import random
import subprocess
import sys
import time
from dataclasses import asdict

import numpy as np
import torch
import torch.nn as nn

from benchmark.faults import ArgumentError, RunState, Stop
from benchmark.runfolder import (
    CHECKPOINT,
    CHECKPOINT_STATE,
    LOCK,
    locked,
    result_fields,
    resumable,
    run_folders,
    same_run,
    write_json_atomic,
)
from benchmark.saved_model import script_file
from benchmark.stacks import running_stack, stack_of

FORMAT = 2  # the layout of the checkpoint's dict; a checkpoint of another format is refused


def source_digest(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def git_commit(folder: str) -> str | None:
    git = subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True)
    return git.stdout.strip() if git.returncode == 0 else None


# ---- what an object's state is: its own state_dict where it has one, else its attributes ----
def state_of(obj):
    """The state of a module, an optimizer, a buffer, an env, the recorder or the evaluator (their state_dict()),
    a numpy generator, a tensor, a number, or an agent: the state of each of its attributes of those kinds (not
    its Args)."""
    if hasattr(obj, "state_dict"):
        return obj.state_dict()
    if isinstance(obj, np.random.Generator):
        return obj.bit_generator.state
    if isinstance(obj, torch.Tensor):
        return obj.detach().clone()
    if isinstance(obj, (bool, int, float)):
        return obj
    return {name: state_of(value) for name, value in vars(obj).items() if name != "args" and has_state(value)}


def has_state(value) -> bool:
    kinds = (nn.Module, torch.optim.Optimizer, torch.Tensor, np.random.Generator, bool, int, float)
    return isinstance(value, kinds) or hasattr(value, "state_dict")


def load_state(obj, state):
    """Put `state` (from state_of) back into `obj` in place: tensors are copied into the ones there, so that the
    optimizers still hold the parameters they step (log alpha, lambda)."""
    if hasattr(obj, "load_state_dict"):
        return obj.load_state_dict(state)
    if isinstance(obj, np.random.Generator):
        obj.bit_generator.state = state
        return None
    for name, saved in state.items():
        value = getattr(obj, name)
        if isinstance(value, torch.Tensor):
            with torch.no_grad():
                value.copy_(saved)
        elif isinstance(value, (bool, int, float)):
            setattr(obj, name, saved)
        else:
            load_state(value, saved)
    return None


def random_state() -> dict:
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_random_state(state: dict) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# ---- which run a command continues ----
def find_run_to_continue(args, script: str) -> str | None:
    """The newest incomplete run folder of these settings (benchmark/resume.py's rule) holding a checkpoint."""
    fields = result_fields(asdict(args))
    for folder in reversed(run_folders(args.runs_dir, args.env_id, args.exp_name, args.seed)):
        if resumable(folder) and same_run(folder, script, fields):
            return folder
    return None


LOADED = {}  # run folder -> its checkpoint, loaded once by the checks and handed to the run


def stack_of_folder(folder: str) -> str | None:
    """The simulation stack a run folder's config.json records (None where it cannot be read)."""
    try:
        with open(os.path.join(folder, "config.json")) as f:
            return stack_of(json.load(f)["packages"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_checkpoint(args, script_path: str) -> None:
    """--resume (the default) / --resume-from: find the run folder to continue and load its checkpoint, refusing
    in one line, before any work, a checkpoint that cannot be read or that another script, other code or other
    settings wrote. Sets args.resume_from to the folder continued ("" for a fresh run)."""
    script = os.path.basename(script_path)
    folder = args.resume_from or (find_run_to_continue(args, script) if args.resume else None)
    if not folder:
        args.resume_from = ""
        return
    folder = os.path.normpath(folder)
    path = os.path.join(folder, CHECKPOINT)
    if not os.path.isfile(path):
        raise ArgumentError(f"--resume-from {folder!r} holds no {CHECKPOINT}")
    if os.path.isfile(os.path.join(folder, "summary.json")):
        raise ArgumentError(f"--resume-from {folder!r} is a complete run (it holds summary.json)")
    if locked(folder):
        raise ArgumentError(f"run folder {folder} is being written by another process (it holds {LOCK})")
    try:
        saved = torch.load(path, map_location="cpu", weights_only=False)  # the run's own file (a pickle)
        assert isinstance(saved, dict) and "format" in saved
    except Exception as error:  # a truncated or damaged file: torch and pickle raise several kinds
        raise ArgumentError(
            f"checkpoint {path} is unreadable ({type(error).__name__}: truncated or damaged); nothing was changed: "
            "delete it to continue from scratch, or --no-resume for a fresh run folder"
        ) from None
    if saved["script"] != script:
        raise ArgumentError(f"checkpoint {path} was written by {saved['script']}, not {script}")
    written_on, running_on = stack_of_folder(folder), running_stack()
    if written_on is not None and written_on != running_on:
        raise ArgumentError(
            f"checkpoint {path} was written on the stack {written_on}, this Python runs {running_on}: other physics; "
            "continue it on its own stack, or --no-resume for a fresh run folder"
        )
    if saved["format"] != FORMAT:
        raise ArgumentError(
            f"checkpoint {path} has layout {saved['format']}, this code reads layout {FORMAT}: continue it with the code "
            f"that wrote it (commit {saved.get('git_commit')}, e.g. git worktree add), or --no-resume for a fresh run folder"
        )
    if saved["script_sha256"] != source_digest(script_path):
        raise ArgumentError(
            f"checkpoint {path} was written by another version of {script} (commit {saved['git_commit']}): continue it "
            "with that code (e.g. git worktree add), or --no-resume for a fresh run folder"
        )
    saved_fields = result_fields(saved["args"], script)
    differ = sorted(k for k, v in result_fields(asdict(args)).items() if saved_fields.get(k, object()) != v)
    if differ:
        flags = ", ".join(f"--{k.replace('_', '-')}" for k in differ)
        raise ArgumentError(f"checkpoint {path} was written with other settings ({flags}); nothing was changed")
    args.resume_from = folder
    LOADED[folder] = saved


class Checkpoint:
    """Writes the run's checkpoint every `args.checkpoint_minutes` of wall time (and every `args.checkpoint_every`
    env steps, where given), when the loop ends and when a stop is asked for, and puts a loaded one back.
    `objects` are the run's stateful parts by name (the evaluator, the agent, the buffer, the env, generators),
    restored in that order after the recorder; the loop's own variables are handed to save() and returned by
    restore()."""

    def __init__(self, args, recorder, **objects):
        self.args, self.recorder, self.objects = args, recorder, {"recorder": recorder, **objects}
        self.path = os.path.join(recorder.dir, CHECKPOINT)
        self.saved = LOADED.pop(args.resume_from, None) if args.resume_from else None
        self.every = args.checkpoint_every
        self.next = self.every
        self.seconds = args.checkpoint_minutes * 60
        self.last_written = time.monotonic()  # the interval counts from the start (or the resume) of this process
        self.enabled = self.every > 0 or self.seconds > 0
        self.final_written = False
        script_path = script_file(args)
        self.written_by = {  # the code a checkpoint belongs to (check_checkpoint refuses another's)
            "script": os.path.basename(script_path),
            "script_sha256": source_digest(script_path),
            "git_commit": git_commit(os.path.dirname(script_path)),
        }
        self.defer_signals()

    def defer_signals(self):
        """While there is a checkpoint to write, a signal waits for the end of the step in progress."""
        Stop.defer = self.enabled and not self.final_written

    @property
    def resuming(self) -> bool:
        return self.saved is not None

    def restore(self) -> dict:
        """Put the checkpoint back into every object, the random streams last; returns the loop's variables."""
        saved = self.saved
        for name, obj in self.objects.items():
            load_state(obj, saved["objects"][name])
        set_random_state(saved["random"])
        step = saved["loop"]["global_step"]
        self.next = (step // self.every + 1) * self.every if self.every else 0
        self.final_written = step >= self.args.total_timesteps
        self.defer_signals()
        print(f"continuing {self.recorder.dir} from its checkpoint at step {step:,}", file=sys.stderr, flush=True)
        self.saved = None
        return saved["loop"]

    def due(self, global_step: int) -> bool:
        """Whether to write a checkpoint after this step: every --checkpoint-minutes (and --checkpoint-every steps),
        once when the loop ends, and when a stop was asked for."""
        if not self.enabled:
            return False
        if global_step >= self.args.total_timesteps:
            return not self.final_written
        if Stop.requested is not None or (self.every and global_step >= self.next):
            return True
        return self.seconds > 0 and time.monotonic() - self.last_written >= self.seconds

    def save(self, **loop):
        """Write the checkpoint (then stop, when a stop was asked for). The previous one stays whole until the new
        one is: a temporary file, fsync, rename. A failed write (a full disk) leaves it and is reported."""
        step = loop["global_step"]
        RunState.stage = "writing a checkpoint"
        start = time.time()
        state = {
            "format": FORMAT,
            **self.written_by,
            "args": asdict(self.args),
            "loop": loop,
            "objects": {name: state_of(obj) for name, obj in self.objects.items()},
            "random": random_state(),
        }
        tmp = f"{self.path}.tmp"
        try:
            with open(tmp, "wb") as f:
                torch.save(state, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
            seconds = time.time() - start
            write_json_atomic(
                os.path.join(self.recorder.dir, CHECKPOINT_STATE),
                {"global_step": step, "written_at": time.time(), "bytes": os.path.getsize(self.path), "write_s": seconds},
            )
        except OSError as error:
            try:
                os.remove(tmp)
            except OSError:
                pass
            self.recorder.say(f"step {step}: checkpoint not written ({error.strerror or error}); the previous one is kept")
        else:
            RunState.checkpoint_step = step
            self.final_written = step >= self.args.total_timesteps
            self.defer_signals()  # after the last one, a signal stops the run at once: it continues from there
        self.next = (step // self.every + 1) * self.every if self.every else 0
        self.last_written = time.monotonic()  # after a failed write too: the next try is an interval later
        RunState.stage = "training"
        if Stop.requested is not None:
            raise Stop.requested from None
