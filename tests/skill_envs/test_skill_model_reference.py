"""Reference-decoder skill models: planning, acting through the servos, save / load, use in a skill env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401
from skill_envs.skills.model import (
    ActionMapping,
    Normaliser,
    SkillModel,
    SkillModelConfig,
    SkillModelError,
    fit_skill_prior,
)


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


def _with_prior(model: SkillModel, seed: int = 0) -> SkillModel:
    rng = np.random.default_rng(seed)
    basis = rng.normal(0, 1, (16, 16)) * np.r_[np.full(10, 0.8), np.full(6, 0.01)]  # ~10-D, like a corpus
    model.prior = fit_skill_prior(rng.normal(0, 1, (500, 16)) @ basis.T + 0.3)
    return model


def test_whitened_coordinates_of_the_fitted_skills_are_standard_normal():
    rng = np.random.default_rng(4)
    skills = rng.normal(0, 1, (2000, 16)) @ (rng.normal(0, 1, (16, 16)) * 0.5) + 1.0
    prior = fit_skill_prior(skills)
    u = prior.to_whitened(skills)
    np.testing.assert_allclose(u.mean(0), 0, atol=1e-9)
    np.testing.assert_allclose(np.cov(u, rowvar=False), np.eye(16), atol=1e-6)
    np.testing.assert_allclose(prior.to_skill(u), skills, atol=1e-9)
    with pytest.raises(ValueError, match="need"):
        fit_skill_prior(skills[:10])


def test_the_prior_is_saved_and_loaded(tmp_path):
    model = _with_prior(reference_model())
    loaded = SkillModel.load(model.save(tmp_path / "m.pt"))
    np.testing.assert_array_equal(loaded.prior.transform, model.prior.transform)
    np.testing.assert_array_equal(loaded.prior.mean, model.prior.mean)


def test_a_whitened_env_runs_the_skill_its_action_names():
    model = _with_prior(reference_model())
    whitened = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model, skill_action="whitened")
    raw = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model)
    assert whitened.action_space.high[0] == 2.0 and raw.action_space.high[0] == model.config.z_bound
    whitened.reset(seed=3), raw.reset(seed=3)
    u = np.random.default_rng(5).uniform(-0.5, 0.5, 16).astype(np.float32)  # z stays inside z_bound
    z = whitened.unwrapped.skill_from_action(u)
    a, *_ = whitened.step(u)
    b, *_ = raw.step(z.astype(np.float64))
    np.testing.assert_array_equal(a["observation"], b["observation"])
    np.testing.assert_allclose(whitened.unwrapped.action_from_skill(z), u, atol=1e-5)


def test_whitened_needs_a_prior_and_a_known_name():
    with pytest.raises(ValueError, match="skill prior"):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=reference_model(), skill_action="whitened")
    with pytest.raises(ValueError, match="skill_action='gaussian'"):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=reference_model(), skill_action="gaussian")


def test_a_wider_whitened_box_reaches_skills_the_default_box_clips():
    model = _with_prior(reference_model())
    wide = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model, skill_action="whitened", action_bound=3.5)
    default = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model, skill_action="whitened")
    assert wide.action_space.high.tolist() == [3.5] * 16 and wide.action_space.low.tolist() == [-3.5] * 16
    wide.reset(seed=3), default.reset(seed=3)
    u = np.zeros(16)
    u[0] = 3.0  # three standard deviations along the first direction
    z = model.prior.to_skill(u)
    np.testing.assert_allclose(wide.unwrapped.action_from_skill(z), u, atol=1e-5)
    assert default.unwrapped.action_from_skill(z)[0] == 2.0  # the default box cuts it to 2
    a, *_ = wide.step(u.astype(np.float32))
    b, *_ = default.step(u.astype(np.float32))
    assert not np.array_equal(a["observation"], b["observation"])  # so another skill ran
    import pickle
    assert pickle.loads(pickle.dumps(wide.unwrapped)).action_space == wide.action_space


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"skill_action": "raw", "action_bound": 3.0}, "action_bound=3.0 is given but skill_action='raw'"),
    ({"skill_action": "effect", "action_bound": 3.0}, "half-width of the 'whitened' / 'prior' box"),
    ({"skill_action": "whitened", "action_bound": 0.0}, "action_bound=0.0; expected a positive finite"),
    ({"skill_action": "whitened", "action_bound": float("nan")}, "action_bound=nan"),
    ({"skill_action": "prior", "action_bound": "3"}, "action_bound='3'"),
])
def test_a_bad_action_bound_is_refused_with_the_fix(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", **kwargs)


def test_the_translated_skill_wrapper_sends_the_action_of_the_translated_skill():
    from skill_envs.translators import make_translator
    from skill_envs.wrappers import TranslatedSkillWrapper

    model = _with_prior(reference_model())
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model, skill_action="whitened")
    translator = make_translator("identity", source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16)
    wrapped = TranslatedSkillWrapper(env, translator)
    z = np.full(16, 0.25)
    np.testing.assert_allclose(wrapped.action(z), env.unwrapped.action_from_skill(z))
    assert not np.allclose(wrapped.action(z), z)


def test_a_flat_encoder_reads_a_short_segment_as_one_that_holds_still_after_its_end():
    from skill_envs.skills.networks import FlatSegmentEncoder

    torch.manual_seed(0)
    encoder = FlatSegmentEncoder(8, 16, length=14, hidden=32)
    states, actions = torch.randn(1, 9, 8), torch.randn(1, 9, 8)
    short, _ = encoder(states, actions, torch.ones(1, 9))
    held = torch.cat([states, states[:, -1:].expand(1, 5, 8)], dim=1)
    still = torch.cat([actions, torch.zeros(1, 5, 8)], dim=1)
    full, _ = encoder(held, still, torch.ones(1, 14))
    torch.testing.assert_close(short, full)
    with pytest.raises(ValueError, match="longer than"):
        encoder(torch.randn(1, 16, 8), torch.randn(1, 16, 8), torch.ones(1, 16))


def test_a_flat_encoder_model_saves_loads_and_encodes(tmp_path):
    torch.manual_seed(1)
    config = SkillModelConfig(robot="Sawyer", policy_type="reference", segmentation="fixed", encoder_type="flat",
                              decoder_hidden=32, decoder_layers=2)
    normaliser = Normaliser(np.full(8, -2.0), np.full(8, 2.0), np.full(8, 0.01), reference_scale=np.ones(8))
    model = SkillModel(config, normaliser)
    loaded = SkillModel.load(model.save(tmp_path / "flat.pt"))
    states = np.cumsum(np.random.default_rng(0).normal(0, 0.01, (40, 8)), 0)
    (za, sa), (zb, sb) = model.encode(states), loaded.encode(states)
    np.testing.assert_array_equal(sa, [0, 14, 28])
    np.testing.assert_allclose(za, zb, atol=1e-6)
    with pytest.raises(SkillModelError, match="encoder_type"):
        SkillModel(SkillModelConfig(robot="Sawyer", encoder_type="conv"), normaliser)


@pytest.mark.parametrize("bad", [np.full(16, 1 + 1j), "z" * 16, {"z": 1}, np.array(["a"] * 16), None, np.ones(16, bool)])
def test_a_skill_action_that_is_not_real_numbers_is_refused(bad):
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=reference_model())
    env.reset(seed=0)
    with pytest.raises(TypeError, match="expected real numbers"):
        env.step(bad)
