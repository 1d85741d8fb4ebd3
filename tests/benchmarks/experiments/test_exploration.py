"""skill-bench exploration: random episodes measured per low-level step, keyed results read back, a section,
and bad options refused before anything is written."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

from benchmarks import cli
from benchmarks.experiments import exploration as ex
from benchmarks.harness.sections import read_section

TINY = ["exploration", "--robots", "Sawyer", "--tasks", "Push", "--episodes", "2", "--workers", "1"]


def test_a_random_episode_measures_every_low_level_step_and_repeats_on_its_seed():
    skill = gym.make("SkillEnvs/Push-Sawyer-Skill-v0", skill_action="whitened", action_bound=3.5)
    joint = gym.make("SkillEnvs/Push-Sawyer-v0")
    moved = ex.random_episode(skill, 7_000_001)  # this seed's random skills push the block (the tiny run's probe)
    assert moved["farthest_cm"] > 2.0 and moved["low_level_steps"] == 120 and moved["closest_cm"] < 4.0
    assert ex.random_episode(skill, 7_000_001) == moved  # the action space is seeded with the episode's seed
    still = ex.random_episode(joint, 7_000_001)
    assert still["farthest_cm"] < 1e-6 and still["low_level_steps"] == 120 and still["closest_cm"] > 5.0
    assert ex.random_episode(skill, 7_000_000) != moved
    skill.close(), joint.close()


def test_summary_counts_the_episodes_that_moved_the_block():
    episodes = [{"farthest_cm": d, "closest_cm": 3.0, "success": d > 5, "any_success": d > 4, "low_level_steps": 120}
                for d in (0.0, 1.9, 2.0, 6.0)]
    s = ex.summarise(episodes, moved_cm=2.0)
    assert s["moved"] == 0.5 and s["success"] == 0.25 and s["any_success"] == 0.25
    assert s["moved_ci"][0] <= 0.5 <= s["moved_ci"][1] and s["farthest_mean_cm"] == pytest.approx(2.475)
    assert ex.summarise(episodes, moved_cm=1.0)["moved"] == 0.75


def test_tiny_run_writes_keyed_results_and_a_section_and_a_rerun_reads_them(tmp_path, monkeypatch, capsys):
    out, board = tmp_path / "out", tmp_path / "lb.md"
    argv = [*TINY, "--spaces", "joint", "prior", "--action-bound", "3", "--out", str(out), "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    joint, prior = out / "Push-Sawyer" / "joint.json", out / "Push-Sawyer" / "prior_bound3.json"
    stored = json.loads(prior.read_text())
    assert [e["seed"] for e in stored["episodes"]] == [7_000_000, 7_000_001]
    assert stored["fingerprint"]["env_kwargs"] == {"skill_action": "prior", "action_bound": 3.0}
    assert set(stored["fingerprint"]["files_sha256"]) == {"skill_model", "state_prior"}
    assert json.loads(joint.read_text())["fingerprint"]["env_kwargs"] == {}  # the bound is not the joint box's
    section = read_section(board.read_text(), "exploration_bound3")
    assert "| `Push-Sawyer` | `joint` |" in section and "| `Push-Sawyer` | `prior` ±3 |" in section
    assert "Best skill space vs joint space" in section and "skill-bench exploration" in section
    before = {p: p.stat().st_mtime_ns for p in (joint, prior)}

    def no_pool(*args, **kwargs):
        raise AssertionError("a stored result was run again")

    monkeypatch.setattr(ex.mp, "get_context", no_pool)
    assert cli.main(argv) == 0  # every result read back: no worker pool, files untouched
    assert {p: p.stat().st_mtime_ns for p in (joint, prior)} == before
    capsys.readouterr()
    with pytest.raises(SystemExit):  # another bound is another result: it would run
        cli.main([*TINY, "--spaces", "prior", "--action-bound", "2.5", "--out", str(out), "--no-leaderboard"])
    assert "a stored result was run again" in capsys.readouterr().err


@pytest.mark.parametrize("argv, expected", [
    (["--tasks", "Reach"], ["--tasks", "invalid choice"]),
    (["--spaces", "joints"], ["--spaces", "invalid choice"]),
    (["--spaces", "raw", "raw"], ["--spaces raw raw", "distinct"]),
    (["--spaces", "joint", "raw", "--action-bound", "3"], ["--action-bound 3 with --spaces joint raw",
                                                            "whitened / prior"]),
    (["--spaces", "prior", "--action-bound", "0"], ["--action-bound 0.0", "positive"]),
    (["--episodes", "0"], ["--episodes 0"]),
    (["--moved-cm", "-1"], ["--moved-cm -1.0", "positive"]),
    (["--model", "Sawyer=/nonexistent/Sawyer.pt"], ["no skill model for Sawyer", "/nonexistent/Sawyer.pt"]),
    (["--model", "Robby=x.pt"], ["--model 'Robby=x.pt'"]),
    (["--leaderboard", "x.md", "--no-leaderboard"], ["--leaderboard and --no-leaderboard"]),
])
def test_bad_options_are_refused_in_one_line_before_anything_is_written(argv, expected, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main([*TINY, "--out", str(tmp_path / "out"), *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for text in expected:
        assert text in err, f"{text!r} not in {err!r}"
    assert not (tmp_path / "out").exists()
