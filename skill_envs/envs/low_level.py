"""The three low-level tasks as Gymnasium environments (registered as ``SkillEnvs/<Task>-<Robot>-v0``)."""

from __future__ import annotations

from skill_envs.envs.docs import env_doc
from skill_envs.envs.manipulation import ManipulationEnv


class ReachEnv(ManipulationEnv):
    def __init__(self, robot: str = "Sawyer", **kwargs):
        super().__init__(robot=robot, task="Reach", **kwargs)


class PushEnv(ManipulationEnv):
    def __init__(self, robot: str = "Sawyer", **kwargs):
        super().__init__(robot=robot, task="Push", **kwargs)


class SlideEnv(ManipulationEnv):
    def __init__(self, robot: str = "Sawyer", **kwargs):
        super().__init__(robot=robot, task="Slide", **kwargs)


_PUSH_REWARDS = """    ``reward_reach = -w_reach * ||eef - red||`` (dense only) and
    ``reward_success = w_success * [||red - green|| < distance_threshold]`` (0.06 m); both weights
    default to 1. ``info`` holds each term, ``is_success`` and ``eef_pos``; ``compute_reward`` recomputes
    the sum from the goals and ``info`` (batched)."""

ReachEnv.__doc__ = env_doc(
    """Reach: move the end effector to a red block on the table (paper appendix A.1.4).

    ## Description
    A robot arm (Sawyer, or one arm of Baxter) must bring its grip site within ``distance_threshold``
    (0.05 m) of the centre of a 4 cm red block. ``achieved_goal`` is the end-effector position,
    ``desired_goal`` the block's, both in the table frame.""",
    """    ``reward_dist = -w_dist * ||eef - block||`` (dense only) and
    ``reward_success = w_success * [||eef - block|| < distance_threshold]``; both weights default to 1.
    ``info`` holds each term, ``is_success`` and ``eef_pos``.""",
    ("red",),
)

PushEnv.__doc__ = env_doc(
    """Push: push a red block and a green block together (paper appendix A.1.4).

    ## Description
    The blocks start 0.10-0.15 m apart; the robot must push the red one until the blocks' centres are
    within ``distance_threshold``. ``achieved_goal`` is the red block's position, ``desired_goal`` the
    green block's (table frame).""",
    _PUSH_REWARDS,
    ("red", "green"),
)

SlideEnv.__doc__ = env_doc(
    """Slide: push the red block over a longer way to a green block placed farther off (appendix A.1.4).

    ## Description
    As Push, but the blocks start 0.22-0.30 m apart and episodes are longer. ``achieved_goal`` is the
    red block's position, ``desired_goal`` the green block's (table frame).""",
    _PUSH_REWARDS,
    ("red", "green"),
)

LOW_LEVEL_ENVS = {"Reach": ReachEnv, "Push": PushEnv, "Slide": SlideEnv}
