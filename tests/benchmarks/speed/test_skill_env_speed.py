"""skill-bench skill-speed: the policy overhead per env and action space, and its section."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import cli
from benchmarks.harness.sections import read_section
from benchmarks.speed import skill_env_speed as speed

PUSH = "SkillEnvs/Push-Sawyer-Skill-v0"


def test_each_action_space_is_measured_apart_and_named_in_the_section(tmp_path, capsys):
    out, board = tmp_path / "speed.json", tmp_path / "lb.md"
    argv = ["skill-speed", "--envs", PUSH, "--skill-actions", "raw", "effect", "--rounds", "1", "--skills", "3",
            "--out", str(out), "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    results = json.loads(out.read_text())["results"]
    assert list(results) == [PUSH, f"{PUSH} skill_action=effect"]  # raw keeps the env id as its key
    for label, space in zip(results, ("raw", "effect")):
        res = results[label]
        assert res["skill_action"] == space and res["env_id"] == PUSH and res["skill_length"] == 14
        assert np.isfinite(res["median_overhead"]) and res["low_level_steps_per_s"] > 0
    section = read_section(board.read_text(), "skill_env_speed")
    assert "| env | action space | H |" in section
    assert f"| {PUSH} | `raw` | 14 |" in section and f"| {PUSH} | `effect` | 14 |" in section
    assert "skill_action=effect: policy overhead" in capsys.readouterr().out


def test_a_raw_only_result_keeps_the_table_it_had():
    result = {"command": "skill-bench skill-speed", "machine": {}, "target": 0.25, "rounds": 1, "skills": 3,
              "results": {PUSH: {"median_overhead": 0.1, "low_level_steps_per_s": 500.0, "skill_length": 14}}}
    body = speed.section_body(result)
    assert "| env | H | policy overhead (<= 25%) | low-level steps/s |" in body and "action space" not in body
    assert f"| {PUSH} | 14 | +10.0% ✓ | 500 |" in body


@pytest.mark.parametrize("argv, expected", [
    (["--skill-actions", "joint"], "invalid choice"),
    (["--skill-actions", "raw", "raw"], "--skill-actions raw raw: pass distinct values"),
])
def test_bad_action_spaces_are_refused(argv, expected, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["skill-speed", "--envs", PUSH, *argv, "--out", str(tmp_path / "s.json"), "--leaderboard", ""])
    assert info.value.code == 2 and expected in capsys.readouterr().err
    assert not (tmp_path / "s.json").exists()
