"""Registers every environment id with Gymnasium; runs once when :mod:`skill_envs` is imported."""

from __future__ import annotations

import gymnasium as gym

from skill_envs.robots import ROBOTS
from skill_envs.tasks import TASKS

NAMESPACE = "SkillEnvs"


def low_level_id(task: str, robot: str) -> str:
    return f"{NAMESPACE}/{task}-{robot}-v0"


LOW_LEVEL_IDS = [low_level_id(task, robot) for task in TASKS for robot in ROBOTS]


def register_envs() -> None:
    """Register ``SkillEnvs/{Reach,Push,Slide}-{Sawyer,BaxterLeft,BaxterRight}-v0``."""
    for task, task_cls in TASKS.items():
        for robot in ROBOTS:
            env_id = low_level_id(task, robot)
            if env_id in gym.registry:
                continue
            gym.register(
                id=env_id,
                entry_point=f"skill_envs.envs.low_level:{task}Env",
                kwargs={"robot": robot},
                max_episode_steps=task_cls.max_episode_steps,
            )
