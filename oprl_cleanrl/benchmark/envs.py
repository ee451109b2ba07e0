"""The 30 benchmark environments: their ids (full, without version, the paper's codes), action repeat, and
Safety-Gymnasium's world compiled without its skybox."""

from __future__ import annotations

import difflib
import re
import types
from dataclasses import dataclass

import numpy as np

from benchmark.catalog import ENVS
from benchmark.faults import ArgumentError

PAPER_CODES = {code: full for code, full, _family in ENVS}  # the 30 benchmark environments (benchmark/catalog.py)


def resolve_env_id(name: str, option: str = "--env-id") -> str:
    """Map a full id, an id without version or a paper code to the full Safety-Gymnasium id; an unknown name is an
    ArgumentError naming `option`, the flag it came from."""
    aliases = {}
    for code, full in PAPER_CODES.items():
        aliases.update({full.lower(): full, full.rsplit("-", 1)[0].lower(): full, code.lower(): full})
    if name.lower() in aliases:
        return aliases[name.lower()]
    closest = difflib.get_close_matches(name.lower(), list(aliases), n=3, cutoff=0.5)
    hint = ", ".join(dict.fromkeys(aliases[c] for c in closest)) or ", ".join(list(PAPER_CODES.values())[:3]) + ", ..."
    raise ArgumentError(f"{option} {name!r} is not one of the 30 benchmark environments; closest: {hint}")


def random_streams(env) -> dict:
    """The env's own random generators, by name: gymnasium's (velocity tasks draw their initial state from it)
    and the navigation task's layout generator (layouts, goals, initial placements)."""
    unwrapped, streams = env.unwrapped, {}
    if unwrapped._np_random is not None:  # (the np_random property would seed a fresh one)
        streams["np_random"] = unwrapped._np_random
    task = getattr(unwrapped, "task", None)
    if task is not None:
        streams["layout"] = task.random_generator.random_generator
    return streams


def stream_state(stream):
    return stream.bit_generator.state if isinstance(stream, np.random.Generator) else stream.get_state()


def set_stream_state(stream, state) -> None:
    if isinstance(stream, np.random.Generator):
        stream.bit_generator.state = state
    else:
        stream.set_state(state)


class ActionRepeat:
    """Apply each action `repeat` times; rewards and costs are summed, every env step counts.

    It also remembers how the current episode came about, for checkpoints: the seed of its reset (or the state
    of the env's random generators just before it) and the actions since. Safety-Gymnasium's envs do not
    pickle, and their state is more than MuJoCo's arrays (layout, goal, button timers, gremlin phases, last
    distances, the solver's warm start); replaying the episode from its reset rebuilds all of it exactly, since
    a reset from the same generator state and the same actions give the same numbers bit for bit."""

    def __init__(self, env, repeat: int):
        self.env, self.repeat = env, repeat
        self.action_space, self.observation_space = env.action_space, env.observation_space
        self.episode = {"seed": None, "streams": None, "actions": []}

    def reset(self, seed=None):
        streams = None if seed is not None else {k: stream_state(s) for k, s in random_streams(self.env).items()}
        self.episode = {"seed": seed, "streams": streams, "actions": []}
        return self.env.reset(seed=seed)

    def step(self, action):
        self.episode["actions"].append(np.array(action, copy=True))
        reward = cost = 0.0
        for n in range(1, self.repeat + 1):  # noqa: B007 (n is read after the loop)
            obs, r, c, terminated, truncated, info = self.env.step(action)
            reward, cost = reward + float(r), cost + float(c)
            if terminated or truncated:
                break
        info["env_steps"] = n
        return obs, reward, cost, terminated, truncated, info

    def state_dict(self) -> dict:
        """How the current episode came about: its reset and its actions (at most one episode's worth)."""
        return {"seed": self.episode["seed"], "streams": self.episode["streams"], "actions": list(self.episode["actions"])}

    def load_state_dict(self, state: dict):
        """Bring the env to where the saved one was, mid-episode: the same reset, then the same actions again.
        Returns the observation it is at."""
        if state["seed"] is None:
            self.env.reset()  # the env's generators exist from a first reset on
            streams = random_streams(self.env)
            for name, saved in state["streams"].items():
                set_stream_state(streams[name], saved)
        obs, _ = self.reset(seed=state["seed"])
        if state["seed"] is None:  # reset() recorded the states it found, which are now the saved ones
            self.episode["streams"] = state["streams"]
        for action in state["actions"]:
            obs, *_ = self.step(action)
        return obs

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()


