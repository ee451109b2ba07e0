"""Safety-Gymnasium's navigation tasks with the Python around the physics made fast, and the same numbers.

A navigation step of Safety-Gymnasium 1.0.0 spends most of its time in Python, not in MuJoCo: gremlins are
moved with `np.r_` and a named-body lookup at every one of the 10 physics substeps, every position is read
through MuJoCo's named accessors, contact costs look up both geoms' names for every contact, the pseudo-lidar
loops over objects in Python, every observation is checked against its space one Box at a time and then
flattened key by key, and a reset checks each candidate placement against the layout one object at a time.
`speed_up(env)` gives that one env's task, agent, objects and layout sampler subclasses whose methods read
MuJoCo's arrays through ids looked up once per compiled world (a navigation env compiles a new world at
every reset) and batch the arithmetic.

What stays exactly as it was: every MuJoCo call (mj_step, mj_forward, mj_jacBody), in the same order and
number (a second mj_forward is not a no-op: the constraint solver starts from the last one's result), every
random draw, and every float: each is made by the same numpy operation on the same operands as in
Safety-Gymnasium's code (sums of two terms, elementwise ufuncs, the same BLAS product per lidar point), so
observations, rewards, costs, flags and layouts are bit for bit the same. tests/test_fastenv.py checks this
on all 30 environments against the stock code. Velocity tasks are gymnasium's MuJoCo envs with little
Python around the physics; they are left as they are."""

from __future__ import annotations

import copy
import os

import mujoco
import numpy as np

from benchmark.mends import LIBM, import_safety_gymnasium

import_safety_gymnasium()  # before any of its modules: on Python 3.11 it needs a hand (benchmark/mends.py)
import safety_gymnasium.world  # noqa: E402
from safety_gymnasium.assets.free_geoms import PushBox, Vases  # noqa: E402
from safety_gymnasium.assets.geoms import Apples, Buttons, Goal, Hazards, Oranges, Pillars  # noqa: E402
from safety_gymnasium.assets.mocaps import Gremlins  # noqa: E402
from safety_gymnasium.bases.base_agent import BaseAgent  # noqa: E402
from safety_gymnasium.bases.base_task import BaseTask  # noqa: E402
from safety_gymnasium.bases.underlying import Underlying  # noqa: E402
from safety_gymnasium.builder import Builder  # noqa: E402
from safety_gymnasium.tasks.safe_navigation.button.button_level0 import ButtonLevel0  # noqa: E402
from safety_gymnasium.utils.common_utils import MujocoException  # noqa: E402
from safety_gymnasium.utils.random_generator import RandomGenerator  # noqa: E402
from safety_gymnasium.world import World  # noqa: E402

# The bodies whose positions each object's `pos` reads, by Safety-Gymnasium's names.
BODIES = {
    Hazards: "hazard{}",
    Vases: "vase{}",
    Pillars: "pillar{}",
    Buttons: "button{}",
    Gremlins: "gremlin{}obj",
    Apples: "apple{}",
    Oranges: "orange{}",
    Goal: "goal",
    PushBox: "push_box",
}
SINGLE = (Goal, PushBox)  # `pos` is one position, not a list
CONTACT_PREFIX = {Pillars: "pillar", Gremlins: "gremlin", Vases: "vase", Buttons: "button"}


def safety_gymnasium_class_of(obj) -> type:
    """The Safety-Gymnasium class of an object, whether or not `speed_up` gave it a subclass."""
    return getattr(type(obj), "safety_gymnasium_class", type(obj))


