"""Registers every environment id with Gymnasium; runs once when :mod:`skill_envs` is imported."""

from __future__ import annotations

import gymnasium as gym

from skill_envs.robots import ROBOTS
from skill_envs.tasks import TASKS

NAMESPACE = "SkillEnvs"
SHIPPED_SKILL_LENGTH = 14
"""``H`` of the shipped skill models (the skill envs also stop on their own low-level budget)."""


def low_level_id(task: str, robot: str) -> str:
    return f"{NAMESPACE}/{task}-{robot}-v0"


def skill_id(task: str, robot: str) -> str:
    return f"{NAMESPACE}/{task}-{robot}-Skill-v0"


LOW_LEVEL_IDS = [low_level_id(task, robot) for task in TASKS for robot in ROBOTS]
SKILL_IDS = [skill_id(task, robot) for task in TASKS for robot in ROBOTS]


def register_envs() -> None:
    """Register ``SkillEnvs/{Reach,Push,Slide}-{Sawyer,BaxterLeft,BaxterRight}-v0`` and their ``-Skill-v0``
    twins (their time limit in skill steps assumes the shipped models' ``H`` of 14)."""
    for task, task_cls in TASKS.items():
        for robot in ROBOTS:
            env_id = low_level_id(task, robot)
            if env_id not in gym.registry:
                gym.register(
                    id=env_id,
                    entry_point=f"skill_envs.envs.low_level:{task}Env",
                    kwargs={"robot": robot},
                    max_episode_steps=task_cls.max_episode_steps,
                )
            skill_env_id = skill_id(task, robot)
            if skill_env_id not in gym.registry:
                gym.register(
                    id=skill_env_id,
                    entry_point="skill_envs.envs.skill:SkillEnv",
                    kwargs={"robot": robot, "task": task},
                    max_episode_steps=-(-task_cls.max_episode_steps // SHIPPED_SKILL_LENGTH),
                )
