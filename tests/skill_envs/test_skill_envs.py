"""Every skill-latent env (``SkillEnvs/<Task>-<Robot>-Skill-v0``), through the low-level envs' checks.

They run the shipped skill models; a step is ``H`` low-level steps, so rollouts here are short.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import skill_envs
from skill_envs.envs.skill import SkillEnv
from skill_envs.skills import SkillModelError, load_skill_model, shipped_model_path
from test_envs import UNBOUNDED_BOX_WARNINGS, assert_same, record_warnings

IDS = skill_envs.SKILL_IDS
parametrize_ids = pytest.mark.parametrize("env_id", IDS, ids=[i.split("/")[1] for i in IDS])


def skills(env, n: int, seed: int = 0) -> np.ndarray:
    space = env.action_space
    return np.random.default_rng(seed).uniform(space.low, space.high, (n, *space.shape)).astype(np.float32)


def rollout(env, actions, seed):
    return [env.reset(seed=seed)] + [env.step(a) for a in actions]


# The action is the skill latent itself, Box(-z_bound, z_bound) as DESIGN.md fixes it (translators map z to
# z), so Gymnasium's advice to normalise a Box action space to [-1, 1] is the one other warning allowed.
NORMALISED_BOX_ADVICE = ("we recommend using a symmetric and normalized space",  # Gymnasium
                         "We recommend you to use a symmetric and normalized Box action space")  # SB3


def unexpected(messages):
    return [m for m in messages if m not in UNBOUNDED_BOX_WARNINGS and not any(a in m for a in NORMALISED_BOX_ADVICE)]


@parametrize_ids
def test_checkers(env_id):
    env = gym.make(env_id)
    messages = record_warnings(gym_check_env, env.unwrapped)
    assert unexpected(messages) == []
    assert unexpected(record_warnings(sb3_check_env, gym.make(env_id).unwrapped, warn=True)) == []


@parametrize_ids
def test_spaces_and_low_level_steps(env_id):
    env = gym.make(env_id)
    unwrapped = env.unwrapped
    model = unwrapped.skill_model
    assert env.action_space.shape == (16,) and model.z_dim == 16
    assert env.observation_space == gym.make(env_id.replace("-Skill", "")).observation_space
    assert model.robot == unwrapped.low_level.robot.name
    env.reset(seed=0)
    _, _, _, _, info = env.step(skills(env, 1)[0])
    assert info["low_level_steps"] == model.skill_length == info["total_low_level_steps"]
    assert info["achieved_goals"].shape == (model.skill_length, 3)


@parametrize_ids
def test_seeded_rollouts_are_identical_and_pickle(env_id):
    actions = skills(gym.make(env_id), 3, seed=1)
    first, second = (rollout(gym.make(env_id), actions, seed=5) for _ in range(2))
    assert_same(first, second)
    env = gym.make(env_id)
    rollout(env, actions[:1], seed=2)
    clone = pickle.loads(pickle.dumps(env))
    assert_same([env.step(a) for a in actions], [clone.step(a) for a in actions])


@parametrize_ids
def test_reward_is_the_sum_of_low_level_rewards(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    obs, reward, _, _, info = env.step(skills(env, 1, seed=3)[0])
    compute = env.get_wrapper_attr("compute_reward")
    assert compute(obs["achieved_goal"], obs["desired_goal"], info) == reward  # exact, the GoalEnv contract
    batched = compute(obs["achieved_goal"][None], obs["desired_goal"][None], [info])
    assert batched.shape == (1,) and batched[0] == reward
    # ... and it is the sum of the low-level rewards (up to the goal moving within the step)
    assert reward == pytest.approx(info["low_level_reward_sum"], abs=0.05 * info["low_level_steps"])
    # relabelled to the achieved goal itself: every low-level step of a Push/Slide then counts a success
    relabelled = compute(obs["achieved_goal"], obs["achieved_goal"], info)
    assert relabelled != reward or env.unwrapped.low_level.task.name == "Reach"


@parametrize_ids
def test_episode_ends_with_the_low_level_budget(env_id):
    env = gym.make(env_id)
    unwrapped = env.unwrapped
    env.reset(seed=0)
    budget = unwrapped.episode_low_level_steps
    assert env.spec.max_episode_steps == unwrapped.max_skill_steps == -(-budget // unwrapped.skill_length)
    total = 0
    for t in range(1, unwrapped.max_skill_steps + 1):
        _, _, terminated, truncated, info = env.step(np.zeros(16, np.float32))
        total += info["low_level_steps"]
        assert terminated is False and truncated is (t == unwrapped.max_skill_steps)
    assert total == info["total_low_level_steps"] == budget


def test_record_low_level_holds_each_low_level_step_and_changes_nothing_else():
    """``record_low_level=True`` adds the step's path to the info: every low-level observation (the last is the
    one returned) and the skill states from the step's start on; the rollout itself is the same, and the
    attribute survives a pickle."""
    env_id, actions = "SkillEnvs/Push-Sawyer-Skill-v0", skills(gym.make("SkillEnvs/Push-Sawyer-Skill-v0"), 2)
    plain, recorded = gym.make(env_id), gym.make(env_id, record_low_level=True)
    unwrapped = recorded.unwrapped
    for env in (plain, recorded):
        env.reset(seed=4)
    start = unwrapped._skill_state()
    for action in actions:
        first, second = plain.step(action), recorded.step(action)
        info = second[4]
        assert_same(first[:4], second[:4])
        assert set(info) - set(first[4]) == {"low_level_observations", "skill_states"}
        rows, states, ran = info["low_level_observations"], info["skill_states"], info["low_level_steps"]
        assert set(rows) == set(second[0]) and all(len(v) == ran for v in rows.values())
        assert all(np.array_equal(rows[k][-1], second[0][k]) for k in rows)
        assert len(np.unique(rows["observation"], axis=0)) == ran  # one fresh observation per low-level step
        assert np.array_equal(rows["achieved_goal"], info["achieved_goals"])
        assert states.shape == (ran + 1, unwrapped.skill_model.config.state_dim)
        assert np.array_equal(states[0], start) and np.array_equal(states[-1], unwrapped._skill_state())
        start = states[-1]
    assert pickle.loads(pickle.dumps(unwrapped)).record_low_level is True
    unwrapped.record_low_level = False
    assert "skill_states" not in recorded.step(actions[0])[4]
    with pytest.raises(TypeError, match=r"record_low_level='yes'; pass True or False"):
        gym.make(env_id, record_low_level="yes")
    with pytest.raises(ValueError, match="record_low_level=True is not supported by the native vector env"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", record_low_level=True)


def test_bad_actions_and_models_fail_clearly(tmp_path):
    env = gym.make("SkillEnvs/Push-Sawyer-Skill-v0")
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(16))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(8,\); expected \(16,\)"):
        env.step(np.zeros(8))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(16, np.nan))
    with pytest.raises(ValueError, match="trained for robot 'BaxterLeft'.*robot is 'Sawyer'"):
        SkillEnv(robot="Sawyer", task="Push", skill_model=load_skill_model("BaxterLeft"))
    with pytest.raises(SkillModelError, match="is for robot 'Sawyer', not 'BaxterRight'"):
        load_skill_model(shipped_model_path("Sawyer"), robot="BaxterRight")


def test_skill_model_kwarg_takes_a_file(tmp_path):
    path = load_skill_model("Sawyer").save(tmp_path / "copy.pt")
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_model=str(path))
    shipped = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0")
    actions = skills(env, 2)
    assert_same(rollout(env, actions, seed=1), rollout(shipped, actions, seed=1))


def test_shipped_models_record_their_provenance():
    for robot in ("Sawyer", "BaxterLeft", "BaxterRight"):
        model = load_skill_model(robot)
        assert model.robot == robot
        for key in ("command", "commit", "seed", "corpus", "train_seconds"):
            assert key in model.provenance, (robot, key)
        assert shipped_model_path(robot).stat().st_size < 3_000_000  # reference models: ~1M float16 weights


def test_shipped_translators_were_trained_on_the_shipped_models():
    """A retrained skill model moves its skill space: the shipped translators must be retrained with it."""
    from skill_envs.translators import read_translator_metadata, shipped_translator_path, shipped_translators

    pairs = shipped_translators()
    assert len(pairs) == 3
    for pair in pairs:
        trained_on = read_translator_metadata(shipped_translator_path(*pair))["skill_models"]
        for robot in pair:
            expected = hashlib.sha256(shipped_model_path(robot).read_bytes()).hexdigest()
            assert load_skill_model(robot).file_sha256 == expected
            assert trained_on[robot]["sha256"] == expected, (pair, robot, "retrain: skill-bench evaluate --ship")


def test_shipped_models_were_trained_with_the_shipped_recipe():
    """The paper suite trains with ``RECIPES["shipped"]``: it must be what made the shipped files."""
    from agents.tvi.train import TVIConfig, recipe_config

    for robot in ("Sawyer", "BaxterLeft", "BaxterRight"):
        model = load_skill_model(robot)
        stored = dict(model.provenance["tvi_config"])
        config, segmentation = recipe_config("shipped", **{k: stored[k] for k in ("corpus", "out", "run_dir", "threads")})
        expected = dataclasses.asdict(config)
        added = set(expected) - set(stored)  # fields added after the model was trained must keep their defaults
        assert stored == {k: v for k, v in expected.items() if k not in added}, robot
        assert all(expected[k] == getattr(TVIConfig, k) for k in added), (robot, sorted(added))
        assert model.config.segmentation == segmentation