class MujocoWithoutSkybox:
    """The `mujoco` module as Safety-Gymnasium's world builder sees it, minus the skybox texture.

    A navigation env recompiles its world from XML at every reset, and 1.2 of the 1.25 s go into decoding
    the six HD star-field PNGs of the skybox (190 MB of texels). Nothing observed depends on them: the
    observations are lidar and body sensors. Compiling without the skybox cuts a reset from about 1.25 s to
    15 ms; tests/test_package.py checks that trajectories stay identical. Videos (record_video) keep it."""

    SKYBOX = re.compile(r'<texture[^>]*type="skybox"[^>]*?(?:/>|>\s*</texture>)')
    keep_skybox = False  # set while record_video builds its rendering env

    def __init__(self, mujoco):
        self.mujoco = mujoco

        def compile_xml(xml, *args, **kwargs):
            xml = xml if MujocoWithoutSkybox.keep_skybox else self.SKYBOX.sub("", xml)
            return mujoco.MjModel.from_xml_string(xml, *args, **kwargs)

        self.MjModel = types.SimpleNamespace(from_xml_string=compile_xml)

    def __getattr__(self, name):
        return getattr(self.mujoco, name)


FIRST_BUILD_CLASSES = {}  # a navigation task's class -> its subclass whose first build ends as every later one


def forward_after_first_build(task) -> None:
    """Make a navigation task's first reset build its world as every later reset does.

    Safety-Gymnasium 1.0.0 builds the world of a first reset in a fresh MjData with one mj_forward
    (Underlying._build: World(...), reset, build), and every later world in a fresh MjData with two
    (World.rebuild: build, then mj_forward again). mj_forward stores its accelerations as the constraint
    solver's warm start (qacc_warmstart), which the next mj_forward starts from, so where a contact is active
    at the reset the first episode starts 1e-19 to 2e-15 away from every later episode of the same seed, and
    contacts grow that to visible numbers (10 of the 30 envs: PointPush1, CarButton1, ...). The second
    mj_forward, once, on the first world makes every reset the later kind: each builds a new model and MjData,
    so nothing else of an earlier episode reaches the next (tests/test_same_numbers.py and
    tools/check_resets.py check all 30 envs). Where no contact is active at the reset (the other 20), the
    second mj_forward finds the solution the first did and changes no number."""
    import mujoco

    base = type(task)
    if base not in FIRST_BUILD_CLASSES:

        def _build(self):
            first = self.world is None
            base._build(self)
            if first:
                mujoco.mj_forward(self.model, self.data)  # as World.rebuild does after build

        methods = {"_build": _build, "__module__": base.__module__}
        if "safety_gymnasium_class" in base.__dict__:  # the fast path's class: still the fast path's (fastenv.py)
            methods["safety_gymnasium_class"] = base.__dict__["safety_gymnasium_class"]
        FIRST_BUILD_CLASSES[base] = type(base.__name__, (base,), methods)
    task.__class__ = FIRST_BUILD_CLASSES[base]


@dataclass(frozen=True)
class EnvSpec:
    """Which env a run trains and is tested on, as one picklable value: the evaluation workers, the videos and
    --load-model rebuild the env from it (make_env)."""

    env_id: str
    action_repeat: int = 1
    fast: bool = True  # navigation tasks: benchmark/fastenv.py's Python path around the physics (the same numbers)

    @classmethod
    def of(cls, args) -> EnvSpec:
        return cls(args.env_id, args.action_repeat, args.fast_env)


def make_env(spec: EnvSpec, render_mode: str | None = None) -> ActionRepeat:
    """The benchmark's env: Safety-Gymnasium's, compiled without the skybox, with the fast Python path around
    its physics (benchmark/fastenv.py: the same numbers) unless `spec.fast` is False, and each action repeated."""
    from benchmark.mends import import_safety_gymnasium

    import_safety_gymnasium()  # here, so that `import sac` stays light for tests
    import safety_gymnasium
    import safety_gymnasium.world

    from benchmark.fastenv import speed_up

    if isinstance(safety_gymnasium.world.mujoco, types.ModuleType):  # not yet wrapped (by any script)
        safety_gymnasium.world.mujoco = MujocoWithoutSkybox(safety_gymnasium.world.mujoco)
    options = {"render_mode": render_mode}
    if render_mode and "Velocity" not in spec.env_id:  # navigation: the camera that follows the robot from above
        options["camera_name"] = "track"
    env = safety_gymnasium.make(spec.env_id, **options)
    if spec.fast:
        speed_up(env.unwrapped)
    if hasattr(env.unwrapped, "task"):  # navigation; velocity tasks have no first-reset path of their own
        forward_after_first_build(env.unwrapped.task)  # after speed_up, which declines a task subclassed before
    return ActionRepeat(env, spec.action_repeat)
