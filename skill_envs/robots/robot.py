"""A :class:`Robot` binds a :class:`RobotSpec` to a compiled model: indices, limits, state and commands."""

from __future__ import annotations

import mujoco
import numpy as np

from skill_envs.robots.base import ARM_DOF, RobotSpec
from skill_envs.scene import GRIPPER_PREFIX, arm_joint_names

# Left-finger joint positions of robosuite's RethinkGripper (m); the right finger mirrors it. The servo's
# control range opens the fingers to +0.0115 (4.3 cm between pads); the joint limit stops closing at
# -0.0115, and the closed command aims past it so the fingers squeeze.
FINGER_OPEN = 0.0115
FINGER_CLOSED = -0.0115
FINGER_SQUEEZE = -0.020833


class Robot:
    """The controlled arm of ``spec`` inside ``model``.

    The action convention is robosuite's: joint-position deltas in radians for the 7 arm joints and a
    gripper command in ``[-1, 1]`` (-1 open, +1 closed). The skill state is the 7 arm joint angles and
    the gripper opening in ``[0, 1]`` (0 closed, 1 open).
    """

    def __init__(self, spec: RobotSpec, model: mujoco.MjModel):
        self.spec = spec
        self.name = spec.name
        joints = [model.joint(n) for n in arm_joint_names(spec.arm, spec.model_name)]
        self.qpos_idx = np.array([j.qposadr[0] for j in joints])
        self.qvel_idx = np.array([j.dofadr[0] for j in joints])
        self.dof_idx = self.qvel_idx
        self.joint_limits = np.stack([j.range for j in joints]).astype(np.float64)  # (7, 2)
        self._lower, self._upper = self.joint_limits[:, 0].copy(), self.joint_limits[:, 1].copy()
        by_joint = {model.actuator_trnid[i, 0]: i for i in range(model.nu)}
        self.arm_act_idx = np.array([by_joint[j.id] for j in joints])
        left = model.joint(f"{GRIPPER_PREFIX}{spec.arm}_l_finger_joint")
        right = model.joint(f"{GRIPPER_PREFIX}{spec.arm}_r_finger_joint")
        self.finger_qpos_idx = np.array([left.qposadr[0], right.qposadr[0]])
        self.finger_act_idx = np.array([by_joint[left.id], by_joint[right.id]])
        self.ee_site = model.site(f"{GRIPPER_PREFIX}{spec.arm}_grip_site").id
        robot_bodies = [
            i for i in range(model.nbody) if model.body(i).name.startswith(("robot0_", GRIPPER_PREFIX))
        ]
        self.body_ids = np.array(robot_bodies)

    # ----------------------------------------------------------------------------------------- state
    def joint_positions(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_idx]

    def joint_velocities(self, data: mujoco.MjData) -> np.ndarray:
        return data.qvel[self.qvel_idx]

    def finger_positions(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.finger_qpos_idx]

    def gripper_opening(self, data: mujoco.MjData) -> float:
        """Gripper opening in ``[0, 1]``: 0 fully closed, 1 fully open."""
        qpos = data.qpos
        width = 0.5 * (qpos[self.finger_qpos_idx[0]] - qpos[self.finger_qpos_idx[1]])
        return min(max((width - FINGER_CLOSED) / (FINGER_OPEN - FINGER_CLOSED), 0.0), 1.0)

    def skill_state(self, data: mujoco.MjData) -> np.ndarray:
        """The 8-D skill state: 7 arm joint angles + gripper opening."""
        return np.append(data.qpos[self.qpos_idx], self.gripper_opening(data))

    def ee_pos(self, data: mujoco.MjData) -> np.ndarray:
        """End-effector (grip site) position in the world frame."""
        return data.site_xpos[self.ee_site]

    def ee_quat(self, data: mujoco.MjData) -> np.ndarray:
        """End-effector orientation as a (w, x, y, z) quaternion in the world frame."""
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[self.ee_site])
        return quat

    # -------------------------------------------------------------------------------------- commands
    def set_home(self, data: mujoco.MjData, arm_qpos: np.ndarray | None = None) -> None:
        """Put the controlled arm at its home pose (or at ``arm_qpos``), servos on target, gripper open.

        Other arms need nothing: they are welded at their home pose (:mod:`skill_envs.scene`).
        """
        arm_qpos = self.spec.home if arm_qpos is None else arm_qpos
        data.qpos[self.qpos_idx] = arm_qpos
        data.ctrl[self.arm_act_idx] = arm_qpos
        self.command_gripper(data, -1.0)
        data.qpos[self.finger_qpos_idx] = [FINGER_OPEN, -FINGER_OPEN]

    def command_joints(self, data: mujoco.MjData, target: np.ndarray) -> None:
        """Set the arm servos' targets, clipped to the joint limits."""
        data.ctrl[self.arm_act_idx] = np.minimum(np.maximum(target, self._lower), self._upper)

    def command_gripper(self, data: mujoco.MjData, command: float) -> None:
        """Gripper command in ``[-1, 1]``: -1 open, +1 closed, linear in between."""
        closed = 0.5 * (1.0 + command)
        left = FINGER_OPEN + closed * (FINGER_SQUEEZE - FINGER_OPEN)
        data.ctrl[self.finger_act_idx] = (left, -left)

    def ee_jacobian(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Translational and rotational Jacobians (3, 7) of the end effector w.r.t. the arm joints."""
        jacp = np.zeros((3, model.nv))
        jacr = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, self.ee_site)
        return jacp[:, self.dof_idx], jacr[:, self.dof_idx]


__all__ = ["Robot", "ARM_DOF"]
