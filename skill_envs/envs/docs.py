"""Docstring sections shared by the low-level environments (Gymnasium's layout: one section per topic)."""

from __future__ import annotations


def box_rows(start: int, box: str) -> str:
    """Observation-table rows of one box, starting at index ``start``."""
    return (
        f"    | {start}-{start + 2} | {box}_pos | {box} block centre, table frame | m |\n"
        f"    | {start + 3}-{start + 5} | {box}_rel_pos | {box} block minus end-effector position | m |\n"
        f"    | {start + 6}-{start + 8} | {box}_vel | {box} block linear velocity, world frame | m/s |\n"
    )


def observation_table(boxes: tuple[str, ...]) -> str:
    """The full ``observation`` table: robot-agnostic task part, then proprioception."""
    rows = (
        "    | Index | Name | Observation | Unit |\n"
        "    |-------|------|-------------|------|\n"
        "    | 0-2 | eef_pos | end-effector (grip site) position, table frame | m |\n"
        "    | 3 | gripper_opening | gripper opening, 0 closed to 1 open | - |\n"
    )
    start = 4
    for box in boxes:
        rows += box_rows(start, box)
        start += 9
    rows += (
        f"    | {start}-{start + 6} | joint_pos | arm joint angles | rad |\n"
        f"    | {start + 7}-{start + 13} | joint_vel | arm joint velocities | rad/s |\n"
        f"    | {start + 14}-{start + 15} | finger_pos | left, right finger joint positions | m |\n"
        f"    | {start + 16}-{start + 19} | eef_quat | end-effector orientation (w, x, y, z), world frame | - |\n"
    )
    return rows


COMMON = """
    ## Action Space
    ``Box(-1, 1, (8,), float32)``: indices 0-6 are arm joint-position changes, scaled by
    ``action_scale`` (0.1 rad by default) and added to the current joint angles as the position
    servos' targets (clipped to the joint limits); index 7 is the gripper command (-1 open, +1 closed).
    An action of the wrong shape or with NaN / inf raises ``ValueError``.

    ## Observation Space
    A ``Dict`` with ``observation``, ``achieved_goal`` (3,) and ``desired_goal`` (3,) (Gymnasium-Robotics'
    ``GoalEnv`` contract). ``observation`` starts with a robot-agnostic task part (the same layout on
    every robot; its length is ``env.unwrapped.task_obs_dim``) followed by proprioception.
    ``env.unwrapped.observation_layout`` maps each name below to its slice.

{table}
    ## Starting State
    The controlled arm starts at its home pose plus uniform noise of ``init_qpos_noise`` rad (Baxter's
    other arm is welded at its home pose); the gripper is open. Boxes are placed uniformly in the robot's
    object range (``RobotSpec.object_x_range`` / ``object_y_range``, the only difference between robots'
    task instances) with a random yaw in [-45, 45] degrees. All draws use ``np_random``;
    ``options={{"object_xy": ...}}`` places the boxes explicitly.

    ## Episode End
    No termination: the episode is truncated after ``max_episode_steps`` (in the registered spec) by
    the ``TimeLimit`` wrapper. If the physics diverges (a MuJoCo instability warning, or NaN state)
    the step returns the last valid observation, reward 0, ``truncated=True`` and
    ``info["physics_error"]``; call ``reset()`` before stepping again.

    ## Arguments
    ``robot`` (``Sawyer``, ``BaxterLeft``, ``BaxterRight``), ``reward_type`` (``dense`` / ``sparse``),
    ``reward_weights``, ``distance_threshold``, ``action_scale``, ``init_qpos_noise``, ``render_mode``
    (``rgb_array``), ``width``, ``height``, ``camera_name``; see :class:`ManipulationEnv`.

    ## Version History
    * v0: initial release.
"""


def env_doc(description: str, rewards: str, boxes: tuple[str, ...]) -> str:
    """Docstring of a low-level env: its description and rewards, then the common sections."""
    return f"{description}\n\n    ## Rewards\n{rewards}\n" + COMMON.format(table=observation_table(boxes))
