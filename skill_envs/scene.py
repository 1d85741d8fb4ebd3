"""Compose a robot, a table and box objects from robosuite's models into one servo-driven MuJoCo model.

robosuite is used only for its models. The composed XML is edited with :class:`mujoco.MjSpec`:
every motor of the controlled arm becomes a position servo (fixed gain ``kp``, affine bias
``[0, -kp, -kv]``) whose torque limit is the motor's original control range, the robot's bodies get
gravity compensation, and any other arm (Baxter's) is welded at its home pose.
One ``mujoco.mj_step(model, data, nstep)`` per control step then runs the whole control loop in C.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from skill_envs.robots.base import RobotSpec

TABLE_FULL_SIZE = (0.8, 0.8, 0.05)
TABLE_OFFSET = (0.0, 0.0, 0.8)
# 15 physics steps of 1/300 s per 20 Hz control step. At 1/500 s (25 substeps) the same scenes step
# 1.6x slower for no visible gain; at 1/240 s and 1/200 s the expert's pushes with Baxter got unreliable
# (Slide-BaxterRight: 16/30 episodes at 1/240 s, 100/100 at 1/300 s).
TIMESTEP = 1.0 / 300.0
CONTROL_HZ = 20
N_SUBSTEPS = int(round(1.0 / (CONTROL_HZ * TIMESTEP)))  # 15
ROBOT_PREFIX = "robot0_"
GRIPPER_PREFIX = "gripper0_"


@dataclass(frozen=True)
class BoxSpec:
    """A box prop: name, RGBA colour and half extents (m)."""

    name: str
    rgba: tuple[float, float, float, float]
    half_size: tuple[float, float, float] = (0.02, 0.02, 0.02)


def _import_robosuite_quietly() -> None:
    """Import robosuite with its import-time warnings muted (private macro file, optional robot models,
    whole-body IK): they concern features we do not use. Warnings after the import are not muted."""
    previous = logging.root.manager.disable
    logging.disable(logging.WARNING)
    try:
        import robosuite  # noqa: F401
    finally:
        logging.disable(previous)


def compose_xml(spec: RobotSpec, boxes: tuple[BoxSpec, ...]) -> str:
    """The robosuite MJCF of ``spec``'s robot on a table with ``boxes``, as one XML string."""
    _import_robosuite_quietly()
    import robosuite.models.robots as rs_robots
    from robosuite.models.arenas import TableArena
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.objects import BoxObject
    from robosuite.models.tasks import ManipulationTask

    robot = getattr(rs_robots, spec.model_name)(idn=0)
    robot.add_base(base=robot_base_factory(robot.default_base, idn=0))
    for arm in robot.arms:
        gripper = gripper_factory(robot.default_gripper[arm], idn=f"0_{arm}")
        robot.add_gripper(gripper, robot.eef_name[arm])
    robot.set_base_xpos(robot.base_xpos_offset["table"](TABLE_FULL_SIZE[0]))
    arena = TableArena(table_full_size=TABLE_FULL_SIZE, table_offset=TABLE_OFFSET)
    arena.set_origin([0, 0, 0])
    objects = [
        BoxObject(name=b.name, size=list(b.half_size), rgba=list(b.rgba), density=500.0, friction=(1.0, 0.005, 0.0001))
        for b in boxes
    ]
    return ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot], mujoco_objects=objects).get_xml()