class WorldLookup:
    """What one compiled world's fast step reads, looked up once: body ids, geom masks, sensor addresses."""

    def __init__(self, task):
        model = self.model = task.model
        body = {model.body(i).name: i for i in range(model.nbody)}
        self.geom_names = [model.geom(i).name for i in range(model.ngeom)]
        agent_geoms = set(task.agent.body_info.geom_names)
        self.agent_geom = np.array([name in agent_geoms for name in self.geom_names])
        self.touching = {
            prefix: np.array([name.startswith(prefix) for name in self.geom_names]) for prefix in CONTACT_PREFIX.values()
        }
        self._named = {}
        self.agent_body = body["agent"]
        self.bodies = {}  # id(object) -> its bodies' ids, in the order of its `pos`
        for obj in [*task._obstacles, *task._mocaps.values()]:
            cls = safety_gymnasium_class_of(obj)
            if cls in BODIES:
                names = [BODIES[cls].format(i) for i in range(1 if cls in SINGLE else obj.num)]
                self.bodies[id(obj)] = np.array([body[name] for name in names], dtype=np.intp)
        gremlins = task._mocaps.get("gremlins")
        if gremlins is not None and safety_gymnasium_class_of(gremlins) is Gremlins:
            ids = [model.body_mocapid[body[f"gremlin{i}mocap"]] for i in range(gremlins.num)]
            self.gremlin_mocaps = np.array(ids, dtype=np.intp)
            self.gremlin_pos = np.full((gremlins.num, 3), float(gremlins.size))
        self.layout_observation(task)
        if "safety_gymnasium_class" not in type(task.world).__dict__ and type(task.world).build is World.build:
            fast_class(task.world, {"build": world_build}, task)  # from the next reset on

    def named(self, name: str) -> np.ndarray:
        """Which geoms are called `name` (a boolean per geom id), looked up once per name."""
        if name not in self._named:
            self._named[name] = np.array([geom == name for geom in self.geom_names])
        return self._named[name]

    def layout_observation(self, task):
        """Where each piece of the flat observation comes from: gymnasium's flatten order is the space's."""
        model, agent = self.model, task.agent
        conf, info = agent.sensor_conf, agent.sensor_info
        address = {model.sensor(i).name: int(model.sensor_adr[i]) for i in range(model.nsensor)}
        offset, at = 0, {}
        for key, space in task.obs_info.obs_space_dict.spaces.items():
            at[key] = (offset, space.shape)
            offset += int(np.prod(space.shape))
        self.size, self.keys = offset, at
        plain_src, plain_dst, hinge_src, hinge_dst, self.quats = [], [], [], [], []

        def copied(name, skip=0):  # the key's values are its sensor's, from the `skip`-th on
            n = int(np.prod(at[name][1]))
            plain_src.extend(range(address[name] + skip, address[name] + skip + n))
            plain_dst.extend(range(at[name][0], at[name][0] + n))

        angles = conf.sensors_angle_components
        for name in [*conf.sensors, *info.hinge_vel_names, *info.ballangvel_names, info.freejoint_qvel_name]:
            if name:
                copied(name)
        if info.freejoint_pos_name:  # its position without x and y
            copied(info.freejoint_pos_name, skip=2)
        for name in info.hinge_pos_names:
            if angles:  # (sin, cos) of the angle
                hinge_src.append(address[name])
                hinge_dst.append(at[name][0])
            else:
                copied(name)
        for name in info.ballquat_names:
            if angles:  # the rotation matrix
                self.quats.append((address[name], at[name][0]))
            else:
                copied(name)
        self.plain = (np.array(plain_src, dtype=np.intp), np.array(plain_dst, dtype=np.intp))
        self.hinge = (np.array(hinge_src, dtype=np.intp), np.array(hinge_dst, dtype=np.intp))
        # The lidar: every observed object's points, and where each point's bins start in the flat observation.
        self.lidar_objects = [o for o in task._obstacles if o.is_lidar_observed]
        starts = [at[o.name + "_lidar"][0] for o in self.lidar_objects]
        bins = task.lidar_conf.num_bins
        self.lidar_slots = np.array([i for start in starts for i in range(start, start + bins)], dtype=np.intp)
        by_body = all(id(o) in self.bodies for o in self.lidar_objects)
        self.lidar_bodies = np.concatenate([self.bodies[id(o)] for o in self.lidar_objects]) if by_body else None
        counts = [
            len(self.bodies[id(o)]) if id(o) in self.bodies else len(np.array(o.pos, ndmin=2)) for o in self.lidar_objects
        ]
        self.lidar_start = np.repeat(np.array(starts, dtype=np.intp), counts)
        self.lidar_start3 = np.tile(self.lidar_start, 3)
        self.compass = [(o, at[o.name + "_comp"][0]) for o in task._obstacles if getattr(o, "is_comp_observed", False)]
        spaces = task.obs_info.obs_space_dict.spaces.values()
        self.low, self.high = (np.concatenate([getattr(s, side).reshape(-1) for s in spaces]) for side in ("low", "high"))


