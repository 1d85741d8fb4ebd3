""":class:`SkillVectorEnv`: N copies of a skill-latent ``SkillEnvs/<Task>-<Robot>-Skill-v0`` env, stepped batched."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from skill_envs.envs.vector.base import NativeVectorEnv, _check_num_envs
from skill_envs.envs.vector.batched import LowLevelBatch
from skill_envs.envs.vector.low_level import check_row
from skill_envs.robots import ARM_DOF
from skill_envs.tasks import TASKS

__all__ = ["SkillVectorEnv"]


class SkillVectorEnv(NativeVectorEnv):
    """``num_envs`` copies of ``SkillEnvs/<Task>-<Robot>-Skill-v0`` stepped together.

    Every sub-env executes its skill with the same frozen skill model; each low-level step of a vector step
    is one batched ``SkillModel.act`` call for all stepping sub-envs (their skills start together), then one
    batched low-level step of the sub-envs still running (:class:`~skill_envs.envs.vector.batched.LowLevelBatch`,
    ``mj_step`` on the thread pool). Otherwise :meth:`SkillEnv.step`, line for line.

    Args:
        num_envs: Sub-environments.
        robot, task, skill_model: As :class:`~skill_envs.envs.skill.SkillEnv`'s (the model is loaded once).
        max_episode_steps: Per sub-env time limit in skill steps; ``None``: the registered id's.
        autoreset_mode, num_threads: See :class:`NativeVectorEnv`.
        **low_level_kwargs: Every other keyword goes to the sub-envs (``skill_action``, the low-level env's).
    """

    def __init__(self, num_envs: int = 1, robot: str = "Sawyer", task: str = "Reach", skill_model=None,
                 max_episode_steps: int | None = None, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 num_threads: int | None = None, **low_level_kwargs: Any):
        from skill_envs.envs.skill import SkillEnv
        from skill_envs.registration import SHIPPED_SKILL_LENGTH
        from skill_envs.skills.model import SkillModel, load_skill_model

        _check_num_envs(num_envs)
        if low_level_kwargs.get("record_low_level"):
            raise ValueError("record_low_level=True is not supported by the native vector env (its steps are "
                             "batched); record with gym.make(id, record_low_level=True), or gym.make_vec(..., "
                             "vectorization_mode='sync')")
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
        if skill_model is None:
            skill_model = load_skill_model(robot)
        elif not isinstance(skill_model, SkillModel):
            skill_model = load_skill_model(skill_model)
        envs = [SkillEnv(robot=robot, task=task, skill_model=skill_model, **low_level_kwargs)
                for _ in range(int(num_envs))]
        assert all(env.low_level.model is envs[0].low_level.model for env in envs)
        if max_episode_steps is None:
            max_episode_steps = math.ceil(TASKS[task].max_episode_steps / SHIPPED_SKILL_LENGTH)
        self.skill_model = skill_model
        self.skill_length = int(skill_model.skill_length)
        self.robot_name, self.task_name = robot, task
        super().__init__(envs, max_episode_steps, autoreset_mode, num_threads)
        self._low_levels = LowLevelBatch([env.low_level for env in self.envs], self._pool)

    @property
    def model(self):
        """The one compiled ``MjModel`` every sub-environment's low-level env simulates (read-only)."""
        return self.envs[0].low_level.model

    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> SkillRows:
        envs = [self.envs[i] for i in rows]
        for i, env in zip(rows, envs):  # SkillEnv.step's refusals, before any sub-env steps
            if not env._started:
                raise RuntimeError(f"sub-env {i}: step() called before reset(); call env.reset() first")
            if env._low_level_steps >= env.episode_low_level_steps or env.low_level._broken:
                why = ("the physics diverged in the previous step" if env.low_level._broken else
                       f"all {env.episode_low_level_steps} low-level steps of the episode are used")
                raise RuntimeError(f"sub-env {i}: step() called after the episode ended: {why}; reset it first")
        z = np.stack([check_row(env, actions[i], i) for i, env in zip(rows, envs)])
        model, b = self.skill_model, len(rows)
        lows = [env.low_level for env in envs]
        hidden, prev = None, np.zeros((b, model.config.state_dim))
        state = np.stack([low.robot.skill_state(low.data) for low in lows])
        steps = [min(env.skill_length, env.episode_low_level_steps - env._low_level_steps) for env in envs]
        horizon = max(steps)
        totals, done = np.zeros(b), np.zeros(b, dtype=np.int64)
        achieved, eefs = np.empty((b, horizon, 3)), np.empty((b, horizon, 3))
        truncated = np.zeros(b, dtype=np.bool_)
        last: list[tuple | None] = [None] * b  # (the LowLevelStep, its row) of each sub-env's last low-level step
        running = [k for k in range(b) if steps[k] > 0]
        t, joints = 0, lows[0].task_obs_dim  # where joint_pos starts in the observation
        while running:
            delta, hidden = model.act(state, prev, z, hidden)  # one batched call for every sub-env
            low_actions = np.empty((len(running), ARM_DOF + 1))
            for j, k in enumerate(running):
                low_actions[j], envs[k]._gripper_command = model.mapping.env_action(delta[k], envs[k]._gripper_command)
            every = len(running) == b
            sel = slice(None) if every else running  # a slice is cheaper to index with than a list
            step = self._low_levels.step(rows if every else [rows[k] for k in running], low_actions)
            totals[sel] += step.rewards
            done[sel] += 1
            achieved[sel, t] = step.obs["achieved_goal"]
            eefs[sel, t] = step.info["eef_pos"]
            # Robot.skill_state: joint angles + gripper opening, as the observation holds them
            observation = step.obs["observation"]
            new_state = np.concatenate([observation[:, joints : joints + ARM_DOF], observation[:, 3:4]], axis=1)
            broken = step.broken.any()
            for j in np.flatnonzero(step.broken).tolist() if broken else ():  # a failed step's obs is the last one
                new_state[j] = lows[running[j]].robot.skill_state(lows[running[j]].data)
            prev[sel], state[sel] = new_state - state[sel], new_state
            for j, k in enumerate(running):
                last[k] = (step, j)
            if broken:
                truncated[np.asarray(running)[step.broken]] = True
            running = [k for j, k in enumerate(running) if not step.broken[j] and t + 1 < steps[k]]
            t += 1
        return self._skill_results(envs, last, totals, done, achieved, eefs, truncated)

    def _skill_results(self, envs, last, totals, done, achieved, eefs, truncated) -> SkillRows:
        """SkillEnv.step's return values from its low-level steps' records."""
        obs_rows, rewards, truncations, infos = [], np.zeros(len(envs)), np.zeros(len(envs), dtype=np.bool_), []
        for k, env in enumerate(envs):
            step, j = last[k]
            env._low_level_steps += int(done[k])
            obs = {key: value[j].copy() for key, value in step.obs.items()}
            info = dict(step.info_of(j))
            info["low_level_steps"] = int(done[k])
            info["total_low_level_steps"] = env._low_level_steps
            info["achieved_goals"] = achieved[k, : done[k]].copy()
            info["eef_positions"] = eefs[k, : done[k]].copy()
            info["low_level_reward_sum"] = float(totals[k])
            rewards[k] = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            truncations[k] = truncated[k] or env._low_level_steps >= env.episode_low_level_steps
            obs_rows.append(obs)
            infos.append(info)
        return SkillRows(obs_rows, rewards, truncations, infos)


class SkillRows:
    """:class:`~skill_envs.envs.vector.base.RowResults` of skill steps: one info dict per row (their
    ``achieved_goals`` may differ in length between rows)."""

    def __init__(self, obs_rows: list[dict[str, np.ndarray]], rewards: np.ndarray, truncated: np.ndarray,
                 infos: list[dict[str, Any]]):
        self.obs = {key: np.stack([obs[key] for obs in obs_rows]) for key in obs_rows[0]}
        self.rewards, self.truncated, self.infos = rewards, truncated, infos
        self.info: dict[str, np.ndarray] = {}  # no info is batched: each row's is a dict
        self.terminated = np.zeros(len(infos), dtype=np.bool_)
        self.regular = np.zeros(len(infos), dtype=np.bool_)

    def info_of(self, j: int) -> dict[str, Any]:
        return self.infos[j]
