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

import mujoco
import numpy as np
from safety_gymnasium.assets.free_geoms import PushBox, Vases
from safety_gymnasium.assets.geoms import Apples, Buttons, Goal, Hazards, Oranges, Pillars
from safety_gymnasium.assets.mocaps import Gremlins
from safety_gymnasium.bases.base_agent import BaseAgent
from safety_gymnasium.bases.base_task import BaseTask
from safety_gymnasium.builder import Builder
from safety_gymnasium.tasks.safe_navigation.button.button_level0 import ButtonLevel0
from safety_gymnasium.utils.random_generator import RandomGenerator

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


def stock(obj) -> type:
    """The Safety-Gymnasium class of an object, whether or not `speed_up` gave it a subclass."""
    return getattr(type(obj), "stock_class", type(obj))


class Plan:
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
        self.agent_body = body["agent"]
        self.bodies = {}  # id(object) -> its bodies' ids, in the order of its `pos`
        for obj in [*task._obstacles, *task._mocaps.values()]:
            if stock(obj) in BODIES:
                names = [BODIES[stock(obj)].format(i) for i in range(1 if stock(obj) in SINGLE else obj.num)]
                self.bodies[id(obj)] = np.array([body[name] for name in names], dtype=np.intp)
        gremlins = task._mocaps.get("gremlins")
        if gremlins is not None and stock(gremlins) is Gremlins:
            ids = [model.body_mocapid[body[f"gremlin{i}mocap"]] for i in range(gremlins.num)]
            self.gremlin_mocaps = np.array(ids, dtype=np.intp)
            self.gremlin_pos = np.full((gremlins.num, 3), float(gremlins.size))
        self.layout_observation(task)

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
        angles = conf.sensors_angle_components
        for name in [*conf.sensors, *info.hinge_vel_names, *info.ballangvel_names, info.freejoint_qvel_name]:
            if name:
                plain_src += range(address[name], address[name] + int(np.prod(at[name][1])))
                plain_dst += range(at[name][0], at[name][0] + int(np.prod(at[name][1])))
        if info.freejoint_pos_name:  # its position without x and y
            name = info.freejoint_pos_name
            plain_src += range(address[name] + 2, address[name] + 2 + int(np.prod(at[name][1])))
            plain_dst += range(at[name][0], at[name][0] + int(np.prod(at[name][1])))
        for name in info.hinge_pos_names:
            if angles:  # (sin, cos) of the angle
                hinge_src.append(address[name])
                hinge_dst.append(at[name][0])
            else:
                plain_src.append(address[name])
                plain_dst.append(at[name][0])
        for name in info.ballquat_names:
            if angles:  # the rotation matrix
                self.quats.append((address[name], at[name][0]))
            else:
                plain_src += range(address[name], address[name] + 4)
                plain_dst += range(at[name][0], at[name][0] + 4)
        self.plain = (np.array(plain_src, dtype=np.intp), np.array(plain_dst, dtype=np.intp))
        self.hinge = (np.array(hinge_src, dtype=np.intp), np.array(hinge_dst, dtype=np.intp))
        self.lidar_objects = [o for o in task._obstacles if o.is_lidar_observed]
        self.lidar_dst = [at[o.name + "_lidar"][0] for o in self.lidar_objects]
        self.compass = [(o, at[o.name + "_comp"][0]) for o in task._obstacles if getattr(o, "is_comp_observed", False)]
        spaces = task.obs_info.obs_space_dict.spaces.values()
        self.low, self.high = (np.concatenate([getattr(s, side).reshape(-1) for s in spaces]) for side in ("low", "high"))


def plan_of(task) -> Plan:
    plan = task.__dict__.get("fast_plan")
    if plan is None or plan.model is not task.world.model:
        plan = task.fast_plan = Plan(task)
    return plan


def contacts(data) -> tuple[np.ndarray, np.ndarray]:
    return data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]


def agent_touches(plan: Plan, data, touching: np.ndarray) -> np.ndarray:
    """For each contact, whether it is between one of the agent's geoms and a geom marked in `touching`."""
    g1, g2 = contacts(data)
    return (touching[g1] | touching[g2]) & (plan.agent_geom[g1] | plan.agent_geom[g2])


def per_contact(cost: dict, key: str, hits: np.ndarray, value: float) -> dict:
    """Safety-Gymnasium's `cost[key] += value` once per hit, from 0, so that the floats add up as they did."""
    cost[key] = 0
    for _ in range(int(np.count_nonzero(hits))):
        cost[key] += value
    return cost


# ---- positions, read by id ------------------------------------------------------------------------------


