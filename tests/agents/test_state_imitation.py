"""State-based imitation: decode in the source sim, follow with IK on the target, encode, regress."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from agents.translators.state_imitation import (
    StateImitationConfig,
    carry_path,
    decode_skill,
    home_quat,
    imitate_path,
    imitation_pairs,
    train_state_imitation,
)
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.frames import workspace_map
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


def _turn(axis, angle):
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=np.float64), angle)
    return quat


def _after(turn, quat):
    out = np.empty(4)
    mujoco.mju_mulQuat(out, turn, quat)
    return out


def _same_rotation(a, b):
    return abs(abs(float(np.dot(a, b))) - 1.0) < 1e-9


def test_carry_path_maps_positions_by_the_frame_and_turns_from_home_to_home():
    homes = {r: home_quat(ManipulationEnv(robot=r)) for r in ("BaxterRight", "BaxterLeft", "Sawyer")}
    assert not _same_rotation(homes["BaxterRight"], homes["BaxterLeft"])  # the grip sites differ by a half turn
    positions = np.array([[0.0, -0.2, 0.1], [0.05, -0.25, 0.12]])
    turned = _after(_turn([1, 0, 0], 0.3), homes["BaxterRight"])  # the source's home tilted about world x
    path = {"positions": positions, "quats": np.stack([homes["BaxterRight"], turned]), "grippers": np.array([1.0])}
    mirrored = carry_path(path, "BaxterRight", "BaxterLeft", "mirror", homes["BaxterRight"], homes["BaxterLeft"])
    np.testing.assert_allclose(mirrored["positions"], workspace_map("BaxterLeft", "BaxterRight").position(positions))
    assert np.all(mirrored["positions"][:, 1] > 0)  # onto the left arm's side of the table
    assert _same_rotation(mirrored["quats"][0], homes["BaxterLeft"])  # home -> home, no half turn of the wrist
    assert _same_rotation(mirrored["quats"][1], _after(_turn([1, 0, 0], -0.3), homes["BaxterLeft"]))  # reflected
    shifted = carry_path(path, "BaxterRight", "Sawyer", "shift", homes["BaxterRight"], homes["Sawyer"])
    np.testing.assert_allclose(shifted["positions"] - positions, np.broadcast_to(
        workspace_map("Sawyer", "BaxterRight").position(np.zeros(3)), positions.shape))  # a shift: distances kept
    assert _same_rotation(shifted["quats"][1], _after(_turn([1, 0, 0], 0.3), homes["Sawyer"]))  # the same turn
    np.testing.assert_array_equal(shifted["grippers"], path["grippers"])


def test_the_frame_brings_the_other_arms_paths_into_reach():
    source, target = make_model("BaxterRight", 0), make_model("BaxterLeft", 1)
    z = np.random.default_rng(0).normal(size=(3, 16))
    starts = np.stack([start("BaxterRight")] * 3)
    raw = imitation_pairs(source, target, z, starts, StateImitationConfig())
    framed = imitation_pairs(source, target, z, starts, StateImitationConfig(frame="mirror"))
    assert framed["ik_error"].max() < 0.05 < raw["ik_error"].min()  # metres from the (carried) source path


def test_bad_frame_is_refused():
    with pytest.raises(ValueError, match="frame='sideways'"):
        StateImitationConfig(frame="sideways")
