"""State-based imitation: decode in the source sim, follow with IK on the target, encode, regress."""

from __future__ import annotations

import numpy as np
import torch

from agents.translators.state_imitation import (
    StateImitationConfig,
    decode_skill,
    imitate_path,
    imitation_pairs,
    train_state_imitation,
)
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.robots import get_robot_spec
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.translators import MLPTranslator


def make_model(robot, seed=0) -> SkillModel:
    torch.manual_seed(seed)
    normaliser = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.full(8, 0.01))
    return SkillModel(SkillModelConfig(robot=robot), normaliser, ActionMapping())


def start(robot):
    return np.append(get_robot_spec(robot).home, 1.0)


def test_a_path_followed_on_the_same_robot_stays_close():
    env = ManipulationEnv(robot="Sawyer")
    path = decode_skill(env, make_model("Sawyer"), np.linspace(-1, 1, 16), start("Sawyer"), seed=0)
    assert path["positions"].shape == (15, 3) and path["quats"].shape == (15, 4) and len(path["grippers"]) == 14
    states, error = imitate_path(ManipulationEnv(robot="Sawyer"), path, StateImitationConfig(), seed=0)
    assert states.shape == (15, 8) and np.all(np.isfinite(states))
    assert error < 0.02  # metres: the same robot can follow its own path


def test_pairs_and_regression_translator_across_robots():
    source, target = make_model("BaxterRight", 0), make_model("BaxterLeft", 1)
    rng = np.random.default_rng(0)
    z = rng.normal(size=(3, 16))
    starts = np.stack([start("BaxterRight")] * 3)
    pairs = imitation_pairs(source, target, z, starts, StateImitationConfig())
    assert pairs["target_z"].shape == (3, 16) and np.all(np.isfinite(pairs["target_z"]))
    assert pairs["ik_error"].shape == (3,) and np.all(pairs["ik_error"] >= 0)
    config = StateImitationConfig(n_skills=2, iterations=300)
    result = train_state_imitation(source, target, z, starts, config)
    translator = result.translator
    assert isinstance(translator, MLPTranslator)
    assert (translator.source_robot, translator.target_robot) == ("BaxterRight", "BaxterLeft")
    terms = result.restarts[0].terms
    assert terms["n_pairs"] == 2 and terms["regression_mse"] < 1.0 and np.isnan(result.restarts[0].objective)
    again = train_state_imitation(source, target, z, starts, config)
    np.testing.assert_array_equal(again.translator.translate(z), translator.translate(z))  # seeded
