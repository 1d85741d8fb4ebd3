"""The effect-matching translator: effects of the expert's skills, the fit, translation, the file, the wrapper."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401
from agents.demo_sac import WINDOW_SEED_BASE
from agents.effect_translator import (
    EffectTranslatedSkillWrapper,
    EffectTranslatorConfig,
    fit_effect_translator,
    fit_forward_model,
    fit_inverse_model,
    load_effect_translator,
    new_effect_translator,
    skill_effects,
)
from agents.expert_skills import collect_expert_skills, collect_expert_windows

SOURCE, TARGET = "SkillEnvs/Reach-BaxterRight-Skill-v0", "SkillEnvs/Reach-BaxterLeft-Skill-v0"
SEEDS = [WINDOW_SEED_BASE, WINDOW_SEED_BASE + 1]
TINY = EffectTranslatorConfig(hidden=(32,), components=2, steps=30)


@pytest.fixture(scope="module")
def data():
    return (collect_expert_windows(SOURCE, SEEDS, workers=1, progress=False),
            collect_expert_windows(TARGET, SEEDS, workers=1, progress=False))


@pytest.fixture(scope="module")
def envs():
    source, target = gym.make(SOURCE), gym.make(TARGET)
    yield source, target
    source.close(), target.close()


def test_effects_are_the_displacement_over_the_skill_and_unknown_at_the_end(data):
    windows = data[0]
    h = 14
    effects = skill_effects(windows, h)
    obs = windows.observations["observation"]
    first = np.flatnonzero(windows.episode == 0)
    np.testing.assert_allclose(effects[first[2]], obs[first[2 + h], :4] - obs[first[2], :4], atol=1e-6)
    assert np.isnan(effects[first[-h:]]).all() and np.isfinite(effects[first[:-h]]).all()
    closed = collect_expert_skills(SOURCE, [2_000_000], workers=1, progress=False)  # one pair per skill step
    steps = skill_effects(closed, h)
    np.testing.assert_allclose(steps[0], closed.observations["observation"][1, :4] - closed.observations["observation"][0, :4],
                               atol=1e-6)
    assert np.isnan(steps[-1]).all()


def _same_state(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_halves_fitted_for_other_pairs_assemble_the_translator_fitted_whole(data, envs):
    """f_S does not depend on the target nor g_T on the source: the harness fits each once per robot and seed."""
    source_env, target_env = envs
    whole, report = fit_effect_translator(*data, source_env, target_env, TINY, seed=3)
    third = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0")
    for_sawyer = new_effect_translator(source_env, third, TINY)  # BaxterRight -> Sawyer: the same f_S
    torch.manual_seed(123)  # whatever ran before, each fit reseeds
    forward = fit_forward_model(for_sawyer, data[0], source_env, seed=3)
    assert _same_state(for_sawyer.forward_model, whole.forward_model)
    assert forward == {k: getattr(report, k) for k in ("forward_pairs", "forward_abs_error", "effect_abs_mean")}
    from_left = new_effect_translator(target_env, target_env, TINY)  # BaxterLeft -> BaxterLeft: the same g_T
    inverse = fit_inverse_model(from_left, data[1], target_env, seed=3)
    assert _same_state(from_left.inverse, whole.inverse)
    assert repr(inverse.__dict__) == repr(report.inverse)  # NaN valid NLL with two episodes: compare as text
    assembled = new_effect_translator(source_env, target_env, TINY)
    assembled.forward_model.load_state_dict(for_sawyer.forward_model.state_dict())
    assembled.inverse.load_state_dict(from_left.inverse.state_dict())
    assert _same_state(assembled, whole)
    other, _ = fit_effect_translator(*data, source_env, target_env, TINY, seed=4)
    assert not _same_state(other.forward_model, whole.forward_model) and not _same_state(other.inverse, whole.inverse)
    third.close()


def test_fit_translate_save_load_and_the_wrapper(data, envs, tmp_path):
    source_env, target_env = envs
    translator, report = fit_effect_translator(*data, source_env, target_env, TINY, seed=0)
    assert translator.mapping.kind == "mirror" and report.forward_pairs == 2 * (50 - 14)
    assert len(report.forward_abs_error) == 4 and report.inverse["steps"] == 30
    again, _ = fit_effect_translator(*data, source_env, target_env, TINY, seed=0)
    wrapped = EffectTranslatedSkillWrapper(target_env, translator)
    obs, _ = wrapped.reset(seed=5)
    raw = target_env.unwrapped.low_level  # the wrapper shows the mirrored task part
    assert obs["observation"].shape == (raw.task_obs_dim,) and wrapped.observation_space.contains(obs)
    z = np.full(16, 0.3, dtype=np.float32)
    target_obs = wrapped._raw
    out = translator.translate(z, obs, target_obs)
    assert out.shape == (16,) and out.dtype == np.float32
    np.testing.assert_array_equal(out, again.translate(z, obs, target_obs))  # same seed, same translator
    assert target_env.action_space.contains(out)
    batch = translator.translate(np.stack([z, -z]), {k: np.stack([v, v]) for k, v in obs.items()},
                                 {k: np.stack([v, v]) for k, v in target_obs.items()})
    assert batch.shape == (2, 16)
    np.testing.assert_allclose(batch[0], out, atol=1e-5)

    loaded = load_effect_translator(translator.save(tmp_path / "t.pt"), target_env)
    np.testing.assert_array_equal(loaded.translate(z, obs, target_obs), out)
    obs2, reward, terminated, truncated, info = wrapped.step(z)
    np.testing.assert_array_equal(info["translated_skill"], out)  # in the target's box already
    assert np.isfinite(reward) and obs2["observation"].shape == obs["observation"].shape

    with pytest.raises(ValueError, match="finite: False"):
        translator.translate(np.full(16, np.nan, dtype=np.float32), obs, target_obs)
    with pytest.raises(ValueError, match="source skill space is"):
        wrapped.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="this env's robot is BaxterRight"):
        EffectTranslatedSkillWrapper(source_env, translator)
    with pytest.raises(ValueError, match="this env's robot is BaxterRight"):
        load_effect_translator(tmp_path / "t.pt", source_env)
    (tmp_path / "bad.pt").write_bytes(b"not a file")
    with pytest.raises(ValueError, match="not a readable effect translator"):
        load_effect_translator(tmp_path / "bad.pt", target_env)
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a file of the effect translator format"):
        load_effect_translator(tmp_path / "other.pt", target_env)


def test_fit_refuses_envs_of_two_tasks(data, envs):
    push = gym.make("SkillEnvs/Push-BaxterLeft-Skill-v0")
    with pytest.raises(ValueError, match="envs of one task"):
        fit_effect_translator(*data, envs[0], push, TINY)


def test_a_constant_effect_does_not_blow_up_where_the_data_had_none(data, envs):
    """Reach has no gripper change: with the 1e-6 scaling the inverse model read a predicted gripper effect of
    1e-5 as 10 standard units; the default floor of 1e-2 keeps it a small input."""
    translator, _ = fit_effect_translator(*data, *envs, TINY, seed=0)
    gripper = translator.inverse.shift.numel() - 1  # the effect's last value, the gripper change, comes last
    assert translator.config.std_floor == 1e-2
    assert float(translator.inverse.scale[gripper]) == pytest.approx(1e2, rel=1e-3)
    assert float(translator.forward_model.scale.max()) <= 1e2
    with pytest.raises(ValueError, match="std_floor >= 0"):
        EffectTranslatorConfig(std_floor=-1.0)
