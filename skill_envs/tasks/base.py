"""What every task defines: its boxes, how they start, its goals and its named reward terms.

A task is composed with a robot by :class:`skill_envs.envs.ManipulationEnv`; it never touches MuJoCo.
All positions are in the table frame (origin at the table-top centre, z up). Reward functions are
vectorised over leading dimensions so that ``compute_reward`` works on batches (e.g. for HER).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from skill_envs.robots.base import RobotSpec
from skill_envs.scene import BoxSpec

RED = BoxSpec("red", (0.85, 0.1, 0.1, 1.0))
GREEN = BoxSpec("green", (0.1, 0.75, 0.1, 1.0))


def distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance over the last axis, batched over the leading ones."""
    diff = np.subtract(a, b)
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


@dataclass
class Task:
    """Base class: the constants of one task. Subclasses set them and implement the goal functions.

    Attributes:
        name: Task name used in env ids.
        boxes: Box props, in observation order.
        max_episode_steps: Episode length (control steps at 20 Hz); episodes are truncated, never terminated.
        distance_threshold: Success distance (m).
        reward_weights: Weight of each named reward term; the step reward is their weighted sum.
        reward_type: ``"dense"`` (shaped distance term + success bonus, the paper's) or ``"sparse"``
            (success bonus only).
    """

    name: str = ""
    boxes: tuple[BoxSpec, ...] = ()
    max_episode_steps: int = 100
    distance_threshold: float = 0.05
    reward_weights: dict[str, float] = field(default_factory=dict)
    reward_type: str = "dense"
    eef_terms: ClassVar[tuple[str, ...]] = ()
    """Reward terms computed from the end-effector position, which the goals do not determine."""

    def __post_init__(self):
        if self.reward_type not in ("dense", "sparse"):
            raise ValueError(f"reward_type={self.reward_type!r}; expected 'dense' or 'sparse'")
        if self.reward_type == "sparse":
            self.reward_weights = {k: (v if k == "reward_success" else 0.0) for k, v in self.reward_weights.items()}

    # -------------------------------------------------------------------------------- episode setup
    def sample_object_xy(self, np_random: np.random.Generator, robot: RobotSpec) -> np.ndarray:
        """Initial (x, y) of each box in the table frame, shape ``(len(boxes), 2)``."""
        raise NotImplementedError

    # ------------------------------------------------------------------------------------ goals
    def achieved_goal(self, eef_pos: np.ndarray, object_pos: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def desired_goal(self, eef_pos: np.ndarray, object_pos: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def reward_terms(self, achieved: np.ndarray, desired: np.ndarray, eef_pos: np.ndarray | None) -> dict[str, np.ndarray]:
        """Named, weighted reward terms (batched); the reward is their sum.

        ``eef_pos`` may be ``None`` when :meth:`terms_needing_eef` is empty (the goals alone determine
        the reward).
        """
        raise NotImplementedError

    def terms_needing_eef(self) -> list[str]:
        """The reward terms of nonzero weight that need the end-effector position besides the goals."""
        return [name for name in self.eef_terms if self.reward_weights.get(name, 0.0) != 0.0]

    def is_success(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        return distance(achieved, desired) < self.distance_threshold


def uniform_xy(np_random: np.random.Generator, robot: RobotSpec) -> np.ndarray:
    """One (x, y) uniformly in ``robot``'s object range."""
    return np.array([np_random.uniform(*robot.object_x_range), np_random.uniform(*robot.object_y_range)])


def pair_xy(
    np_random: np.random.Generator,
    robot: RobotSpec,
    separation: tuple[float, float],
    margin: float = 0.05,
    approach: float = 0.07,
) -> np.ndarray:
    """Red (x, y) in the robot's range and green (x, y) ``separation`` away from it in a random direction.

    Green, and the point ``approach`` behind red from which red is pushed toward green, may lie up to
    ``margin`` outside the range; draws are repeated until both fit.
    """
    low = np.array([robot.object_x_range[0], robot.object_y_range[0]]) - margin
    high = np.array([robot.object_x_range[1], robot.object_y_range[1]]) + margin
    red = uniform_xy(np_random, robot)
    for _ in range(1000):
        angle = np_random.uniform(-np.pi, np.pi)
        direction = np.array([np.cos(angle), np.sin(angle)])
        green = red + np_random.uniform(*separation) * direction
        behind = red - approach * direction
        if np.all(np.minimum(green, behind) >= low) and np.all(np.maximum(green, behind) <= high):
            return np.stack([red, green])
        red = uniform_xy(np_random, robot)
    raise RuntimeError(f"could not place two boxes {separation} m apart in {robot.name}'s object range")
