""":meth:`ManipulationEnv.step` for many sub-environments at once, bit for bit.

The single env's step is ~0.15-0.2 ms of Python around ~0.6 ms of ``mj_step``; stepped whole on a thread
pool, that Python holds the GIL while another thread could simulate (the old vector env's threads spent
~30% of their time waiting for it). Here the Python runs once per vector step, on ``(num_envs, ...)``
arrays, in the calling thread; the pool threads run each row's ``mj_step`` (GIL released) with a few
microseconds of copying around it. Each line mirrors the single env's (cited in the comments); elementwise
float operations give the same bits on an array as on its rows, and ``tests/skill_envs/test_vector_envs.py``
checks every output bit for bit against ``gym.make`` envs. A sub-env whose physics fails takes the single
env's own code path.

``mujoco.rollout`` is not used: it restarts each trajectory from ``mjSTATE_FULLPHYSICS`` (no solver warm
start, warning counters cleared, stops at the first warning) on per-thread scratch ``MjData``, so a step
would differ from the env's ``mj_step(nstep=N_SUBSTEPS)`` on its own ``MjData``, which is already one C call.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import mujoco
import numpy as np

from skill_envs.envs.manipulation import _BADQACC, _BADQPOS, _BADQVEL, ManipulationEnv, _copy_obs
from skill_envs.robots import ARM_DOF
from skill_envs.robots.robot import FINGER_CLOSED, FINGER_OPEN, FINGER_SQUEEZE
from skill_envs.scene import N_SUBSTEPS

__all__ = ["LowLevelBatch", "LowLevelStep"]


class LowLevelStep:
    """What :meth:`ManipulationEnv.step` returned for each of sub-envs ``rows`` (row ``j`` is ``rows[j]``).

    Attributes:
        obs: The observations, ``(len(rows), ...)`` per key.
        rewards: ``(len(rows),)`` float64.
        broken: ``(len(rows),)`` bool: the physics failed (the single env's ``truncated``).
        info: Each info key's values, ``(len(rows), ...)`` (broken rows included).
        error_infos: The info dicts of the broken rows (they also hold ``physics_error``), by row.
    """

    def __init__(self, rows: list[int], obs: dict[str, np.ndarray], rewards: np.ndarray, broken: np.ndarray,
                 info: dict[str, np.ndarray], error_infos: dict[int, dict[str, Any]]):
        self.rows, self.obs, self.rewards, self.broken = rows, obs, rewards, broken
        self.info, self.error_infos = info, error_infos
        self.terminated = np.zeros(len(rows), dtype=np.bool_)  # manipulation episodes never terminate
        self.truncated = broken
        self.regular = ~broken
        """Rows whose info is exactly ``{key: info[key][j]}`` (a broken row's also has ``physics_error``)."""

    def info_of(self, j: int) -> dict[str, Any]:
        """Row ``j``'s info dict, as the single env returns it (same keys, order and types)."""
        if j in self.error_infos:
            return self.error_infos[j]
        return {key: (float(values[j]) if values.ndim == 1 else values[j].copy()) for key, values in self.info.items()}


class LowLevelBatch:
    """Steps any subset of ``envs`` (unwrapped :class:`ManipulationEnv`, one id and constructor arguments,
    one shared ``MjModel``) as their own ``step`` would.

    A step is three phases: the servo commands of all rows as array operations; one task per pool thread
    that, for each of its rows, writes the controls, runs ``mj_step`` (GIL released), checks the physics
    and copies the few ``MjData`` values the observation needs (a few microseconds of Python between long
    stretches of C, so the threads rarely wait for each other); then the observations, rewards and infos
    of all rows as array operations. It keeps views of each sub-env's ``MjData`` arrays (their memory never
    moves) and updates the sub-envs' own state (``_last_obs``, ``_broken``, the warning count) as ``step`` does.
    """

    def __init__(self, envs: list[ManipulationEnv], pool):
        first = envs[0]
        if any(env._init_kwargs != first._init_kwargs or env.model is not first.model for env in envs):
            raise ValueError("LowLevelBatch needs sub-envs of one id built with the same arguments")
        self.envs, self.pool, self.model = envs, pool, first.model
        self.task, robot = first.task, first.robot
        self._datas = datas = [env.data for env in envs]
        self._qpos, self._qvel, self._ctrl = [d.qpos for d in datas], [d.qvel for d in datas], [d.ctrl for d in datas]
        self._warnings = [d.warning.number for d in datas]
        self._ee_xpos = [d.site_xpos[robot.ee_site] for d in datas]
        self._ee_xmat = [d.site_xmat[robot.ee_site] for d in datas]
        boxes = _columns(first.box_body_ids)  # views of the boxes' rows of xpos where they are consecutive
        self._box_xpos = [d.xpos[boxes] if isinstance(boxes, slice) else None for d in datas]
        self._xpos = [d.xpos for d in datas]
        # column indices as slices where they are consecutive: indexing with a slice is several times cheaper
        self._qpos_idx, self._qvel_idx = _columns(robot.qpos_idx), _columns(robot.qvel_idx)
        self._finger_idx, self._fingers = _columns(robot.finger_qpos_idx), robot.finger_qpos_idx
        self._arm_act, self._finger_act = _columns(robot.arm_act_idx), robot.finger_act_idx
        commanded = sorted([*robot.arm_act_idx.tolist(), *robot.finger_act_idx.tolist()])
        self._all_commanded = commanded == list(range(first.model.nu))  # no other ctrl to carry over
        self._lower, self._upper = robot._lower, robot._upper
        self._scale, self._origin = first.action_scale, first.table_origin
        self._box_ids, self._box_vel_idx = first.box_body_ids, _columns(first._box_vel_idx)
        self._obs_dim, self._task_dim, self._boxes_end = first._obs_dim, first.task_obs_dim, first._boxes_end
        self._after: dict[int, _After] = {}  # reused buffers, by number of rows: read only within a step

    def step(self, rows: list[int], actions: np.ndarray) -> LowLevelStep:
        """Step sub-envs ``rows`` with ``actions`` (``(len(rows), 8)`` float64, checked and clipped as
        :meth:`ManipulationEnv._check_action` does)."""
        k, model = len(rows), self.model
        ctrl = self._controls(rows, actions)
        after = self._after.get(k) or self._after.setdefault(k, _After(k, model.nq, model.nv, len(self._box_ids)))
        after.broken[:] = False
        self.pool.run(partial(self._advance, rows, ctrl, after), range(k))
        broken = after.broken.copy()  # the buffer is reused by the next step
        if broken.any():
            good = np.flatnonzero(~broken).tolist()
            after = after.rows(good)
        else:
            good = None
        obs = self._observe(after)
        info = self._info(obs)
        rewards = sum(info[name] for name in self.task.reward_weights)  # 0 + term + term, as the single env
        private = {key: value.copy() for key, value in obs.items()}  # the caller may modify what it is given
        for j, i in enumerate(rows if good is None else [rows[j] for j in good]):
            self.envs[i]._last_obs = {key: value[j] for key, value in private.items()}
        if good is None:
            return LowLevelStep(rows, obs, np.asarray(rewards, dtype=np.float64), broken, info, {})
        return self._with_errors(rows, good, obs, rewards, broken, info)

    # ------------------------------------------------------------------------------------ helpers
    def _controls(self, rows: list[int], actions: np.ndarray) -> np.ndarray:
        """Every row's ``ctrl`` after Robot.command_joints and Robot.command_gripper, batched."""
        qpos = np.array([self._qpos[i] for i in rows])
        ctrl = np.empty((len(rows), self.model.nu)) if self._all_commanded else np.array([self._ctrl[i] for i in rows])
        target = qpos[:, self._qpos_idx] + self._scale * actions[:, :ARM_DOF]
        ctrl[:, self._arm_act] = np.minimum(np.maximum(target, self._lower), self._upper)
        closed = 0.5 * (1.0 + actions[:, ARM_DOF])
        left = FINGER_OPEN + closed * (FINGER_SQUEEZE - FINGER_OPEN)
        ctrl[:, self._finger_act[0]], ctrl[:, self._finger_act[1]] = left, -left
        return ctrl

    def _advance(self, rows: list[int], ctrl: np.ndarray, after: _After, j: int) -> None:
        """Row ``j`` on a pool thread: ManipulationEnv.step from the servo commands to the observation's inputs."""
        i = rows[j]
        data, qpos, qvel, warnings = self._datas[i], self._qpos[i], self._qvel[i], self._warnings[i]
        self._ctrl[i][:] = ctrl[j]
        mujoco.mj_step(self.model, data, nstep=N_SUBSTEPS)
        # ManipulationEnv._physics_error: more bad-qacc/qpos/qvel warnings than before, or a NaN / inf
        count = int(warnings[_BADQACC]) + int(warnings[_BADQPOS]) + int(warnings[_BADQVEL])
        if count > self.envs[i]._warning_count or not math.isfinite(qpos.sum() + qvel.sum()):
            after.broken[j] = True
            return
        mujoco.mj_kinematics(self.model, data)
        boxes = self._box_xpos[i]
        after.qpos[j], after.qvel[j], after.ee[j] = qpos, qvel, self._ee_xpos[i]
        after.boxes[j] = self._xpos[i][self._box_ids] if boxes is None else boxes
        mujoco.mju_mat2Quat(after.quat[j], self._ee_xmat[i])

    def _observe(self, after: _After) -> dict[str, np.ndarray]:
        """ManipulationEnv._get_obs, batched over the rows of ``after``."""
        n, nb, task, qpos, qvel = len(after.qpos), len(self._box_ids), self.task, after.qpos, after.qvel
        eef = after.ee - self._origin
        objects = after.boxes - self._origin
        obs = np.empty((n, self._obs_dim))
        obs[:, 0:3] = eef
        width = 0.5 * (qpos[:, self._fingers[0]] - qpos[:, self._fingers[1]])  # Robot.gripper_opening
        obs[:, 3] = np.minimum(np.maximum((width - FINGER_CLOSED) / (FINGER_OPEN - FINGER_CLOSED), 0.0), 1.0)
        boxes = obs[:, 4 : self._boxes_end].reshape(n, nb, 3, 3)  # a view: splits each row's contiguous slice
        boxes[:, :, 0] = objects
        boxes[:, :, 1] = objects - eef[:, None]
        boxes[:, :, 2] = qvel[:, self._box_vel_idx].reshape(n, nb, 3)
        t = self._task_dim  # joint_pos 7, joint_vel 7, finger_pos 2, eef_quat 4
        obs[:, t : t + 7] = qpos[:, self._qpos_idx]
        obs[:, t + 7 : t + 14] = qvel[:, self._qvel_idx]
        obs[:, t + 14 : t + 16] = qpos[:, self._finger_idx]
        obs[:, t + 16 : t + 20] = after.quat
        # the task's goal functions take one row; a task's goal is a copy of a row of eef or objects
        achieved = np.array([task.achieved_goal(eef[j], objects[j]) for j in range(n)]).reshape(n, 3)
        desired = np.array([task.desired_goal(eef[j], objects[j]) for j in range(n)]).reshape(n, 3)
        return {"observation": obs, "achieved_goal": achieved, "desired_goal": desired}

    def _info(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """ManipulationEnv._info, batched: each term, is_success and eef_pos, ``(n, ...)``."""
        eef = obs["observation"][:, 0:3]
        terms = self.task.reward_terms(obs["achieved_goal"], obs["desired_goal"], eef)
        info = {name: np.asarray(value, dtype=np.float64) for name, value in terms.items()}
        info["is_success"] = self.task.is_success(obs["achieved_goal"], obs["desired_goal"]).astype(np.float64)
        info["eef_pos"] = eef.copy()
        return info

    def _with_errors(self, rows, good, obs, rewards, broken, info) -> LowLevelStep:
        """The full step once some rows' physics failed: those take ManipulationEnv.step's error branch."""
        n = len(rows)
        full_obs = {key: np.empty((n, *value.shape[1:])) for key, value in obs.items()}
        full_info = {key: np.empty((n, *value.shape[1:]), dtype=value.dtype) for key, value in info.items()}
        full_rewards = np.zeros(n, dtype=np.float64)
        full_rewards[good] = rewards
        for key in obs:
            full_obs[key][good] = obs[key]
        for key in info:
            full_info[key][good] = info[key]
        errors = {}
        for j in np.flatnonzero(broken).tolist():
            env = self.envs[rows[j]]
            message = env._physics_error()  # the single env's check again: sets its warning count, names the error
            env._broken = True
            error_info = env._info(env._last_obs)
            error_info.update({name: 0.0 for name in env.task.reward_weights})
            error_info["physics_error"] = message
            errors[j] = error_info
            for key, value in _copy_obs(env._last_obs).items():
                full_obs[key][j] = value
            for key, values in full_info.items():
                values[j] = error_info[key]
        return LowLevelStep(rows, full_obs, full_rewards, broken, full_info, errors)


class _After:
    """What the pool threads copy out of each row's ``MjData`` after its step (row ``j`` by the thread
    stepping it): the arrays the observation is computed from, and whether the physics failed."""

    def __init__(self, n: int, nq: int, nv: int, nboxes: int):
        self.qpos, self.qvel = np.empty((n, nq)), np.empty((n, nv))
        self.ee, self.boxes, self.quat = np.empty((n, 3)), np.empty((n, nboxes, 3)), np.empty((n, 4))
        self.broken = np.zeros(n, dtype=np.bool_)

    def rows(self, rows: list[int]) -> _After:
        """Only ``rows`` (the ones whose physics did not fail)."""
        part = _After.__new__(_After)
        part.qpos, part.qvel, part.ee = self.qpos[rows], self.qvel[rows], self.ee[rows]
        part.boxes, part.quat, part.broken = self.boxes[rows], self.quat[rows], self.broken[rows]
        return part


def _columns(indices) -> slice | np.ndarray:
    """``indices`` as a slice where they are consecutive (the same elements, cheaper to index with)."""
    indices = np.asarray(indices)
    if indices.ndim == 1 and indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices
