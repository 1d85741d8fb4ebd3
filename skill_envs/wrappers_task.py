"""Observation side of the transfer harness: :class:`TaskObservationWrapper` shows a high-level policy only
what every robot shares, so a policy trained on one robot can act on another."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class TaskObservationWrapper(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Flattens a ``GoalEnv`` observation to its robot-agnostic task part plus the desired goal.

    The skill and low-level envs' ``observation`` vector starts with a task part of the same layout on every
    robot (end-effector position in the table frame, gripper opening, then per box its position, position
    relative to the end effector and velocity); the robot's proprioception (joint angles and velocities,
    finger positions, end-effector quaternion) follows and differs between robots in meaning. This wrapper
    returns ``concatenate([observation[:task_obs_dim], desired_goal])`` as a float32 ``Box``, so the
    observation space of a task is the same for Sawyer, BaxterLeft and BaxterRight (Reach 13 + 3, Push and
    Slide 22 + 3).

    ``task_obs_dim`` is read from ``env.unwrapped.task_obs_dim`` (low-level env) or
    ``env.unwrapped.low_level.task_obs_dim`` (skill env), unless given. The wrapper changes nothing else:
    actions, rewards and ``info`` pass through.

    Args:
        env: a ``SkillEnvs`` env (skill-latent or low-level), possibly already wrapped (e.g. by
            :class:`~skill_envs.wrappers.TranslatedSkillWrapper`).
        task_obs_dim: length of the robot-agnostic prefix of ``observation``; ``None`` reads it from the env.

    Example::

        import gymnasium as gym
        import skill_envs
        from skill_envs.wrappers_task import TaskObservationWrapper

        env = TaskObservationWrapper(gym.make("SkillEnvs/Push-Sawyer-Skill-v0"))
        obs, info = env.reset(seed=0)   # shape (25,) on every robot
    """

    def __init__(self, env: gym.Env, task_obs_dim: int | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, task_obs_dim=task_obs_dim)
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or not {"observation", "desired_goal"} <= set(space.spaces):
            raise ValueError(
                f"TaskObservationWrapper needs a GoalEnv Dict observation with 'observation' and 'desired_goal', "
                f"got {space}; wrap a SkillEnvs env"
            )
        if task_obs_dim is None:
            task_obs_dim = _task_obs_dim_of(env.unwrapped)
        obs_dim = space["observation"].shape[0]
        if not 0 < int(task_obs_dim) <= obs_dim:
            raise ValueError(f"task_obs_dim={task_obs_dim} must be in 1..{obs_dim} (the observation's length)")
        self.task_obs_dim = int(task_obs_dim)
        goal_dim = space["desired_goal"].shape[0]
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.task_obs_dim + goal_dim,), dtype=np.float32)

    def observation(self, observation: dict) -> np.ndarray:
        """``observation[:task_obs_dim]`` followed by ``desired_goal``, as float32."""
        task = np.asarray(observation["observation"])[: self.task_obs_dim]
        return np.concatenate([task, np.asarray(observation["desired_goal"])]).astype(np.float32)


class TaskDictObservationWrapper(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Keeps a ``GoalEnv``'s ``Dict`` but cuts its ``observation`` to the robot-agnostic task part.

    The ``Dict`` form of :class:`TaskObservationWrapper`, for learners that need the goals apart, such as SB3's
    ``HerReplayBuffer``: ``achieved_goal`` and ``desired_goal`` pass unchanged, so relabelling stays exact, and
    ``observation`` becomes ``observation[:task_obs_dim]`` (the same layout on every robot: Reach 13, Push and Slide
    22). Actions, rewards, ``info`` and ``compute_reward`` pass through. In the ``effect`` skill action space the
    robot's joints are not needed by the policy: the chart reads them itself.

    Args:
        env: a ``SkillEnvs`` env (skill-latent or low-level), possibly already wrapped.
        task_obs_dim: length of the robot-agnostic prefix of ``observation``; ``None`` reads it from the env.

    Example::

        import gymnasium as gym
        import skill_envs
        from skill_envs.wrappers_task import TaskDictObservationWrapper

        env = TaskDictObservationWrapper(gym.make("SkillEnvs/Reach-BaxterLeft-Skill-v0", skill_action="effect"))
        obs, info = env.reset(seed=0)   # obs["observation"].shape == (13,) on every robot
    """

    def __init__(self, env: gym.Env, task_obs_dim: int | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, task_obs_dim=task_obs_dim)
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or not {"observation", "achieved_goal", "desired_goal"} <= set(
            space.spaces
        ):
            raise ValueError(
                f"TaskDictObservationWrapper needs a GoalEnv Dict observation with 'observation', "
                f"'achieved_goal' and 'desired_goal', got {space}; wrap a SkillEnvs env"
            )
        if task_obs_dim is None:
            task_obs_dim = _task_obs_dim_of(env.unwrapped)
        old = space["observation"]
        if not 0 < int(task_obs_dim) <= old.shape[0]:
            raise ValueError(f"task_obs_dim={task_obs_dim} must be in 1..{old.shape[0]} (the observation's length)")
        self.task_obs_dim = int(task_obs_dim)
        self.observation_space = spaces.Dict(
            {
                **space.spaces,
                "observation": spaces.Box(old.low[: self.task_obs_dim], old.high[: self.task_obs_dim], dtype=old.dtype),
            }
        )

    def observation(self, observation: dict) -> dict:
        """The same ``Dict`` with ``observation`` cut to ``observation[:task_obs_dim]``."""
        return {**observation, "observation": np.asarray(observation["observation"])[: self.task_obs_dim]}


def _task_obs_dim_of(env) -> int:
    for holder in (env, getattr(env, "low_level", None)):
        dim = getattr(holder, "task_obs_dim", None)
        if dim is not None:
            return int(dim)
    raise ValueError(
        f"{env!r} has no task_obs_dim (nor low_level.task_obs_dim); pass task_obs_dim= to TaskObservationWrapper"
    )


__all__ = ["TaskDictObservationWrapper", "TaskObservationWrapper"]
