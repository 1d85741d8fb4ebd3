"""The expert choosing skills closed loop in a skill env, the pairs it records, DAgger labels and their file."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401
from agents.expert_skills import (
    collect_expert_actions,
    collect_expert_skills,
    collect_expert_windows,
    expert_skill_rollout,
    load_expert_skills,
)
from skill_envs.demos import record_demo

REACH = "SkillEnvs/Reach-Sawyer-Skill-v0"


def test_rollout_records_one_pair_per_skill_step_and_reaches(reach_skill_env):
    record: list = []
    result = expert_skill_rollout(reach_skill_env, seed=7, vary=True, record=record)
    assert result["skill_steps"] == reach_skill_env.unwrapped.max_skill_steps == len(record)
    assert result["success"], result  # the expert's closed-loop skills solve Reach (100% on 50 seeds)
    space = reach_skill_env.action_space
    for obs, action in record:
        assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
        assert space.contains(action.astype(space.dtype))
    # The same seed gives the same skills (the expert variation and the env both come from the seed).
    again: list = []
    expert_skill_rollout(reach_skill_env, seed=7, vary=True, record=again)
    np.testing.assert_array_equal(np.stack([a for _, a in record]), np.stack([a for _, a in again]))


def test_dagger_runs_the_policy_and_labels_with_the_expert(reach_skill_env):
    """With ``act`` the env runs the policy's action (here: doing nothing useful), the record keeps the
    expert's labels, and the result is the policy's failure."""
    zero = np.zeros(reach_skill_env.action_space.shape, dtype=np.float32)
    record: list = []
    result = expert_skill_rollout(reach_skill_env, seed=7, vary=True, record=record, act=lambda obs: zero)
    assert not result["success"]
    labels = np.stack([a for _, a in record])
    assert np.abs(labels).max() > 0.1  # the expert's skills, not the policy's zeros
    # The expert plans from where the policy left the arm: its labels differ from its own episode's.
    own: list = []
    expert_skill_rollout(reach_skill_env, seed=7, vary=True, record=own)
    assert not np.allclose(labels[1:], np.stack([a for _, a in own])[1:])


def test_collect_save_load_and_extend(tmp_path):
    data = collect_expert_skills(REACH, [3, 4], workers=1, progress=False)
    steps = gym.make(REACH).unwrapped.max_skill_steps
    assert len(data) == 2 * steps and data.actions.shape == (2 * steps, 16)
    np.testing.assert_array_equal(data.episode, np.repeat([0, 1], steps))
    assert data.successes.tolist() == [True, True] and data.model_sha256
    path = data.save(tmp_path / "reach.npz")
    back = load_expert_skills(path)
    np.testing.assert_array_equal(back.actions, data.actions)
    np.testing.assert_array_equal(back.observations["desired_goal"], data.observations["desired_goal"])
    assert (back.env_id, back.skill_action, back.model_sha256) == (REACH, "raw", data.model_sha256)
    both = data.extend(back)
    assert len(both) == 2 * len(data) and both.episode.max() == 3 and both.seeds.tolist() == [3, 4, 3, 4]
    other = collect_expert_skills("SkillEnvs/Reach-BaxterLeft-Skill-v0", [3], workers=1, progress=False)
    with pytest.raises(ValueError, match="cannot join"):
        data.extend(other)


def test_bad_files_fail_with_the_fix(tmp_path):
    with pytest.raises(FileNotFoundError, match="collect_expert_skills"):
        load_expert_skills(tmp_path / "none.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="collect it again"):
        load_expert_skills(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", actions=np.zeros((2, 16)))
    with pytest.raises(ValueError, match="not an expert skill file"):
        load_expert_skills(tmp_path / "other.npz")
    data = collect_expert_skills(REACH, [3], workers=1, progress=False)
    data.actions[0, 0] = np.nan
    data.save(tmp_path / "nan.npz")
    with pytest.raises(ValueError, match=r"NaN or inf in \['actions'\]"):
        load_expert_skills(tmp_path / "nan.npz")
    with pytest.raises(ValueError, match="seeds is empty"):
        collect_expert_skills(REACH, [], workers=1, progress=False)


def test_windows_pair_every_expert_step_with_the_encoding_of_its_next_h_steps():
    """``collect_expert_windows``: one pair per step of the expert's own episode (to the time limit), the
    observation of that step and the skill model's ``z`` of the next ``H`` steps (shorter at the end)."""
    data = collect_expert_windows(REACH, [5], workers=1, progress=False)
    env = gym.make(REACH).unwrapped
    demo = record_demo("SkillEnvs/Reach-Sawyer-v0", 5, vary=True, full_episode=True)
    steps = len(demo.skill_states) - 1
    assert steps == env.episode_low_level_steps == len(data) and data.successes.tolist() == [demo.success]
    np.testing.assert_allclose(data.observations["observation"], demo.observations[:steps], atol=1e-5)
    model, horizon = env.skill_model, env.skill_length
    for t in (0, 3, steps - 2):  # a full window, another, and one cut by the episode's end
        z = model.encode_segment(demo.skill_states[t:t + horizon + 1])
        np.testing.assert_allclose(data.actions[t], np.clip(z, env.action_space.low, env.action_space.high),
                                   atol=1e-5)
    assert not np.allclose(data.actions[0], data.actions[3])
    with pytest.raises(ValueError, match="seeds is empty"):
        collect_expert_windows(REACH, [], workers=1, progress=False)


