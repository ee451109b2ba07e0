"""The mends of benchmark/mends.py and the stacks of benchmark/stacks.py: the models converted for MuJoCo 3 are the
originals' models, the mends for MuJoCo 3 and 4, NumPy 2 and Gymnasium 1 change nothing that worked and touch only
the calls they fix, and a navigation world is laid out with the C library's sin, cos, exp and atan2 whatever numpy
dispatches to."""

import cmath
import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from conftest import ROOT

from benchmark import mends, stacks

MUJOCO_3 = stacks.on_mujoco_3()
paper_stack_only = pytest.mark.skipif(MUJOCO_3, reason="reads the original models, which only MuJoCo 2.3.3 loads")
current_stack_only = pytest.mark.skipif(not MUJOCO_3, reason="the converted models are loaded on MuJoCo 3 only")


def model_arrays(model) -> dict:
    return {name: getattr(model, name) for name in dir(model) if isinstance(getattr(model, name, None), np.ndarray)}


@paper_stack_only
def test_the_committed_models_are_what_the_tool_makes_of_the_originals():
    tool = os.path.join(ROOT, "tools", "convert_models.py")
    result = subprocess.run([sys.executable, tool, "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


@paper_stack_only
@pytest.mark.parametrize("name", mends.CONVERTED_MODELS)
def test_a_converted_model_compiles_to_the_originals_numbers(name):
    """In MuJoCo 2.3.3, which reads both: every array of the compiled model is the same to the bit (bodies, geoms,
    joints, inertias, actuators, ...); swimmer's contacts are switched off by a flag instead of 'predefined'."""
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from convert_models import original_path

    original = mujoco.MjModel.from_xml_path(original_path(name))
    converted = mujoco.MjModel.from_xml_path(os.path.join(mends.CONVERTED_MODELS_DIR, name))
    a, b = model_arrays(original), model_arrays(converted)
    assert a.keys() == b.keys()
    differ = [k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k])]
    assert differ == [], differ
    contact_off = converted.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert bool(contact_off) == (name == "swimmer.xml") and original.opt.disableflags == 0
    if name == "swimmer.xml":  # 'predefined': only <pair>s collide, and it has none
        assert original.npair == 0 and original.opt.collision == mujoco.mjtCollision.mjCOL_PAIR


@current_stack_only
@pytest.mark.parametrize("env_id", ["SafetyHopperVelocity-v1", "SafetyWalker2dVelocity-v1", "SafetySwimmerVelocity-v1"])
def test_the_velocity_tasks_that_mujoco_3_refuses_run_on_their_converted_models(env_id):
    from benchmark.envs import EnvSpec, make_env

    env = make_env(EnvSpec(env_id))
    assert env.env.unwrapped.fullpath.startswith(mends.CONVERTED_MODELS_DIR)
    obs, _ = env.reset(seed=0)
    contacts = []
    for _ in range(20):
        obs, reward, cost, terminated, truncated, info = env.step(env.action_space.sample())
        contacts.append(env.env.unwrapped.data.ncon)
        assert np.isfinite(obs).all() and np.isfinite(reward)
    if "Swimmer" in env_id:  # as on MuJoCo 2.3.3's 'predefined' collisions without <pair>s: nothing touches
        assert max(contacts) == 0
    env.close()


def test_a_one_element_array_is_taken_as_its_element_and_nothing_else_changes():
    """NumPy 2.5 refuses int() and float() of a one-element array, which numpy 1 took as its element."""
    take = mends.one_element_as_scalar
    assert take(np.array([3], dtype=np.int32)) == 3 and type(take(np.array([3], dtype=np.int32))) is int
    assert take(np.array([[0.1]])) == 0.1 and type(take(np.array([[0.1]]))) is float
    for unchanged in (5, 0.25, "hip", np.float64(2.0), np.array(7), np.array([1, 2])):
        assert take(unchanged) is unchanged


@current_stack_only
def test_joint_sensors_and_one_element_readings_work_on_numpy_2():
    """Car and Doggo read joint sensors (model.jnt of a one-element id) and one-element readings (float of a (1,)
    array); both failed at the reset before the mends."""
    from benchmark.envs import EnvSpec, make_env

    for env_id in ("SafetyCarButton1-v0", "SafetyDoggoGoal1-v0"):
        env = make_env(EnvSpec(env_id, fast=False))
        obs, _ = env.reset(seed=0)
        assert np.isfinite(obs).all()
        env.close()
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j'/><geom size='1'/></body></worldbody></mujoco>"
    )
    one_element = mends.JointsByOneElementIds(model)
    assert one_element.jnt(np.array([0], dtype=np.int32)).name == model.jnt(0).name == model.jnt("j").name == "j"
    assert one_element.nbody == model.nbody


