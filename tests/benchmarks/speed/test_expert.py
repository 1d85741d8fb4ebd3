"""The scripted expert solves every low-level env (a small seeded sample; the benchmark runs 100 episodes)."""

import gymnasium as gym
import numpy as np
import pytest

import skill_envs
from benchmarks.speed.expert_success import run_episode

EPISODES = 6


@pytest.mark.parametrize("env_id", skill_envs.LOW_LEVEL_IDS)
def test_expert_success_rate(env_id):
    env = gym.make(env_id)
    episodes = [run_episode(env, seed=1000 + s) for s in range(EPISODES)]
    successes = sum(e["success"] for e in episodes)
    assert successes >= EPISODES - 1, f"{env_id}: expert succeeded in {successes}/{EPISODES}: {episodes}"


def test_expert_is_deterministic():
    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    a, b = run_episode(env, seed=3), run_episode(env, seed=3)
    assert a == b
    assert np.isfinite(a["return"])


def test_cli_expert_writes_raw_results(tmp_path):
    import json

    from benchmarks.cli import main

    out, board = tmp_path / "expert.json", tmp_path / "leaderboard.md"
    board.write_text("# Leaderboard\n\nkept text\n")
    argv = ["expert", "--episodes", "2", "--env-ids", "SkillEnvs/Reach-Sawyer-v0", "--out", str(out)]
    assert main([*argv, "--leaderboard", str(board)]) == 0
    payload = json.loads(out.read_text())
    text = board.read_text()
    assert "kept text" in text and "## Scripted expert" in text
    successes = sum(e["success"] for e in payload["results"]["SkillEnvs/Reach-Sawyer-v0"]["episodes"])
    assert f"| SkillEnvs/Reach-Sawyer-v0 | {successes}/2 |" in text
    episodes = payload["results"]["SkillEnvs/Reach-Sawyer-v0"]["episodes"]
    assert [e["seed"] for e in episodes] == [0, 1]
    assert payload["results"]["SkillEnvs/Reach-Sawyer-v0"]["success_rate"] == sum(e["success"] for e in episodes) / 2


def _check_segments(demo):
    """Segment indices count up from 0 by one, and every label change starts a new segment."""
    seg = demo.segments
    assert seg is not None and seg.shape == demo.labels.shape and seg[0] == 0
    assert set(np.diff(seg).tolist()) <= {0, 1}
    assert np.all(np.diff(seg)[np.diff(demo.labels) != 0] == 1)


@pytest.mark.parametrize("task", ["Reach", "Push", "Slide"])
def test_demo_stops_a_few_steps_after_success(task):
    from skill_envs.demos import POST_SUCCESS_STEPS, record_demo

    env_id = f"SkillEnvs/{task}-BaxterLeft-v0"
    env = gym.make(env_id)
    limit = env.spec.max_episode_steps
    for seed in range(2):
        short = record_demo(env_id, seed, env)
        full = record_demo(env_id, seed, env, full_episode=True)
        steps = len(short.actions)
        assert short.success and full.success
        assert steps < limit and len(full.actions) == limit
        # the early-stopped demo is the full one's beginning (the expert does not know it will stop)
        np.testing.assert_array_equal(short.actions, full.actions[:steps])
        np.testing.assert_array_equal(short.segments, full.segments[:steps])
        first = run_episode(env, seed)["first_success_step"]
        assert first + POST_SUCCESS_STEPS <= steps
        _check_segments(short)
        _check_segments(full)


def test_long_expert_motions_are_split_into_short_instances():
    from skill_envs.demos import SKILL_LABELS, record_demo

    env = gym.make("SkillEnvs/Slide-Sawyer-v0")
    push = SKILL_LABELS.index("push")
    pushes = []
    for seed in range(3):
        demo = record_demo("SkillEnvs/Slide-Sawyer-v0", seed, env, vary=True, action_noise=0.05)
        _check_segments(demo)
        lengths = np.bincount(demo.segments)
        assert lengths.max() <= 16 + 7, f"seed {seed}: instance lengths {lengths.tolist()}"
        pushes += [n for k, n in enumerate(lengths) if demo.labels[np.flatnonzero(demo.segments == k)[0]] == push]
        assert sum(demo.labels == push) > 40  # a long push ...
    assert len(pushes) >= 9 and 12 <= np.median(pushes) <= 16  # ... is a chain of push instances
    # holding a pose at the end of a full episode is split too
    full = record_demo("SkillEnvs/Reach-Sawyer-v0", 0, full_episode=True)
    assert np.bincount(full.segments).max() <= 16
