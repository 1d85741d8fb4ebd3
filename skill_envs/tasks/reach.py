"""Reach (paper appendix A.1.4): bring the end effector to a block on the table."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skill_envs.robots.base import RobotSpec
from skill_envs.scene import BoxSpec
from skill_envs.tasks.base import RED, Task, distance, uniform_xy


@dataclass
class Reach(Task):
    """Reach a red block: shaped reward on end-effector-to-block distance, bonus within the threshold.

    ``achieved_goal`` is the end-effector position, ``desired_goal`` the block position (table frame).
    """

    name: str = "Reach"
    boxes: tuple[BoxSpec, ...] = (RED,)
    max_episode_steps: int = 50
    distance_threshold: float = 0.05
    reward_weights: dict[str, float] = field(default_factory=lambda: {"reward_dist": 1.0, "reward_success": 1.0})

    def sample_object_xy(self, np_random: np.random.Generator, robot: RobotSpec) -> np.ndarray:
        return uniform_xy(np_random, robot)[None]

    def achieved_goal(self, eef_pos, object_pos):
        return eef_pos.copy()

    def desired_goal(self, eef_pos, object_pos):
        return object_pos[0].copy()

    def reward_terms(self, achieved, desired, eef_pos):
        d = distance(achieved, desired)
        return {
            "reward_dist": -self.reward_weights["reward_dist"] * d,
            "reward_success": self.reward_weights["reward_success"] * (d < self.distance_threshold),
        }
