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


# ------------------------------------------------------------------------------- layouts_of
def test_layouts_of_places_another_robots_layouts_on_this_table_or_falls_back_to_its_own():
    """Each layout is either a Sawyer layout (in Sawyer's object range) mapped onto BaxterLeft's table by the
    shift frame, or, where that lands off the table, BaxterLeft's own draw of the same seed; the same seed gives
    the same layout, and the default env is untouched."""
    from skill_envs.frames import workspace_map
    from skill_envs.robots import get_robot_spec

    env = gym.make("SkillEnvs/Slide-BaxterLeft-v0", layouts_of="Sawyer")
    own = gym.make("SkillEnvs/Slide-BaxterLeft-v0")
    back = workspace_map("Sawyer", "BaxterLeft")  # BaxterLeft's table frame onto Sawyer's
    sawyer = get_robot_spec("Sawyer")
    mapped = fell_back = 0
    for seed in range(60):
        obs, _ = env.reset(seed=seed)
        mine, _ = own.reset(seed=seed)
        red = obs["achieved_goal"]
        if np.array_equal(red, mine["achieved_goal"]) and np.array_equal(obs["desired_goal"], mine["desired_goal"]):
            fell_back += 1
            continue
        x, y, _ = back.position(red)  # where Sawyer would have put it
        assert sawyer.object_x_range[0] <= x <= sawyer.object_x_range[1], seed
        assert sawyer.object_y_range[0] <= y <= sawyer.object_y_range[1], seed
        mapped += 1
        again, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(again["achieved_goal"], red)
    assert mapped > 30 and fell_back > 0  # Sawyer's range is twice as deep: some of it lands off Baxter's table
    assert env.unwrapped.layouts_of == "Sawyer" and own.unwrapped.layouts_of is None
    assert "layouts_of" not in own.unwrapped._init_kwargs  # what is keyed on the default env's kwargs is unchanged
    skill = gym.make("SkillEnvs/Slide-BaxterLeft-Skill-v0", layouts_of="Sawyer")  # the skill env passes it down
    first, _ = skill.reset(seed=3)
    np.testing.assert_array_equal(first["achieved_goal"], env.reset(seed=3)[0]["achieved_goal"])


@pytest.mark.parametrize("value", ["Fetch", 3, ["Sawyer"]])
def test_bad_layouts_of_is_refused_naming_it(value):
    with pytest.raises(ValueError, match=r"layouts_of=.*expected None .*one of \['BaxterLeft', 'BaxterRight', 'Sawyer'\]"):
        gym.make("SkillEnvs/Push-BaxterLeft-v0", layouts_of=value)
