"""Faults and signals: a bad value refused in one line, the one-line message of a failed stage (its traceback in
error.log), SIGTERM handled as Ctrl-C, a writer thread's failed write reported once."""

from __future__ import annotations

import os
import signal
import sys
import threading
import traceback


class ArgumentError(ValueError):
    """A bad command-line value; reported as one line before any work starts."""


def require_common_algorithm_fields(args) -> None:
    """The fields every script declares with its own default: the discount, the (mini)batch, the networks."""
    require(args, "gamma", 0.0 <= args.gamma <= 1.0, "in [0, 1]")
    require(args, "batch_size", args.batch_size >= 1, "an integer >= 1")
    for name in ("actor_hidden_sizes", "critic_hidden_sizes"):
        require(args, name, bool(getattr(args, name)) and min(getattr(args, name)) >= 1, "one or more positive integers")


def require(args, name: str, ok: bool, allowed: str) -> None:
    """Refuse a field's value with one line that names the flag, the value and what is allowed."""
    if not ok:
        raise ArgumentError(f"--{name.replace('_', '-')} must be {allowed}, got {getattr(args, name)!r}")


def require_memory(n_bytes: int, flag: str, value) -> None:
    """Refuse an allocation larger than the memory this machine has available, before making it."""
    try:
        with open("/proc/meminfo") as f:
            available = 1024 * next(int(line.split()[1]) for line in f if line.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError):
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if n_bytes > available:
        raise ArgumentError(
            f"{flag} {value} needs {n_bytes / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB of memory available"
        )


class RunState:
    """What a failure message names: the stage the run is in, its run folder and its last checkpoint's step, set
    as the run goes."""

    stage, dir, checkpoint_step = "setting up", None, None

    @classmethod
    def failure(cls, error: BaseException) -> str:
        """One line for the user; the full traceback goes to error.log in the run folder where it can."""
        lines = str(error).strip().splitlines()
        text = f"{cls.stage} failed: {lines[0] if lines else type(error).__name__}"
        if cls.dir:
            details = getattr(error, "details", None) or "".join(
                traceback.format_exception(type(error), error, error.__traceback__)
            )
            try:
                with open(os.path.join(cls.dir, "error.log"), "w") as f:
                    f.write(details)
                text += f" (run folder {cls.dir}, incomplete; rows written so far are intact; traceback in error.log)"
            except OSError:
                text += f" (run folder {cls.dir}, incomplete; rows written so far are intact)"
        return text


class Terminated(KeyboardInterrupt):
    """SIGTERM, what Slurm sends at a time limit or on scancel: stops the run as Ctrl-C does."""


class Stop:
    """A stop asked for by Ctrl-C or SIGTERM. While the training loop has a checkpoint to write (`defer`), the
    signal is kept in `requested` and the loop stops at the end of the step in progress, after writing one; a
    second signal, or one at any other time, stops the run at once."""

    defer, requested = False, None


def on_stop_signal(signum, frame):
    stop = Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
    if Stop.defer and Stop.requested is None:
        Stop.requested = stop
        name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
        print(f"{name}: writing a checkpoint at the end of this step, then stopping (again: stop now)", file=sys.stderr)
        return
    raise stop


def quiet_thread_oserror(hook_args):
    """TensorBoard's writer thread re-raises a failed write (a full disk) in the main thread, which reports it
    in one line: keep the thread from printing its own traceback as well."""
    if not issubclass(hook_args.exc_type, OSError):
        threading.__excepthook__(hook_args)
