"""Push (paper appendix A.1.4): push a red block and a green block together."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from skill_envs.robots.base import RobotSpec
from skill_envs.scene import BoxSpec
from skill_envs.tasks.base import GREEN, RED, Task, distance, pair_xy


@dataclass
class Push(Task):
    """Push the red block against the green one.

    Shaped reward on the end-effector-to-red distance; bonus when the blocks' centres are within the
    threshold. ``achieved_goal`` is the red block's position, ``desired_goal`` the green block's.

    Attributes:
        separation: Range of the blocks' initial centre distance (m).
    """

    name: str = "Push"
    boxes: tuple[BoxSpec, ...] = (RED, GREEN)
    max_episode_steps: int = 120
    distance_threshold: float = 0.06
    separation: tuple[float, float] = (0.10, 0.15)
    reward_weights: dict[str, float] = field(default_factory=lambda: {"reward_reach": 1.0, "reward_success": 1.0})
    eef_terms: ClassVar[tuple[str, ...]] = ("reward_reach",)

    def sample_object_xy(self, np_random: np.random.Generator, robot: RobotSpec) -> np.ndarray:
        return pair_xy(np_random, robot, self.separation)

    def achieved_goal(self, eef_pos, object_pos):
        return object_pos[0].copy()

    def desired_goal(self, eef_pos, object_pos):
        return object_pos[1].copy()

    def reward_terms(self, achieved, desired, eef_pos):
        gap = distance(achieved, desired)
        if eef_pos is None:  # the goals alone: only when the reach term has weight 0 (e.g. sparse rewards)
            if self.terms_needing_eef():
                raise ValueError(f"{self.name}'s reward_reach term needs eef_pos; got None")
            reach = np.zeros(np.shape(gap))
        else:
            reach = -self.reward_weights["reward_reach"] * distance(eef_pos, achieved)
        return {
            "reward_reach": reach,
            "reward_success": self.reward_weights["reward_success"] * (gap < self.distance_threshold),
        }
