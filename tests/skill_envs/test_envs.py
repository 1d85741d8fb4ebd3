"""Every registered low-level env, checked the way Gymnasium's own suite checks its envs.

One parametrised test per property, looping over :data:`skill_envs.LOW_LEVEL_IDS`: the Gymnasium and
stable-baselines3 env checkers, exact seeded determinism, pickling, the reward contract (sum of named
terms, batched ``compute_reward``), seeded initial states, the documented observation layout, errors on
bad input and on diverged physics, time limits, rendering and the 8-D skill state.

Models are compiled once per (robot, boxes) pair by ``skill_envs.scene.build_model``'s cache, so every
test makes fresh envs with ``gym.make`` at little cost.
"""

from __future__ import annotations

import itertools
import pickle
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import skill_envs
from skill_envs.registration import low_level_id
from skill_envs.robots import ROBOTS, SKILL_STATE_DIM
from skill_envs.tasks import TASKS

IDS = skill_envs.LOW_LEVEL_IDS
RENDER_ID = "SkillEnvs/Push-Sawyer-v0"  # one id only: a renderer (GL context) per env costs time
ACTION_DIM = 8
HOLD = np.array([0.0] * 7 + [-1.0])  # no joint change, gripper kept open (as at reset)

# Gymnasium's own test suite (tests/envs/test_envs.py) ignores exactly these two: the observations hold
# velocities and free-body positions, which have no finite bound. Any other warning fails the test.
UNBOUNDED_BOX_WARNINGS = {
    "\x1b[33mWARN: A Box observation space minimum value is -infinity. This is probably too low.\x1b[0m",
    "\x1b[33mWARN: A Box observation space maximum value is infinity. This is probably too high.\x1b[0m",
}

parametrize_ids = pytest.mark.parametrize("env_id", IDS, ids=[i.split("/")[1] for i in IDS])


# ------------------------------------------------------------------------------------------ helpers
def random_actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, ACTION_DIM)).astype(np.float32)


def rollout(env, actions, seed: int | None = None) -> list[tuple]:
    """With ``seed``, the reset's ``(obs, info)`` first; then each step's 5-tuple."""
    steps = [env.reset(seed=seed)] if seed is not None else []
    steps += [env.step(action) for action in actions]
    return steps


def assert_same(a, b, path: str = "") -> None:
    """Exact equality (no tolerance, same dtypes and types) of nested step outputs: tuples, dicts, arrays, scalars."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for key in a:
            assert_same(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), path
    else:
        assert type(a) is type(b) and a == b, f"{path}: {a!r} != {b!r}"


def record_warnings(fn, *args, **kwargs) -> list[str]:
    """Run ``fn`` and return the messages of every warning it raised (none are filtered)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    return [str(w.message) for w in caught]


def parse_observation_table(doc: str) -> dict[str, slice]:
    """``{name: slice}`` from the rows ``| 4-6 | red_pos | ... |`` of an env docstring's table."""
    rows = re.findall(r"^\s*\|\s*(\d+)(?:-(\d+))?\s*\|\s*(\w+)\s*\|", doc, flags=re.MULTILINE)
    return {name: slice(int(first), int(last or first) + 1) for first, last, name in rows}


# ---------------------------------------------------------------------------------- env checkers
@parametrize_ids
def test_gymnasium_check_env(env_id):
    messages = record_warnings(gym_check_env, gym.make(env_id).unwrapped)
    assert [m for m in messages if m not in UNBOUNDED_BOX_WARNINGS] == []


@parametrize_ids
def test_sb3_check_env(env_id):
    """SB3's checker on the unwrapped env, and the wrapped path SB3's HER actually uses.

    ``sb3_check_env(gym.make(...))`` cannot pass for any GoalEnv with Gymnasium >= 1.0: the checker
    calls ``env.compute_reward`` on the outer ``TimeLimit``, and Gymnasium 1.x wrappers no longer
    forward attributes. SB3's ``VecEnv.env_method`` (used by HER) goes through ``get_wrapper_attr``.
    """
    assert record_warnings(sb3_check_env, gym.make(env_id).unwrapped, warn=True) == []

    env = gym.make(env_id)
    env.reset(seed=0)
    obs, reward, _, _, info = env.step(random_actions(1)[0])
    assert env.get_wrapper_attr("compute_reward")(obs["achieved_goal"], obs["desired_goal"], info) == reward
    vec_env = DummyVecEnv([lambda: env])
    (batched,) = vec_env.env_method(
        "compute_reward", obs["achieved_goal"][None], obs["desired_goal"][None], np.array([info])
    )
    assert batched.shape == (1,) and batched[0] == reward


