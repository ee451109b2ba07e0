"""Safety-Gymnasium 1.0.0 imported so that it runs on the two simulation stacks, and one line on any other Python.

The paper's stack, on Python 3.10 and 3.11: mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1 (its numbers never move).
The current stack, on Python 3.12 and 3.13, where those pins have no wheels: mujoco 3.17, numpy 2.5, gymnasium 0.29.1
(the newest that safety-gymnasium 1.0.0 imports with; 1.0 removed modules it imports). requirements.txt picks the
stack by the Python's version. Another MuJoCo is other physics: runs record their packages (config.json) and the
results tool never pools two stacks in one cell (`stack_of`).

What each stack needs, done as safety_gymnasium is first imported (nothing of the installed package is edited):
- Python 3.11 and later refuse a dataclass field whose default is unhashable, and the asset dataclasses of
  safety-gymnasium 1.0.0 default a dozen fields (colours, sizes) to numpy arrays: while it is imported, such a
  default becomes a `default_factory` returning a copy of the same array (on 3.10 nothing is touched).
- MuJoCo 3 refuses three of gymnasium's velocity models (hopper.xml and walker2d.xml use global coordinates,
  swimmer.xml an option MuJoCo 3 removed): gymnasium's MuJoCo envs load the copies that tools/convert_models.py
  made from the originals (benchmark/mujoco3_models/) instead.
- MuJoCo 3 deprecates `settotalmass` (gymnasium's half_cheetah.xml) and reports it at every build of the model,
  which MuJoCo's default handler writes into MUJOCO_LOG.TXT in the working folder: MuJoCo's warnings are Python
  warnings instead (shown once, filterable).
- NumPy 2.5 no longer turns a one-element array into a Python number, and safety-gymnasium does so twice (a
  joint sensor's id, passed to `MjModel.jnt`, and `float` of a one-element sensor reading): both take the one
  element, as numpy 1 did; a call that worked before is unchanged.
tests/test_python_versions.py checks that 3.10 and 3.11 give the same numbers, tests/test_simulator.py the mends."""

from __future__ import annotations

import builtins
import contextlib
import dataclasses
import importlib
import os
import sys

PAPER_STACK = ((3, 10), (3, 11))  # mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1
CURRENT_STACK = ((3, 12), (3, 13))  # mujoco 3.17, numpy 2.5, gymnasium 0.29.1
SUPPORTED = PAPER_STACK + CURRENT_STACK
WHY = "the two simulation stacks of requirements.txt have wheels for these alone"

# The packages that make a run's physics, by the names config.json records their versions under.
SIMULATION_PACKAGES = ("mujoco", "numpy", "gymnasium", "safety-gymnasium")

CONVERTED_MODELS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mujoco3_models")
CONVERTED_MODELS = ("hopper.xml", "walker2d.xml", "swimmer.xml")  # the ones MuJoCo 3 refuses as gymnasium ships them


def require_supported_python() -> None:
    """One line and exit code 1 on a Python this project cannot run on."""
    if sys.version_info[:2] not in SUPPORTED:
        versions = ", ".join(f"{a}.{b}" for a, b in SUPPORTED)
        sys.exit(f"error: oprl_cleanrl runs on Python {versions}, not {sys.version.split()[0]}: {WHY}")


def stack_of(packages: dict) -> str:
    """The simulation stack a run was made on, from its config.json's package versions: 'mujoco 2.3.3, numpy
    1.23.5, gymnasium 0.28.1, safety-gymnasium 1.0.0' (a package it does not record reads '?')."""
    return ", ".join(f"{name} {packages.get(name, '?')}" for name in SIMULATION_PACKAGES)


def running_stack() -> str:
    """The simulation stack this process runs, in stack_of's words."""
    from importlib import metadata

    return stack_of({name: metadata.version(name) for name in SIMULATION_PACKAGES})


def on_paper_stack() -> bool:
    """Is this process on the paper's stack (MuJoCo 2.3.3), where the committed runs and golden numbers were made?"""
    from importlib import metadata

    return metadata.version("mujoco") == "2.3.3"


def on_mujoco_3() -> bool:
    """Is the installed MuJoCo 3 or later? Read from its metadata: mujoco reads MUJOCO_GL once, as it is imported."""
    from importlib import metadata

    return int(metadata.version("mujoco").split(".")[0]) >= 3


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


def one_element_as_scalar(value):
    """A one-element integer or float array as the Python number numpy 1 made of it; anything else unchanged."""
    import numpy as np

    if isinstance(value, np.ndarray) and value.size == 1 and value.ndim > 0:
        return value.reshape(()).item()
    return value


def load_converted_models() -> None:
    """gymnasium's MuJoCo envs load tools/convert_models.py's copy of a model that MuJoCo 3 refuses."""
    from gymnasium.envs.mujoco import mujoco_env

    init = mujoco_env.MujocoEnv.__init__
    if getattr(init, "loads_converted_models", False):
        return

    def init_with_converted_models(self, model_path, *args, **kwargs):
        if model_path in CONVERTED_MODELS:
            model_path = os.path.join(CONVERTED_MODELS_DIR, model_path)
        init(self, model_path, *args, **kwargs)

    init_with_converted_models.loads_converted_models = True
    mujoco_env.MujocoEnv.__init__ = init_with_converted_models


def warnings_as_python_warnings() -> None:
    """MuJoCo's warnings as Python's (once per place, filterable), not lines in ./MUJOCO_LOG.TXT."""
    import warnings

    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda text: warnings.warn(f"MuJoCo: {text}", RuntimeWarning, stacklevel=2))


def take_one_element_arrays() -> None:
    """Where safety-gymnasium hands numpy 2.5 a one-element array for a number, take its element as numpy 1 did."""
    import mujoco
    from safety_gymnasium.bases import base_agent

    jnt = mujoco.MjModel.jnt
    if getattr(jnt, "takes_one_element_arrays", False):
        return

    def jnt_of_one_element(self, key=""):  # base_agent._init_jnt_sensors: model.jnt(sensor.objid), a (1,) array
        return jnt(self, one_element_as_scalar(key))

    jnt_of_one_element.takes_one_element_arrays = True
    mujoco.MjModel.jnt = jnt_of_one_element
    # base_agent.obs_sensor: float(self.get_sensor(name)) of a (1,) reading; a module global comes before builtins
    base_agent.float = lambda value=0.0: builtins.float(one_element_as_scalar(value))


def import_safety_gymnasium():
    """`import safety_gymnasium` with what this Python's stack needs (see the module's docstring)."""
    require_supported_python()
    if "safety_gymnasium" not in sys.modules:
        with array_defaults_as_factories() if sys.version_info >= (3, 11) else contextlib.nullcontext():
            importlib.import_module("safety_gymnasium")
    if on_mujoco_3():
        load_converted_models()
        warnings_as_python_warnings()
        take_one_element_arrays()
    return sys.modules["safety_gymnasium"]