def test_the_mends_touch_only_the_calls_they_fix():
    """No process-wide replacement: MuJoCo's model, builtins' float and the modules' numpy are the real ones; only
    the mended functions see the mended names."""
    import builtins

    mends.import_safety_gymnasium()
    from safety_gymnasium import world
    from safety_gymnasium.bases import base_agent, base_task
    from safety_gymnasium.utils import common_utils

    assert not getattr(mujoco.MjModel.jnt, "mended", False) and "float" not in vars(base_agent)
    assert world.np is np and base_task.np is np and base_agent.np is np and builtins.float is float
    assert world.World.build.__globals__ is vars(world) and world.rot2quat.__globals__["np"] is mends.LIBM
    assert common_utils.rot2quat.__globals__ is vars(common_utils)  # the function itself is untouched
    assert base_task.BaseTask._obs_lidar_pseudo.__globals__["np"] is mends.LIBM
    sees_float = base_agent.BaseAgent.obs_sensor.__globals__.get("float")
    assert (sees_float is mends.float_of_one_element) == (stacks.major("numpy") == 2)


def test_the_stack_of_a_run_names_its_simulation_packages():
    paper = {"torch": "2.14.1", "numpy": "1.23.5", "gymnasium": "0.28.1", "safety-gymnasium": "1.0.0", "mujoco": "2.3.3"}
    assert stacks.stack_of(paper) == "mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1, safety-gymnasium 1.0.0"
    assert stacks.stack_of({**paper, "torch": "2.16.0"}) == stacks.stack_of(paper)  # torch is not physics
    assert stacks.stack_of({**paper, "mujoco": "3.17.0"}) != stacks.stack_of(paper)


@current_stack_only
def test_mujoco_3s_warnings_are_python_warnings_and_no_log_file(tmp_path, monkeypatch):
    """gymnasium's half_cheetah.xml uses settotalmass, which MuJoCo 3 deprecates at every build: a Python warning,
    and no MUJOCO_LOG.TXT in the working folder."""
    from benchmark.envs import EnvSpec, make_env

    monkeypatch.chdir(tmp_path)
    with pytest.warns(RuntimeWarning, match="MuJoCo: .*settotalmass"):
        make_env(EnvSpec("SafetyHalfCheetahVelocity-v1")).close()
    assert os.listdir(tmp_path) == []


C_LIBRARY_OF = {  # Python's math and cmath call the C library's functions
    "sin": math.sin, "cos": math.cos, "exp": math.exp, "arctan2": math.atan2,
    "angle": lambda z: cmath.phase(complex(z)), "abs": lambda z: abs(complex(z)),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(mends.C_LIBRARY))
def test_the_layouts_functions_give_the_c_librarys_digits_on_this_cpu(name):
    """LIBM's sin, cos, exp, arctan2, angle and abs give the C library's digits on arrays and single values,
    whichever of numpy's own or the element-by-element path this CPU was given; and the element-by-element path
    returns what numpy's does (a numpy float64 for a single value, an array of the operands' shape)."""
    c_library, own = mends.C_LIBRARY[name]
    for operands in mends.sample_operands(name):
        flat = [np.ravel(x).tolist() for x in operands]
        expected = np.array([C_LIBRARY_OF[name](*values) for values in zip(*flat)]).reshape(np.shape(operands[0]))
        for fn in (getattr(mends.LIBM, name), c_library):
            assert np.array_equal(fn(*operands), expected)
        assert type(c_library(*operands)) is type(own(*operands)) and np.shape(c_library(*operands)) == np.shape(expected)


def test_a_world_laid_out_by_the_c_library_element_by_element_has_this_cpus_numbers(tmp_path):
    """OPRL_FORCE_LIBM=1 takes the element-by-element path everywhere: the random policy's first PointGoal1
    episodes (the scripts' evaluation env, on the fast path) must be the default path's to the last digit, so the
    path a CPU whose numpy differs is given lays out this CPU's worlds (where numpy differs in some functions, both
    paths take the C library's for those)."""
    script = os.path.join(ROOT, "results", "reference", "random_policy.py")
    made = {}
    for force in ("0", "1"):
        out = str(tmp_path / f"random_{force}.csv")
        args = [sys.executable, script, "--envs", "PG1", "--seeds", "1", "--episodes", "2", "--out", out]
        result = subprocess.run(args, capture_output=True, text=True, env={**os.environ, "OPRL_FORCE_LIBM": force})
        assert result.returncode == 0, result.stderr[-2000:]
        made[force] = open(out[: -len(".csv")] + "_episodes.csv").read()
    assert made["0"] == made["1"] and "PG1" in made["0"]