# ---------------------------------------------------------------------------- determinism, pickle
@parametrize_ids
def test_seeded_rollouts_are_identical(env_id):
    actions = random_actions(30, seed=1)
    first, second = (rollout(gym.make(env_id), actions, seed=7) for _ in range(2))
    assert_same(first, second)
    # Observations are fresh arrays every call (dm_control's suite checks this too).
    observations = [step[0]["observation"] for step in first]
    for a, b in zip(observations, observations[1:]):
        assert not np.shares_memory(a, b)


@parametrize_ids
def test_pickle_round_trip(env_id):
    env = gym.make(env_id)
    rollout(env, random_actions(5, seed=2), seed=3)
    for original in (env, env.unwrapped):
        clone = pickle.loads(pickle.dumps(original))
        assert clone.unwrapped.model is clone.unwrapped.data.model  # one model, not two copies
        actions = random_actions(5, seed=4)
        assert_same(rollout(original, actions), rollout(clone, actions))


# --------------------------------------------------------------------------------------- rewards
@parametrize_ids
@pytest.mark.parametrize("distance_threshold", [None, 1.0], ids=["default_threshold", "always_success"])
def test_reward_is_sum_of_info_terms(env_id, distance_threshold):
    env = gym.make(env_id, distance_threshold=distance_threshold)
    terms = list(env.unwrapped.task.reward_weights)
    steps = rollout(env, random_actions(30, seed=5), seed=0)[1:]
    for _, reward, _, _, info in steps:
        assert reward == sum(info[name] for name in terms)
        assert info["is_success"] == float(info["reward_success"] > 0)
    if distance_threshold == 1.0:  # both terms are exercised, not just the shaped one
        assert all(info["reward_success"] == 1.0 for *_, info in steps)

    doubled = gym.make(env_id, distance_threshold=distance_threshold, reward_weights={n: 2.0 for n in terms})
    rewards = [step[1] for step in steps]
    doubled_rewards = [step[1] for step in rollout(doubled, random_actions(30, seed=5), seed=0)[1:]]
    assert np.array_equal(2.0 * np.array(rewards), doubled_rewards)  # the weights are applied


@parametrize_ids
def test_compute_reward_batched(env_id):
    env = gym.make(env_id)
    steps = rollout(env, random_actions(20, seed=6), seed=1)[1:]
    achieved = np.stack([obs["achieved_goal"] for obs, *_ in steps])
    desired = np.stack([obs["desired_goal"] for obs, *_ in steps])
    infos = [step[4] for step in steps]
    rewards = np.array([step[1] for step in steps])
    compute_reward = env.unwrapped.compute_reward
    for info_batch in (infos, np.array(infos)):  # a list, and HER's object array of dicts
        batched = compute_reward(achieved, desired, info_batch)
        assert batched.shape == (20,)
        np.testing.assert_allclose(batched, rewards, rtol=0, atol=1e-12)
    for (obs, reward, *_, info) in steps:
        assert compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == reward


@parametrize_ids
def test_sparse_rewards_are_zero_or_one(env_id):
    for threshold, expected in ((None, {0.0, 1.0}), (1.0, {1.0})):
        env = gym.make(env_id, reward_type="sparse", distance_threshold=threshold)
        rewards = {step[1] for step in rollout(env, random_actions(20, seed=7), seed=2)[1:]}
        assert rewards <= expected
    assert rewards == {1.0}


