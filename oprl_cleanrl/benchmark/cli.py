"""A script's entry point: its command line, its checks, and one line and an exit code for every way it ends."""

from __future__ import annotations

import os
import signal
import sys
import threading

import tyro

from benchmark.args import check_args, resolve_args
from benchmark.checkpoint import check_checkpoint
from benchmark.faults import ArgumentError, RunState, Stop, Terminated, on_stop_signal, quiet_thread_oserror
from benchmark.saved_model import evaluate_saved_model, script_file
from benchmark.video import find_gl_backend


def join_docstring_lines() -> None:
    """Let --help read a field's multi-line docstring as one paragraph. tyro keeps a docstring's line break where
    the next line starts with something other than a letter (a list, say), and the continuation lines of a
    docstring in a class body start with its indentation, so every source line break showed in --help. Dedenting
    them first leaves tyro's rule to the text itself. tyro's helper is private: where a version lacks it, --help
    keeps the breaks and nothing else changes. Called once, as this module is imported."""
    strings = getattr(tyro, "_strings", None)
    join = getattr(strings, "remove_single_line_breaks", None)
    if join is None:
        return

    def dedent_then_join(text: str) -> str:
        return join("\n".join(line.strip() for line in text.split("\n")))

    strings.remove_single_line_breaks = dedent_then_join


join_docstring_lines()


def main(args_class, train, check_algorithm_args, actor_class: type, play_episode, resolve_defaults=None) -> None:
    """A script's command line: parse `args_class`, fill in what the values stand for (resolve_args, with the
    script's `resolve_defaults`), check every value (`check_algorithm_args` checks the algorithm's own), then
    `train(args)`, which returns the run folder, or with --load-model evaluate the saved `actor_class` with the
    script's `play_episode`. Every way it ends is one line and an exit code: 2 for a bad
    value (before any work), 130 for Ctrl-C, 143 for SIGTERM, 1 for a failed stage."""
    # Ctrl-C, and SIGTERM (Slurm's time limit or scancel), stop the run cleanly, even where a shell started
    # it in the background with SIGINT ignored
    signal.signal(signal.SIGINT, on_stop_signal)
    signal.signal(signal.SIGTERM, on_stop_signal)
    threading.excepthook = quiet_thread_oserror
    args = tyro.cli(args_class)
    try:
        resolve_args(args, resolve_defaults)
        check_args(args, check_algorithm_args)
        if args.capture_video:  # offscreen OpenGL, chosen before mujoco is imported, here and in the workers
            os.environ["MUJOCO_GL"] = find_gl_backend()
        if not args.load_model:
            check_checkpoint(args, script_file(args))  # which run folder this command continues, if any
        if args.load_model:  # evaluate a saved actor instead of training
            evaluate_saved_model(args, actor_class, play_episode)
            return
        run_dir = train(args)
    except ArgumentError as e:  # before any work; or once the env is known (a buffer larger than memory)
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt as e:
        how, code = ("terminated (SIGTERM)", 143) if isinstance(e, Terminated) else ("interrupted", 130)
        if RunState.checkpoint_step is None:
            print(f"{how}: the run folder has no summary.json and counts as incomplete", file=sys.stderr)
        else:
            print(
                f"{how}: the run folder holds a checkpoint at step {RunState.checkpoint_step:,}; "
                "the same command continues it",
                file=sys.stderr,
            )
        sys.exit(code)
    except (RuntimeError, OSError) as e:  # a failed evaluation worker, torch, a full disk: which stage, in one line
        print(f"error: {RunState.failure(e)}", file=sys.stderr)
        sys.exit(1)
    finally:
        Stop.defer, Stop.requested = False, None
    print(f"run folder: {run_dir}")