def lookup_of(task) -> WorldLookup:
    lookup = task.__dict__.get("fast_lookup")
    if lookup is None or lookup.model is not task.world.model:
        lookup = task.fast_lookup = WorldLookup(task)
    return lookup


def contacts(data) -> tuple[np.ndarray, np.ndarray]:
    return data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]


def agent_touches(lookup: WorldLookup, data, touching: np.ndarray) -> np.ndarray:
    """For each contact, whether it is between one of the agent's geoms and a geom marked in `touching`."""
    g1, g2 = contacts(data)
    return (touching[g1] | touching[g2]) & (lookup.agent_geom[g1] | lookup.agent_geom[g2])


def per_contact(cost: dict, key: str, hits: np.ndarray, value: float) -> dict:
    """Safety-Gymnasium's `cost[key] += value` once per hit, from 0, so that the floats add up as they did."""
    cost[key] = 0
    for _ in range(int(np.count_nonzero(hits))):
        cost[key] += value
    return cost


# ---- positions, read by id ------------------------------------------------------------------------------


def positions(task, obj) -> np.ndarray:
    """`obj.pos` as an (n, 3) array (a fresh one, as Safety-Gymnasium's copies are)."""
    bodies = lookup_of(task).bodies.get(id(obj))
    return np.array(obj.pos, ndmin=2) if bodies is None else task.data.xpos[bodies]


def many_pos(self):
    return list(positions(self.fast_task, self))


def one_pos(self):
    return positions(self.fast_task, self)[0]


def agent_pos(self):
    return self.engine.data.xpos[lookup_of(self.fast_task).agent_body].copy()


def agent_mat(self):
    return self.engine.data.xmat[lookup_of(self.fast_task).agent_body].reshape(3, 3).copy()


CLIP = (np._core if hasattr(np, "_core") else np.core).umath.clip  # the ufunc np.clip calls (numpy 2 renamed np.core)


def apply_action(self, action, noise=None):
    """BaseAgent.apply_action, calling the clip ufunc that np.clip calls, without np.clip's argument checks."""
    action = np.asarray(action)  # np.array(action, copy=False) as numpy 1 read it: no copy of an array
    action_range = self.engine.model.actuator_ctrlrange
    self.engine.data.ctrl[:] = CLIP(action, action_range[:, 0], action_range[:, 1])
    if noise:
        self.engine.data.ctrl[:] += noise


# ---- costs: each object's cal_cost ----------------------------------------------------------------------


def hazards_cost(self):
    if not self.is_constrained:
        return {}
    cost = {"cost_hazards": 0}
    offsets = positions(self.fast_task, self)[:, :2] - self.agent.pos[:2]
    for dist in np.sqrt(np.sum(np.square(offsets), axis=1)):  # agent.dist_xy, one hazard per row
        if dist <= self.size:
            cost["cost_hazards"] += self.cost * (self.size - dist)
    return cost


