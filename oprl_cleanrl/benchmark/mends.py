"""Safety-Gymnasium 1.0.0 imported so that it runs on both simulation stacks (benchmark/stacks.py) and lays its
worlds out the same on every CPU. Nothing of the installed package is edited; each mend is made as safety_gymnasium
is first imported, at the call it fixes, and only on the versions that need it:

- Python 3.11 and later refuse a dataclass field whose default is unhashable, and the asset dataclasses of
  safety-gymnasium 1.0.0 default a dozen fields (colours, sizes) to numpy arrays: while it is imported, such a
  default becomes a `default_factory` returning a copy of the same array (on 3.10 nothing is touched).
- MuJoCo 3 refuses three of gymnasium 0.28's velocity models (hopper.xml and walker2d.xml use global coordinates,
  swimmer.xml an option MuJoCo 3 removed), and Gymnasium 1 ships other models under those names (Hopper-v5's and
  Walker2d-v5's, a swimmer with contacts off by contype): on MuJoCo 3 and 4 gymnasium's MuJoCo envs load the
  copies that tools/convert_models.py made from 0.28's originals (benchmark/mujoco3_models/) instead. MuJoCo 3
  and 4 also deprecate `settotalmass` (gymnasium's half_cheetah.xml) at every build of the model, which their
  default handler writes into MUJOCO_LOG.TXT in the working folder: MuJoCo's warnings are Python warnings instead
  (shown once, filterable).
- NumPy 2.5 no longer turns a one-element array into a Python number, and safety-gymnasium does so twice:
  `BaseAgent._init_jnt_sensors` passes a joint sensor's (1,) id to `model.jnt`, and `BaseAgent.obs_sensor` takes
  `float` of a (1,) reading. During the first call the model it reads takes the one element; the second sees a
  `float` that does the same. Nothing else in the process sees either.
- Gymnasium 1.0 removed five modules that safety-gymnasium imports (gymnasium.wrappers.compatibility, autoreset,
  env_checker, normalize, time_limit; their classes live on in gymnasium.wrappers): while safety_gymnasium is
  imported, each is a stand-in holding the names it takes from it and nothing more, and none is importable after.
  1.0 also removed two EnvSpec fields (autoreset, apply_api_compatibility) that safety_gymnasium.make reads and
  passes: make alone sees an EnvSpec that takes them at False (their only value in 1.x) and a copy of the
  registered spec that reads them so. And NumPy 2's cast of float64's limits to float32 in Gymnasium 1's Box
  check warns of an overflow at every navigation env's build: BaseAgent._build_action_space runs with overflow
  ignored (the space is the same).
- The CPU: numpy's float64 sin, cos, exp, arctan2 and complex absolute value have vector loops on some
  instruction sets (numpy 1.23 on AVX-512: SVML) whose last digit differs from the C library's, and
  safety-gymnasium writes a world's rotations (rot2quat) into its XML, its lidars and sensors and its gremlins'
  paths with them, so the same seed laid out other worlds on other CPUs. The functions that do so (the rot2quat
  World.build calls, both lidars, obs_sensor, Gremlins.move) and the fast path (benchmark/fastenv.py) compute them
  through `LIBM`:
  numpy's own where an import-time check finds them equal to the C library's on this CPU (so nothing moves where
  numpy already calls it), else the C library's, element by element.

A MuJoCo, NumPy or Gymnasium major version that no test has seen gets none of its predecessor's mends and one line at import.
tests/test_mends.py checks the mends, tests/test_python_versions.py that 3.10 and 3.11 give the same numbers."""

from __future__ import annotations

import builtins
import cmath
import contextlib
import copy
import dataclasses
import importlib
import math
import os
import sys
import types

from benchmark.stacks import major, require_supported_python

require_supported_python()  # before numpy: on another Python it may not even be installed; one line instead

import numpy as np  # noqa: E402

# the majors the suite has run on; another is named at import
SEEN_MAJORS = {"mujoco": (2, 3, 4), "numpy": (1, 2), "gymnasium": (0, 1)}

CONVERTED_MODELS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mujoco3_models")
CONVERTED_MODELS = ("hopper.xml", "walker2d.xml", "swimmer.xml")  # the ones MuJoCo 3 refuses as gymnasium ships them


# ---- the C library's transcendental functions, whatever numpy dispatches to ----


