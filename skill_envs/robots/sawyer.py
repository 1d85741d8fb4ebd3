"""Rethink Sawyer: a single 7-DoF arm with a Rethink parallel-jaw gripper."""

from skill_envs.robots.base import RobotSpec

SAWYER = RobotSpec(
    name="Sawyer",
    model_name="Sawyer",
    arm="right",
    # Gripper pointing down 0.15 m above the centre of the object range (solved with skill_envs.ik).
    home_qpos=(-0.035, -0.803, -0.325, 2.012, 0.543, 0.445, -0.597),
    object_x_range=(-0.12, 0.08),
    object_y_range=(-0.15, 0.15),
)
