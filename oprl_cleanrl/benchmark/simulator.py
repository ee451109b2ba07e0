"""Safety-Gymnasium 1.0.0, imported so that it works on Python 3.10 and 3.11, and one line on any other Python.

On 3.11 its import fails: Python 3.11 refuses a dataclass field whose default is unhashable, and the asset
dataclasses of safety-gymnasium 1.0.0 default a dozen fields (colours, sizes) to numpy arrays. While it is
imported, such a default becomes a `default_factory` that returns a copy of the same array, so each instance
starts from the same values as before; nothing else of the package is touched, and on 3.10 nothing at all.
tests/test_python_versions.py checks that runs and env numbers are the same on both."""

from __future__ import annotations

import contextlib
import dataclasses
import sys

SUPPORTED = ((3, 10), (3, 11))
WHY = (
    "safety-gymnasium 1.0.0, mujoco 2.3.3 and numpy 1.23.5 (the paper's stack) have no wheels for newer Pythons, "
    "and another MuJoCo is other physics"
)


def require_supported_python() -> None:
    """One line and exit code 1 on a Python this project cannot run on."""
    if sys.version_info[:2] not in SUPPORTED:
        versions = " or ".join(f"{a}.{b}" for a, b in SUPPORTED)
        sys.exit(f"error: oprl_cleanrl runs on Python {versions}, not {sys.version.split()[0]}: {WHY}")


@contextlib.contextmanager
def array_defaults_as_factories():
    """While active, a dataclass field whose default is a numpy array gets a default_factory copying it instead."""
    import numpy as np

    get_field = dataclasses._get_field

    def get_field_with_factories(cls, name, *args, **kwargs):
        default = getattr(cls, name, dataclasses.MISSING)
        if isinstance(default, np.ndarray):
            setattr(cls, name, dataclasses.field(default_factory=default.copy))
        return get_field(cls, name, *args, **kwargs)

    dataclasses._get_field = get_field_with_factories
    try:
        yield
    finally:
        dataclasses._get_field = get_field


def import_safety_gymnasium():
    """`import safety_gymnasium`, on Python 3.10 as it is, on 3.11 with array defaults as factories."""
    require_supported_python()
    if "safety_gymnasium" in sys.modules or sys.version_info < (3, 11):
        import safety_gymnasium
    else:
        with array_defaults_as_factories():
            import safety_gymnasium
    return safety_gymnasium
