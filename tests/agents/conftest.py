"""Shared fixtures of the learner tests."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    """Training tests run on one thread (the CI machine has 2 shared cores); restored afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def reach_skill_env():
    """``SkillEnvs/Reach-Sawyer-Skill-v0`` with raw skill actions (4 skill steps an episode), one per module."""
    import gymnasium as gym

    import skill_envs  # noqa: F401  (registers the ids)

    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="raw")
    yield env
    env.close()