# -------------------------------------------------------------------------------- initial state
@parametrize_ids
def test_initial_state_is_seeded(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    positions = []
    for seed in range(5):
        first = env.reset(seed=seed)
        positions.append(u.object_positions().copy())
        rollout(env, random_actions(3, seed=seed))  # a reset after steps starts afresh
        assert_same(env.reset(seed=seed), first)
        assert_same(gym.make(env_id).reset(seed=seed), first)  # and so does another instance
    for a, b in itertools.combinations(positions, 2):
        assert np.abs(a - b).max() > 1e-3, "different seeds gave the same object positions"


@parametrize_ids
def test_initial_state_is_valid(env_id):
    """Boxes rest on the table in the robot's range, apart; the robot penetrates nothing; all stay put."""
    env = gym.make(env_id)
    u = env.unwrapped
    spec, task = u.robot_spec, u.task
    margin = 0.05 + 1e-9  # green may lie this far outside the range (tasks.base.pair_xy)
    for seed in range(5):
        env.reset(seed=seed)
        boxes = u.object_positions().copy()
        np.testing.assert_allclose(boxes[:, 2], u.box_half_z, atol=1e-9)
        for i, (x, y) in enumerate(boxes[:, :2]):
            slack = 1e-9 if i == 0 else margin
            assert spec.object_x_range[0] - slack <= x <= spec.object_x_range[1] + slack
            assert spec.object_y_range[0] - slack <= y <= spec.object_y_range[1] + slack
        if len(boxes) == 2:
            gap = np.linalg.norm(boxes[0, :2] - boxes[1, :2])
            assert task.separation[0] - 1e-9 <= gap <= task.separation[1] + 1e-9
            assert gap > 2 * np.sqrt(2) * max(u.box_half_z)  # the blocks cannot overlap
        robot_bodies = set(u.robot.body_ids.tolist())
        for contact in u.data.contact:
            bodies = {u.model.geom_bodyid[contact.geom1], u.model.geom_bodyid[contact.geom2]}
            if bodies & robot_bodies:
                assert contact.dist > -1e-3, f"robot penetrates {[u.model.body(b).name for b in bodies]}"
        eef = u.eef_pos().copy()
        for _ in range(10):
            _, _, _, truncated, info = env.step(HOLD)
            assert not truncated and "physics_error" not in info
        assert np.abs(u.eef_pos() - eef).max() < 1e-3, "the arm drifts under a hold action"
        assert np.abs(u.object_positions() - boxes).max() < 1e-3, "a box moves by itself after reset"


def test_object_xy_option_places_boxes():
    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    xy = np.array([[0.0, -0.05], [0.05, 0.08]])
    env.reset(seed=0, options={"object_xy": xy})
    np.testing.assert_allclose(env.unwrapped.object_positions()[:, :2], xy, atol=1e-12)
    with pytest.raises(ValueError, match=r"\(1, 2\)"):
        env.reset(seed=0, options={"object_xy": xy[:1]})


# ------------------------------------------------------------------------ documentation vs. code
@parametrize_ids
def test_documented_observation_layout(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    documented = parse_observation_table(type(u).__doc__)
    assert list(documented) == list(u.observation_layout)
    assert documented == u.observation_layout
    stops = [s.stop for s in documented.values()]
    assert [s.start for s in documented.values()] == [0, *stops[:-1]]  # contiguous, no gaps
    assert stops[-1] == env.observation_space["observation"].shape[0]
    assert u.task_obs_dim == u.observation_layout["joint_pos"].start

    # Each documented name holds what it says.
    rollout(env, random_actions(5, seed=8), seed=0)
    obs = u._get_obs()["observation"]
    part = {name: obs[s] for name, s in u.observation_layout.items()}
    assert np.array_equal(part["eef_pos"], u.eef_pos())
    assert 0.0 <= part["gripper_opening"][0] <= 1.0
    for box, pos in zip(u.task.boxes, u.object_positions()):
        assert np.array_equal(part[f"{box.name}_pos"], pos)
        assert np.array_equal(part[f"{box.name}_rel_pos"], pos - part["eef_pos"])
    assert np.array_equal(part["joint_pos"], u.robot.joint_positions(u.data))
    assert np.array_equal(part["joint_vel"], u.robot.joint_velocities(u.data))
    assert np.array_equal(part["finger_pos"], u.robot.finger_positions(u.data))
    np.testing.assert_allclose(np.linalg.norm(part["eef_quat"]), 1.0, atol=1e-9)
    goals = {"Reach": ("eef_pos", "red_pos"), "Push": ("red_pos", "green_pos"), "Slide": ("red_pos", "green_pos")}
    achieved, desired = goals[u.task.name]
    assert np.array_equal(u._get_obs()["achieved_goal"], part[achieved])
    assert np.array_equal(u._get_obs()["desired_goal"], part[desired])


@pytest.mark.parametrize("task", list(TASKS))
def test_task_part_is_robot_agnostic(task):
    envs = [gym.make(low_level_id(task, robot)).unwrapped for robot in ROBOTS]
    assert len({e.task_obs_dim for e in envs}) == 1
    layouts = [{k: v for k, v in e.observation_layout.items() if v.stop <= e.task_obs_dim} for e in envs]
    assert all(layout == layouts[0] for layout in layouts)


@pytest.mark.parametrize("task", list(TASKS))
def test_documented_constants(task):
    """Numbers written in the docstrings equal the code's defaults (Gymnasium's docs drifted once)."""
    env = gym.make(low_level_id(task, "Sawyer")).unwrapped
    doc = type(env).__doc__
    scale = re.search(r"``action_scale`` \(([\d.]+) rad by default\)", doc)
    assert float(scale.group(1)) == env.action_scale
    threshold = re.search(r"distance_threshold\S*\s+\(([\d.]+) m\)", doc)
    assert float(threshold.group(1)) == env.task.distance_threshold
    assert re.search(r"``Box\(-1, 1, \(8,\), float32\)``", doc)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
    if task != "Reach":
        apart = re.search(r"start ([\d.]+)-([\d.]+) m apart", doc)
        assert (float(apart.group(1)), float(apart.group(2))) == env.task.separation


# ------------------------------------------------------------------------------------ bad input
@parametrize_ids
def test_bad_actions_raise(env_id):
    env = gym.make(env_id)
    with pytest.raises(ResetNeeded):  # gym.make's OrderEnforcing
        env.step(HOLD)
    with pytest.raises(RuntimeError, match="reset"):  # the env itself, unwrapped
        gym.make(env_id).unwrapped.step(HOLD)

    env.reset(seed=0)
    time_before = env.unwrapped.data.time
    for action, message in [
        (np.zeros(7), r"shape \(7,\)"),
        (np.zeros((2, ACTION_DIM)), r"shape \(2, 8\)"),
        (np.full(ACTION_DIM, np.nan), "NaN"),
        (np.array([0.0] * 7 + [np.inf]), "inf"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.step(action)
    assert env.unwrapped.data.time == time_before  # a rejected action does not advance the simulation
    env.step(HOLD)


CORRUPTIONS = {
    "nan_qpos": lambda data: data.qpos.__setitem__(0, np.nan),
    "huge_qvel": lambda data: data.qvel.__setitem__(slice(None), 1e12),
    "fast_qvel": lambda data: data.qvel.__setitem__(slice(None), 1e6),  # finite, but qacc blows up
}


@parametrize_ids
@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_physics_blow_up_truncates(env_id, corruption, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to MUJOCO_LOG.TXT in the working directory
    env = gym.make(env_id)
    env.reset(seed=0)
    last_obs, *_ = env.step(HOLD)
    CORRUPTIONS[corruption](env.unwrapped.data)
    obs, reward, terminated, truncated, info = env.step(HOLD)
    assert truncated is True and terminated is False
    assert "physics_error" in info and reward == 0.0
    assert all(info[name] == 0.0 for name in env.unwrapped.task.reward_weights)
    assert all(np.isfinite(v).all() for v in obs.values())
    assert_same(obs, last_obs)  # the last valid observation ...
    assert not np.shares_memory(obs["observation"], last_obs["observation"])  # ... as a fresh array
    for _ in range(2):
        with pytest.raises(RuntimeError, match="reset"):
            env.step(HOLD)

    # A reset recovers completely: the same as a fresh env from then on.
    actions = random_actions(5, seed=9)
    recovered = rollout(env, actions, seed=1)
    assert_same(recovered, rollout(gym.make(env_id), actions, seed=1))
    assert not any("physics_error" in step[-1] for step in recovered)


# ----------------------------------------------------------------------------- episode, render
@parametrize_ids
def test_episodes_are_truncated_by_the_time_limit(env_id):
    env = gym.make(env_id)
    limit = env.spec.max_episode_steps
    assert limit == env.unwrapped.task.max_episode_steps
    env.reset(seed=0)
    for t, action in enumerate(random_actions(limit, seed=10), start=1):
        _, _, terminated, truncated, info = env.step(action)
        assert terminated is False and "physics_error" not in info
        assert truncated is (t == limit)


def test_render_rgb_array():
    env = gym.make(RENDER_ID, render_mode="rgb_array", width=96, height=64)
    messages = record_warnings(gym_check_env, env.unwrapped)  # includes Gymnasium's render checks
    assert [m for m in messages if m not in UNBOUNDED_BOX_WARNINGS] == []
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 50  # not blank
    clone = pickle.loads(pickle.dumps(env))  # the OpenGL context is dropped, a new one made on demand
    assert np.array_equal(clone.render(), frame)
    env.close()
    clone.close()
    no_render = gym.make(RENDER_ID)
    no_render.reset(seed=0)
    assert no_render.render() is None
    with pytest.raises(ValueError, match="render_mode='ansi'"):
        type(env.unwrapped)(render_mode="ansi")  # gym.make would wrap "human" in HumanRendering instead


# ------------------------------------------------------------------------------------- skill state
@parametrize_ids
def test_skill_state_within_limits(env_id):
    """The 8-D skill state stays in the joint limits and [0, 1], even when driven into the limits."""
    env = gym.make(env_id)
    robot, data = env.unwrapped.robot, env.unwrapped.data
    limits = robot.joint_limits
    assert limits.shape == (7, 2) and np.all(limits[:, 0] < limits[:, 1])
    tolerance = 5e-3  # rad: MuJoCo's soft joint limits let a servo pushing into a limit overshoot slightly
    env.reset(seed=0)
    actions = [np.array([sign] * 7 + [gripper]) for sign in (1.0, -1.0) for gripper in (1.0, -1.0)]
    for action in actions:
        for _ in range(20):
            obs, *_, info = env.step(action)
            assert "physics_error" not in info
            state = robot.skill_state(data)
            assert state.shape == (SKILL_STATE_DIM,) == (8,)
            assert np.all(state[:7] >= limits[:, 0] - tolerance) and np.all(state[:7] <= limits[:, 1] + tolerance)
            assert 0.0 <= state[7] <= 1.0
            assert np.array_equal(state[:7], obs["observation"][env.unwrapped.observation_layout["joint_pos"]])
            assert state[7] == obs["observation"][env.unwrapped.observation_layout["gripper_opening"]][0]


@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_joint_limits_hold_when_driven_into_them(robot_name):
    """Each joint driven to each of its limits in turn (one id per robot: the limits are the robot's).

    ``action_scale=0.3`` gets there in a few dozen steps; the servo targets are clipped to the limits,
    and the joints may overshoot them only by MuJoCo's soft-constraint give (Sawyer's heavy shoulder
    pan ``j0`` most: about 4e-3 rad at this scale, 1e-2 rad at ``action_scale=1``).
    """
    env = gym.make(low_level_id("Reach", robot_name), action_scale=0.3)
    robot, data = env.unwrapped.robot, env.unwrapped.data
    limits = robot.joint_limits
    reached = 0
    for joint, (side, sign) in itertools.product(range(7), ((0, -1.0), (1, 1.0))):
        env.reset(seed=0)
        action = HOLD.copy()
        action[joint] = sign
        for _ in range(50):
            _, _, _, _, info = env.step(action)
            assert "physics_error" not in info
            state = robot.skill_state(data)
            assert np.all(state[:7] >= limits[:, 0] - 5e-3) and np.all(state[:7] <= limits[:, 1] + 5e-3)
            assert 0.0 <= state[7] <= 1.0
            if abs(state[joint] - limits[joint, side]) < 1e-2:
                reached += 1
                break
    assert reached >= 6, f"only {reached} of 14 joint limits were reached; the test no longer exercises them"