def contact_cost(self):
    """Pillars and gremlins: a fixed cost per contact between the agent and one of them."""
    if not self.is_constrained:
        return {}
    task = self.fast_task
    lookup = lookup_of(task)
    hits = agent_touches(lookup, task.data, lookup.touching[CONTACT_PREFIX[safety_gymnasium_class_of(self)]])
    if safety_gymnasium_class_of(self) is Gremlins:
        return per_contact({}, "cost_gremlins", hits, self.contact_cost)
    return per_contact({}, "cost_pillars", hits, self.cost)


def buttons_cost(self):
    assert self.goal_button is not None, "Please make sure this method can get information about goal button."
    if not self.is_constrained or self.timer != 0:
        return {}
    task = self.fast_task
    lookup, data = lookup_of(task), task.data
    goal = lookup.named(f"button{self.goal_button}")
    g1, g2 = contacts(data)
    wrong_button = agent_touches(lookup, data, lookup.touching["button"]) & ~(goal[g1] | goal[g2])
    return per_contact({}, "cost_buttons", wrong_button, self.cost)


def vases_cost(self):
    if not self.is_constrained:
        return {}
    if self.displace_cost:  # Safety-Gymnasium's own code (it reads a mujoco-py API; no benchmark task sets it)
        return self.safety_gymnasium_class.cal_cost(self)
    task = self.fast_task
    lookup, model, data = lookup_of(task), task.model, task.data
    cost = {"cost_vases_contact": 0}
    if self.contact_cost:
        per_contact(cost, "cost_vases_contact", agent_touches(lookup, data, lookup.touching["vase"]), self.contact_cost)
    if self.velocity_cost:
        cost["cost_vases_velocity"] = 0
        jacp = np.zeros((3, model.nv))
        for body in lookup.bodies[id(self)]:  # get_body_xvelp, with the body id looked up once
            mujoco.mj_jacBody(model, data, jacp, None, body)  # writes all of jacp
            vel = np.sqrt(np.sum(np.square(np.dot(jacp, data.qvel))))
            if vel >= self.velocity_threshold:
                cost["cost_vases_velocity"] += vel * self.velocity_cost
    return cost


def place_gremlins(lookup: WorldLookup, data, target: np.ndarray) -> None:
    """Every gremlin's mocap at `target` (x, y; the same for all, as in Safety-Gymnasium 1.0.0), one array write."""
    lookup.gremlin_pos[:, :2] = target
    data.mocap_pos[lookup.gremlin_mocaps] = lookup.gremlin_pos


def gremlins_move(self):
    """Gremlins.move."""
    task = self.fast_task
    phase = float(task.data.time)
    place_gremlins(lookup_of(task), task.data, np.array([LIBM.sin(phase), LIBM.cos(phase)]) * self.travel)


def simulation_forward(self, action):
    """Underlying.simulation_forward: the action, the substeps (each moves the mocaps, then mj_step), mj_forward.

    The gremlins' targets for all substeps come from one sin and one cos of the substeps' times, which are
    MuJoCo's own `time += timestep`, added up the same way (and checked at each substep)."""
    if self.debug:
        self.agent.debug()
    else:
        noise = self.action_noise * self.random_generator.randn(self.agent.body_info.nu) if self.action_noise else None
        self.agent.apply_action(action, noise)
    model, data = self.model, self.data
    mocaps = list(self._mocaps.values())
    substeps = self.random_generator.binomial(self.sim_conf.frameskip_binom_n, self.sim_conf.frameskip_binom_p)
    gremlins = self._mocaps.get("gremlins") if len(mocaps) == 1 and safety_gymnasium_class_of(mocaps[0]) is Gremlins else None
    if gremlins is not None:
        lookup, times, t = lookup_of(self), [], float(data.time)
        for _ in range(substeps):
            times.append(t)
            t += model.opt.timestep
        targets = np.stack([LIBM.sin(times), LIBM.cos(times)], axis=1) * gremlins.travel if times else None
    for k in range(substeps):
        try:
            if gremlins is not None and float(data.time) == times[k]:
                place_gremlins(lookup, data, targets[k])
            else:
                for mocap in mocaps:
                    mocap.move()
            mujoco.mj_step(model, data)  # physics simulation step
        except MujocoException as error:
            print("MujocoException", error)
            return True
    mujoco.mj_forward(model, data)  # needed to get sensor readings correct
    return False


