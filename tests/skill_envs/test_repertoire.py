"""Directed skill programs (skill_envs.directed) over the skill repertoire (skill_envs.repertoire).

Each robot's directed tasks succeed by their own tests in most seeded episodes, chain several skills of
typical length, label every step with a known skill and record deterministically. Scene envs are shared
per (robot, scene) to keep the run short.
"""

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401  (registers the envs)
from skill_envs.demos import SKILL_LABELS, Demo, record_demo, record_program_demo, segment_lengths
from skill_envs.directed import DIRECTED_TASKS, MAX_PROGRAM_STEPS, ROBOT_TASKS
from skill_envs.repertoire import SKILL_NAMES

SEEDS = range(5)
_ENVS: dict[str, gym.Env] = {}


def _env(env_id: str) -> gym.Env:
    if env_id not in _ENVS:
        _ENVS[env_id] = gym.make(env_id, max_episode_steps=MAX_PROGRAM_STEPS)
    return _ENVS[env_id]


CASES = [(robot, task) for robot, tasks in ROBOT_TASKS.items() for task in tasks]


@pytest.mark.parametrize("robot,task", CASES, ids=[f"{r}-{t}" for r, t in CASES])
def test_directed_task_succeeds_with_several_skills(robot, task):
    env = _env(DIRECTED_TASKS[task].env_id(robot))
    demos = [record_program_demo(task, robot, seed, env) for seed in SEEDS]
    successes = sum(d.success for d in demos)
    assert successes >= 4, f"{robot}/{task}: {successes}/5 successes"
    lengths = []
    for d in demos:
        assert isinstance(d, Demo) and d.task == task and d.env_id == DIRECTED_TASKS[task].env_id(robot)
        T = len(d.labels)
        assert 0 < T < MAX_PROGRAM_STEPS
        assert d.skill_states.shape == (T + 1, 8) and d.observations.shape[0] == T + 1
        assert d.actions.shape == (T, 8) and d.actions.dtype == np.float64
        assert d.rewards.shape == (T,) and d.dones.sum() == 1 and d.dones[-1] == 1
        assert np.isfinite(d.actions).all() and np.abs(d.actions).max() <= 1.0
        assert len(set(d.labels.tolist())) >= 2
        assert {SKILL_LABELS[i] for i in d.labels} <= set(SKILL_NAMES)
        lengths += segment_lengths(d.segments)  # skill instances (two turns in a row are two)
    assert 8 <= np.median(lengths) <= 25, f"{robot}/{task}: median skill segment {np.median(lengths)} steps"


def test_robot_task_lists_intersect_but_differ():
    sets = {robot: set(tasks) for robot, tasks in ROBOT_TASKS.items()}
    assert set(sets) == {"Sawyer", "BaxterLeft", "BaxterRight"}
    assert all(set(tasks) <= set(DIRECTED_TASKS) for tasks in sets.values())
    assert len(ROBOT_TASKS["Sawyer"]) >= 8 and all(len(ROBOT_TASKS[r]) >= 12 for r in ("BaxterLeft", "BaxterRight"))
    for a in sets:
        for b in sets:
            if a != b:
                assert sets[a] & sets[b] and sets[a] != sets[b]


def test_program_recording_is_deterministic():
    env = _env(DIRECTED_TASKS["pick_place"].env_id("BaxterLeft"))
    a = record_program_demo("pick_place", "BaxterLeft", 7, env, vary=True, action_noise=0.05)
    b = record_program_demo("pick_place", "BaxterLeft", 7, env, vary=True, action_noise=0.05)
    c = record_program_demo("pick_place", "BaxterLeft", 8, env, vary=True, action_noise=0.05)
    for field in ("skill_states", "actions", "observations", "rewards", "dones", "labels"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.success == b.success
    assert a.actions.shape != c.actions.shape or not np.array_equal(a.actions, c.actions)


def test_actions_replay_to_the_same_states():
    demo = record_program_demo("push_left", "Sawyer", 3)
    env = gym.make(demo.env_id, max_episode_steps=MAX_PROGRAM_STEPS)
    env.reset(seed=demo.seed)
    states = [env.unwrapped.robot.skill_state(env.unwrapped.data)]
    for action in demo.actions:
        env.step(action)
        states.append(env.unwrapped.robot.skill_state(env.unwrapped.data))
    np.testing.assert_array_equal(np.asarray(states), demo.skill_states)


def test_labels_appended_and_expert_demos_unchanged():
    assert SKILL_LABELS[:6] == ("reach", "descend", "push", "lift", "retreat", "rest")
    assert set(SKILL_NAMES) <= set(SKILL_LABELS) and len(set(SKILL_LABELS)) == len(SKILL_LABELS)
    demo = record_demo("SkillEnvs/Reach-Sawyer-v0", 0)
    assert demo.task == "Reach" and demo.task_name is None
    assert max(demo.labels) < 6


def test_segment_lengths():
    assert segment_lengths(np.array([1, 1, 2, 2, 2, 1])) == [2, 3, 1]
    assert segment_lengths(np.array([], dtype=int)) == []


def test_wrong_scene_env_is_refused():
    with pytest.raises(ValueError, match="runs in SkillEnvs/Push-Sawyer-v0"):
        record_program_demo("stack", "Sawyer", 0, _env("SkillEnvs/Reach-Sawyer-v0"))
    with pytest.raises(KeyError, match="unknown directed task"):
        record_program_demo("juggle", "Sawyer", 0)


@pytest.mark.parametrize("robot", ["Sawyer", "BaxterLeft"])
def test_program_segments_follow_labels_and_split_long_skills(robot):
    """Every label change starts a segment; a turn of the slow wrist is split into instances of <= 16 steps."""
    lengths: dict[str, list[int]] = {}
    for task in ("rotate_and_lift", "pick_place"):
        env = _env(DIRECTED_TASKS[task].env_id(robot))
        for seed in range(3):
            demo = record_program_demo(task, robot, seed, env, vary=True, action_noise=0.05)
            seg = demo.segments
            assert seg.shape == demo.labels.shape and seg[0] == 0 and set(np.diff(seg).tolist()) <= {0, 1}
            assert np.all(np.diff(seg)[np.diff(demo.labels) != 0] == 1)
            for k, n in enumerate(np.bincount(seg)):
                lengths.setdefault(SKILL_LABELS[demo.labels[np.flatnonzero(seg == k)[0]]], []).append(int(n))
    assert max(lengths["rotate_wrist"]) <= 16, lengths["rotate_wrist"]
    assert np.median(lengths["place"]) <= 16 and np.median(lengths["reach"]) <= 16, lengths
    every = [n for v in lengths.values() for n in v]
    assert 12 <= np.median(every) <= 16 and max(every) <= 34, lengths