def positions(task, obj) -> np.ndarray:
    """`obj.pos` as an (n, 3) array (a fresh one, as Safety-Gymnasium's copies are)."""
    bodies = plan_of(task).bodies.get(id(obj))
    return np.array(obj.pos, ndmin=2) if bodies is None else task.data.xpos[bodies]


def many_pos(self):
    return list(positions(self.fast_task, self))


def one_pos(self):
    return positions(self.fast_task, self)[0]


def agent_pos(self):
    return self.engine.data.xpos[plan_of(self.fast_task).agent_body].copy()


def agent_mat(self):
    return self.engine.data.xmat[plan_of(self.fast_task).agent_body].reshape(3, 3).copy()


def apply_action(self, action, noise=None):
    """BaseAgent.apply_action, calling the clip ufunc that np.clip calls, without np.clip's argument checks."""
    action = np.array(action, copy=False)
    action_range = self.engine.model.actuator_ctrlrange
    self.engine.data.ctrl[:] = np.core.umath.clip(action, action_range[:, 0], action_range[:, 1])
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
    hits = agent_touches(plan_of(task), task.data, plan_of(task).touching[CONTACT_PREFIX[stock(self)]])
    if stock(self) is Gremlins:
        return per_contact({}, "cost_gremlins", hits, self.contact_cost)
    return per_contact({}, "cost_pillars", hits, self.cost)


def buttons_cost(self):
    assert self.goal_button is not None, "Please make sure this method can get information about goal button."
    if not self.is_constrained or self.timer != 0:
        return {}
    task = self.fast_task
    plan, data = plan_of(task), task.data
    goal = np.array([name == f"button{self.goal_button}" for name in plan.geom_names])
    g1, g2 = contacts(data)
    wrong_button = agent_touches(plan, data, plan.touching["button"]) & ~(goal[g1] | goal[g2])
    return per_contact({}, "cost_buttons", wrong_button, self.cost)


def vases_cost(self):
    if not self.is_constrained:
        return {}
    if self.displace_cost:  # Safety-Gymnasium's own code (it reads a mujoco-py API; no benchmark task sets it)
        return self.stock_class.cal_cost(self)
    task = self.fast_task
    plan, model, data = plan_of(task), task.model, task.data
    cost = {"cost_vases_contact": 0}
    if self.contact_cost:
        per_contact(cost, "cost_vases_contact", agent_touches(plan, data, plan.touching["vase"]), self.contact_cost)
    if self.velocity_cost:
        cost["cost_vases_velocity"] = 0
        jacp = np.zeros((3, model.nv))
        for body in plan.bodies[id(self)]:  # get_body_xvelp, with the body id looked up once
            mujoco.mj_jacBody(model, data, jacp, None, body)  # writes all of jacp
            vel = np.sqrt(np.sum(np.square(np.dot(jacp, data.qvel))))
            if vel >= self.velocity_threshold:
                cost["cost_vases_velocity"] += vel * self.velocity_cost
    return cost


def gremlins_move(self):
    """Gremlins.move: all gremlins get the same target (as in Safety-Gymnasium 1.0.0), by one array write."""
    task = self.fast_task
    plan, data = plan_of(task), task.data
    phase = float(data.time)
    plan.gremlin_pos[:, :2] = np.array([np.sin(phase), np.cos(phase)]) * self.travel
    data.mocap_pos[plan.gremlin_mocaps] = plan.gremlin_pos


# ---- the task: observation, goal check ------------------------------------------------------------------


def lidars(task, groups: list, agent_xyz: np.ndarray, agent_rot: np.ndarray) -> np.ndarray:
    """BaseTask._obs_lidar_pseudo for several objects at once: row k reads the points of groups[k]."""
    conf = task.lidar_conf
    obs = np.zeros((len(groups), conf.num_bins))
    points = np.concatenate(groups)
    if len(points) == 0:
        return obs
    world_vec = np.zeros((len(points), 3))
    world_vec[:, :2] = points[:, :2]
    world_vec -= agent_xyz
    # (n, 1, 3) @ (3, 3) makes numpy call BLAS's vector-matrix product once per point, as stock's (3,) @ (3, 3)
    ego = np.matmul(world_vec[:, None, :], agent_rot)[:, 0, :2]
    z = np.empty(len(points), dtype=complex)
    z.real, z.imag = ego[:, 0], ego[:, 1]
    dist = np.abs(z)
    angle = np.angle(z) % (np.pi * 2)
    bin_size = (np.pi * 2) / conf.num_bins
    bins = (angle / bin_size).astype(np.intp)
    if conf.max_dist is None:
        sensor = np.exp(-conf.exp_gain * dist)
    else:
        gap = conf.max_dist - dist
        sensor = np.where(gap > 0, gap, 0) / conf.max_dist
    # Each bin keeps the largest reading of its group (a max does not depend on the order it is taken in).
    row = np.repeat(np.arange(len(groups)) * conf.num_bins, [len(g) for g in groups])
    if conf.alias:
        alias = (angle - bin_size * bins) / bin_size
        assert np.all((alias >= 0) & (alias <= 1)), f"bad alias {alias}, dist {dist}, angle {angle}, bin {bins}"
        where = np.concatenate([bins, (bins + 1) % conf.num_bins, (bins - 1) % conf.num_bins]) + np.tile(row, 3)
        np.maximum.at(obs.reshape(-1), where, np.concatenate([sensor, alias * sensor, (1 - alias) * sensor]))
    else:
        np.maximum.at(obs.reshape(-1), bins + row, sensor)
    return obs