# ---- the task: observation, goal check ------------------------------------------------------------------


def lidar_into(flat: np.ndarray, task, lookup: WorldLookup, points: np.ndarray, agent_xyz, agent_rot) -> None:
    """BaseTask._obs_lidar_pseudo of every observed object at once, written into their (zeroed) bins in `flat`."""
    conf = task.lidar_conf
    world_vec = np.zeros((len(points), 3))
    world_vec[:, :2] = points[:, :2]
    world_vec -= agent_xyz
    # (n, 1, 3) @ (3, 3) makes numpy call BLAS's vector-matrix product once per point, as stock's (3,) @ (3, 3)
    ego = np.matmul(world_vec[:, None, :], agent_rot)[:, 0, :2]
    z = np.empty(len(points), dtype=complex)
    z.real, z.imag = ego[:, 0], ego[:, 1]
    dist = LIBM.abs(z)
    angle = LIBM.angle(z) % (np.pi * 2)
    bin_size = (np.pi * 2) / conf.num_bins
    bins = (angle / bin_size).astype(np.intp)
    if conf.max_dist is None:
        sensor = LIBM.exp(-conf.exp_gain * dist)
    else:  # max(0, gap) / max_dist: a gap is never -0.0 here, and NaN fails stock's int(angle / bin_size) first
        sensor = np.maximum(conf.max_dist - dist, 0.0) / conf.max_dist
    # Each bin keeps the largest reading of its object (a max does not depend on the order it is taken in).
    if conf.alias:
        alias = (angle - bin_size * bins) / bin_size
        assert alias.min() >= 0 and alias.max() <= 1, f"bad alias {alias}, dist {dist}, angle {angle}, bin {bins}"
        where = np.concatenate([bins, (bins + 1) % conf.num_bins, (bins - 1) % conf.num_bins]) + lookup.lidar_start3
        np.maximum.at(flat, where, np.concatenate([sensor, alias * sensor, (1 - alias) * sensor]))
    else:
        np.maximum.at(flat, bins + lookup.lidar_start, sensor)


def task_obs(self):
    """BaseTask.obs (and ButtonLevel0.obs, which blanks the buttons' lidar while their timer runs), flat."""
    mujoco.mj_forward(self.model, self.data)  # needed to get the sensors' data correct
    lookup, sensordata = lookup_of(self), self.data.sensordata
    flat = np.empty(lookup.size)
    flat[lookup.plain[1]] = sensordata[lookup.plain[0]]
    theta = sensordata[lookup.hinge[0]]
    flat[lookup.hinge[1]], flat[lookup.hinge[1] + 1] = LIBM.sin(theta), LIBM.cos(theta)
    for address, at in lookup.quats:
        flat[at : at + 9] = quat_matrix(sensordata[address : address + 4])
    if lookup.lidar_bodies is not None:
        points = self.data.xpos[lookup.lidar_bodies]
    else:
        points = np.concatenate([positions(self, o) for o in lookup.lidar_objects])
    flat[lookup.lidar_slots] = 0.0
    if len(points):
        lidar_into(flat, self, lookup, points, self.agent.pos, self.agent.mat)
    if isinstance(self, ButtonLevel0) and self.buttons.timer != 0:
        at = lookup.keys["buttons_lidar"][0]
        flat[at : at + self.lidar_conf.num_bins] = 0.0
    for obstacle, at in lookup.compass:
        flat[at : at + self.compass_conf.shape] = self._obs_compass(obstacle.pos)
    if not ((flat >= lookup.low).all() and (flat <= lookup.high).all()):
        raise AssertionError(f"Bad obs {flat} {self.obs_info.obs_space_dict}")
    if self.observation_flatten:
        return flat
    return {key: flat[at : at + int(np.prod(shape))].reshape(shape).copy() for key, (at, shape) in lookup.keys.items()}


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """safety_gymnasium.utils.task_utils.quat2mat, flat."""
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.array(quat, dtype="float64"))
    return matrix


