"""The two simulation stacks (benchmark/simulator.py): the models converted for MuJoCo 3 are the originals' models,
and the mends for MuJoCo 3 and NumPy 2 change nothing that worked."""

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from conftest import ROOT

from benchmark import simulator

MUJOCO_3 = simulator.on_mujoco_3()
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
@pytest.mark.parametrize("name", simulator.CONVERTED_MODELS)
def test_a_converted_model_compiles_to_the_originals_numbers(name):
    """In MuJoCo 2.3.3, which reads both: every array of the compiled model is the same to the bit (bodies, geoms,
    joints, inertias, actuators, ...); swimmer's contacts are switched off by a flag instead of 'predefined'."""
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    from convert_models import original_path

    original = mujoco.MjModel.from_xml_path(original_path(name))
    converted = mujoco.MjModel.from_xml_path(os.path.join(simulator.CONVERTED_MODELS_DIR, name))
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
    assert env.env.unwrapped.fullpath.startswith(simulator.CONVERTED_MODELS_DIR)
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
    take = simulator.one_element_as_scalar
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
    assert model.jnt(np.array([0], dtype=np.int32)).name == model.jnt(0).name == model.jnt("j").name == "j"


def test_the_stack_of_a_run_names_its_simulation_packages():
    paper = {"torch": "2.14.1", "numpy": "1.23.5", "gymnasium": "0.28.1", "safety-gymnasium": "1.0.0", "mujoco": "2.3.3"}
    assert simulator.stack_of(paper) == "mujoco 2.3.3, numpy 1.23.5, gymnasium 0.28.1, safety-gymnasium 1.0.0"
    assert simulator.stack_of({**paper, "torch": "2.16.0"}) == simulator.stack_of(paper)  # torch is not physics
    assert simulator.stack_of({**paper, "mujoco": "3.17.0"}) != simulator.stack_of(paper)


@current_stack_only
def test_mujoco_3s_warnings_are_python_warnings_and_no_log_file(tmp_path, monkeypatch):
    """gymnasium's half_cheetah.xml uses settotalmass, which MuJoCo 3 deprecates at every build: a Python warning,
    and no MUJOCO_LOG.TXT in the working folder."""
    from benchmark.envs import EnvSpec, make_env

    monkeypatch.chdir(tmp_path)
    with pytest.warns(RuntimeWarning, match="MuJoCo: .*settotalmass"):
        make_env(EnvSpec("SafetyHalfCheetahVelocity-v1")).close()
    assert os.listdir(tmp_path) == []
