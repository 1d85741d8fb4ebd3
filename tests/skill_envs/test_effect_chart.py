"""The effect chart and ``skill_action="effect"``: play data, fit, coordinates, execution, file safety."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401  (registers the ids)
from agents.effect_chart import EffectChartConfig, collect_play, effect_cap, fit_chart, play_triples
from skill_envs.skills.effect_chart import (
    EFFECT_DIM,
    EffectChart,
    EffectChartError,
    EffectChartNet,
    load_effect_chart,
    shipped_chart_path,
)
from skill_envs.skills.model import load_skill_model
from skill_envs.translators import load_translator, shipped_translator_path
from skill_envs.wrappers import TranslatedSkillWrapper

REACH = "SkillEnvs/Reach-Sawyer-Skill-v0"


@pytest.fixture(scope="module")
def model():
    return load_skill_model("Sawyer")


@pytest.fixture(scope="module")
def play(model):
    return collect_play(EffectChartConfig(robot="Sawyer", tasks=("Reach",), episodes=12), progress=False)


@pytest.fixture(scope="module")
def tiny_chart(model, play):
    chart, metrics = fit_chart(model, play, EffectChartConfig(tasks=("Reach",), episodes=12, iterations=60, hidden=32,
                                                              layers=1, components=2))
    return chart, metrics


def test_play_is_seeded_and_pairs_each_skill_with_its_executed_effect(model, play):
    assert play["states"].shape == (12 * 4, model.config.state_dim) and play["skills"].shape == (48, model.z_dim)
    assert play["effects"].shape == (48, EFFECT_DIM) and (play["task"] == 0).all()
    again = play_triples("Sawyer", "Reach", 2, seed=0, first_episode=3)
    rows = (play["episode"] == 3) | (play["episode"] == 4)
    for k in ("states", "skills", "effects"):
        np.testing.assert_array_equal(again[k], play[k][rows])
    other = play_triples("Sawyer", "Reach", 1, seed=1, first_episode=3)
    assert not np.allclose(other["skills"], play["skills"][play["episode"] == 3])
    # The effect is what the skill did: run the first skill of episode 3 by hand in the raw env.
    env = gym.make(REACH)
    obs, _ = env.reset(seed=9_000_003)
    after, *_ = env.step(again["skills"][0].astype(np.float32))
    np.testing.assert_allclose(after["observation"][:4] - obs["observation"][:4], again["effects"][0], atol=1e-5)
    assert np.abs(play["effects"][:, :3]).max() > 0.01  # the arm moved


def test_cap_and_fit_report(tiny_chart, play):
    chart, metrics = tiny_chart
    np.testing.assert_allclose(chart.cap, effect_cap(play["effects"]))
    assert (chart.cap >= 1e-3).all() and chart.cap.shape == (EFFECT_DIM,)
    assert metrics["train_skills"] + metrics["valid_skills"] == len(play["skills"]) and metrics["valid_skills"] == 8
    assert np.isfinite(metrics["valid_nll"]) and len(metrics["round_trip_abs_error"]) == EFFECT_DIM
    assert metrics["round_trip_rule"] == "closest"
    with pytest.raises(ValueError, match="at least 11 episodes"):
        no_held_out = {k: v[play["episode"] % 10 > 0] for k, v in play.items()}
        fit_chart(chart.model, no_held_out, EffectChartConfig(iterations=1))


def test_chart_coordinates_depend_on_the_state_and_the_effect(tiny_chart, model):
    chart = tiny_chart[0]
    rng = np.random.default_rng(0)
    states = model.normaliser.state_min + rng.uniform(0, 1, (3, 8)) * model.normaliser.span
    a = rng.uniform(-1, 1, (3, EFFECT_DIM))
    z = chart.to_skill(states, a)
    assert z.shape == (3, model.z_dim) and z.dtype == np.float64
    assert not np.allclose(z[0], chart.to_skill(states[1:2], a[0:1])[0])  # another state, another skill
    assert not np.allclose(z[0], chart.to_skill(states[0:1], -a[0:1])[0])  # another effect, another skill
    assert chart.to_action(states, z).shape == (3, EFFECT_DIM)
    np.testing.assert_allclose(chart.effect(states, z), chart.predicted_units(states, z) * chart.cap)
    # The fourth value is the opening to end with: the change asked for is from the opening now.
    units = chart.units(states, a)
    np.testing.assert_array_equal(units[:, :3], a[:, :3])
    np.testing.assert_allclose(units[:, 3] * chart.cap[3], (a[:, 3] + 1) / 2 - states[:, -1])
    np.testing.assert_allclose(chart.action_of(states, units), a)
    assert chart.log_prob(states, a, z).shape == (3,)
    # The chart's skill is the component whose predicted effect is nearest the request: never farther than the
    # most probable component's.
    s_t = chart._states(states)
    u_t = torch.as_tensor(chart.units(states, a), dtype=torch.float32)
    with torch.no_grad():
        gap = lambda z: ((chart.net.effect(s_t, z) - u_t) ** 2).sum(-1)
        assert (gap(chart.net.closest(s_t, u_t)) <= gap(chart.net.mode(s_t, u_t)) + 1e-6).all()
        np.testing.assert_allclose(z, chart.net.closest(s_t, u_t).double().numpy(), rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 8\)"):
        chart.to_skill(np.zeros(7), a[0])


def test_the_numpy_closest_rule_is_the_networks(tiny_chart):
    """``to_skill`` runs :class:`FastClosest` (numpy, float64) in place of ``EffectChartNet.closest`` (torch):
    the same skill for every request, to float32's precision, and leading batch dimensions kept."""
    chart, _ = tiny_chart
    rng = np.random.default_rng(0)
    low, span = chart.model.normaliser.state_min, chart.model.normaliser.span
    states = low + span * rng.uniform(size=(256, chart.net.state_dim))
    actions = rng.uniform(-1, 1, size=(256, 4))
    with torch.no_grad():
        units = torch.as_tensor(chart.units(states, actions), dtype=torch.float32)
        expected = chart.net.closest(chart._states(states), units).double().numpy()
    z = chart.to_skill(states, actions)
    assert z.dtype == np.float64 and z.shape == (256, chart.net.z_dim)
    np.testing.assert_allclose(z, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(chart.to_skill(states.reshape(16, 16, -1), actions.reshape(16, 16, 4)),
                               z.reshape(16, 16, -1))


def test_an_effect_action_runs_exactly_the_chart_skill(tiny_chart, tmp_path):
    """Stepping the effect env with ``a`` and the raw env with ``z = chart(s, a)`` (at each step's start state)
    gives the same trajectory, bit for bit; ``action_from_skill`` is the forward model's effect."""
    path = tiny_chart[0].save(tmp_path / "chart.pt")
    effect_env = gym.make(REACH, skill_action="effect", effect_chart=path)
    raw_env = gym.make(REACH)
    assert effect_env.action_space == gym.spaces.Box(-1, 1, (EFFECT_DIM,), np.float32)
    chart = effect_env.unwrapped.effect_chart
    obs_e, _ = effect_env.reset(seed=3)
    obs_r, _ = raw_env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(3):
        a = rng.uniform(-1.5, 1.5, EFFECT_DIM).astype(np.float32)  # clipped to the box, like any action
        state = raw_env.unwrapped._skill_state()
        bound = raw_env.unwrapped._z_bound
        z = np.clip(chart.to_skill(state, np.clip(a, -1, 1)), -bound, bound)
        np.testing.assert_array_equal(effect_env.unwrapped.skill_from_action(np.clip(a, -1, 1)), z)
        back = effect_env.unwrapped.action_from_skill(z)
        np.testing.assert_allclose(back, np.clip(chart.to_action(state, z), -1, 1).astype(np.float32))
        obs_e, r_e, *_ = effect_env.step(a)
        obs_r, r_r, *_ = raw_env.step(z)  # the float64 skill itself, as the effect env runs it
        np.testing.assert_array_equal(obs_e["observation"], obs_r["observation"])
        assert r_e == r_r


def test_shipped_charts_reach_the_goal_by_asking_for_it():
    """The layer below an agent: on Reach, asking each step for the gap to the goal (in cap units) through the
    shipped chart reaches it on most seeds; the raw box's random skills do not."""
    for robot in ("Sawyer", "BaxterLeft", "BaxterRight"):
        assert shipped_chart_path(robot).is_file()
        env = gym.make(f"SkillEnvs/Reach-{robot}-Skill-v0", skill_action="effect")
        cap = env.unwrapped.effect_chart.cap
        wins = 0
        for seed in range(1_000_000, 1_000_010):
            obs, _ = env.reset(seed=seed)
            done = False
            while not done:
                gap = obs["desired_goal"] - obs["observation"][:3]
                keep = 2 * obs["observation"][3] - 1  # the gripper as it is
                obs, _, terminated, truncated, info = env.step(np.append(np.clip(gap / cap[:3], -1, 1), keep))
                done = terminated or truncated
            wins += bool(info["is_success"])
        assert wins >= 8, (robot, wins)


def test_bad_arguments_and_files_name_the_fix(tiny_chart, model, tmp_path):
    with pytest.raises(ValueError, match="pass skill_action='effect'"):
        gym.make(REACH, effect_chart=tiny_chart[0])
    env = gym.make(REACH, skill_action="effect", effect_chart=tiny_chart[0])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(16,\); expected \(4,\): a skill's effect"):
        env.step(np.zeros(16, np.float32))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, np.nan, 0, 0], np.float32))
    with pytest.raises(EffectChartError, match="train-chart --robot Sawyer"):
        load_effect_chart(tmp_path / "missing.pt", model)
    other = load_skill_model("BaxterLeft")
    with pytest.raises(EffectChartError, match="does not fit|for robot"):
        load_effect_chart(tiny_chart[0].save(tmp_path / "c.pt"), other)
    fake = EffectChart(tiny_chart[0].net, model, tiny_chart[0].cap, "0" * 64)
    with pytest.raises(EffectChartError, match="fitted to skill model sha256 0000000000"):
        load_effect_chart(fake.save(tmp_path / "fake.pt"), model)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes((tmp_path / "c.pt").read_bytes()[:100])
    with pytest.raises(EffectChartError, match="unreadable"):
        load_effect_chart(truncated, model)

    class _Boom:
        def __reduce__(self):
            return (print, ("code ran",))

    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps({"format": "skill_envs.effect_chart/1", "x": _Boom()}))
    with pytest.raises(EffectChartError, match="unreadable"):
        load_effect_chart(evil, model)
    with pytest.raises(EffectChartError, match="positive finite"):
        EffectChart(EffectChartNet(8, 16, 8, 1, 1), model, [0.05, 0.0, 0.05, 1.0], None)
    with pytest.raises(ValueError, match="episodes=0"):
        EffectChartConfig(episodes=0)
    with pytest.raises(ValueError, match="tasks="):
        EffectChartConfig(tasks=("Stack",))


def test_translated_skills_drive_an_effect_env():
    target = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="effect")
    translator = load_translator(shipped_translator_path("BaxterLeft", "Sawyer"), target_robot="Sawyer")
    env = TranslatedSkillWrapper(target, translator)
    assert env.action_space.shape == (16,)
    env.reset(seed=0)
    z_source = np.full(16, 0.3, np.float32)
    expected = target.unwrapped.action_from_skill(translator.translate(z_source))
    np.testing.assert_array_equal(env.action(z_source), expected)
    assert expected.shape == (EFFECT_DIM,) and np.abs(expected).max() <= 1
    env.step(z_source)


def test_sac_her_trains_on_an_effect_env():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make(REACH, skill_action="effect")
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, learning_starts=20, seed=0, device="cpu",
                replay_buffer_kwargs={"copy_info_dict": True})
    model.learn(total_timesteps=60)
    assert model.num_timesteps == 60 and model.replay_buffer.size() > 0
