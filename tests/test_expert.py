"""The scripted expert solves every low-level env (a small seeded sample; the benchmark runs 100 episodes)."""

import gymnasium as gym
import numpy as np
import pytest

import skill_envs
from benchmarks.expert_success import run_episode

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
