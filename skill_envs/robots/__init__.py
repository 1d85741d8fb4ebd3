"""The three robots of the benchmark: Rethink Sawyer and the two arms of Rethink Baxter."""

from skill_envs.robots.base import ARM_DOF, SKILL_STATE_DIM, RobotSpec
from skill_envs.robots.baxter import BAXTER_LEFT, BAXTER_RIGHT
from skill_envs.robots.robot import Robot
from skill_envs.robots.sawyer import SAWYER

ROBOTS: dict[str, RobotSpec] = {spec.name: spec for spec in (SAWYER, BAXTER_LEFT, BAXTER_RIGHT)}
ROBOT_NAMES: tuple[str, ...] = tuple(ROBOTS)
"""The robots' names, in the order every table lists them."""


def get_robot_spec(name: str) -> RobotSpec:
    """The :class:`RobotSpec` called ``name``; a clear error lists the known names."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}") from None


__all__ = ["ARM_DOF", "SKILL_STATE_DIM", "ROBOTS", "ROBOT_NAMES", "Robot", "RobotSpec", "get_robot_spec"]
