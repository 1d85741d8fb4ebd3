""":class:`ManipulationVectorEnv`: N copies of a low-level ``SkillEnvs/<Task>-<Robot>-v0`` env, stepped batched."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from skill_envs.envs.low_level import LOW_LEVEL_ENVS
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.envs.vector.base import NativeVectorEnv, _check_num_envs
from skill_envs.envs.vector.batched import LowLevelBatch, LowLevelStep
from skill_envs.tasks import TASKS

__all__ = ["ManipulationVectorEnv"]


class ManipulationVectorEnv(NativeVectorEnv):
    """``num_envs`` copies of ``SkillEnvs/<Task>-<Robot>-v0`` stepped together (see :mod:`skill_envs.envs.vector`).

    Args:
        num_envs: Sub-environments.
        robot, task: As the single env's (the id fixes them).
        max_episode_steps: Per sub-env time limit; ``None``: the registered id's (the task's 50 / 120 / 200).
        autoreset_mode, num_threads: See :class:`NativeVectorEnv`.
        **env_kwargs: Every other keyword of the single env (``reward_type``, ``render_mode``, ...).
    """

    def __init__(self, num_envs: int = 1, robot: str = "Sawyer", task: str = "Reach",
                 max_episode_steps: int | None = None, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 num_threads: int | None = None, **env_kwargs: Any):
        _check_num_envs(num_envs)
        if task not in LOW_LEVEL_ENVS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(LOW_LEVEL_ENVS)}")
        env_class = LOW_LEVEL_ENVS[task]
        envs = [env_class(robot=robot, **env_kwargs) for _ in range(int(num_envs))]
        assert all(env.model is envs[0].model for env in envs)  # one compiled model, N MjData
        if max_episode_steps is None:
            max_episode_steps = TASKS[task].max_episode_steps
        self.robot_name, self.task_name = robot, task
        super().__init__(envs, max_episode_steps, autoreset_mode, num_threads)
        self._batch = LowLevelBatch(self.envs, self._pool)

    @property
    def model(self):
        """The one compiled ``MjModel`` every sub-environment simulates (read-only)."""
        return self.envs[0].model

    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> LowLevelStep:
        # ManipulationEnv.step's refusals and its action check (_check_action), for all rows before any steps
        for i in rows:
            env = self.envs[i]
            if env._last_obs is None or env._broken:
                ManipulationEnv.step(env, actions[i])  # raises the single env's RuntimeError
        chosen = actions[rows]
        if chosen.dtype.kind not in "iuf" or not np.isfinite(chosen).all():
            finite = np.isfinite(chosen).all(axis=1) if chosen.dtype.kind in "iuf" else np.zeros(len(rows), bool)
            for k in np.flatnonzero(~finite).tolist():
                check_row(self.envs[rows[k]], actions[rows[k]], rows[k])
        chosen = chosen.astype(np.float64, copy=False)
        return self._batch.step(rows, np.minimum(np.maximum(chosen, -1.0), 1.0))


def check_row(env, action, i: int) -> np.ndarray:
    """The single env's own action check on sub-env ``i``'s row, its error naming the sub-env."""
    try:
        return env._check_z(action) if hasattr(env, "_check_z") else ManipulationEnv._check_action(env, action)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"sub-env {i}: {exc}") from None