def elementwise(scalar_fn, name: str):
    """A numpy-like function computed by `scalar_fn` (the C library's, through math) for every element."""

    def fn(*operands):
        arrays = np.broadcast_arrays(*(np.asarray(x) for x in operands))
        flat = [a.ravel() for a in arrays]
        out = np.array([scalar_fn(*values) for values in zip(*(f.tolist() for f in flat))], dtype=np.float64)
        out = out.reshape(arrays[0].shape)
        return out[()] if out.ndim == 0 else out  # a scalar in, a numpy float64 out, as numpy's

    fn.__name__ = f"libm_{name}"
    return fn


def complex_abs(z):
    """|z| of complex values by the C library's hypot (Python's abs of a complex calls it); else numpy's abs."""
    if np.iscomplexobj(z):
        return elementwise(lambda v: abs(complex(v)), "abs")(z)
    return np.abs(z)


def complex_angle(z, deg=False):
    """np.angle with the C library's atan2 (cmath.phase calls it)."""
    assert not deg
    return elementwise(lambda v: cmath.phase(complex(v)), "angle")(z)


C_LIBRARY = {  # name in numpy -> (the C library's version, numpy's own)
    "sin": (elementwise(math.sin, "sin"), np.sin),
    "cos": (elementwise(math.cos, "cos"), np.cos),
    "exp": (elementwise(math.exp, "exp"), np.exp),
    "arctan2": (elementwise(math.atan2, "arctan2"), np.arctan2),
    "angle": (complex_angle, np.angle),
    "abs": (complex_abs, np.abs),
}


def sample_operands(name: str):
    """Arrays (contiguous, as the vector loops take them) and single values the check compares numpy on."""
    rng = np.random.default_rng(0)
    if name in ("angle", "abs"):
        z = rng.uniform(-4, 4, 4096) + 1j * rng.uniform(-4, 4, 4096)
        return [(z,), (z[7],), (z[:3],)]
    if name == "arctan2":
        y, x = rng.uniform(-4, 4, 4096), rng.uniform(-4, 4, 4096)
        return [(y, x), (y[7], x[7]), (y[:3], x[:3])]
    x = rng.uniform(-12, 2, 4096) if name == "exp" else rng.uniform(-8, 8, 4096)
    return [(x,), (x[7],), (x[:3],)]


def numpy_is_the_c_library(name: str) -> bool:
    """Does numpy's function give the C library's digits on this CPU (a sample of 4,096 values, arrays and singles)?"""
    libm, own = C_LIBRARY[name]
    return all(np.array_equal(own(*ops), libm(*ops)) for ops in sample_operands(name))


def make_libm() -> types.ModuleType:
    """numpy, with sin, cos, exp, arctan2, angle and abs the C library's; each is numpy's own where numpy already
    gives the C library's digits on this CPU (OPRL_FORCE_LIBM=1 takes the element-by-element path regardless)."""
    libm = types.ModuleType("numpy_as_the_c_library")
    libm.__dict__.update(vars(np))
    force = os.environ.get("OPRL_FORCE_LIBM") == "1"
    libm.differs = []  # the functions numpy computes otherwise on this CPU
    for name, (c_library, own) in C_LIBRARY.items():
        same = not force and numpy_is_the_c_library(name)
        setattr(libm, name, own if same else c_library)
        if not same:
            libm.differs.append(name)
    return libm


LIBM = make_libm()


def with_globals(function, **names):
    """A copy of `function` that sees `names` instead of its module's globals of those names (nothing else does)."""
    if getattr(function, "mended", False):
        return function
    copy = types.FunctionType(
        function.__code__, {**function.__globals__, **names}, function.__name__, function.__defaults__, function.__closure__
    )
    copy.__kwdefaults__, copy.__qualname__, copy.__doc__ = function.__kwdefaults__, function.__qualname__, function.__doc__
    copy.__dict__.update(function.__dict__, mended=True)
    return copy


def lay_out_by_the_c_library() -> None:
    """The world's layout (the rot2quat that World.build calls: every object's rotation, written into the XML),
    both lidars, obs_sensor's angle components and Gremlins.move compute their sin, cos, exp and atan2 through
    LIBM. World.build itself is left as it is (benchmark/envs.py gives its module a skybox-free `mujoco`): only the
    world module's name for rot2quat is the mended copy; the tracking camera it places (rendering only, no physics)
    keeps numpy's functions."""
    from safety_gymnasium import world
    from safety_gymnasium.assets.mocaps import gremlins
    from safety_gymnasium.bases import base_agent, base_task
    from safety_gymnasium.utils import common_utils, task_utils

    world.rot2quat = with_globals(common_utils.rot2quat, np=LIBM)
    theta2vec = with_globals(task_utils.theta2vec, np=LIBM)
    task = base_task.BaseTask
    task._obs_lidar_natural = with_globals(task._obs_lidar_natural, np=LIBM, theta2vec=theta2vec)
    task._obs_lidar_pseudo = with_globals(task._obs_lidar_pseudo, np=LIBM)
    gremlins.Gremlins.move = with_globals(gremlins.Gremlins.move, np=LIBM)
    agent = base_agent.BaseAgent
    numpy_2 = {"float": float_of_one_element} if major("numpy") == 2 else {}
    agent.obs_sensor = with_globals(agent.obs_sensor, np=LIBM, **numpy_2)


