"""Slide (paper appendix A.1.4): push the red block over a longer way to a green block placed farther off."""

from __future__ import annotations

from dataclasses import dataclass

from skill_envs.tasks.push import Push


@dataclass
class Slide(Push):
    """Push the red block to within the threshold of a green block placed farther away than in Push.

    Same reward form as :class:`~skill_envs.tasks.push.Push`; longer episodes for the longer way.
    """

    name: str = "Slide"
    max_episode_steps: int = 200
    separation: tuple[float, float] = (0.22, 0.30)
