"""SB3 HER on the skill-latent and low-level envs, and stepping a skill env after its episode ended."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC, HerReplayBuffer

import skill_envs  # noqa: F401  (registers the envs)

FIX = r"replay_buffer_kwargs=dict\(copy_info_dict=True\)"


def _sac(env, learning_starts=20, **buffer_kwargs):
    # HER samples only once an episode has ended: learning_starts past the first episode's end.
    return SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs=buffer_kwargs,
               learning_starts=learning_starts, batch_size=16, buffer_size=2000, train_freq=1, gradient_steps=1,
               policy_kwargs=dict(net_arch=[32, 32]), seed=0, device="cpu")


# ------------------------------------------------------------------------------- skill envs
def test_skill_env_reward_without_info_names_the_fix():
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0")
    obs, _ = env.reset(seed=0)
    compute = env.get_wrapper_attr("compute_reward")
    with pytest.raises(ValueError, match=rf"info lacks \['achieved_goals', 'eef_positions'\].*{FIX}"):
        compute(obs["achieved_goal"], obs["desired_goal"], {})
    with pytest.raises(ValueError, match=FIX):  # batched, as HER passes it
        compute(obs["achieved_goal"][None], obs["desired_goal"][None], [{}])


def test_default_her_on_a_skill_env_fails_at_the_first_relabelling_naming_the_fix():
    model = _sac(gym.make("SkillEnvs/Reach-Sawyer-Skill-v0"))
    with pytest.raises(ValueError, match=FIX):
        model.learn(total_timesteps=40)
    # It failed at the first HER sample (after learning_starts), not after silently training.
    assert model.num_timesteps <= 21


def test_her_with_copied_infos_trains_on_a_skill_env():
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0")
    model = _sac(env, copy_info_dict=True)
    model.learn(total_timesteps=200)
    assert model.num_timesteps == 200 and model.replay_buffer.size() > 0
    # The relabelled rewards HER trains on are the env's own: recompute one stored transition by hand.
    buffer = model.replay_buffer
    info = buffer.infos[5, 0]
    achieved = buffer.next_observations["achieved_goal"][5, 0]
    desired = buffer.observations["desired_goal"][5, 0]
    compute = env.get_wrapper_attr("compute_reward")
    assert compute(achieved, desired, info) == pytest.approx(float(buffer.rewards[5, 0]), rel=1e-6)
    relabelled = buffer.sample(8)
    assert relabelled.rewards.shape == (8, 1) and np.isfinite(relabelled.rewards.cpu().numpy()).all()


# ------------------------------------------------------------------------------- low-level envs
@pytest.mark.parametrize("env_id", ["SkillEnvs/Reach-Sawyer-v0", "SkillEnvs/Push-Sawyer-v0"])
def test_default_her_on_a_low_level_env(env_id):
    """Reach's reward is a function of the goals alone: default HER trains. Push's reach term needs the
    end-effector position from info: default HER fails at once, naming the fix; with copied infos it trains."""
    starts = gym.spec(env_id).max_episode_steps + 5
    if "Reach" in env_id:
        model = _sac(gym.make(env_id), starts)
        model.learn(total_timesteps=starts + 30)
        assert model.num_timesteps == starts + 30
    else:
        model = _sac(gym.make(env_id), starts)
        with pytest.raises(ValueError, match=rf"info lacks 'eef_pos'.*{FIX}"):
            model.learn(total_timesteps=starts + 30)
        assert model.num_timesteps <= starts + 1  # at the first relabelling, not after training on wrong rewards
        model = _sac(gym.make(env_id), starts, copy_info_dict=True)
        model.learn(total_timesteps=starts + 30)
        assert model.num_timesteps == starts + 30


@pytest.mark.parametrize("robot", ["Sawyer", "BaxterLeft"])
def test_low_level_rewards_without_info_are_exact_where_the_goals_determine_them(robot):
    for task, info_free in (("Reach", True), ("Push", False), ("Slide", False)):
        env = gym.make(f"SkillEnvs/{task}-{robot}-v0")
        env.reset(seed=1)
        obs, reward, _, _, info = env.step(env.action_space.sample())
        compute = env.get_wrapper_attr("compute_reward")
        assert compute(obs["achieved_goal"], obs["desired_goal"], info) == reward
        if info_free:
            assert compute(obs["achieved_goal"], obs["desired_goal"], {}) == reward
            batch = compute(obs["achieved_goal"][None].repeat(3, 0), obs["desired_goal"][None].repeat(3, 0), [{}] * 3)
            np.testing.assert_array_equal(batch, np.full(3, reward))
        else:
            with pytest.raises(ValueError, match=rf"{task} reward's reward_reach term.*{FIX}"):
                compute(obs["achieved_goal"], obs["desired_goal"], {})
            with pytest.raises(ValueError, match=FIX):
                compute(obs["achieved_goal"][None], obs["desired_goal"][None], np.array([{}]))


def test_sparse_push_reward_needs_no_info():
    env = gym.make("SkillEnvs/Push-Sawyer-v0", reward_type="sparse")
    obs, _ = env.reset(seed=0)
    obs, reward, _, _, info = env.step(env.action_space.sample())
    compute = env.get_wrapper_attr("compute_reward")
    assert compute(obs["achieved_goal"], obs["desired_goal"], {}) == reward == compute(
        obs["achieved_goal"], obs["desired_goal"], info)
    assert compute(obs["desired_goal"], obs["desired_goal"], {}) == 1.0  # success relabelled


# ------------------------------------------------------------------------- episode end
def test_skill_env_stepped_after_truncation_says_reset():
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0").unwrapped  # no TimeLimit: the env's own budget
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _, _, _, truncated, info = env.step(np.zeros(16, np.float32))
    assert info["total_low_level_steps"] == env.episode_low_level_steps == 50
    with pytest.raises(RuntimeError, match=r"after the episode ended: all 50 low-level steps .*call env.reset\(\)"):
        env.step(np.zeros(16, np.float32))
    env.reset(seed=0)  # and reset makes it usable again
    _, _, _, truncated, info = env.step(np.zeros(16, np.float32))
    assert not truncated and info["low_level_steps"] == env.skill_length


def test_skill_env_stepped_after_a_physics_error_says_reset():
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0").unwrapped
    env.reset(seed=0)
    env.low_level._broken = True  # as ManipulationEnv.step leaves it after a physics error
    with pytest.raises(RuntimeError, match=r"physics diverged in the previous step; call env.reset\(\)"):
        env.step(np.zeros(16, np.float32))