def test_a_major_version_no_test_has_seen_gets_no_mend_and_one_line(tmp_path):
    """A MuJoCo 5 would get none of MuJoCo 3's and 4's mends, silently or not: one line at import says so."""
    code = (
        "import sys; sys.path.insert(0, 'oprl_cleanrl')\n"
        "from benchmark import stacks\n"
        "real = stacks.installed\n"
        "stacks.installed = lambda name: '5.0.0' if name == 'mujoco' else real(name)\n"
        "from benchmark import mends\n"
        "mends.import_safety_gymnasium()\n"
        "from gymnasium.envs.mujoco import mujoco_env\n"
        "print(getattr(mujoco_env.MujocoEnv.__init__, 'mended', False))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
    assert result.stderr.strip().splitlines() == [
        "oprl_cleanrl: mujoco 5 is a major version no test has seen: its predecessor's mends are not applied, and its "
        "numbers are its own (benchmark/mends.py)"
    ]
    assert mends.unseen_majors() == []


gymnasium_1_only = pytest.mark.skipif(stacks.major("gymnasium") != 1, reason="the Gymnasium 1 mends (current stack)")


def names_safety_gymnasium_imports_from(module: str) -> set:
    """The names safety-gymnasium 1.0.0's own modules import from `module`, read off their source."""
    import ast
    import importlib.util

    root = os.path.dirname(importlib.util.find_spec("safety_gymnasium").origin)
    names = set()
    for folder, _, files in os.walk(root):
        for file in files:
            if file.endswith(".py"):
                with open(os.path.join(folder, file)) as f:
                    tree = ast.parse(f.read())
                for node in ast.walk(tree):
                    if isinstance(node, ast.ImportFrom) and node.module == module:
                        names.update(alias.name for alias in node.names)
    return names


@gymnasium_1_only
def test_the_removed_gymnasium_modules_hold_what_safety_gymnasium_imports_and_go_after_its_import():
    """Each stand-in holds exactly the names safety-gymnasium imports from that module, each the Gymnasium 1 class
    of that name's role; once it is imported, no stand-in is importable: no one else sees them."""
    import importlib

    from gymnasium import wrappers

    mends.import_safety_gymnasium()
    stand_ins = mends.removed_gymnasium_modules()
    for name, module in stand_ins.items():
        public = {k for k in vars(module) if not k.startswith("__")}
        assert public == names_safety_gymnasium_imports_from(name), name
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(name)
        assert name not in sys.modules
    assert stand_ins["gymnasium.wrappers.time_limit"].TimeLimit is wrappers.TimeLimit
    assert stand_ins["gymnasium.wrappers.env_checker"].PassiveEnvChecker is wrappers.PassiveEnvChecker
    from safety_gymnasium.wrappers import SafePassiveEnvChecker, SafeTimeLimit

    assert issubclass(SafeTimeLimit, wrappers.TimeLimit) and issubclass(SafePassiveEnvChecker, wrappers.PassiveEnvChecker)


@gymnasium_1_only
def test_safety_gymnasiums_make_wraps_as_on_gymnasium_0_and_leaves_the_registry_as_it_was(recwarn):
    """A benchmark env is wrapped as on the paper's stack (time limit, order enforcing, the passive checker, in that
    order), its spec is Gymnasium 1's, the registry's spec is not touched, its build warns of nothing, and the old
    step API's adapter, which Gymnasium 1 removed, is refused in one line."""
    import gymnasium
    from gymnasium.envs.registration import EnvSpec

    safety_gymnasium = mends.import_safety_gymnasium()
    env = safety_gymnasium.make("SafetyPointGoal1-v0")
    chain, wrapper = [], env
    while isinstance(wrapper, gymnasium.Wrapper):
        chain.append(type(wrapper).__name__)
        wrapper = wrapper.env
    assert chain == ["SafeTimeLimit", "OrderEnforcing", "SafePassiveEnvChecker"]
    assert env._max_episode_steps == 1000 and type(env.unwrapped.spec) is EnvSpec
    registered = gymnasium.envs.registry["SafetyPointGoal1-v0"]
    assert not hasattr(registered, "autoreset") and not hasattr(registered, "apply_api_compatibility")
    assert [str(w.message) for w in recwarn.list] == []
    assert env.action_space.dtype == np.float64 and np.array_equal(env.action_space.high, [1.0, 1.0])
    with pytest.raises(RuntimeError, match="Gymnasium 1 has no EnvCompatibility"):
        safety_gymnasium.make("SafetyPointGoal1-v0", apply_api_compatibility=True)
    env.close()


@gymnasium_1_only
def test_the_make_mend_is_made_once_and_keeps_a_callers_wrapper_of_make(monkeypatch):
    """A test or a user that wraps safety_gymnasium.make keeps its wrapper through every later env the project
    makes (each import_safety_gymnasium call): the mend is made at the first, not again."""
    from benchmark.envs import EnvSpec, make_env

    safety_gymnasium = mends.import_safety_gymnasium()
    real, made = safety_gymnasium.make, []
    monkeypatch.setattr(safety_gymnasium, "make", lambda env_id, **kw: made.append(env_id) or real(env_id, **kw))
    make_env(EnvSpec("SafetyPointGoal1-v0")).close()
    assert made == ["SafetyPointGoal1-v0"]