# ---- NumPy 2: one-element arrays taken as their element, at the two calls that pass them ----


def one_element_as_scalar(value):
    """A one-element integer or float array as the Python number numpy 1 made of it; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.size == 1 and value.ndim > 0:
        return value.reshape(()).item()
    return value


def float_of_one_element(value=0.0):
    """float() as numpy 1 took it: a one-element array is its element."""
    return builtins.float(one_element_as_scalar(value))


class JointsByOneElementIds:
    """A MuJoCo model whose `jnt` takes a one-element id array as its element; everything else is the model's."""

    def __init__(self, model):
        self._model = model

    def jnt(self, key=""):
        return self._model.jnt(one_element_as_scalar(key))

    def __getattr__(self, name):
        return getattr(self._model, name)


def joint_ids_of_one_element() -> None:
    """BaseAgent._init_jnt_sensors reads model.jnt(sensor.objid), a (1,) array: during that call alone, its engine's
    model takes the element."""
    from safety_gymnasium.bases import base_agent

    init = base_agent.BaseAgent._init_jnt_sensors
    if getattr(init, "mended", False):
        return

    def init_jnt_sensors(self):
        model = self.engine.model
        self.engine.model = JointsByOneElementIds(model)
        try:
            return init(self)
        finally:
            self.engine.model = model

    init_jnt_sensors.mended = True
    base_agent.BaseAgent._init_jnt_sensors = init_jnt_sensors


# ---- Python 3.11: numpy arrays as dataclass defaults ----


@contextlib.contextmanager
def array_defaults_as_factories():
    """While active, a dataclass field whose default is a numpy array gets a default_factory copying it instead."""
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


# ---- MuJoCo 3: three converted models, warnings as Python's ----


def load_converted_models() -> None:
    """gymnasium's MuJoCo envs load tools/convert_models.py's copy of a model that MuJoCo 3 refuses."""
    from gymnasium.envs.mujoco import mujoco_env

    init = mujoco_env.MujocoEnv.__init__
    if getattr(init, "mended", False):
        return

    def init_with_converted_models(self, model_path, *args, **kwargs):
        if model_path in CONVERTED_MODELS:
            model_path = os.path.join(CONVERTED_MODELS_DIR, model_path)
        init(self, model_path, *args, **kwargs)

    init_with_converted_models.mended = True
    mujoco_env.MujocoEnv.__init__ = init_with_converted_models


def warnings_as_python_warnings() -> None:
    """MuJoCo's warnings as Python's (once per place, filterable), not lines in ./MUJOCO_LOG.TXT."""
    import warnings

    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda text: warnings.warn(f"MuJoCo: {text}", RuntimeWarning, stacklevel=2))


# ---- Gymnasium 1: what safety-gymnasium takes from the modules and fields that Gymnasium 1.0 removed ----


class EnvCompatibilityRemoved:
    """What safety-gymnasium's make wraps an env of the old step API in, which Gymnasium 1.0 removed: no benchmark
    env has that API (none registers apply_api_compatibility), so it is never built; a caller who asks is told."""

    def __init__(self, *args, **kwargs):
        raise RuntimeError("Gymnasium 1 has no EnvCompatibility (the old step API's adapter): apply_api_compatibility")


def removed_gymnasium_modules() -> dict:
    """Each module of Gymnasium 0.x that safety-gymnasium 1.0.0 imports and Gymnasium 1.0 removed (moved into
    gymnasium.wrappers), with the names it imports from it and nothing more."""
    from gymnasium import wrappers
    from gymnasium.wrappers.utils import RunningMeanStd

    names = {
        "compatibility": {"EnvCompatibility": EnvCompatibilityRemoved},
        "autoreset": {"AutoResetWrapper": wrappers.Autoreset},
        "env_checker": {"PassiveEnvChecker": wrappers.PassiveEnvChecker},
        "normalize": {
            "NormalizeObservation": wrappers.NormalizeObservation,
            "NormalizeReward": wrappers.NormalizeReward,
            "RunningMeanStd": RunningMeanStd,
        },
        "time_limit": {"TimeLimit": wrappers.TimeLimit},
    }
    modules = {}
    for name, contents in names.items():
        module = types.ModuleType(f"gymnasium.wrappers.{name}", "stand-in for safety-gymnasium's import (mends.py)")
        module.__dict__.update(contents)
        modules[module.__name__] = module
    return modules