def test_windows_in_effect_coordinates_are_the_charts_action_of_each_encoding():
    """Under ``skill_action="effect"`` a window's label is the action that asks for the chart's predicted effect of
    the encoded skill (from the state where the window starts), clipped to the box."""
    data = collect_expert_windows(REACH, [5], skill_action="effect", workers=1, progress=False)
    env = gym.make(REACH, skill_action="effect").unwrapped
    demo = record_demo("SkillEnvs/Reach-Sawyer-v0", 5, vary=True, full_episode=True)
    assert data.actions.shape == (env.episode_low_level_steps, 4) and data.skill_action == "effect"
    for t in (0, 7):
        z = env.skill_model.encode_segment(demo.skill_states[t:t + env.skill_length + 1])
        want = np.clip(env.effect_chart.to_action(demo.skill_states[t], z), -1, 1)
        np.testing.assert_allclose(data.actions[t], want, atol=1e-5)


def test_expert_actions_pair_every_step_with_the_joint_action_the_expert_took(tmp_path):
    """``collect_expert_actions``: the same expert episode as the windows, in joint space (no skill model)."""
    low = "SkillEnvs/Reach-Sawyer-v0"
    data = collect_expert_actions(low, [5, 6], workers=1, progress=False)
    demos = [record_demo(low, seed, vary=True, full_episode=True) for seed in (5, 6)]
    assert len(data) == sum(len(d.actions) for d in demos) and data.episode.tolist() == [0] * 50 + [1] * 50
    assert data.skill_action == "joint" and data.model_sha256 == "" and data.successes.tolist() == [True, True]
    np.testing.assert_allclose(data.actions, np.concatenate([d.actions for d in demos]), atol=1e-6)
    np.testing.assert_allclose(data.observations["observation"][:50], demos[0].observations[:50], atol=1e-5)
    assert load_expert_skills(data.save(tmp_path / "joint.npz")).actions.shape == (100, 8)
    with pytest.raises(ValueError, match="pass its SkillEnvs/<Task>-<Robot>-v0 id"):
        collect_expert_actions(REACH, [5], workers=1, progress=False)


def test_successful_keeps_only_the_pairs_of_successful_episodes_renumbered():
    from agents.expert_skills import ExpertSkills

    obs = {"observation": np.arange(7, dtype=np.float32)[:, None]}
    data = ExpertSkills("SkillEnvs/Push-Sawyer-Skill-v0", "raw", obs, np.arange(7, dtype=np.float32)[:, None],
                        np.array([0, 0, 1, 1, 1, 2, 3]), np.array([10, 11, 12, 13]),
                        np.array([True, False, True, False]), "sha")
    kept = data.successful()
    np.testing.assert_array_equal(kept.observations["observation"][:, 0], [0, 1, 5])
    np.testing.assert_array_equal(kept.actions[:, 0], [0, 1, 5])
    np.testing.assert_array_equal(kept.episode, [0, 0, 1])
    np.testing.assert_array_equal(kept.seeds, [10, 12])
    assert kept.successes.all() and kept.model_sha256 == "sha" and len(data.extend(kept)) == 10
