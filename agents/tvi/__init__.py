"""TVI skill learning (training side); the frozen model's API is :mod:`skill_envs.skills`."""

from agents.tvi.train import TVIConfig, train

__all__ = ["TVIConfig", "train"]