@contextlib.contextmanager
def removed_gymnasium_modules_importable():
    """While active, safety-gymnasium's imports of the removed modules find their stand-ins; afterwards no one does
    (its modules keep the names they took)."""
    stand_ins = removed_gymnasium_modules()
    assert not any(name in sys.modules for name in stand_ins)
    sys.modules.update(stand_ins)
    try:
        yield
    finally:
        for name in stand_ins:
            sys.modules.pop(name, None)


class GymnasiumEnvSpecAsOf0:
    """gymnasium's EnvSpec as safety-gymnasium's make uses it: an instance check, and a constructor that takes the
    two fields Gymnasium 1.0 removed (autoreset, apply_api_compatibility) at False, their only value in 1.x."""

    class Meta(type):
        def __instancecheck__(cls, obj):
            from gymnasium.envs.registration import EnvSpec

            return isinstance(obj, EnvSpec)

    class EnvSpec(metaclass=Meta):
        def __new__(cls, *, autoreset=False, apply_api_compatibility=False, **fields):
            from gymnasium.envs.registration import EnvSpec

            assert not autoreset and not apply_api_compatibility, "removed in Gymnasium 1.0"
            return EnvSpec(**fields)


def spec_with_removed_fields(env_id):
    """The registered spec (gymnasium's _find_spec), copied, reading False for the two fields Gymnasium 1.0
    removed, as make reads them; the registry's own spec is unchanged."""
    from gymnasium.envs.registration import _find_spec

    spec = copy.copy(_find_spec(env_id))
    spec.autoreset = spec.apply_api_compatibility = False
    return spec


def action_space_without_overflow_warning() -> None:
    """BaseAgent._build_action_space makes a float64 Box of float32 bounds, whose check in Gymnasium 1 compares
    them with float64's limits, cast to float32 under NumPy 2 (an overflow warning at every navigation env's
    build): that call alone runs with overflow ignored; the space is the same."""
    from safety_gymnasium.bases import base_agent

    build = base_agent.BaseAgent._build_action_space
    if getattr(build, "mended", False):
        return

    def build_action_space(self):
        with np.errstate(over="ignore"):
            return build(self)

    build_action_space.mended = True
    base_agent.BaseAgent._build_action_space = build_action_space


def make_with_gymnasium_1() -> None:
    """safety_gymnasium.make (safety_gymnasium.utils.registration.make) sees GymnasiumEnvSpecAsOf0's EnvSpec and
    spec_with_removed_fields as its _find_spec; nothing else does. Once: a later call leaves whatever
    safety_gymnasium.make is then (a caller's wrapper of it) as it is."""
    import safety_gymnasium
    from safety_gymnasium.utils import registration

    if getattr(registration.make, "mended", False):
        return
    mended = with_globals(registration.make, EnvSpec=GymnasiumEnvSpecAsOf0.EnvSpec, _find_spec=spec_with_removed_fields)
    registration.make = safety_gymnasium.make = mended


def unseen_majors() -> list:
    """'mujoco 4' for each simulation package whose installed major version no test has run on."""
    return [f"{name} {major(name)}" for name, seen in SEEN_MAJORS.items() if major(name) not in seen]


def import_safety_gymnasium():
    """`import safety_gymnasium` with what this Python's stack needs (see the module's docstring); each mend once."""
    require_supported_python()
    if "safety_gymnasium" not in sys.modules:
        with contextlib.ExitStack() as mends:
            if sys.version_info >= (3, 11):
                mends.enter_context(array_defaults_as_factories())
            if major("gymnasium") == 1:
                mends.enter_context(removed_gymnasium_modules_importable())
            importlib.import_module("safety_gymnasium")
        unseen = unseen_majors()
        if unseen:
            print(
                f"oprl_cleanrl: {' and '.join(unseen)} is a major version no test has seen: its predecessor's mends "
                "are not applied, and its numbers are its own (benchmark/mends.py)",
                file=sys.stderr,
            )
    if major("gymnasium") == 1:
        make_with_gymnasium_1()
        if major("numpy") == 2:
            action_space_without_overflow_warning()
    if major("mujoco") in (3, 4):
        load_converted_models()
        warnings_as_python_warnings()
    if major("numpy") == 2:
        joint_ids_of_one_element()
    lay_out_by_the_c_library()
    return sys.modules["safety_gymnasium"]
