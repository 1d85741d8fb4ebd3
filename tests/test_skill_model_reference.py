"""Reference-decoder skill models: planning, acting through the servos, save / load, use in a skill env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401
from skill_envs.skills.model import ActionMapping, Normaliser, SkillModel, SkillModelConfig, SkillModelError


def reference_model(seed: int = 0) -> SkillModel:
    torch.manual_seed(seed)
    config = SkillModelConfig(robot="Sawyer", policy_type="reference", segmentation="fixed", decoder_hidden=32,
                              decoder_layers=2, z_bound=2.0)
    normaliser = Normaliser(state_min=np.full(8, -2.0), state_max=np.full(8, 2.0), action_scale=np.full(8, 0.01),
                            reference_scale=np.r_[np.full(7, 0.02), 1.0])
    return SkillModel(config, normaliser, ActionMapping(joint_gain=np.linspace(0.4, 0.6, 7)))


def test_act_commands_exactly_the_planned_targets():
    model = reference_model()
    rng = np.random.default_rng(0)
    state, z = rng.normal(0, 0.3, 8), rng.normal(0, 1, 16)
    joints, gripper = model.plan(state[None], z[None])  # the first act() plans from the state it is given
    hidden, command = None, -1.0
    for step in range(5):
        current = state if step == 0 else state + rng.normal(0, 0.01, 8)  # wherever the servos got the arm
        delta, hidden = model.act(current, np.zeros(8), z, hidden)
        action, command = model.mapping.env_action(delta, command)
        # the env's servo target is q + action_scale * action: the plan's target for this step
        if np.all(np.abs(action[:7]) < 1):
            np.testing.assert_allclose(current[:7] + 0.1 * action[:7], joints[0, step], atol=1e-12)
        expected = 1.0 if gripper[0, step] > model.mapping.gripper_threshold else (
            -1.0 if gripper[0, step] < -model.mapping.gripper_threshold else None)
        if expected is not None:
            assert command == expected


def test_the_plan_starts_from_the_state_it_is_given():
    model = reference_model()
    z = np.random.default_rng(1).normal(0, 1, (1, 16))
    a, _ = model.plan(np.zeros((1, 8)), z)
    shifted = np.r_[np.full(7, 0.05), 0.0][None]
    b, _ = model.plan(shifted, z)
    # the decoder sees the start state, so the offsets may differ, but the plan is anchored at that state
    assert not np.allclose(a, b)
    assert a.shape == (1, model.config.max_skill_length, 7)


def test_batched_act_equals_one_by_one():
    model = reference_model()
    rng = np.random.default_rng(2)
    states, zs = rng.normal(0, 0.3, (4, 8)), rng.normal(0, 1, (4, 16))
    batch, _ = model.act(states, np.zeros((4, 8)), zs)
    for i in range(4):
        single, _ = model.act(states[i], np.zeros(8), zs[i])
        np.testing.assert_allclose(batch[i], single, rtol=0, atol=1e-12)


def test_save_and_load_round_trip_acts_the_same(tmp_path):
    model = reference_model()
    path = model.save(tmp_path / "ref.pt")
    loaded = SkillModel.load(path, robot="Sawyer")
    assert loaded.config.policy_type == "reference" and loaded.policy is None
    np.testing.assert_array_equal(loaded.normaliser.reference_scale, model.normaliser.reference_scale)
    rng = np.random.default_rng(3)
    state, z = rng.normal(0, 0.3, (2, 8)), rng.normal(0, 1, (2, 16))
    for a, b in zip(model.plan(state, z), loaded.plan(state, z)):
        np.testing.assert_array_equal(a, b)


def test_a_reference_file_without_its_scale_or_decoder_is_refused(tmp_path):
    model = reference_model()
    blob = model.state_dict()
    blob["normaliser"].pop("reference_scale")
    torch.save(blob, tmp_path / "a.pt")
    with pytest.raises(SkillModelError, match="reference_scale"):
        SkillModel.load(tmp_path / "a.pt")
    blob = model.state_dict()
    blob["decoder"] = None
    torch.save(blob, tmp_path / "b.pt")
    with pytest.raises(SkillModelError, match="decoder"):
        SkillModel.load(tmp_path / "b.pt")


def test_an_lstm_model_has_no_plan():
    model = SkillModel(SkillModelConfig(robot="Sawyer"), Normaliser(np.zeros(8), np.ones(8), np.ones(8)))
    with pytest.raises(SkillModelError, match="no plan"):
        model.plan(np.zeros((1, 8)), np.zeros((1, 16)))


def test_a_skill_env_runs_a_reference_model_to_the_time_limit():
    model = reference_model()
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model)
    obs, info = env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and not terminated
        steps += 1
    assert steps == env.unwrapped.max_skill_steps and info["total_low_level_steps"] == 50
