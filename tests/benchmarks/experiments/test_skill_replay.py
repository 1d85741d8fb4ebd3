"""skill-bench skill-replay: the harness replays a demo exactly when the skills are exact."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401
from benchmarks.experiments import skill_replay as sr
from skill_envs.demos import record_demo
from skill_envs.skills.model import ActionMapping, Normaliser, SkillModel, SkillModelConfig


class OracleSkills(SkillModel):
    """A reference model whose 'skills' index one demo: z[0] is the step the skill starts at, and the plan
    is the demo's own commanded positions from there, anchored at wherever the arm is. A replay harness
    that feeds the right skill at the right step reproduces the demo."""

    def __init__(self, demo):
        config = SkillModelConfig(robot="Sawyer", policy_type="reference", segmentation="fixed", z_bound=1000.0)
        norm = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.ones(8), reference_scale=np.ones(8))
        super().__init__(config, norm, ActionMapping())
        self.states, self.actions = demo.skill_states, demo.actions

    def encode(self, skill_states):
        steps = len(skill_states) - 1
        z = np.zeros((steps, self.z_dim))
        z[:, 0] = (np.arange(steps) // self.skill_length) * self.skill_length
        return z, np.arange(0, steps, self.skill_length)

    def plan(self, start_state, z):
        first = int(round(z[0, 0]))
        horizon = self.config.max_skill_length
        index = np.minimum(np.arange(first, first + horizon), len(self.actions) - 1)
        commanded = self.states[index, :7] + 0.1 * self.actions[index, :7]
        joints = start_state[:, None, :7] + (commanded - self.states[first, :7])[None]
        return joints, self.actions[index, 7][None]


@pytest.mark.parametrize("task", ["Reach", "Push"])
def test_exact_skills_replay_the_expert_demo(task):
    demo = record_demo(f"SkillEnvs/{task}-Sawyer-v0", 100_003, vary=True, action_noise=0.05, full_episode=True)
    model = OracleSkills(demo)
    env = gym.make(f"SkillEnvs/{task}-Sawyer-Skill-v0", skill_model=model)
    result = sr.replay_skills(model, demo.skill_states, env, seed=100_003)
    final = env.unwrapped.low_level.robot.skill_state(env.unwrapped.low_level.data)
    np.testing.assert_allclose(final, demo.skill_states[-1], atol=1e-6)
    assert result["success"] == demo.success
    assert result["skill_steps"] == env.unwrapped.max_skill_steps


def test_a_skill_fed_one_step_late_does_not_replay_the_demo():
    """The check above can fail: shifting every skill by one skill step loses the demo."""
    demo = record_demo("SkillEnvs/Reach-Sawyer-v0", 100_003, vary=True, action_noise=0.05, full_episode=True)
    model = OracleSkills(demo)
    real = model.encode
    model.encode = lambda states: (np.roll(real(states)[0], model.skill_length, axis=0), real(states)[1])
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=model)
    sr.replay_skills(model, demo.skill_states, env, seed=100_003)
    final = env.unwrapped.low_level.robot.skill_state(env.unwrapped.low_level.data)
    assert np.abs(final - demo.skill_states[-1]).max() > 1e-3


def test_run_writes_raw_results_skips_finished_envs_and_writes_the_section(tmp_path, monkeypatch):
    calls = []

    def fake_episode(job):
        calls.append(job)
        robot, task, seed = job[:3]
        return {"seed": seed, "expert_success": True, "replay_success": seed % 2 == 0, "replay_any_success": True,
                "replay_return": -1.0, "replay_skill_steps": 4, "replay_final_distance": 0.01,
                "closed_success": True, "closed_any_success": True, "closed_return": -0.5}

    class InlinePool:
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def imap(self, fn, jobs, chunksize=1):
            return map(fn, jobs)

    monkeypatch.setattr(sr, "replay_episode", fake_episode)
    monkeypatch.setattr(sr.mp, "get_context", lambda kind: type("C", (), {"Pool": InlinePool})())
    config = sr.SkillReplayConfig(robots=("Sawyer",), tasks=("Reach", "Push"), episodes=4, out=str(tmp_path / "r"),
                                  sheet_rows=0)
    results = sr.run(config, progress=False)
    assert len(calls) == 8 and set(results) == {"Reach-Sawyer", "Push-Sawyer"}
    stored = json.loads((tmp_path / "r" / "Push-Sawyer.json").read_text())
    assert stored["replay_success"] == 0.5 and stored["expert_success"] == 1.0 and len(stored["episodes"]) == 4
    sr.run(config, progress=False)  # same fingerprint: nothing re-run
    assert len(calls) == 8
    text = sr.leaderboard_section(results, config, "skill-bench skill-replay")
    assert "met on 0 of 2 envs open loop, 2 of 2 closed loop; with the interval's lower end" in text
    assert "| `Push-Sawyer` | 100% | 50% | 50% [0%, 100%] ✗ | 100% | 100% | 100% [100%, 100%] ✓ | 100% |" in text


def test_bad_model_arguments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="ROBOT=PATH"):
        sr.config_from_args(type("A", (), {"model": ["Sawyer"], "robots": ["Sawyer"], "tasks": ["Reach"],
                                           "episodes": 1, "first_seed": 0, "out": "x", "sheet_rows": 0,
                                           "workers": 1})())
    with pytest.raises(FileNotFoundError, match="does not exist"):
        sr.run(sr.SkillReplayConfig(robots=("Sawyer",), models={"Sawyer": str(tmp_path / "none.pt")},
                                    out=str(tmp_path / "r")), progress=False)
    with pytest.raises(ValueError, match="unknown robots"):
        sr.run(sr.SkillReplayConfig(models={"Fetch": "x.pt"}, out=str(tmp_path / "r")), progress=False)


class ActionLog(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.sent = []

    def step(self, action):
        self.sent.append((self.env.unwrapped._skill_state(), np.array(action, copy=True)))
        return self.env.step(action)


def test_replays_in_the_effect_space_send_each_encoded_skill_as_the_effect_it_asks_for():
    demo = record_demo("SkillEnvs/Reach-Sawyer-v0", 100_000, vary=True, full_episode=True)
    env = ActionLog(gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="effect"))
    inner = env.unwrapped
    z, _ = inner.skill_model.encode(demo.skill_states)
    result = sr.replay_skills(inner.skill_model, demo.skill_states, env, seed=100_000)
    assert len(env.sent) == result["skill_steps"] == inner.max_skill_steps
    for k, (state, action) in enumerate(env.sent):  # the chart's action for the demo's skill, at the state then
        expected = np.clip(inner.effect_chart.to_action(state, z[min(k * inner.skill_length, len(z) - 1)]), -1, 1)
        np.testing.assert_allclose(action, expected, atol=1e-6)
    job = ("Sawyer", "Reach", 100_000, str(sr.SkillReplayConfig().model_path("Sawyer")), True, 0.0,
           sr.SkillReplayConfig(skill_action="effect").env_kwargs())
    episode = sr.replay_episode(job)
    assert episode["replay_skill_steps"] == result["skill_steps"] and episode["replay_success"] == result["success"]
    assert {"closed_success", "closed_any_success", "closed_return"} <= set(episode)


def test_another_action_space_is_keyed_apart_and_named_in_its_section(tmp_path):
    raw = sr._fingerprint(sr.SkillReplayConfig(), "Sawyer", "Reach")
    effect = sr._fingerprint(sr.SkillReplayConfig(skill_action="effect"), "Sawyer", "Reach")
    assert "skill_action" not in raw and "action_files" not in raw  # raw results stored before keep their key
    chart = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="effect").unwrapped.effect_chart
    assert effect["skill_action"] == "effect" and effect["action_files"] == {"effect_chart": chart.file_sha256}
    assert {k: v for k, v in effect.items() if k not in ("skill_action", "action_files")} == raw
    episodes = [{"expert_success": True, "replay_success": True, "closed_success": False}] * 2
    summary = {"expert_success": 1.0, "replay_success": 1.0, "replay_retained": 1.0, "replay_any_success": 1.0,
               "replay_return": 1.0, "closed_success": 0.0, "closed_retained": 0.0, "closed_any_success": 0.0,
               "closed_return": 0.0}
    results = {"Reach-Sawyer": {"fingerprint": effect, "machine": {}, "episodes": episodes, **summary}}
    text = sr.leaderboard_section(results, sr.SkillReplayConfig(skill_action="effect"), "skill-bench skill-replay")
    assert text.startswith("## Skill replay in the `effect` action space")
    assert f"Sawyer's `effect_chart` {chart.file_sha256[:10]}" in text and "met on 1 of 1 envs open loop, 0 of 1" in text
    with pytest.raises(ValueError, match="skill_action='joint'; expected one of"):
        sr.run(sr.SkillReplayConfig(skill_action="joint", out=str(tmp_path / "r")), progress=False)


def test_a_wider_box_is_keyed_apart_passed_to_the_env_and_named(tmp_path):
    wide = sr.SkillReplayConfig(skill_action="whitened", action_bound=3.5)
    assert wide.env_kwargs() == {"skill_action": "whitened", "action_bound": 3.5}
    assert sr.SkillReplayConfig(skill_action="whitened").env_kwargs() == {"skill_action": "whitened"}
    key = sr._fingerprint(wide, "Sawyer", "Reach")
    assert key["action_bound"] == 3.5 and "action_bound" not in sr._fingerprint(
        sr.SkillReplayConfig(skill_action="whitened"), "Sawyer", "Reach")
    job = ("Sawyer", "Reach", 100_000, str(wide.model_path("Sawyer")), True, 0.0, wide.env_kwargs())
    assert sr.replay_episode(job)["replay_skill_steps"] >= 1
    assert sr._ENVS[next(k for k in sr._ENVS if "action_bound" in k)].action_space.high[0] == 3.5
    summary = {k: 1.0 for k in ("expert_success", "replay_success", "replay_retained", "replay_any_success",
                                "replay_return", "closed_success", "closed_retained", "closed_any_success",
                                "closed_return")}
    results = {"Reach-Sawyer": {"fingerprint": key, "machine": {}, "episodes": [
        {"expert_success": True, "replay_success": True, "closed_success": True}], **summary}}
    text = sr.leaderboard_section(results, wide, "skill-bench skill-replay")
    assert text.startswith("## Skill replay in the `whitened` action space (action_bound=3.5):")
    assert "skill_action='whitened', action_bound=3.5)" in text
    with pytest.raises(ValueError, match="action_bound=3.5 is given but skill_action='raw'"):
        sr.run(sr.SkillReplayConfig(action_bound=3.5, out=str(tmp_path / "r")), progress=False)
    assert not (tmp_path / "r").exists()  # refused before anything is written
