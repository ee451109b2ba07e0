"""Which simulation stack this Python runs, and how a run folder names the one it was made on.

The paper's stack, on Python 3.10 and 3.11: mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1, the numbers of every
committed result. The current stack, on Python 3.12 and 3.13, where those pins have no wheels: today's releases,
mujoco 4.2, numpy 2.5, gymnasium 1.4 (safety-gymnasium 1.0.0 mended for them: mends.py). requirements.txt picks the stack
by the Python's version. Another stack is other physics: runs record their packages (config.json), a checkpoint
continues only on its own stack (benchmark/checkpoint.py) and a report never mixes two (analysis/runs.py).
Within one stack the CPU can move the last digits too (docs/evaluation.md): runs record it, and runs of one stack
on different CPUs are equally valid and pooled.

Standard library only at import: tools/check_python.py runs before anything is installed."""

from __future__ import annotations

import sys
from importlib import metadata

PAPER_PYTHONS = ((3, 10), (3, 11))
CURRENT_PYTHONS = ((3, 12), (3, 13))
SUPPORTED = PAPER_PYTHONS + CURRENT_PYTHONS
WHY = "the two simulation stacks of requirements.txt have wheels for these alone"

# The packages that make a run's physics, by the names config.json records their versions under.
SIMULATION_PACKAGES = ("mujoco", "numpy", "gymnasium", "safety-gymnasium")
# The paper's stack, the one definition the code and the tests use.
PAPER_STACK = {"mujoco": "2.3.3", "numpy": "1.23.5", "gymnasium": "0.28.1", "safety-gymnasium": "1.0.0"}


def require_supported_python() -> None:
    """One line and exit code 1 on a Python this project cannot run on."""
    if sys.version_info[:2] not in SUPPORTED:
        versions = ", ".join(f"{a}.{b}" for a, b in SUPPORTED)
        sys.exit(f"error: oprl_cleanrl runs on Python {versions}, not {sys.version.split()[0]}: {WHY}")


def stack_of(packages: dict) -> str:
    """The simulation stack of a set of package versions (a run's config.json "packages"): 'mujoco 2.3.3, numpy
    1.23.5, gymnasium 0.28.1, safety-gymnasium 1.0.0' (a package it does not record reads '?')."""
    return ", ".join(f"{name} {packages.get(name, '?')}" for name in SIMULATION_PACKAGES)


def installed(name: str) -> str:
    return metadata.version(name)


def running_stack() -> str:
    """The simulation stack this process runs, in stack_of's words."""
    return stack_of({name: installed(name) for name in SIMULATION_PACKAGES})


def on_paper_stack() -> bool:
    """Is this process on the paper's stack, where the committed runs and golden numbers were made?"""
    return running_stack() == stack_of(PAPER_STACK)


def major(name: str) -> int:
    """The installed package's major version, from its metadata (mujoco reads MUJOCO_GL once, as it is imported)."""
    return int(installed(name).split(".")[0])


def on_mujoco_3() -> bool:
    """Is the installed MuJoCo 3 or later?"""
    return major("mujoco") >= 3
