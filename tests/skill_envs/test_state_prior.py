"""The state-conditioned skill prior and ``skill_action="prior"``: coordinates, execution, file safety."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import skill_envs  # noqa: F401  (registers the ids)
from skill_envs.skills.model import load_skill_model
from skill_envs.skills.state_prior import (
    StatePrior,
    StatePriorError,
    StatePriorNet,
    load_state_prior,
    shipped_prior_path,
)


@pytest.fixture(scope="module")
def model():
    return load_skill_model("Sawyer")


@pytest.fixture()
def prior_file(model, tmp_path):
    torch.manual_seed(0)
    net = StatePriorNet(model.config.state_dim, model.z_dim, hidden=32, layers=1)
    return StatePrior(net, model, model.file_sha256).save(tmp_path / "prior.pt")


def test_coordinates_round_trip_and_depend_on_the_state(model, prior_file):
    prior = load_state_prior(prior_file, model)
    rng = np.random.default_rng(0)
    states = model.normaliser.state_min + rng.uniform(0, 1, (5, 8)) * model.normaliser.span
    u = rng.uniform(-2, 2, (5, 16))
    z = prior.to_skill(states, u)
    np.testing.assert_allclose(prior.to_action(states, z), u, atol=1e-8)
    mean, tril = prior.params(states)
    assert np.allclose(np.triu(tril, 1), 0) and (np.diagonal(tril, axis1=-2, axis2=-1) > 0).all()
    assert not np.allclose(mean[0], mean[1])  # a different start state, a different prior
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 8\)"):
        prior.params(np.zeros(7))


def test_a_prior_action_runs_exactly_the_skill_it_names(model, prior_file):
    """Stepping the prior env with ``u`` and the raw env with ``z = mean(s) + L(s) u`` (computed at each step's
    start state) gives the same trajectory, bit for bit."""
    prior_env = gym.make("SkillEnvs/Push-Sawyer-Skill-v0", skill_action="prior", state_prior=prior_file)
    raw_env = gym.make("SkillEnvs/Push-Sawyer-Skill-v0")
    prior = prior_env.unwrapped.state_prior
    obs_p, _ = prior_env.reset(seed=3)
    obs_r, _ = raw_env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(3):
        u = rng.uniform(-1, 1, 16).astype(np.float32)
        low, bound = raw_env.unwrapped.low_level, raw_env.unwrapped._z_bound
        z = np.clip(prior.to_skill(low.robot.skill_state(low.data), u.astype(np.float64)), -bound, bound)
        np.testing.assert_array_equal(prior_env.unwrapped.skill_from_action(u), z)
        obs_p, reward_p, *_ = prior_env.step(u)
        obs_r, reward_r, *_ = raw_env.step(z)
        for key in obs_p:
            np.testing.assert_array_equal(obs_p[key], obs_r[key])
        assert reward_p == reward_r
    assert prior_env.action_space.shape == (16,) and prior_env.action_space.high[0] == 2.0


def test_action_from_skill_inverts_at_the_current_state(model, prior_file):
    env = gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="prior", state_prior=prior_file).unwrapped
    env.reset(seed=0)
    u = np.linspace(-1, 1, 16)
    z = env.skill_from_action(u)
    np.testing.assert_allclose(env.action_from_skill(z), u, atol=1e-5)


def test_prior_of_another_model_is_refused_with_the_fix(model, tmp_path):
    net = StatePriorNet(model.config.state_dim, model.z_dim, hidden=8, layers=1)
    path = StatePrior(net, model, "0" * 64).save(tmp_path / "other.pt")
    with pytest.raises(StatePriorError, match="retrain the prior for this model"):
        load_state_prior(path, model)
    with pytest.raises(StatePriorError, match="skill-bench train-prior"):
        load_state_prior(tmp_path / "missing.pt", model)


def test_damaged_and_foreign_files_are_refused(model, prior_file, tmp_path):
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(prior_file.read_bytes()[:100])
    with pytest.raises(StatePriorError, match="unreadable"):
        load_state_prior(truncated, model)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": {}}, foreign)
    with pytest.raises(StatePriorError, match="not a state prior file"):
        load_state_prior(foreign, model)


class _Boom:
    def __reduce__(self):
        return (pytest.fail, ("unpickling ran code from the prior file",))


def test_no_code_runs_from_a_prior_file(model, tmp_path):
    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps({"format": "skill_envs.state_prior/1", "x": _Boom()}))
    with pytest.raises(StatePriorError, match="unreadable"):
        load_state_prior(evil, model)


def test_bad_arguments_name_the_fix(prior_file):
    with pytest.raises(ValueError, match="pass skill_action='prior'"):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", state_prior=prior_file)
    with pytest.raises(ValueError, match="'raw' .* 'whitened', 'prior' or 'effect'"):
        gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="gaussian")


def test_shipped_priors_load_for_the_shipped_models():
    for robot in ("Sawyer", "BaxterLeft", "BaxterRight"):
        assert shipped_prior_path(robot).is_file()
        env = gym.make(f"SkillEnvs/Reach-{robot}-Skill-v0", skill_action="prior")
        prior = env.unwrapped.state_prior
        assert prior.model_sha256 == env.unwrapped.skill_model.file_sha256
        assert prior.provenance["valid_nll"] < prior.provenance["marginal_valid_nll"]


def test_native_vector_env_acts_in_prior_coordinates_like_single_envs(prior_file):
    vec = gym.make_vec("SkillEnvs/Reach-Sawyer-Skill-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       skill_action="prior", state_prior=prior_file)
    singles = [gym.make("SkillEnvs/Reach-Sawyer-Skill-v0", skill_action="prior", state_prior=prior_file)
               for _ in range(2)]
    vec.reset(seed=[0, 1])
    for i, env in enumerate(singles):
        env.reset(seed=i)
    actions = np.random.default_rng(0).uniform(-1, 1, (2, 16)).astype(np.float32)
    obs, rewards, *_ = vec.step(actions)
    for i, env in enumerate(singles):
        single_obs, single_reward, *_ = env.step(actions[i])
        np.testing.assert_array_equal(obs["observation"][i], single_obs["observation"])
        assert rewards[i] == single_reward
