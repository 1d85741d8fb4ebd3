"""Success-filtered fine-tuning: seeded episodes, nothing learnt from failures, the successes imitated."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.expert_skills import collect_expert_skills
from agents.skill_clone import MixtureClone, MixtureCloneConfig, fit_mixture_clone
from agents.success_finetune import FINETUNE_SEED_BASE, SuccessFinetuneConfig, success_finetune

ENV = "SkillEnvs/Reach-BaxterLeft-Skill-v0"


class ReportSuccess(gym.Wrapper):
    """The env with every episode's end reported as a success (what the target's reward would say)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "is_success": 1.0} if terminated or truncated else info


@pytest.fixture(scope="module")
def fitted():
    data = collect_expert_skills(ENV, [2_000_000, 2_000_001], workers=1, progress=False)
    env = gym.make(ENV)
    clone = MixtureClone(env.observation_space, env.action_space, MixtureCloneConfig(2, (32,)))
    fit_mixture_clone(clone, data, steps=20, seed=0, check_every=10)
    return data, clone.state_dict()


def _clone(state) -> MixtureClone:
    env = gym.make(ENV)
    clone = MixtureClone(env.observation_space, env.action_space, MixtureCloneConfig(2, (32,)))
    clone.load_state_dict(state)
    return clone


def test_failures_leave_the_strategy_unchanged(fitted):
    data, state = fitted
    clone = _clone(state)
    report = success_finetune(clone, data, gym.make(ENV), SuccessFinetuneConfig(episodes=2, steps=5), seed=0)
    assert report.seeds == [FINETUNE_SEED_BASE, FINETUNE_SEED_BASE + 1] and report.successes == [0.0, 0.0]
    assert report.steps == 0 and report.success_pairs == 0
    assert all(torch.equal(v, state[k]) for k, v in clone.state_dict().items())


def test_successes_are_imitated_and_the_same_seed_gives_the_same_strategy(fitted):
    data, state = fitted
    config = SuccessFinetuneConfig(episodes=2, steps=5, batch_size=8)
    first, second = _clone(state), _clone(state)
    report = success_finetune(first, data, ReportSuccess(gym.make(ENV)), config, seed=3)
    success_finetune(second, data, ReportSuccess(gym.make(ENV)), config, seed=3)
    assert report.successes == [1.0, 1.0] and report.steps == 5 and report.success_pairs > 0
    assert np.isfinite(report.final_nll)
    assert not torch.equal(first.state_dict()["head.weight"], state["head.weight"])  # it learnt
    assert all(torch.equal(v, second.state_dict()[k]) for k, v in first.state_dict().items())
    assert torch.equal(first.scale, state["scale"])  # its input statistics are kept


def test_bad_input_is_refused(fitted):
    data, state = fitted
    with pytest.raises(ValueError, match="0 < share <= 1"):
        SuccessFinetuneConfig(share=0.0)
    with pytest.raises(ValueError, match="wrap the env"):
        success_finetune(_clone(state), data, gym.make("SkillEnvs/Reach-BaxterLeft-v0"), SuccessFinetuneConfig(1))