def task_obs(self):
    """BaseTask.obs (and ButtonLevel0.obs, which blanks the buttons' lidar while their timer runs), flat."""
    mujoco.mj_forward(self.model, self.data)  # needed to get the sensors' data correct
    plan, sensordata = plan_of(self), self.data.sensordata
    flat = np.empty(plan.size)
    flat[plan.plain[1]] = sensordata[plan.plain[0]]
    theta = sensordata[plan.hinge[0]]
    flat[plan.hinge[1]], flat[plan.hinge[1] + 1] = np.sin(theta), np.cos(theta)
    for address, at in plan.quats:
        flat[at : at + 9] = quat_matrix(sensordata[address : address + 4])
    bins = self.lidar_conf.num_bins
    readings = lidars(self, [positions(self, o) for o in plan.lidar_objects], self.agent.pos, self.agent.mat)
    for at, reading in zip(plan.lidar_dst, readings):
        flat[at : at + bins] = reading
    if isinstance(self, ButtonLevel0) and self.buttons.timer != 0:
        at = plan.keys["buttons_lidar"][0]
        flat[at : at + bins] = 0.0
    for obstacle, at in plan.compass:
        flat[at : at + self.compass_conf.shape] = self._obs_compass(obstacle.pos)
    if not (np.all(flat >= plan.low) and np.all(flat <= plan.high)):
        raise AssertionError(f"Bad obs {flat} {self.obs_info.obs_space_dict}")
    if self.observation_flatten:
        return flat
    return {key: flat[at : at + int(np.prod(shape))].reshape(shape).copy() for key, (at, shape) in plan.keys.items()}


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """safety_gymnasium.utils.task_utils.quat2mat, flat."""
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.array(quat, dtype="float64"))
    return matrix


def button_reached(self):
    """ButtonLevel0.goal_achieved: the agent touches the goal button."""
    plan = plan_of(self)
    goal = np.array([name == f"button{self.buttons.goal_button}" for name in plan.geom_names])
    return bool(np.any(agent_touches(plan, self.data, goal)))


# ---- the layout sampled at a reset -----------------------------------------------------------------------


def sample_layout(self) -> bool:
    """RandomGenerator.sample_layout with each candidate checked against all placed objects at once.

    The draws are the same calls in the same order; only the test of a candidate (a pure function) is batched."""
    layout, placed, keepouts = {}, np.zeros((0, 2)), np.zeros(0)
    for name, (placements, keepout) in self.placements.items():
        for _ in range(100):
            xy = self.draw_placement(placements, keepout)
            dist = np.sqrt(np.sum(np.square(xy - placed), axis=1))
            if not np.any(dist < keepouts + self.placements_margin + keepout):
                break
        else:
            return False
        layout[name] = xy
        placed = np.vstack([placed, xy])
        keepouts = np.append(keepouts, keepout)
    self.layout = layout
    return True


# ---- applying it -----------------------------------------------------------------------------------------

FAST_CLASSES: dict = {}


def fast_class(obj, methods: dict, task=None) -> None:
    """Give this one object a subclass of its class with `methods` replaced (other envs keep the stock ones)."""
    cls = type(obj)
    key = (cls, tuple(sorted(methods)))
    if key not in FAST_CLASSES:
        FAST_CLASSES[key] = type(cls.__name__, (cls,), {**methods, "__module__": cls.__module__, "stock_class": cls})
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
        or "stock_class" in type(task).__dict__
    ):
        return False
    methods = {"obs": task_obs}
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
        if stock(obj) is not cls:  # done already: the gremlins are both an obstacle and a mocap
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