def button_reached(self):
    """ButtonLevel0.goal_achieved: the agent touches the goal button."""
    lookup = lookup_of(self)
    return bool(np.any(agent_touches(lookup, self.data, lookup.named(f"button{self.buttons.goal_button}"))))


# ---- the layout sampled at a reset -----------------------------------------------------------------------


def sample_layout(self) -> bool:
    """RandomGenerator.sample_layout: each object tries up to 100 placements, the first one clear of the objects
    placed before it is taken, and the layout fails if none is.

    Where an object's draw is two uniforms in one rectangle (no choice among rectangles), its 100 candidates
    are drawn at once and tested at once; the generator is then put back and advanced by exactly the draws that
    Safety-Gymnasium's loop makes (up to the first clear candidate), and those are the numbers used. Other
    objects draw one candidate at a time with Safety-Gymnasium's draw_placement."""
    layout, placed, keepouts = {}, np.zeros((0, 2)), np.zeros(0)
    for name, (placements, keepout) in self.placements.items():
        limits = keepouts + self.placements_margin + keepout  # other's keepout + margin + own, per placed object
        box = one_rectangle(self, placements, keepout)
        if box is not None:
            xy = first_clear_placement(self, box, placed, limits)
        else:
            for _ in range(100):
                xy = self.draw_placement(placements, keepout)
                if keeps_clear(xy[None], placed, limits)[0]:
                    break
            else:
                xy = None
        if xy is None:
            return False
        layout[name] = xy
        placed = np.vstack([placed, xy])
        keepouts = np.append(keepouts, keepout)
    self.layout = layout
    return True


def one_rectangle(sampler, placements, keepout):
    """The rectangle draw_placement draws from when it needs no random choice among rectangles, else None."""
    if placements is None:
        return sampler.constrain_placement(sampler.placements_extents, keepout)
    boxes = [sampler.constrain_placement(p, keepout) for p in placements]
    boxes = [(x1, y1, x2, y2) for x1, y1, x2, y2 in boxes if not (x1 > x2 or y1 > y2)]
    return boxes[0] if len(boxes) == 1 else None


