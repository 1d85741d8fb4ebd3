"""TranslatedSkillWrapper against a fake skill-latent env (the real skill envs are not built yet)."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from skill_envs.translators import (
    IdentityTranslator,
    RandomTranslator,
    Translator,
    TranslatorError,
    load_translator,
    make_translator,
    register_translator,
    unregister_translator,
)
from skill_envs.wrappers import TranslatedSkillWrapper
from skill_envs.wrappers_task import TaskDictObservationWrapper


class FakeSkillEnv(gym.Env):
    """A skill env stand-in: records the skill it was given; ``skill_model`` has ``robot`` and ``z_dim``."""

    def __init__(self, robot: str = "Sawyer", z_dim: int = 16, bound: float = 2.0):
        self.skill_model = SimpleNamespace(robot=robot, z_dim=z_dim)
        self.action_space = spaces.Box(-bound, bound, (z_dim,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.last_action = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, np.float32), {}

    def step(self, action):
        assert self.action_space.contains(action), action
        self.last_action = np.array(action)
        return np.zeros(3, np.float32), 0.0, False, False, {}


class ShiftTranslator(Translator):
    """A third-party translator used through the wrapper: ``z + shift``."""

    def __init__(self, source_robot, target_robot, z_dim, shift: float = 0.5):
        super().__init__(source_robot, target_robot, z_dim)
        self.shift = shift

    def forward(self, z):
        return z + self.shift


class NaNTranslator(IdentityTranslator):
    def forward(self, z):
        return torch.full_like(z, float("nan"))


def test_wrapper_translates_and_clips():
    env = FakeSkillEnv(bound=2.0)
    translator = RandomTranslator("BaxterLeft", "Sawyer", 16, seed=0, scale=3.0)
    wrapped = TranslatedSkillWrapper(gym.wrappers.PassiveEnvChecker(env), translator, source_bound=2.0)
    assert wrapped.action_space.shape == (16,) and wrapped.action_space.dtype == np.float32
    np.testing.assert_array_equal(wrapped.action_space.high, env.action_space.high)
    wrapped.reset(seed=0)
    source = np.random.default_rng(0).uniform(-2, 2, 16).astype(np.float32)
    wrapped.step(source)
    expected = np.clip(translator.translate(source), -2, 2)
    np.testing.assert_allclose(env.last_action, expected, rtol=1e-6)
    assert np.any(np.abs(translator.translate(source)) > 2)  # clipping happened
    saved = wrapped._saved_kwargs["translator"]  # RecordConstructorArgs keeps a copy of the arguments
    assert type(saved) is RandomTranslator and saved.config() == translator.config()


def test_action_space_is_the_source_skill_space():
    from skill_envs.skills import load_skill_model

    translator = IdentityTranslator("BaxterLeft", "Sawyer", 16)
    wrapped = TranslatedSkillWrapper(FakeSkillEnv(bound=2.0), translator)
    np.testing.assert_array_equal(wrapped.action_space.high, load_skill_model("BaxterLeft").config.z_bound)
    explicit = TranslatedSkillWrapper(FakeSkillEnv(bound=2.0), translator, source_bound=1.5)
    np.testing.assert_array_equal(explicit.action_space.low, -1.5)
    with pytest.raises(TranslatorError, match="source_bound -1"):
        TranslatedSkillWrapper(FakeSkillEnv(), translator, source_bound=-1)


def test_third_party_registered_translator_plugs_in():
    register_translator("shift-test", ShiftTranslator)
    try:
        translator = make_translator("shift-test", source_robot="BaxterRight", target_robot="Sawyer", z_dim=16)
        wrapped = TranslatedSkillWrapper(FakeSkillEnv(), translator)
        wrapped.reset(seed=0)
        wrapped.step(np.zeros(16, np.float32))
        np.testing.assert_allclose(wrapped.unwrapped.last_action, 0.5)
    finally:
        unregister_translator("shift-test")


def test_wrong_robot_fails_at_construction_naming_both():
    with pytest.raises(TranslatorError, match=r"'BaxterLeft'.*'Sawyer'"):
        TranslatedSkillWrapper(FakeSkillEnv(robot="Sawyer"), IdentityTranslator("BaxterRight", "BaxterLeft", 16))


def test_wrong_z_dim_fails_at_construction_naming_both():
    with pytest.raises(TranslatorError, match=r"z_dim 8 .*z_dim 16"):
        TranslatedSkillWrapper(FakeSkillEnv(z_dim=16), IdentityTranslator("BaxterRight", "Sawyer", 8))


def test_env_without_skill_model_fails():
    env = FakeSkillEnv()
    del env.skill_model
    with pytest.raises(TranslatorError, match="no skill_model"):
        TranslatedSkillWrapper(env, IdentityTranslator("BaxterRight", "Sawyer", 16))


def test_nan_action_and_nan_translation_fail_at_step():
    wrapped = TranslatedSkillWrapper(FakeSkillEnv(), IdentityTranslator("BaxterRight", "Sawyer", 16))
    wrapped.reset(seed=0)
    bad = np.zeros(16, np.float32)
    bad[3] = np.inf
    with pytest.raises(TranslatorError, match="non-finite"):
        wrapped.step(bad)
    with pytest.raises(TranslatorError, match="shape"):
        wrapped.step(np.zeros(8, np.float32))
    nan = TranslatedSkillWrapper(FakeSkillEnv(), NaNTranslator("BaxterRight", "Sawyer", 16))
    nan.reset(seed=0)
    with pytest.raises(TranslatorError, match=r"NaNTranslator \(BaxterRight->Sawyer\) returned a non-finite"):
        nan.step(np.zeros(16, np.float32))


def _translator_file(tmp_path, trained_on: str):
    path = IdentityTranslator("BaxterRight", "Sawyer", 16).save(
        tmp_path / "t.pt", metadata={"skill_models": {"Sawyer": {"path": "Sawyer.pt", "sha256": trained_on}}})
    return load_translator(path)


def test_translator_trained_on_another_skill_model_warns_naming_both(tmp_path):
    env = FakeSkillEnv()
    env.skill_model.file_sha256 = "b" * 64
    with pytest.warns(UserWarning, match=r"sha256 aaaaaaaaaaaa.*sha256 bbbbbbbbbbbb.*Retrain"):
        TranslatedSkillWrapper(env, _translator_file(tmp_path, "a" * 64))


def test_translator_trained_on_the_env_skill_model_does_not_warn(tmp_path):
    env = FakeSkillEnv()
    env.skill_model.file_sha256 = "a" * 64
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        TranslatedSkillWrapper(env, _translator_file(tmp_path, "a" * 64))
        TranslatedSkillWrapper(env, IdentityTranslator("BaxterRight", "Sawyer", 16))  # no metadata: not checked


@pytest.mark.parametrize("env_id", ["SkillEnvs/Reach-BaxterLeft-Skill-v0", "SkillEnvs/Push-Sawyer-v0"])
def test_task_dict_observation_cuts_only_the_observation_and_keeps_the_goals_for_her(env_id):
    inner = gym.make(env_id)
    env = TaskDictObservationWrapper(gym.make(env_id))
    dim = env.task_obs_dim
    assert dim == (13 if "Reach" in env_id else 22) and env.observation_space["observation"].shape == (dim,)
    assert env.observation_space["desired_goal"] == inner.observation_space["desired_goal"]
    obs, _ = env.reset(seed=5)
    full, _ = inner.reset(seed=5)
    np.testing.assert_array_equal(obs["observation"], full["observation"][:dim])
    for key in ("achieved_goal", "desired_goal"):
        np.testing.assert_array_equal(obs[key], full[key])
    action = env.action_space.sample()
    obs, reward, *_, info = env.step(action)
    full, full_reward, *_ = inner.step(action)
    np.testing.assert_array_equal(obs["observation"], full["observation"][:dim])
    assert env.observation_space.contains(obs) and reward == full_reward
    assert env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == reward


def test_task_dict_observation_refuses_what_it_cannot_cut():
    with pytest.raises(ValueError, match="GoalEnv Dict"):
        TaskDictObservationWrapper(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="task_obs_dim=99 must be in 1..") as raised:
        TaskDictObservationWrapper(gym.make("SkillEnvs/Reach-Sawyer-v0"), task_obs_dim=99)
    assert "the observation's length" in str(raised.value)
