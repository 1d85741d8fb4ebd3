"""Gymnasium environments of skill_envs."""

from skill_envs.envs.low_level import LOW_LEVEL_ENVS, PushEnv, ReachEnv, SlideEnv
from skill_envs.envs.manipulation import ManipulationEnv

__all__ = ["LOW_LEVEL_ENVS", "ManipulationEnv", "PushEnv", "ReachEnv", "SlideEnv"]