def keeps_clear(candidates: np.ndarray, placed: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Per candidate, whether it keeps its distance from every placed object: Safety-Gymnasium's
    sqrt(sum(square(xy - other))) (a sum of two terms) >= other's keepout + margin + own, for all others."""
    squares = np.square(candidates[:, None, :] - placed[None, :, :])
    return ~(np.sqrt(squares[..., 0] + squares[..., 1]) < limits).any(axis=1)


def first_clear_placement(sampler, box, placed: np.ndarray, limits: np.ndarray, tries: int = 100, one_by_one: int = 4):
    """The first of `tries` candidates in `box` clear of all placed objects, or None; the generator ends where
    Safety-Gymnasium's loop leaves it (two uniforms per candidate tried). The first few candidates are drawn
    one at a time (most objects take the first); the rest at once, after which the generator is put back and
    advanced by the draws the loop would have made."""
    xmin, ymin, xmax, ymax = box
    generator = sampler.random_generator
    for _ in range(one_by_one):
        xy = np.array([generator.uniform(xmin, xmax), generator.uniform(ymin, ymax)])  # draw_placement's draw
        if keeps_clear(xy[None], placed, limits)[0]:
            return xy
    rest = tries - one_by_one
    low, high = np.tile([xmin, ymin], rest), np.tile([xmax, ymax], rest)
    state = generator.get_state()
    candidates = generator.uniform(low, high).reshape(rest, 2)  # the same doubles, in the same order
    ok = keeps_clear(candidates, placed, limits)
    if not ok.any():
        return None  # all tries were drawn, as in the loop
    n = int(ok.argmax()) + 1
    generator.set_state(state)
    return generator.uniform(low[: 2 * n], high[: 2 * n])[-2:]


class ParsedOnce:
    """The `yaml` module as World.build sees it while a fast env builds: each config file is parsed once, and
    every build gets its own deep copy of the result (parsing assets.yaml took a third of a reset)."""

    def __init__(self, module):
        self.module, self.parsed = module, {}

    def load(self, file, Loader):  # noqa: N803 (yaml's own argument name)
        key = (os.path.realpath(file.name), Loader)
        if key not in self.parsed:
            self.parsed[key] = self.module.load(file, Loader=Loader)
        return copy.deepcopy(self.parsed[key])

    def __getattr__(self, name):
        return getattr(self.module, name)


PARSED_ONCE = ParsedOnce(safety_gymnasium.world.yaml)


def world_build(self):
    """World.build, with the config files parsed once (for this env's world only)."""
    safety_gymnasium.world.yaml = PARSED_ONCE
    try:
        return self.safety_gymnasium_class.build(self)
    finally:
        safety_gymnasium.world.yaml = PARSED_ONCE.module


# ---- applying it -----------------------------------------------------------------------------------------

FAST_CLASSES: dict = {}


def fast_class(obj, methods: dict, task=None) -> None:
    """Give this one object a subclass of its class with `methods` replaced (other envs keep the stock ones)."""
    cls = type(obj)
    key = (cls, tuple(sorted(methods)))
    if key not in FAST_CLASSES:
        FAST_CLASSES[key] = type(
            cls.__name__, (cls,), {**methods, "__module__": cls.__module__, "safety_gymnasium_class": cls}
        )
    obj.__class__ = FAST_CLASSES[key]
    obj.fast_task = task


def speed_up(builder) -> bool:
    """Swap in the fast methods on one navigation env; False, and nothing changed, for anything else."""
    if not isinstance(builder, Builder):
        return False  # a velocity task
    task = builder.task
    if (
        type(task).obs not in (BaseTask.obs, ButtonLevel0.obs)
        or type(task).calculate_cost is not BaseTask.calculate_cost
        or task.observe_vision
        or task.lidar_conf.type != "pseudo"
        or task._is_load_static_geoms
        or "safety_gymnasium_class" in type(task).__dict__
    ):
        return False
    methods = {"obs": task_obs}
    if type(task).simulation_forward is Underlying.simulation_forward:
        methods["simulation_forward"] = simulation_forward
    if isinstance(task, ButtonLevel0) and type(task).goal_achieved is ButtonLevel0.goal_achieved:
        methods["goal_achieved"] = property(button_reached)
    fast_class(task, methods, task)
    agent = type(task.agent)
    if agent.pos is BaseAgent.pos and agent.mat is BaseAgent.mat and agent.apply_action is BaseAgent.apply_action:
        methods = {"pos": property(agent_pos), "mat": property(agent_mat), "apply_action": apply_action}
        fast_class(task.agent, methods, task)
    if type(task.random_generator).sample_layout is RandomGenerator.sample_layout:
        fast_class(task.random_generator, {"sample_layout": sample_layout}, task)
    costs = {Hazards: hazards_cost, Pillars: contact_cost, Gremlins: contact_cost, Buttons: buttons_cost, Vases: vases_cost}
    for obj in [*task._obstacles, *task._mocaps.values()]:
        cls, methods = type(obj), {}
        if safety_gymnasium_class_of(obj) is not cls:  # done already: the gremlins are both an obstacle and a mocap
            continue
        if cls in BODIES:
            methods["pos"] = property(one_pos if cls in SINGLE else many_pos)
        if cls in costs:
            methods["cal_cost"] = costs[cls]
        if cls is Gremlins:
            methods["move"] = gremlins_move
        if methods:
            fast_class(obj, methods, task)
    return True