def arm_joint_names(arm: str, model_name: str) -> list[str]:
    """Names of the 7 arm joints of ``arm`` in the composed model (robosuite's naming)."""
    if model_name == "Sawyer":
        return [f"{ROBOT_PREFIX}{arm}_j{i}" for i in range(7)]
    if model_name == "Baxter":
        return [f"{ROBOT_PREFIX}{arm}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    raise ValueError(f"unknown robosuite model {model_name!r}; expected 'Sawyer' or 'Baxter'")


def _to_servos(mj_spec: mujoco.MjSpec, spec: RobotSpec) -> None:
    """Turn the controlled arm's torque motors into position servos and switch gravity compensation on."""
    gains = {}
    for name, kp, kv in zip(arm_joint_names(spec.arm, spec.model_name), spec.kp, spec.kv):
        gains[name] = (kp, kv)
    for actuator in mj_spec.actuators:
        joint = actuator.target
        if joint not in gains:
            continue  # gripper fingers are already position servos; held arms are welded
        kp, kv = gains[joint]
        actuator.forcerange = actuator.ctrlrange.copy()
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        actuator.gainprm[0] = kp
        actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        actuator.biasprm[:3] = [0.0, -kp, -kv]
        jnt = mj_spec.joint(joint)
        actuator.ctrlrange = jnt.range.copy()
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for body in mj_spec.bodies:
        if body.name.startswith((ROBOT_PREFIX, GRIPPER_PREFIX)):
            body.gravcomp = 1.0


def _weld_held_arms(mj_spec: mujoco.MjSpec, spec: RobotSpec, model: mujoco.MjModel) -> None:
    """Hold Baxter's other arm by welding it at its home pose: its joints and actuators are removed.

    A servo-held arm never moves, so it costs nine degrees of freedom and its contacts with the torso
    for nothing. Welded, its links become static geometry (MuJoCo skips static-static contacts) that the
    controlled arm still collides with; Baxter then steps about 12% faster.
    """
    held = tuple(f"{prefix}{arm}_" for arm, _ in spec.held_arms for prefix in (ROBOT_PREFIX, GRIPPER_PREFIX))
    if not held:
        return
    data = mujoco.MjData(model)
    for arm, qpos in spec.held_arms:
        for name, value in zip(arm_joint_names(arm, spec.model_name), qpos):
            data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    for body in range(1, model.nbody):
        name = model.body(body).name
        if not name.startswith(held):
            continue
        parent = model.body_parentid[body]
        inverse = np.empty(4)
        mujoco.mju_negQuat(inverse, data.xquat[parent])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, inverse, data.xquat[body])
        element = mj_spec.body(name)
        element.pos = data.xmat[parent].reshape(3, 3).T @ (data.xpos[body] - data.xpos[parent])
        element.quat = quat
        element.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    for actuator in list(mj_spec.actuators):
        if actuator.target.startswith(held):
            mj_spec.delete(actuator)
    for joint in list(mj_spec.joints):
        if joint.name.startswith(held):
            mj_spec.delete(joint)


@functools.lru_cache(maxsize=None)
def build_model(spec: RobotSpec, boxes: tuple[BoxSpec, ...]) -> mujoco.MjModel:
    """The compiled, servo-driven model of ``spec`` with ``boxes`` (cached per process; never mutate it)."""
    mj_spec = mujoco.MjSpec.from_string(compose_xml(spec, boxes))
    _to_servos(mj_spec, spec)
    mj_spec.option.timestep = TIMESTEP
    first = mj_spec.compile()
    _exclude_static_parents(mj_spec, first)
    _weld_held_arms(mj_spec, spec, first)
    return mj_spec.compile()


def _exclude_static_parents(mj_spec: mujoco.MjSpec, model: mujoco.MjModel) -> None:
    """Exclude contacts between each robot arm's first moving link and the static mount it hangs from.

    MuJoCo filters parent-child contacts except when the parent is welded to the world, as robosuite's
    robot bases are; Sawyer's first link otherwise rubs on its base and its shoulder joint sticks.
    """
    for body in range(1, model.nbody):
        parent = model.body_parentid[body]
        name = model.body(body).name
        if model.body_weldid[parent] == 0 and model.body_jntnum[body] > 0 and name.startswith(ROBOT_PREFIX):
            mj_spec.add_exclude(bodyname1=model.body(parent).name, bodyname2=name)


def table_top(model: mujoco.MjModel) -> np.ndarray:
    """World position of the table-top centre: the origin of the table frame."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data.site("table_top").xpos.copy()
