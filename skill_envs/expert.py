"""A scripted, IK-based expert for the Reach / Push / Slide environments.

The expert reads the simulator (it is privileged) and chains short motion primitives, each named after
the skill it performs (``reach``, ``descend``, ``push``, ``lift``, ...). Every control step it turns a
Cartesian waypoint into joint-position deltas with damped least squares (:func:`skill_envs.ik.ik_delta`)
and emits the env's normalised 8-D action. It seeds the demonstration corpora.

Example::

    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    obs, info = env.reset(seed=0)
    expert = ScriptedExpert(env)
    while True:
        obs, reward, terminated, truncated, info = env.step(expert.act(obs))
        if terminated or truncated:
            break
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skill_envs.ik import ik_delta

OPEN, CLOSED = -1.0, 1.0


@dataclass
class ExpertConfig:
    """Motion parameters of the scripted expert (table-frame metres, per 20 Hz control step)."""

    max_speed: float = 0.02
    """Largest end-effector displacement commanded per step."""
    push_speed: float = 0.012
    """End-effector speed while pushing a block."""
    hover_height: float = 0.10
    """Height of the end effector above the table when travelling over blocks."""
    push_height: float = 0.03
    """End-effector height while pushing (the fingertips then meet the block's middle)."""
    standoff: float = 0.065
    """Distance behind the block's centre where a push starts."""
    contact_offset: float = 0.03
    """Distance of the end effector behind the block's centre while pushing."""
    reach_height: float = 0.03
    """Height above the block centre at which Reach stops."""
    tolerance: float = 0.015
    """Waypoint tolerance."""
    joint_gain: float = 2.0
    """Joint displacement commanded per unit of IK displacement (the servos cover about half a step's target)."""
    max_lateral_error: float = 0.03
    """Largest sideways offset from the push line before the expert backs off and re-approaches."""


class ScriptedExpert:
    """Solves the low-level env it is given (any robot); ``skill`` names the primitive being executed."""

    def __init__(self, env, config: ExpertConfig | None = None):
        self.env = env.unwrapped
        self.config = config or ExpertConfig()
        self.task = self.env.task.name
        self.skill = "reach"

        self._quat: np.ndarray | None = None

    def reset(self) -> None:
        """Start a new episode (call after ``env.reset``)."""
        self.skill = "reach"
        self._quat = None

    # ---------------------------------------------------------------------------------- control
    def act(self, obs=None) -> np.ndarray:
        """The action for the current state (``obs`` is accepted for policy-like use; the sim is read)."""
        if self._quat is None:  # gripper down, wrist yaw as at the start of the episode
            self._quat = self._down_orientation(self._site_axis(0))
        if self.task == "Reach":
            return self._reach()
        return self._push()

    def _move(self, target: np.ndarray, quat: np.ndarray, gripper: float, speed: float) -> tuple[np.ndarray, bool]:
        """Action toward ``target`` (table frame) at most ``speed`` away, and whether it is reached."""
        env = self.env
        error = target - env.eef_pos()
        norm = np.linalg.norm(error)
        step = error if norm <= speed else error * (speed / norm)
        waypoint = env.eef_pos() + step + env.table_origin
        dq = ik_delta(env.model, env.data, env.robot, waypoint, quat)
        joints = self.config.joint_gain * dq / env.action_scale
        largest = np.abs(joints).max()
        if largest > 1.0:
            joints /= largest  # scale, don't clip: clipping joints one by one bends the Cartesian path
        action = np.append(joints, gripper)
        return action, bool(norm < self.config.tolerance)

    def _reach(self) -> np.ndarray:
        cfg = self.config
        block = self.env.object_positions()[0]
        above = block + (0.0, 0.0, cfg.hover_height)
        quat = self._quat
        if self.skill == "reach":
            action, done = self._move(above, quat, OPEN, cfg.max_speed)
            if done or np.linalg.norm((self.env.eef_pos() - above)[:2]) < cfg.tolerance:
                self.skill = "descend"
            return action
        action, _ = self._move(block + (0.0, 0.0, cfg.reach_height), quat, OPEN, cfg.max_speed)
        return action

    def _push(self) -> np.ndarray:
        cfg = self.config
        red, green = self.env.object_positions()[:2]
        eef = self.env.eef_pos()
        to_goal = (green - red)[:2]
        u = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        u3 = np.array([u[0], u[1], 0.0])
        quat = self._quat
        start = red - cfg.standoff * u3
        done_dist = self.env.task.distance_threshold - 0.012
        if np.linalg.norm(to_goal) < done_dist and self.skill in ("push", "retreat", "rest"):
            self.skill = "retreat" if self.skill == "push" else self.skill
        if self.skill == "reach":
            action, done = self._move(start + (0, 0, cfg.hover_height), quat, OPEN, cfg.max_speed)
            if done:
                self.skill = "descend"
            return action
        if self.skill == "descend":
            action, done = self._move(start + (0, 0, cfg.push_height), quat, CLOSED, cfg.max_speed)
            if done:
                self.skill = "push"
            return action
        if self.skill == "push":
            rel = (eef - red)[:2]
            lateral = abs(rel[0] * u[1] - rel[1] * u[0])
            behind = -(rel @ u)
            if lateral > cfg.max_lateral_error or behind < 0.01:
                self.skill = "lift"
            # aim at the contact point behind the block; advance only once lined up behind it
            forward = 3 * cfg.push_speed if lateral < 0.5 * cfg.max_lateral_error else 0.0
            target = red + (forward - cfg.contact_offset) * u3
            target[2] = cfg.push_height
            action, _ = self._move(target, quat, CLOSED, cfg.push_speed)
            return action
        if self.skill == "lift":
            action, done = self._move(eef * (1, 1, 0) + (0, 0, cfg.hover_height), quat, OPEN, cfg.max_speed)
            if done:
                self.skill = "reach"
            return action
        # retreat: rise straight up from the blocks and stay there
        if self.skill == "retreat":
            self._retreat_at = eef * (1, 1, 0) + (0, 0, cfg.hover_height)
            self.skill = "rest"
        action, _ = self._move(self._retreat_at, quat, OPEN, cfg.max_speed)
        return action

    def _site_axis(self, axis: int) -> np.ndarray:
        return self.env.data.site_xmat[self.env.robot.ee_site].reshape(3, 3)[:, axis]

    def _down_orientation(self, finger_axis: np.ndarray) -> np.ndarray:
        """Gripper pointing down, finger axis (site x) along the horizontal part of ``finger_axis``.

        Of the two opposite finger axes the one nearer the current wrist yaw is used.
        """
        x = np.array([finger_axis[0], finger_axis[1], 0.0])
        x /= max(np.linalg.norm(x), 1e-9)
        if x @ self._site_axis(0) < 0:
            x = -x
        z = np.array([0.0, 0.0, -1.0])
        y = np.cross(z, x)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
        return quat
