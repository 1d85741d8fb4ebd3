"""Registers every environment id with Gymnasium; runs once when :mod:`skill_envs` is imported."""

from __future__ import annotations

import importlib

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


class _IdEntryPoint:
    """The entry point of one id: builds its env class, refusing a ``robot`` / ``task`` keyword that
    contradicts the id (``gym.make`` merges the caller's keywords over the id's, so
    ``gym.make("SkillEnvs/Reach-Sawyer-v0", robot="BaxterLeft")`` would otherwise build a Baxter env).

    With ``vector=True`` it is the id's ``vector_entry_point``: ``gym.make_vec(id, num_envs=N,
    vectorization_mode="vector_entry_point")`` builds the native vector env (:mod:`skill_envs.envs.vector`)."""

    def __init__(self, task: str, robot: str, skill: bool, vector: bool = False):
        self.task, self.robot, self.skill, self.vector = task, robot, skill, vector
        self.env_id = skill_id(task, robot) if skill else low_level_id(task, robot)
        if vector:
            self.target = f"skill_envs.envs.vector:{'SkillVectorEnv' if skill else 'ManipulationVectorEnv'}"
        else:
            self.target = "skill_envs.envs.skill:SkillEnv" if skill else f"skill_envs.envs.low_level:{task}Env"
        self.__name__ = self.attribute = _attribute(self.env_id, vector)

    @property
    def metadata(self) -> dict:  # what gym.make reads from an entry point for render_mode checks
        # here, not at the top: the env module imports gymnasium_robotics (~0.13 s and an import-time warning),
        # which `import skill_envs` should not pay before an env is made
        from skill_envs.envs.manipulation import ManipulationEnv

        return ManipulationEnv.metadata

    def __call__(self, **kwargs):
        for key, fixed in (("robot", self.robot), ("task", self.task)):
            if key in kwargs and kwargs[key] != fixed:
                other = {"robot": self.robot, "task": self.task, key: kwargs[key]}
                known = ROBOTS if key == "robot" else TASKS
                instead = (f"make {(skill_id if self.skill else low_level_id)(other['task'], other['robot'])!r} "
                           f"instead" if kwargs[key] in known else f"known {key}s: {sorted(known)}")
                maker = "make_vec" if self.vector else "make"
                raise ValueError(f"gym.{maker}({self.env_id!r}, {key}={kwargs[key]!r}): the id fixes "
                                 f"{key}={fixed!r}; {instead}, or drop the {key} argument")
        kwargs["robot"] = self.robot
        if self.skill or self.vector:
            kwargs["task"] = self.task
        else:
            kwargs.pop("task", None)  # the low-level classes fix their task
        module, name = self.target.split(":")
        return getattr(importlib.import_module(module), name)(**kwargs)


def _attribute(env_id: str, vector: bool = False) -> str:
    return ("make_vec_" if vector else "make_") + env_id.split("/")[1].replace("-", "_")


def register_envs() -> None:
    """Register ``SkillEnvs/{Reach,Push,Slide}-{Sawyer,BaxterLeft,BaxterRight}-v0`` and their ``-Skill-v0``
    twins (their time limit in skill steps assumes the shipped models' ``H`` of 14), each with the native vector
    env of :mod:`skill_envs.envs.vector` as its ``vector_entry_point``."""
    for task, task_cls in TASKS.items():
        steps = task_cls.max_episode_steps
        for robot in ROBOTS:
            for env_id, kwargs, limit in ((low_level_id(task, robot), {"robot": robot}, steps),
                                          (skill_id(task, robot), {"robot": robot, "task": task},
                                           -(-steps // SHIPPED_SKILL_LENGTH))):
                if env_id not in gym.registry:
                    gym.register(id=env_id, entry_point=f"{__name__}:{_attribute(env_id)}",
                                 vector_entry_point=f"{__name__}:{_attribute(env_id, vector=True)}",
                                 kwargs=kwargs, max_episode_steps=limit)


for _task in TASKS:
    for _robot in ROBOTS:
        for _skill in (False, True):
            for _vector in (False, True):
                _entry = _IdEntryPoint(_task, _robot, _skill, _vector)
                globals()[_entry.attribute] = _entry
