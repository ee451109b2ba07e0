"""Threads, seeds and the device, chosen before anything random is drawn, and what the run ran on."""

from __future__ import annotations

import os
import platform
import random
import sys
import time

import numpy as np
import torch


def idle_cores(window_s: float = 0.2) -> float:
    """How many of the machine's cores sat idle over a short window (from /proc/stat)."""

    def snapshot():
        with open("/proc/stat") as f:
            jiffies = [int(x) for x in f.readline().split()[1:9]]
        return jiffies[3] + jiffies[4], sum(jiffies)  # idle + iowait, all

    try:
        idle0, total0 = snapshot()
        time.sleep(window_s)
        idle1, total1 = snapshot()
        return (os.cpu_count() or 1) * (idle1 - idle0) / max(1, total1 - total0)
    except (OSError, ValueError, IndexError):
        return float(os.cpu_count() or 1)


def evaluation_workers(args) -> int:
    """The evaluation worker processes a run starts: --eval-workers with --eval-mode async, at most one per test
    episode; none inline or without evaluation."""
    return min(args.eval_workers, args.eval_episodes) if args.eval_freq > 0 and args.eval_mode == "async" else 0


def choose_threads(args) -> int:
    """The trainer's torch threads. torch's default, one per core, collapses as soon as anything else wants a
    core (7x slower beside one busy process), so take the cores this process may use (sched_getaffinity, which
    Slurm and containers set) that are idle now, less one per evaluation worker; --threads or OMP_NUM_THREADS
    override it. Evaluation workers always use one thread. The numbers do not depend on it."""
    if args.threads > 0:
        return args.threads
    if os.environ.get("OMP_NUM_THREADS", "").isdigit() and int(os.environ["OMP_NUM_THREADS"]) > 0:
        return int(os.environ["OMP_NUM_THREADS"])
    allowed = len(os.sched_getaffinity(0))
    return max(1, min(allowed, round(idle_cores())) - evaluation_workers(args))


def setup_torch(args) -> torch.device:
    """Threads, seeds and the device, before anything random is drawn."""
    # The optimizers' fused Adam imports torch._dynamo and with it triton, whose LLVM crashes the process when it
    # loads after Mesa's (MUJOCO_GL=egl or osmesa, e.g. for --capture-video): load it first.
    import torch._dynamo  # noqa: F401

    torch.set_num_threads(choose_threads(args))
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    # --cuda is the default (as CleanRL's): where no GPU is visible the run falls back to the CPU, which its first
    # line says; a warning only where the command line itself asked for a GPU
    if args.cuda and not torch.cuda.is_available() and "--cuda" in sys.argv[1:]:
        print("warning: --cuda was given but no GPU is available; running on the CPU", file=sys.stderr)
    return torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")


def cpu_and_simd() -> dict:
    """The CPU's model name and the vector instructions numpy dispatches to on it. Both can move numbers: numpy's
    vectorised float64 loops differ in the last digit between instruction sets, and a navigation world's layout was
    written from them (docs/evaluation.md; benchmark/mends.py now gives it the C library's), so a report lists them."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__  # numpy 2
    except ImportError:
        from numpy.core._multiarray_umath import __cpu_features__

    cpu = platform.processor()
    if os.path.exists("/proc/cpuinfo"):
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    return {"cpu": cpu, "numpy_simd": sorted(name for name, found in __cpu_features__.items() if found)}


def machine(args) -> dict:
    """What the run really ran on, for config.json: --cuda falls back to the CPU where no GPU is visible."""
    gpu = args.cuda and torch.cuda.is_available()
    return {
        "device": f"cuda ({torch.cuda.get_device_name()})" if gpu else "cpu",
        "torch_threads": torch.get_num_threads(),
        "cpus": len(os.sched_getaffinity(0)),
        "platform": platform.platform(),
        **cpu_and_simd(),
    }
