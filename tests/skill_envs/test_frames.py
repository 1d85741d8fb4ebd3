"""Workspace maps between the robots' table frames, and a target env's observation in a source's frame."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401
from skill_envs.frames import SourceFrameObservation, default_kind, workspace_map
from skill_envs.robots import ROBOTS


def test_the_maps_take_one_object_range_onto_the_other_keeping_distances():
    mirror = workspace_map("BaxterRight", "BaxterLeft")
    assert mirror.kind == "mirror" == default_kind("BaxterLeft", "BaxterRight")
    # BaxterLeft's range (y 0.15..0.30) lands on BaxterRight's (-0.30..-0.15), its ends swapped
    np.testing.assert_allclose(mirror.position([0.05, 0.15, 0.02]), [0.05, -0.15, 0.02])
    np.testing.assert_allclose(mirror.position([0.05, 0.30, 0.02]), [0.05, -0.30, 0.02])
    np.testing.assert_allclose(mirror.vector([0.01, 0.02, 0.03]), [0.01, -0.02, 0.03])
    shift = workspace_map("BaxterLeft", "Sawyer")
    assert shift.kind == "shift" == default_kind("Sawyer", "BaxterRight")
    centre = [np.mean(ROBOTS["Sawyer"].object_x_range), 0.0, 0.0]
    np.testing.assert_allclose(shift.position(centre), [0.0, 0.225, 0.0])
    a, b = np.array([0.0, -0.1, 0.02]), np.array([0.05, 0.1, 0.02])
    for m in (mirror, shift):
        assert np.linalg.norm(m.position(a) - m.position(b)) == pytest.approx(np.linalg.norm(a - b))
        np.testing.assert_allclose(m.vector_back(m.vector(a)), a)
    with pytest.raises(ValueError, match="expected one of shift, mirror"):
        workspace_map("Sawyer", "BaxterLeft", "scale")


def test_source_frame_observation_maps_positions_vectors_and_goals_of_the_task_part():
    env = gym.make("SkillEnvs/Push-BaxterLeft-v0")
    raw, _ = env.reset(seed=3)
    wrapped = SourceFrameObservation(gym.make("SkillEnvs/Push-BaxterLeft-v0"), "BaxterRight")
    obs, _ = wrapped.reset(seed=3)
    layout = env.unwrapped.observation_layout
    assert wrapped.observation_space["observation"].shape == (env.unwrapped.task_obs_dim,) == obs["observation"].shape
    assert wrapped.observation_space.contains(obs)
    flip = np.array([1.0, -1.0, 1.0])
    for name in ("eef_pos", "red_pos", "green_pos"):  # positions: the y of the mirror image
        np.testing.assert_allclose(obs["observation"][layout[name]], raw["observation"][layout[name]] * flip,
                                   atol=1e-6)
    for name in ("red_rel_pos", "red_vel"):  # vectors: mirrored, not moved
        np.testing.assert_allclose(obs["observation"][layout[name]], raw["observation"][layout[name]] * flip,
                                   atol=1e-6)
    np.testing.assert_allclose(obs["observation"][layout["gripper_opening"]], raw["observation"][layout["gripper_opening"]])
    np.testing.assert_allclose(obs["desired_goal"], raw["desired_goal"] * flip, atol=1e-6)
    lo, hi = ROBOTS["BaxterRight"].object_y_range
    assert lo - 0.06 <= obs["achieved_goal"][1] <= hi + 0.06  # the red block sits in the source's range
    with pytest.raises(ValueError, match="unknown robot"):
        SourceFrameObservation(gym.make("SkillEnvs/Push-BaxterLeft-v0"), "Panda")
