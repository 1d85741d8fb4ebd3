"""Damped-least-squares inverse kinematics on ``mj_jacSite`` for a :class:`~skill_envs.robots.Robot`."""

from __future__ import annotations

import mujoco
import numpy as np

from skill_envs.robots.robot import Robot

# Grip-site orientation with the gripper pointing straight down (site z axis along -world z).
DOWN_QUAT = np.array([0.0, 1.0, 0.0, 0.0])


def orientation_error(current_quat: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) that turns ``current_quat`` into ``target_quat``, in the world frame."""
    inverse = np.empty(4)
    mujoco.mju_negQuat(inverse, current_quat)
    delta = np.empty(4)
    mujoco.mju_mulQuat(delta, target_quat, inverse)
    error = np.empty(3)
    mujoco.mju_quat2Vel(error, delta, 1.0)
    return error


def update_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Recompute what :func:`ik_delta` reads (body poses and the Jacobian's dof axes) from ``qpos``."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def ik_delta(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: Robot,
    target_pos: np.ndarray,
    target_quat: np.ndarray | None = DOWN_QUAT,
    *,
    damping: float = 0.05,
    rot_weight: float = 0.3,
    posture: np.ndarray | None = None,
    posture_gain: float = 0.1,
) -> np.ndarray:
    """Joint displacement (7,) that moves the end effector toward ``target_pos`` / ``target_quat``.

    Solves ``J dq = e`` by damped least squares; ``posture`` (7,) pulls the null space toward a joint
    configuration (the home pose by default), which keeps the redundant arm away from odd postures.
    Needs up-to-date kinematics and com-based quantities in ``data`` (a step, or :func:`update_kinematics`).
    """
    jacp, jacr = robot.ee_jacobian(model, data)
    error = np.asarray(target_pos) - robot.ee_pos(data)
    jac = jacp
    if target_quat is not None:
        rot_error = orientation_error(robot.ee_quat(data), target_quat)
        jac = np.vstack([jacp, rot_weight * jacr])
        error = np.concatenate([error, rot_weight * rot_error])
    jjt = jac @ jac.T + damping**2 * np.eye(jac.shape[0])
    pinv = jac.T @ np.linalg.solve(jjt, np.eye(jac.shape[0]))
    dq = pinv @ error
    posture = robot.spec.home if posture is None else posture
    null = np.eye(jac.shape[1]) - pinv @ jac
    dq += posture_gain * null @ (posture - robot.joint_positions(data))
    return dq


def solve_ik(
    model: mujoco.MjModel,
    robot: Robot,
    target_pos: np.ndarray,
    target_quat: np.ndarray | None = DOWN_QUAT,
    *,
    initial_qpos: np.ndarray | None = None,
    posture: np.ndarray | None = None,
    iterations: int = 300,
    tolerance: float = 1e-4,
) -> tuple[np.ndarray, float]:
    """Arm joint angles (7,) that put the end effector at the target pose, and the remaining position error.

    Iterates :func:`ik_delta` kinematically on a scratch ``MjData`` from ``initial_qpos`` (default: home),
    with the null space pulled toward ``posture`` (default: home); no dynamics, no collision checks.
    """
    data = mujoco.MjData(model)
    robot.set_home(data, robot.spec.home if initial_qpos is None else initial_qpos)
    limits = robot.joint_limits
    for _ in range(iterations):
        update_kinematics(model, data)
        q = robot.joint_positions(data)
        dq = ik_delta(model, data, robot, target_pos, target_quat, damping=0.02, posture=posture)
        data.qpos[robot.qpos_idx] = np.clip(q + dq, limits[:, 0], limits[:, 1])
        if np.linalg.norm(dq) < tolerance:
            break
    mujoco.mj_kinematics(model, data)
    return robot.joint_positions(data).copy(), float(np.linalg.norm(target_pos - robot.ee_pos(data)))
