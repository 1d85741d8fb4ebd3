"""Rethink Baxter: one arm is controlled, the other is held at its home pose.

Each arm's objects start on its own half of the table, at least 0.10 m off the centre line even with
pair_xy's margin: closer in, the upper elbow (next to the shoulder) hits the torso whatever the null space.
"""

from skill_envs.robots.base import RobotSpec

# robosuite's half-extended pose, at which the arm that is not controlled is held.
_RIGHT_HELD = (0.403, -0.636, 0.114, 1.432, 0.735, 1.205, -0.269)
_LEFT_HELD = (-0.403, -0.636, -0.114, 1.432, -0.735, 1.205, 0.269)
# Gripper pointing down 0.15 m above the arm's object range, clear of Baxter's body
# (solved with skill_envs.ik.solve_ik from random starts, keeping a collision-free solution; the left
# pose mirrors the right one).
_RIGHT_HOME = (0.421, -0.623, 0.886, 1.627, -0.849, 0.994, -0.759)
_LEFT_HOME = (-0.421, -0.623, -0.886, 1.627, 0.849, 0.994, 0.759)

BAXTER_LEFT = RobotSpec(
    name="BaxterLeft",
    model_name="Baxter",
    arm="left",
    home_qpos=_LEFT_HOME,
    held_arms=(("right", _RIGHT_HELD),),
    object_x_range=(-0.10, 0.10),
    object_y_range=(0.15, 0.30),
)

BAXTER_RIGHT = RobotSpec(
    name="BaxterRight",
    model_name="Baxter",
    arm="right",
    home_qpos=_RIGHT_HOME,
    held_arms=(("left", _LEFT_HELD),),
    object_x_range=(-0.10, 0.10),
    object_y_range=(-0.30, -0.15),
)
