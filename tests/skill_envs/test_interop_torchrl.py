"""Interop: torchrl's ``GymEnv`` wraps a skill-latent env by its Gymnasium id and a collector gathers frames."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401  (registers the SkillEnvs/* ids)

torchrl_envs = pytest.importorskip("torchrl.envs")
from torchrl.collectors import Collector  # noqa: E402  (torchrl 0.15: the single-process collector)
from torchrl.envs.utils import check_env_specs  # noqa: E402

ENV_ID = "SkillEnvs/Reach-Sawyer-Skill-v0"


def test_torchrl_gymenv_wraps_a_skill_env_and_collects_frames():
    torch.manual_seed(0)
    env = torchrl_envs.GymEnv(ENV_ID)
    assert env.action_spec.shape == (16,)
    assert {"observation", "achieved_goal", "desired_goal"} <= set(env.observation_spec.keys())
    check_env_specs(env)
    collector = Collector(env, policy=None, frames_per_batch=4, total_frames=8)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and all(b.batch_size == torch.Size([4]) for b in batches)
    frames = torch.cat([b["next", "reward"] for b in batches])
    assert frames.shape == (8, 1) and torch.isfinite(frames).all()
    obs = batches[0]["next", "observation"]
    assert obs.shape == (4, 33) and np.isfinite(obs.numpy()).all()
