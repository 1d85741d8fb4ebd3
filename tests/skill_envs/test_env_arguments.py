"""Env arguments are validated: reset options, id-contradicting keywords, constructor values."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401  (registers the envs)
from skill_envs.envs.low_level import PushEnv, ReachEnv
from skill_envs.envs.skill import SkillEnv


# ------------------------------------------------------------------------------- reset options
@pytest.mark.parametrize("env_id", ["SkillEnvs/Push-Sawyer-v0", "SkillEnvs/Push-Sawyer-Skill-v0"])
def test_reset_options_unknown_keys_or_non_dicts_are_refused(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError, match=r"unknown keys \['object_x'\]; the one option is 'object_xy'.*shape \(2, 2\)"):
        env.reset(seed=0, options={"object_x": [[0.0, 0.0], [0.1, 0.0]]})
    with pytest.raises(ValueError, match=r"reset\(options=\[\('object_xy', 1\)\]\): expected None or a dict"):
        env.reset(seed=0, options=[("object_xy", 1)])
    # the valid forms still work, and place the boxes
    xy = np.array([[0.0, 0.05], [0.1, -0.05]])
    obs, _ = env.reset(seed=0, options={"object_xy": xy})
    np.testing.assert_allclose(obs["achieved_goal"][:2], xy[0], atol=1e-9)
    env.reset(seed=0, options={})
    env.reset(seed=0, options=None)


# ----------------------------------------------------------------- keywords contradicting the id
def test_a_robot_keyword_contradicting_the_id_is_refused():
    with pytest.raises(ValueError, match=r"gym.make\('SkillEnvs/Reach-Sawyer-v0', robot='BaxterLeft'\): the id fixes "
                                         r"robot='Sawyer'; make 'SkillEnvs/Reach-BaxterLeft-v0' instead"):
        gym.make("SkillEnvs/Reach-Sawyer-v0", robot="BaxterLeft")
    with pytest.raises(ValueError, match=r"make 'SkillEnvs/Push-BaxterRight-Skill-v0' instead"):
        gym.make("SkillEnvs/Push-Sawyer-Skill-v0", robot="BaxterRight")
    with pytest.raises(ValueError, match=r"robot='Atlas'.*known robots: \['BaxterLeft', 'BaxterRight', 'Sawyer'\]"):
        gym.make("SkillEnvs/Reach-Sawyer-v0", robot="Atlas")


def test_a_task_keyword_contradicting_the_id_is_refused():
    with pytest.raises(ValueError, match=r"the id fixes task='Reach'; make 'SkillEnvs/Slide-Sawyer-Skill-v0' instead"):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", task="Slide")
    with pytest.raises(ValueError, match=r"the id fixes task='Reach'; make 'SkillEnvs/Push-Sawyer-v0' instead"):
        gym.make("SkillEnvs/Reach-Sawyer-v0", task="Push")


def test_keywords_agreeing_with_the_id_build_the_ids_env():
    env = gym.make("SkillEnvs/Reach-BaxterLeft-v0", robot="BaxterLeft", task="Reach", action_scale=0.05)
    assert type(env.unwrapped) is ReachEnv and env.unwrapped.robot_spec.name == "BaxterLeft"
    assert env.unwrapped.action_scale == 0.05
    skill = gym.make("SkillEnvs/Push-Sawyer-Skill-v0", task="Push")
    assert type(skill.unwrapped) is SkillEnv and skill.unwrapped.low_level.task.name == "Push"
    assert type(gym.make("SkillEnvs/Push-Sawyer-v0").unwrapped) is PushEnv
    spec = pickle.loads(pickle.dumps(env.spec))  # the spec (its entry point a string) pickles and re-makes
    assert spec.entry_point == "skill_envs.registration:make_Reach_BaxterLeft_v0"
    assert gym.make(spec).unwrapped.robot_spec.name == "BaxterLeft"
    assert pickle.loads(pickle.dumps(env.unwrapped)).robot_spec.name == "BaxterLeft"


# -------------------------------------------------------------------------- constructor values
@pytest.mark.parametrize(("kwargs", "message"), [
    ({"action_scale": -0.1}, r"action_scale=-0.1; expected a finite number >= 0"),
    ({"action_scale": math.nan}, r"action_scale=nan; expected a finite number >= 0"),
    ({"action_scale": "0.1"}, r"action_scale='0.1'; expected a finite number >= 0"),
    ({"init_qpos_noise": math.inf}, r"init_qpos_noise=inf; expected a finite number >= 0"),
    ({"init_qpos_noise": -1}, r"init_qpos_noise=-1; expected a finite number >= 0"),
    ({"distance_threshold": 0.0}, r"distance_threshold=0.0; expected a finite distance > 0 \(m\).*default \(0.05 m\)"),
    ({"distance_threshold": -0.05}, r"distance_threshold=-0.05; expected a finite distance > 0"),
    ({"distance_threshold": math.nan}, r"distance_threshold=nan; expected a finite distance > 0"),
    ({"reward_weights": {"reward_dist": math.nan}}, r"reward_weights \{'reward_dist': nan\} are not finite numbers"),
    ({"reward_weights": {"reward_success": "5"}}, r"reward_weights \{'reward_success': '5'\} are not finite numbers"),
    ({"reward_weights": [("reward_dist", 1.0)]}, r"reward_weights=\[\('reward_dist', 1.0\)\]; expected a dict"),
])
def test_bad_constructor_values_are_refused_naming_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("SkillEnvs/Reach-Sawyer-v0", **kwargs)


def test_valid_edge_values_are_accepted():
    env = gym.make("SkillEnvs/Reach-Sawyer-v0", action_scale=0, init_qpos_noise=0.0, distance_threshold=np.float32(0.1),
                   reward_weights={"reward_dist": np.float64(2.0), "reward_success": 0})
    unwrapped = env.unwrapped
    assert unwrapped.action_scale == 0.0 and unwrapped.init_qpos_noise == 0.0
    assert unwrapped.task.distance_threshold == pytest.approx(0.1)
    assert unwrapped.task.reward_weights == {"reward_dist": 2.0, "reward_success": 0.0}
    obs, _ = env.reset(seed=0)
    before = obs["observation"].copy()
    obs, reward, *_ = env.step(np.ones(8, np.float32))  # action_scale 0: the arm holds its pose
    np.testing.assert_allclose(obs["observation"][:3], before[:3], atol=1e-3)
    assert reward == pytest.approx(-2.0 * np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
