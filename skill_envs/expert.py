"""A scripted, IK-based expert for the Reach / Push / Slide environments.

The expert reads the simulator (it is privileged) and chains short motion primitives, each named after
the skill it performs (``reach``, ``descend``, ``push``, ``lift``, ...). Every control step it turns a
Cartesian waypoint into joint-position deltas with damped least squares (:func:`skill_envs.ik.ik_delta`)
and emits the env's normalised 8-D action. It seeds the demonstration corpora.

A primitive that lasts longer than a skill (a long push, a long reach, holding a pose) is executed as a
chain of skill *instances* of about 12-16 steps (``ExpertConfig.instance_steps``): each instance
re-plans from the state at its start (it re-estimates the rest of the motion from the remaining distance
and, for a push, the progress rate so far, and takes an equal share of it), while the primitive keeps
re-aiming at its goal every step. ``segment`` counts the instances, ``step_skill`` names the primitive
that chose the last action (its label).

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

import math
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
    """Travel height of the end effector: above the block centre when approaching it, above the table when
    lifting off."""
    push_height: float = 0.03
    """End-effector height above the table while descending to and pushing a block (the fingertips, about
    1.5 cm lower, then span the block's middle)."""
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
    max_lateral_error: float = 0.02
    """Largest sideways offset from the push line before the expert backs off and re-approaches."""
    stall_steps: int = 20
    """Push steps without ``stall_progress`` of red-to-green progress after which the expert lifts and
    re-approaches (e.g. the fingers ride on the block's edge and press it into the table)."""
    stall_progress: float = 0.004
    """Progress (m) that resets the stall counter while pushing."""
    backoff_gain: float = 2.0
    """While off the push line, the pusher backs away from the block by this many times its sideways
    offset, so that it corrects the offset out of contact instead of dragging the block sideways."""
    max_backoff: float = 0.03
    """Largest such back-off (m)."""
    pressed_depth: float = 0.0015
    """Sinking of the red block below its resting height (m) that means the fingers press it down."""
    raise_step: float = 0.002
    """Rise of the push height per step while the block is pressed down."""
    max_raise: float = 0.012
    """Largest such rise above ``push_height``."""
    posture_offset: tuple[float, ...] | None = None
    """Offset (rad, 7 values) of the null-space posture target from the home pose: another arm posture
    for the same end-effector path (the arm is redundant)."""
    posture_gain: float = 0.1
    """Null-space pull toward the home pose, per step (fraction of the joint-space gap)."""
    clearance: float = 0.08
    """Arm-to-torso distance below which the null space pushes the arm away from the robot's body."""
    clearance_gain: float = 0.5
    """Strength of that push (radians per metre of Jacobian-mapped displacement at zero distance)."""
    start_clearance: float = 0.01
    """Arm/body geom pairs closer than this at the episode's start (neighbours such as a shoulder and the
    torso it is mounted on) are ignored by the clearance term."""
    instance_steps: tuple[int, int] = (12, 16)
    """Shortest and longest skill instance (steps): a primitive expected to last longer than the longest
    is split into repeated instances of equal share, each between the two where the estimate allows."""
    push_rate: float = 0.004
    """Expected red-to-green progress per push step (m) before a push has measured its own."""
    lag_steps: int = 3
    """Steps the servos lag behind a commanded motion (added to a motion's duration estimate)."""


def varied_config(rng: np.random.Generator, spread: float = 0.2, posture_spread: float = 0.08) -> ExpertConfig:
    """An :class:`ExpertConfig` with travel speed and hover height scaled by up to ``1 ± spread``, a
    pushing speed by ``1 - spread`` to 1 and a standoff by 1 to ``1 + spread`` (faster pushes lose the
    block more often), and a null-space posture offset of up to ``posture_spread`` rad per joint, all
    drawn from ``rng``.

    Demos of one task then differ in speed, approach and arm posture (the corpus needs directed but
    varied demonstrations).
    """
    base = ExpertConfig()

    def scaled(value: float) -> float:
        return float(value * rng.uniform(1.0 - spread, 1.0 + spread))

    return ExpertConfig(
        max_speed=scaled(base.max_speed),
        push_speed=float(base.push_speed * rng.uniform(1.0 - spread, 1.0)),
        hover_height=scaled(base.hover_height),
        standoff=float(base.standoff * rng.uniform(1.0, 1.0 + spread)),
        posture_offset=tuple(rng.uniform(-posture_spread, posture_spread, 7).tolist()),
    )


class ScriptedExpert:
    """Solves the low-level env it is given (any robot); ``skill`` names the primitive being executed,
    ``step_skill`` the one that chose the last action, ``segment`` the index of its skill instance."""

    def __init__(self, env, config: ExpertConfig | None = None):
        self.env = env.unwrapped
        self.config = config or ExpertConfig()
        self.task = self.env.task.name
        self.skill = "reach"
        offset = self.config.posture_offset
        self._posture = self.env.robot.spec.home + (0.0 if offset is None else np.asarray(offset))

        self._quat: np.ndarray | None = None
        self._retreat_at: np.ndarray | None = None
        self._best_dist = np.inf
        self._stall = 0
        self._clearance_pairs = self._body_geom_pairs()
        self._reset_instances()

    def reset(self) -> None:
        """Start a new episode (call after ``env.reset``)."""
        self.skill = "reach"
        self._quat = None
        self._retreat_at = None
        self._best_dist = np.inf
        self._stall = 0
        self._reset_instances()

    def _reset_instances(self) -> None:
        self.step_skill = self.skill
        self.segment = 0
        self._acting = self.skill
        self._instance_skill: str | None = None
        self._instance_steps = 0
        self._instance_budget = 0
        self._steps = 0
        self._phase_start = (0, 0.0)  # (step, red-to-green distance) when the current primitive began
        self._target: np.ndarray | None = None  # last commanded target and speed (for duration estimates)
        self._speed = self.config.max_speed
        self._reached = False
        self._extended = False

    @property
    def finished(self) -> bool:
        """Whether the expert's motion is over: at the block (Reach) or risen off the blocks (Push, Slide);
        from then on it holds its pose."""
        if self.task == "Reach":
            return self.skill == "descend" and self._reached
        return self.skill == "rest"

    # ---------------------------------------------------------------------------------- control
    def act(self, obs=None) -> np.ndarray:
        """The action for the current state (``obs`` is accepted for policy-like use; the sim is read)."""
        if self._quat is None:  # gripper down, wrist yaw as at the start of the episode
            self._quat = self._down_orientation(self._site_axis(0))
        action = self._reach() if self.task == "Reach" else self._push()
        self._count_instance(self._acting)
        return action

    # -------------------------------------------------------------------------------- instances
    def _count_instance(self, skill: str) -> None:
        """Book the step just chosen by ``skill``: a new instance when the primitive changes or the
        current instance has used its step budget (then the budget is re-planned)."""
        if skill != self._instance_skill:
            self._phase_start = (self._steps, self._progress_measure(skill))
            self._extended = False
        elif self._instance_steps >= self._instance_budget and not self._extended:
            # about to split: if the primitive should end within a few steps, let this instance finish it
            # instead of leaving a stub instance (the first estimate of a motion runs short)
            remaining = self._remaining_steps(skill)
            if remaining <= self.config.instance_steps[0] / 2:
                self._instance_budget += math.ceil(remaining) + 1
                self._extended = True
        if skill != self._instance_skill or self._instance_steps >= self._instance_budget:
            if self._instance_skill is not None:
                self.segment += 1
            self._instance_skill, self._instance_steps = skill, 0
            self._instance_budget = self._plan_instance(skill)
            self._extended = False
        self._instance_steps += 1
        self._steps += 1
        self.step_skill = skill

    def _plan_instance(self, skill: str) -> int:
        """Step budget of an instance of ``skill`` starting now: an equal share of the primitive's
        expected remaining duration, between ``instance_steps`` where it allows (the longest when the
        primitive should end within it)."""
        low, high = self.config.instance_steps
        remaining = self._remaining_steps(skill)
        if remaining <= high:
            return high
        if not np.isfinite(remaining):
            return (low + high) // 2
        share = remaining / math.ceil(remaining / high)
        return int(np.clip(round(share), low, high))

    def _remaining_steps(self, skill: str) -> float:
        """Expected remaining steps of the current primitive (inf: it holds a pose until the episode ends)."""
        cfg = self.config
        start_step, start_measure = self._phase_start
        elapsed = self._steps - start_step
        measure = self._progress_measure(skill)
        if skill == "push":
            left = max(measure - self._push_done_distance(), 0.0)
            rate = cfg.push_rate
            if elapsed >= 2 * cfg.lag_steps:
                rate = max((start_measure - measure) / elapsed, 0.25 * cfg.push_rate)
            return left / rate + cfg.lag_steps
        if self._target is None or (self.finished and self._reached):
            return np.inf  # holding a pose
        if elapsed >= cfg.lag_steps and start_measure - measure > 0.25 * self._speed * elapsed:
            return measure / ((start_measure - measure) / elapsed)  # at the rate measured so far
        return measure / max(self._speed, 1e-6) + cfg.lag_steps

    def _progress_measure(self, skill: str) -> float:
        """What the current primitive reduces: red-to-green distance (push), else distance to its target."""
        if skill == "push":
            return self._goal_distance()
        if self._target is None:
            return 0.0
        return float(np.linalg.norm(self._target - self.env.eef_pos()))

    def _goal_distance(self) -> float:
        """Red-to-green distance in the table plane (0 in Reach)."""
        if self.task == "Reach":
            return 0.0
        red, green = self.env.object_positions()[:2]
        return float(np.linalg.norm((green - red)[:2]))

    def _push_done_distance(self) -> float:
        return self.env.task.distance_threshold - 0.012

    def _move(self, target: np.ndarray, quat: np.ndarray, gripper: float, speed: float) -> tuple[np.ndarray, bool]:
        """Action toward ``target`` (table frame) at most ``speed`` away, and whether it is reached."""
        env = self.env
        error = target - env.eef_pos()
        norm = np.linalg.norm(error)
        step = error if norm <= speed else error * (speed / norm)
        waypoint = env.eef_pos() + step + env.table_origin
        q = env.robot.joint_positions(env.data)
        posture = q + self.config.posture_gain * (self._posture - q) + self._clearance_step()
        dq = ik_delta(env.model, env.data, env.robot, waypoint, quat, posture=posture, posture_gain=1.0)
        joints = self.config.joint_gain * dq / env.action_scale
        largest = np.abs(joints).max()
        if largest > 1.0:
            joints /= largest  # scale, don't clip: clipping joints one by one bends the Cartesian path
        action = np.append(joints, gripper)
        self._target, self._speed = np.array(target, dtype=np.float64), speed
        self._reached = bool(norm < self.config.tolerance)
        return action, self._reached

    def _reach(self) -> np.ndarray:
        cfg = self.config
        block = self.env.object_positions()[0]
        above = block + (0.0, 0.0, cfg.hover_height)
        quat = self._quat
        self._acting = self.skill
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
        done_dist = self._push_done_distance()
        if np.linalg.norm(to_goal) < done_dist and self.skill in ("push", "retreat", "rest"):
            self.skill = "retreat" if self.skill == "push" else self.skill
        self._acting = self.skill  # the primitive that chooses this step's action
        if self.skill == "reach":
            action, done = self._move(start + (0, 0, cfg.hover_height), quat, OPEN, cfg.max_speed)
            if done:
                self.skill = "descend"
            return action
        if self.skill == "descend":
            # push_height is above the table, as in push (not above the block's centre, which left the
            # fingertips on the block's top edge: they tipped it and pressed it into the table)
            low = start * (1, 1, 0) + (0, 0, cfg.push_height)
            action, done = self._move(low, quat, CLOSED, cfg.max_speed)
            if done:
                self.skill = "push"
                self._best_dist, self._stall = np.linalg.norm(to_goal), 0
                self._raise = 0.0
            return action
        if self.skill == "push":
            # fingers riding on the block's top edge press it into the table: push a little higher
            if red[2] < self.env.box_half_z[0] - cfg.pressed_depth:
                self._raise = min(self._raise + cfg.raise_step, cfg.max_raise)
            rel = (eef - red)[:2]
            lateral = abs(rel[0] * u[1] - rel[1] * u[0])
            behind = -(rel @ u)
            # stalled: the block is jammed against the fingers' side (or the arm against its limits)
            if np.linalg.norm(to_goal) < self._best_dist - cfg.stall_progress:
                self._best_dist, self._stall = np.linalg.norm(to_goal), 0
            else:
                self._stall += 1
            if lateral > cfg.max_lateral_error or behind < 0.01 or self._stall > cfg.stall_steps:
                self.skill = "lift"
            # aim at the contact point behind the block; advance only once lined up behind it, and while
            # off the line back away from the block so that the sideways correction does not drag it along
            lined_up = lateral < 0.5 * cfg.max_lateral_error
            forward = 3 * cfg.push_speed if lined_up else -min(cfg.backoff_gain * lateral, cfg.max_backoff)
            target = red + (forward - cfg.contact_offset) * u3
            target[2] = cfg.push_height + self._raise
            action, _ = self._move(target, quat, CLOSED, cfg.push_speed)
            return action
        if self.skill == "lift":
            action, done = self._move(eef * (1, 1, 0) + (0, 0, cfg.hover_height), quat, OPEN, cfg.max_speed)
            if done:
                self.skill = "reach"
            return action
        # retreat: rise straight up from the blocks, then rest there
        if self._retreat_at is None:
            self._retreat_at = eef * (1, 1, 0) + (0, 0, cfg.hover_height)
        action, reached = self._move(self._retreat_at, quat, OPEN, cfg.max_speed)
        if reached:
            self.skill = "rest"
        return action

    def _body_geom_pairs(self) -> list[tuple[int, int]]:
        """(arm link geom, body geom) pairs the clearance term keeps apart.

        Body geoms are the robot's collision geoms that the controlled arm's joints do not move (torso,
        head, pedestal); pairs already within ``start_clearance`` at the episode's start pose (e.g. the
        shoulder next to the torso it is mounted on) are left out, as the null space cannot change them.
        """
        model, data, robot = self.env.model, self.env.data, self.env.robot
        arm_prefix = f"robot0_{robot.spec.arm}_"
        jacp = np.zeros((3, model.nv))
        arm, body = [], []
        for g in range(model.ngeom):
            name = model.geom(g).name
            if not name.startswith("robot0_") or not (model.geom_contype[g] or model.geom_conaffinity[g]):
                continue
            mujoco.mj_jacBody(model, data, jacp, None, model.geom_bodyid[g])
            moved = np.abs(jacp[:, robot.dof_idx]).max() > 0
            if name.startswith(arm_prefix) and moved:
                arm.append(g)
            elif not name.startswith(("robot0_left_", "robot0_right_")) and not moved:
                body.append(g)
        clearance = self.config.clearance
        return [
            (a, b)
            for a in arm
            for b in body
            if mujoco.mj_geomDistance(model, data, a, b, clearance, None) >= self.config.start_clearance
        ]

    def _clearance_step(self) -> np.ndarray:
        """Joint displacement (7,) that moves the arm's links away from the robot's own body.

        For each arm link closer than ``clearance`` to the torso/head, the closest point is pushed along
        the separating direction through the transposed Jacobian, weighted by how deep into the margin
        it is. :func:`ik_delta` applies it in the null space, so the end-effector motion is unchanged.
        It keeps Baxter's elbow/forearm off the torso; the upper-elbow link next to the shoulder (within
        ``start_clearance`` at home) is out of its reach, which is why Baxter's object ranges stay
        away from the table's centre line.
        """
        cfg, env = self.config, self.env
        model, data, robot = env.model, env.data, env.robot
        step = np.zeros(len(robot.dof_idx))
        if cfg.clearance_gain <= 0 or not self._clearance_pairs:
            return step
        fromto = np.zeros(6)
        jacp = np.zeros((3, model.nv))
        for arm_geom, body_geom in self._clearance_pairs:
            dist = mujoco.mj_geomDistance(model, data, arm_geom, body_geom, cfg.clearance, fromto)
            if dist >= cfg.clearance:
                continue
            away = fromto[:3] - fromto[3:]
            norm = np.linalg.norm(away)
            if norm < 1e-9:  # touching/penetrating: push away from the body geom's centre
                away = fromto[:3] - data.geom_xpos[body_geom]
                norm = max(np.linalg.norm(away), 1e-9)
            mujoco.mj_jac(model, data, jacp, None, fromto[:3], model.geom_bodyid[arm_geom])
            weight = (cfg.clearance - dist) / cfg.clearance
            step += cfg.clearance_gain * weight * jacp[:, robot.dof_idx].T @ (away / norm)
        return step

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
