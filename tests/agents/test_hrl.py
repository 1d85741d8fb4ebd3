"""HRL (SB3 PPO on skill-latent envs): the task observation, time-out bootstrapping, episode budgets,
resuming, and the one evaluation function. Skill models are small untrained ones, so no shipped file is needed."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

import skill_envs
from agents.hrl import (
    HRLConfig,
    episode_skill_steps,
    evaluate,
    make_ppo,
    policy_actor,
    policy_parameters,
    train_hrl,
)
from agents.transfer import open_loop_actor, task_skill_env, translated_task_env
from skill_envs.registration import low_level_id
from skill_envs.robots import ROBOTS
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.tasks import TASKS
from skill_envs.translators import make_translator
from skill_envs.wrappers_task import TaskObservationWrapper

torch.set_num_threads(1)


def tiny_skill_model(robot: str, z_bound: float = 3.0, seed: int = 0) -> SkillModel:
    """An untrained skill model of the shipped architecture (its behaviour does not matter here)."""
    torch.manual_seed(seed)
    config = SkillModelConfig(robot=robot, z_bound=z_bound)
    normaliser = Normaliser(np.full(8, -2.0), np.full(8, 2.0), np.full(8, 0.01))
    return SkillModel(config, normaliser, ActionMapping(np.full(7, 0.3)))


def tiny_config(**kwargs) -> HRLConfig:
    return HRLConfig(**{"episodes": 2, "episodes_per_update": 2, "n_epochs": 2, "hidden_sizes": (16, 16), **kwargs})


@pytest.mark.parametrize("task", sorted(TASKS))
def test_task_observation_has_the_same_layout_on_every_robot(task):
    shapes = set()
    for robot in ROBOTS:
        env = TaskObservationWrapper(gym.make(low_level_id(task, robot)))
        raw = env.unwrapped
        obs, _ = env.reset(seed=0)
        dict_obs = raw._get_obs()
        expected = np.concatenate([dict_obs["observation"][: raw.task_obs_dim], dict_obs["desired_goal"]])
        np.testing.assert_allclose(obs, expected.astype(np.float32))
        assert env.observation_space.contains(obs)
        shapes.add(env.observation_space.shape)
    assert len(shapes) == 1


def test_task_observation_on_skill_envs_matches_across_robots():
    envs = [task_skill_env(robot, "Push", tiny_skill_model(robot)) for robot in ROBOTS]
    assert all(env.observation_space == envs[0].observation_space for env in envs)
    for env in envs:
        obs, _ = env.reset(seed=3)
        obs, *_ = env.step(env.action_space.sample())
        assert obs.shape == env.observation_space.shape == (25,) and obs.dtype == np.float32


def test_task_observation_rejects_flat_envs():
    with pytest.raises(ValueError, match="GoalEnv Dict"):
        TaskObservationWrapper(gym.make("Pendulum-v1"))


def test_timeouts_are_bootstrapped_by_sb3():
    """SkillEnv ends with truncated=True; SB3 then adds gamma * V(terminal_obs) to the last reward."""
    env = task_skill_env("Sawyer", "Reach", tiny_skill_model("Sawyer"))
    model = make_ppo(env, tiny_config(episodes_per_update=1))
    seen = []

    class Recorder(BaseCallback):  # runs before SB3's bootstrap code of the same step, same policy
        def _on_step(self) -> bool:
            info = dict(self.locals["infos"][0])
            value = None
            if self.locals["dones"][0]:
                obs = self.model.policy.obs_to_tensor(info["terminal_observation"])[0]
                with torch.no_grad():
                    value = float(self.model.policy.predict_values(obs)[0])
            seen.append((bool(self.locals["dones"][0]), float(self.locals["rewards"][0]), info, value))
            return True

    model.learn(model.n_steps, callback=Recorder())
    assert [done for done, *_ in seen] == [False] * (len(seen) - 1) + [True]  # only the time-out ends it
    _, env_reward, info, value = seen[-1]
    assert info["TimeLimit.truncated"] is True and info["terminal_observation"] is not None
    stored = float(model.rollout_buffer.rewards[-1, 0])
    assert stored == pytest.approx(env_reward + model.gamma * value, rel=1e-5, abs=1e-5)
    assert model.gamma == 0.99 and model.gae_lambda == 0.97


def test_training_counts_episodes_and_resumes(tmp_path):
    model = tiny_skill_model("Sawyer")
    env, eval_env = task_skill_env("Sawyer", "Reach", model), task_skill_env("Sawyer", "Reach", model)
    config = tiny_config(episodes=4)
    run = train_hrl(env, config, run_dir=tmp_path, eval_env=eval_env, eval_seeds=[7], evaluate_at=[0, 2, 4],
                    run_name="t")
    length = episode_skill_steps(env)
    assert run.episodes == 4 and len(run.episode_returns) == 4
    assert run.model.num_timesteps == 4 * length
    assert [p["episodes"] for p in run.curve] == [0, 2, 4]
    again = train_hrl(env, config, run_dir=tmp_path, eval_env=eval_env, eval_seeds=[7], evaluate_at=[0, 2, 4],
                      run_name="t")
    assert again.resumed_from == 4 and again.episodes == 4 and again.model.num_timesteps == 4 * length
    assert again.curve == run.curve
    other = train_hrl(env, tiny_config(episodes=4, seed=1), run_dir=tmp_path, eval_env=eval_env, eval_seeds=[7],
                      evaluate_at=[4])
    assert other.resumed_from == 0  # another config does not resume a foreign checkpoint


def test_value_warmup_trains_the_critic_only_then_both(tmp_path):
    model = tiny_skill_model("Sawyer")
    env = task_skill_env("Sawyer", "Reach", model)
    start = train_hrl(env, tiny_config(episodes=2), run_dir=tmp_path / "start")
    init = tmp_path / "start.zip"
    start.model.save(init)

    def weights(ppo):
        actor = torch.cat([p.detach().flatten().clone() for p in policy_parameters(ppo)])
        critic = torch.cat([p.detach().flatten().clone() for p in ppo.policy.value_net.parameters()])
        return actor, critic

    actor0, critic0 = weights(start.model)
    warm = train_hrl(env, tiny_config(episodes=2, value_warmup_episodes=2), init=init)
    actor, critic = weights(warm.model)
    assert torch.equal(actor, actor0) and not torch.equal(critic, critic0)
    assert all(p.requires_grad for p in warm.model.policy.parameters())  # unfrozen after the block
    both = train_hrl(env, tiny_config(episodes=4, value_warmup_episodes=2), init=init)
    assert not torch.equal(weights(both.model)[0], actor0)  # after the warm-up the policy learns
    plain = train_hrl(env, tiny_config(episodes=2), init=init)
    assert not torch.equal(weights(plain.model)[0], actor0)
    assert "value_warmup_episodes" not in tiny_config().learning_key()  # off: earlier runs' keys unchanged
    assert tiny_config(value_warmup_episodes=2).learning_key()["value_warmup_episodes"] == 2
    with pytest.raises(ValueError, match="value_warmup_episodes=3 must be >= 0 and a multiple"):
        train_hrl(env, tiny_config(episodes=4, value_warmup_episodes=3), init=init)


def test_budget_must_split_into_rollouts():
    env = task_skill_env("Sawyer", "Reach", tiny_skill_model("Sawyer"))
    with pytest.raises(ValueError, match="multiple of episodes_per_update"):
        train_hrl(env, tiny_config(episodes=3))


def test_evaluate_is_deterministic_for_fixed_seeds():
    env = task_skill_env("Sawyer", "Reach", tiny_skill_model("Sawyer"))
    model = make_ppo(env, tiny_config())
    first = evaluate(env, policy_actor(model), [11, 12])
    second = evaluate(task_skill_env("Sawyer", "Reach", tiny_skill_model("Sawyer")), policy_actor(model), [11, 12])
    assert first["returns"] == second["returns"] and first["skills"] == second["skills"]
    assert first["lengths"] == [episode_skill_steps(env)] * 2
    assert first["returns"][0] != first["returns"][1]
    assert first["mean_return"] == pytest.approx(np.mean(first["returns"]))


def test_zero_shot_and_open_loop_through_a_translator_with_other_bounds():
    """A source policy (bound 3) acts on a target (bound 2): identity translation replays the same skills."""
    source = task_skill_env("BaxterLeft", "Reach", tiny_skill_model("BaxterLeft", z_bound=3.0))
    model = make_ppo(source, tiny_config())
    recorded = evaluate(source, policy_actor(model), [5])
    translator = make_translator("identity", source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16)
    target = translated_task_env("Sawyer", "Reach", translator, tiny_skill_model("Sawyer", z_bound=2.0),
                                 source_action_space=model.action_space)
    assert target.action_space == model.action_space and target.observation_space == source.observation_space
    closed = evaluate(target, policy_actor(model), [5])
    open_loop = evaluate(target, open_loop_actor(recorded["skills"]), [5])
    assert open_loop["skills"] == recorded["skills"]
    assert len(closed["returns"]) == 1 and np.isfinite(closed["returns"][0])
    act = open_loop_actor([[[1.0] * 16, [2.0] * 16]])
    assert act(None, 0, 5).tolist() == [2.0] * 16  # a longer target episode holds the last skill
    with pytest.raises(ValueError, match="recorded episodes"):
        act(None, 1, 0)
