"""The command-line fields every script shares, and the checks that refuse a bad value in one line before any
work starts."""

from __future__ import annotations

import importlib.util
import math
import os
import tempfile
from dataclasses import dataclass, fields
from typing import Literal

from benchmark.envs import resolve_env_id
from benchmark.faults import ArgumentError, require


@dataclass
class CommonArgs:
    """The fields every script shares; a script's `Args` extends it with its algorithm's own fields (the flags
    stay flat: --seed, not --common.seed). exp_name and total_timesteps have no default here: each script gives
    its own (its name; the paper's budget for its algorithm). The checks of check_args read only these fields;
    a script checks the fields it declares itself (gamma, batch size, network sizes, ...) in check_algorithm_args."""

    # --- experiment ---
    exp_name: str
    """name of the experiment; part of the run folder name"""
    total_timesteps: int
    """environment steps to train for"""
    env_id: str = "SafetyPointGoal1"
    """full id (SafetyCarButton1-v0), id without version (SafetyCarButton1) or paper code (CB1)"""
    seed: int = 1
    """seed of the training run (torch, numpy, random, training env); test seeds derive from it"""
    runs_dir: str = "runs"
    """folder that receives the run folder"""
    torch_deterministic: bool = True
    """set torch.backends.cudnn.deterministic"""
    cuda: bool = True
    """use the GPU when one is present (falls back to the CPU with a warning)"""
    track: bool = False
    """log to Weights & Biases as well (needs `pip install wandb`)"""
    wandb_project_name: str = "oprl_cleanrl"
    """Weights & Biases project, with --track"""
    save_model: bool = False
    """save model.pt at the end: every network's weights and all that rebuilding the actor takes (--load-model)"""
    load_model: str = ""
    """evaluate this model.pt (from --save-model) on --eval-episodes test seeds of --seed instead of training"""
    capture_video: bool = False
    """record the first test episode of every --video-every-th and of the final evaluation to videos/ (mp4)"""
    video_every: int = 25
    """with --capture-video: record every this many evaluations (and always the final one); 0: the final only"""
    threads: int = 0
    """torch threads of the trainer; 0 = auto: idle usable cores less one per evaluation worker, or OMP_NUM_THREADS"""
    # --- evaluation (the paper's protocol) ---
    eval_freq: int = 2000
    """evaluate every this many environment steps and at the end (paper: 2000); 0 disables evaluation"""
    eval_episodes: int = 10
    """test episodes per evaluation, one fixed test seed each (paper: 10)"""
    eval_mode: Literal["async", "inline"] = "async"
    """async: worker processes evaluate snapshots while training goes on; inline: evaluate in the loop"""
    eval_workers: int = 2
    """evaluation worker processes with --eval-mode async (capped at --eval-episodes)"""
    action_repeat: int = 1
    """apply each action for this many environment steps, summing rewards and costs"""
    fast_env: bool = True
    """navigation tasks: run Safety-Gymnasium's Python around the physics through benchmark/fastenv.py (the same
    numbers, bit for bit, in a fraction of the time); --no-fast-env runs Safety-Gymnasium's own code"""
    checkpoint_minutes: float = 30.0
    """write a checkpoint every this many minutes of wall time (and when the loop ends, and at a stop: Ctrl-C,
    SIGTERM), from which the same command continues the run exactly; by time, so that a stop loses at most this
    much on any machine and any algorithm, and no number moves (a resume is exact); 0: none by time"""
    checkpoint_every: int = 0
    """also write one every this many env steps (0: none by steps; with --checkpoint-minutes 0 too: no
    checkpoints at all)"""
    resume: bool = True
    """continue the newest incomplete run folder of these settings that holds a checkpoint; --no-resume: start a
    fresh run folder"""
    resume_from: str = ""
    """continue this run folder (its checkpoint) instead of the one --resume would find"""
    reseed_every_episode: bool = False
    """reset the training env with --seed at every episode: one layout (or initial state) per seed, as OPRL, the
    paper's library, did; by default the env is seeded once and later episodes draw fresh layouts"""


def resolve_args(args, resolve_defaults=None) -> None:
    """What a given value stands for, filled in before any check: the full env id (of an id without version or
    a paper code; an unknown one is refused), then the defaults that depend on other values, by the script's
    `resolve_defaults(args)` (SAC-Lag: lambda's per-task defaults)."""
    args.env_id = resolve_env_id(args.env_id)
    if resolve_defaults:
        resolve_defaults(args)


def check_args(args, check_algorithm_args=None) -> None:
    """Every value that changes what is computed, checked before any work starts, after resolve_args; nothing is
    changed: each float field of the script (finite; learning rates > 0), the CommonArgs fields, then the
    algorithm's own fields (`check_algorithm_args`)."""
    for field in fields(args):
        value = getattr(args, field.name)
        if isinstance(value, float):
            require(args, field.name, math.isfinite(value), "a finite number")
            if field.name.endswith("_lr") or field.name == "learning_rate":
                require(args, field.name, value > 0, "a learning rate > 0")
    for name in ("action_repeat", "eval_workers"):
        require(args, name, getattr(args, name) >= 1, "an integer >= 1")
    require(args, "total_timesteps", args.total_timesteps >= (0 if args.load_model else 1), "an integer >= 1")
    require(args, "video_every", args.video_every >= 0, "an integer >= 0 (0: the final evaluation only)")
    if args.capture_video and not args.load_model:
        require(args, "eval_freq", args.eval_freq > 0, "> 0 with --capture-video (the videos are of evaluation episodes)")
    require(args, "threads", args.threads >= 0, "an integer >= 0 (0 = auto)")
    require(args, "checkpoint_every", args.checkpoint_every >= 0, "an integer >= 0 (0: none by steps)")
    require(args, "checkpoint_minutes", args.checkpoint_minutes >= 0, "a number of minutes >= 0 (0: none by time)")
    require(args, "eval_freq", args.eval_freq >= 0, "an integer >= 0 (0 disables evaluation)")
    if args.eval_freq > 0:
        require(args, "eval_episodes", args.eval_episodes >= 1, "an integer >= 1 while evaluating")
    require(args, "seed", 0 <= args.seed < 2**32, "an integer in [0, 2**32) (numpy's seed range)")
    name = args.exp_name
    require(
        args,
        "exp_name",
        bool(name.strip()) and "/" not in name and "\\" not in name and ".." not in name and "\0" not in name,
        "a non-empty name without '/', '\\' or '..' (it names the run folder)",
    )
    runs_dir = os.path.abspath(args.runs_dir)
    require(args, "runs_dir", not os.path.exists(runs_dir) or os.path.isdir(runs_dir), "a folder, not a file")
    existing = runs_dir
    while not os.path.exists(existing):  # the folder is made later: try making one in its nearest existing parent
        existing = os.path.dirname(existing)
    try:
        with tempfile.TemporaryDirectory(dir=existing):
            writable = True
    except OSError:
        writable = False
    require(args, "runs_dir", writable, "a folder this user can write to")
    if check_algorithm_args:
        check_algorithm_args(args)
    if args.track and importlib.util.find_spec("wandb") is None:
        raise ArgumentError("--track logs to Weights & Biases, which is not installed: pip install wandb")
    if args.load_model:
        from benchmark.saved_model import check_saved_model

        check_saved_model(args)
