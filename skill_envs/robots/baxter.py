"""Rethink Baxter: one arm is controlled, the other is held at its home pose.

Each arm's objects start on its own half of the table, at least 0.10 m off the centre line even with
pair_xy's margin: closer in, the upper elbow (next to the shoulder) hits the torso whatever the null space.
"""

from skill_envs.robots.base import RobotSpec

# robosuite's half-extended pose of the right arm, at which the arm that is not controlled is held.
_RIGHT_HELD = (0.403, -0.636, 0.114, 1.432, 0.735, 1.205, -0.269)
# Gripper pointing down 0.15 m above the right arm's object range, clear of Baxter's body (solved with
# skill_envs.ik.solve_ik from random starts, keeping a collision-free solution).
_RIGHT_HOME = (0.421, -0.623, 0.886, 1.627, -0.849, 0.994, -0.759)


def _mirrored(qpos: tuple[float, ...]) -> tuple[float, ...]:
    """The left arm's pose mirroring a right-arm pose: joints s0, e0, w0 and w2 (0, 2, 4, 6) change sign."""
    return tuple(-q if i % 2 == 0 else q for i, q in enumerate(qpos))


def _baxter_arm(arm: str) -> RobotSpec:
    """Baxter with ``arm`` controlled, the other held; the left arm's poses and object range mirror the right's."""
    right = arm == "right"
    home, held = (_RIGHT_HOME, _mirrored(_RIGHT_HELD)) if right else (_mirrored(_RIGHT_HOME), _RIGHT_HELD)
    return RobotSpec(
        name=f"Baxter{arm.capitalize()}",
        model_name="Baxter",
        arm=arm,
        home_qpos=home,
        held_arms=(("left" if right else "right", held),),
        object_x_range=(-0.10, 0.10),
        object_y_range=(-0.30, -0.15) if right else (0.15, 0.30),
    )


BAXTER_LEFT = _baxter_arm("left")
BAXTER_RIGHT = _baxter_arm("right")
