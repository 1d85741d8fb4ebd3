"""SAC with a KL to a cloned prior: the clone fits, the KL replaces the entropy, save/load keeps the prior."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import SAC, HerReplayBuffer

import skill_envs  # noqa: F401
from agents.demo_sac import ACTION_MARGIN, PriorKLActor, PriorKLPolicy, fit_prior
from agents.expert_skills import ExpertSkills

REACH = "SkillEnvs/Reach-Sawyer-Skill-v0"


@pytest.fixture
def env(reach_skill_env):
    """The shared Reach skill env (conftest), under the short name these tests use."""
    return reach_skill_env


def _model(env, seed=0, **kwargs) -> SAC:
    return SAC(PriorKLPolicy, env, replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs={"copy_info_dict": True},
               learning_starts=env.unwrapped.max_skill_steps, seed=seed, device="cpu", **kwargs)


def _synthetic(env, n=400, seed=0) -> ExpertSkills:
    """An 'expert' whose action is a fixed linear function of the goal: a clone can learn it."""
    rng = np.random.default_rng(seed)
    space = env.observation_space
    obs = {k: rng.uniform(-1, 1, (n, *s.shape)).astype(np.float32) for k, s in space.spaces.items()}
    obs["observation"] *= 0.01  # the proprioception barely varies: the goal decides the action
    weights = rng.normal(0, 1, (3, 16))
    actions = np.tanh(obs["desired_goal"] @ weights).astype(np.float32) * env.action_space.high * 0.8
    return ExpertSkills(REACH, "raw", obs, actions, np.arange(n) // 4, np.arange(n // 4),
                        np.ones(n // 4, dtype=bool), "synthetic")


def test_without_a_prior_the_actor_is_sb3s(env):
    model = _model(env)
    obs = {k: torch.as_tensor(v[None]) for k, v in env.observation_space.sample().items()}
    torch.manual_seed(0)
    _, log_prob = model.actor.action_log_prob(obs)
    torch.manual_seed(0)
    mean, log_std, _ = model.actor.get_action_dist_params(obs)
    _, reference = model.actor.action_dist.log_prob_from_params(mean, log_std)
    torch.testing.assert_close(log_prob, reference)
    assert not bool(model.actor.prior_active)


def test_clone_fits_and_the_kl_starts_near_zero(env):
    data = _synthetic(env, n=1000)
    model = _model(env)
    report = fit_prior(model, data, steps=600, batch_size=128, seed=0)
    assert report.train_pairs + report.valid_pairs == len(data) and report.valid_pairs > 0
    assert report.valid_pairs == 100 and np.isfinite(report.valid_nll)
    held_out = slice(900, 1000)  # the last tenth of the episodes: never trained on
    obs = {k: torch.as_tensor(v[held_out]) for k, v in data.observations.items()}
    with torch.no_grad():
        predicted = model.actor(obs, deterministic=True).numpy()
    target = model.policy.scale_action(data.actions[held_out])
    untrained = _model(env, seed=1)
    with torch.no_grad():
        before = untrained.actor(obs, deterministic=True).numpy()
    assert np.abs(predicted - target).mean() < 0.5 * np.abs(before - target).mean()
    # The prior is a frozen copy: log pi - log p is ~0 at the start, and only the actor has gradients.
    assert bool(model.actor.prior_active)
    with torch.no_grad():
        _, kl = model.actor.action_log_prob(obs)
    assert float(kl.abs().mean()) < 0.05
    assert all(not p.requires_grad for p in model.actor.prior.parameters())
    # Moving the actor away from the prior makes the KL estimate grow.
    with torch.no_grad():
        model.actor.mu.bias.add_(0.5)
        _, kl = model.actor.action_log_prob(obs)
    assert float(kl.mean()) > 1.0


def test_mse_clone_keeps_the_weights_of_lowest_held_out_error(env):
    data = _synthetic(env, n=1000)
    model = _model(env)
    report = fit_prior(model, data, steps=600, batch_size=128, seed=0, loss="mse", check_every=100)
    assert report.kept_step in range(100, 601, 100)
    held_out = slice(900, 1000)
    obs = {k: torch.as_tensor(v[held_out]) for k, v in data.observations.items()}
    with torch.no_grad():
        predicted = model.actor(obs, deterministic=True).numpy()
        before = _model(env, seed=1).actor(obs, deterministic=True).numpy()
    target = np.clip(model.policy.scale_action(data.actions[held_out]), -1 + ACTION_MARGIN, 1 - ACTION_MARGIN)
    # The reported held-out error is that of the weights kept, and they predict the expert.
    assert float(((predicted - target) ** 2).mean()) == pytest.approx(report.valid_mse, rel=1e-4)
    assert report.valid_mse < 0.25 * float(((before - target) ** 2).mean())
    assert np.isfinite(report.valid_nll) and bool(model.actor.prior_active)
    with pytest.raises(ValueError, match="loss='huber'"):
        fit_prior(_model(env), data, steps=1, loss="huber")


def test_learns_saves_and_loads_with_its_prior(env, tmp_path):
    model = _model(env, target_entropy=-1.0, gradient_steps=2)
    fit_prior(model, _synthetic(env, n=80), steps=50, seed=0)
    prior_bias = model.actor.prior.mu.bias.detach().clone()
    model.learn(total_timesteps=3 * env.unwrapped.max_skill_steps)  # HER needs whole episodes; SAC updates once
    assert model.target_entropy == -1.0
    torch.testing.assert_close(model.actor.prior.mu.bias, prior_bias)  # training never moves the prior
    assert not torch.equal(model.actor.mu.bias, prior_bias)  # ... but moves the actor
    model.save(tmp_path / "demo_sac.zip")
    loaded = SAC.load(tmp_path / "demo_sac.zip", env=env, device="cpu")
    assert isinstance(loaded.actor, PriorKLActor) and bool(loaded.actor.prior_active)
    torch.testing.assert_close(loaded.actor.prior.mu.bias, prior_bias)


def test_mismatched_data_and_policy_fail_with_the_fix(env):
    data = _synthetic(env, n=40)
    bad = ExpertSkills(REACH, "raw", data.observations, data.actions[:, :8], data.episode, data.seeds,
                       data.successes, "x")
    with pytest.raises(ValueError, match="collect them in the env the model trains on"):
        fit_prior(_model(env), bad, steps=1)
    missing = ExpertSkills(REACH, "raw", {"observation": data.observations["observation"]}, data.actions,
                           data.episode, data.seeds, data.successes, "x")
    with pytest.raises(ValueError, match="lack the observation keys"):
        fit_prior(_model(env), missing, steps=1)
    plain = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"copy_info_dict": True}, device="cpu")
    with pytest.raises(TypeError, match="policy=PriorKLPolicy"):
        fit_prior(plain, data, steps=1)


def test_actor_delay_trains_the_critic_first(env):
    """During ``actor_delay`` env steps only the critic moves: the cloned actor and the KL coefficient stay."""
    from agents.demo_sac import DemoSAC

    steps = env.unwrapped.max_skill_steps
    model = DemoSAC(PriorKLPolicy, env, replay_buffer_class=HerReplayBuffer,
                    replay_buffer_kwargs={"copy_info_dict": True}, learning_starts=steps, seed=0, device="cpu",
                    actor_delay=3 * steps, target_entropy=-1.0)
    fit_prior(model, _synthetic(env, n=80), steps=20, seed=0)
    actor = {k: v.clone() for k, v in model.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in model.critic.state_dict().items()}
    log_coef = model.log_ent_coef.detach().clone()
    model.learn(total_timesteps=3 * steps)
    for k, v in model.actor.state_dict().items():
        torch.testing.assert_close(v, actor[k])
    torch.testing.assert_close(model.log_ent_coef.detach(), log_coef)
    assert any(not torch.equal(v, critic[k]) for k, v in model.critic.state_dict().items())
    model.learn(total_timesteps=2 * steps, reset_num_timesteps=False)  # past the delay: the actor learns
    assert any(not torch.equal(v, actor[k]) for k, v in model.actor.state_dict().items())
    assert not torch.equal(model.log_ent_coef.detach(), log_coef)
    with pytest.raises(ValueError, match="actor_delay=-1"):
        DemoSAC(PriorKLPolicy, env, actor_delay=-1)


def test_expert_clone_data_with_a_dagger_round(env):
    from agents.demo_sac import CloneConfig, expert_clone_data

    clone = CloneConfig(expert_episodes=2, dagger_rounds=1, dagger_episodes=2, steps=10)
    data, rounds = expert_clone_data(REACH, lambda: _model(env), clone, workers=1, progress=False)
    steps = env.unwrapped.max_skill_steps
    assert len(data) == 4 * steps and data.seeds.tolist() == [2_000_000, 2_000_001, 3_000_000, 3_000_001]
    assert [r["acting"] for r in rounds] == ["expert", "clone"] and rounds[0]["success_rate"] == 1.0
    assert np.isfinite(rounds[0]["clone_train_nll"]) and rounds[1]["pairs"] == len(data)
    with pytest.raises(ValueError, match="dagger_rounds and window_episodes >= 0"):
        CloneConfig(dagger_rounds=-1)
