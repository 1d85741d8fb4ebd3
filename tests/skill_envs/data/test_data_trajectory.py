"""Trajectory validation, default actions, downsampling, and the loader summary."""

import dataclasses

import numpy as np
import pytest

from skill_envs.data import DatasetError, LoadSummary, Trajectory, downsample, state_differences


def ramp(steps: int, dim: int = 8) -> np.ndarray:
    return np.arange(steps * dim, dtype=np.float64).reshape(steps, dim) * 0.1


def test_default_actions_are_state_differences():
    states = ramp(5)
    traj = Trajectory(states, task="Push", robot="Sawyer", source="skill_envs")
    assert len(traj) == 5
    assert traj.actions.shape == (4, 8)
    np.testing.assert_allclose(traj.actions, states[1:] - states[:-1])
    np.testing.assert_allclose(state_differences(states), traj.actions)


def test_env_actions_with_one_row_per_step_are_accepted():
    traj = Trajectory(ramp(5), actions=np.ones((5, 8)), task="Push", robot="Sawyer", source="skill_envs")
    assert traj.actions.shape == (5, 8)


def test_arrays_are_read_only_copies_and_fields_frozen():
    states = ramp(3)
    traj = Trajectory(states, task="Reach", robot="BaxterLeft", source="skill_envs")
    states[0, 0] = 99.0
    assert traj.skill_states[0, 0] == 0.0
    with pytest.raises(ValueError):
        traj.skill_states[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.task = "Push"


def test_two_arm_data_is_16d():
    traj = Trajectory(ramp(4, 16), task="Task_1", robot="Baxter", source="mime")
    assert traj.state_dim == 16


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"skill_states": ramp(4, 7)}, "shape (4, 7); expected (T >= 1, 8)"),
        ({"skill_states": ramp(4, 8), "robot": "Baxter"}, "expected (T >= 1, 16) for robot 'Baxter'"),
        ({"robot": "UR5"}, "robot 'UR5'"),
        ({"source": "d4rl"}, "source 'd4rl'"),
        ({"actions": np.zeros((2, 8))}, "actions (x.h5, demo_3) have shape (2, 8); expected (3 or 4, A)"),
        ({"labels": np.zeros(3, dtype=int)}, "labels (x.h5, demo_3) have shape (3,)"),
        ({"labels": np.zeros(4)}, "dtype float64; expected (4,) integers"),
    ],
)
def test_invalid_fields_raise_naming_the_value(kwargs, fragment):
    fields = {"skill_states": ramp(4), "task": "Push", "robot": "Sawyer", "source": "skill_envs",
              "meta": {"file": "x.h5", "demo": "demo_3"}}
    fields.update(kwargs)
    with pytest.raises(DatasetError) as info:
        Trajectory(**fields)
    assert fragment in str(info.value)


def test_non_finite_states_are_rejected():
    states = ramp(3)
    states[1, 2] = np.nan
    with pytest.raises(DatasetError, match="NaN"):
        Trajectory(states, task="Push", robot="Sawyer", source="skill_envs")


def test_downsample_keeps_every_kth_step_and_recomputes_actions():
    states = ramp(10)
    labels = np.arange(10)
    traj = Trajectory(states, actions=np.ones((10, 8)), labels=labels, task="Push", robot="Sawyer",
                      source="skill_envs", meta={"demo": "demo_0"})
    small = downsample(traj, 3)
    np.testing.assert_array_equal(small.skill_states, states[[0, 3, 6, 9]])
    np.testing.assert_array_equal(small.labels, [0, 3, 6, 9])
    np.testing.assert_allclose(small.actions, np.diff(states[[0, 3, 6, 9]], axis=0))
    assert small.meta == {"demo": "demo_0", "downsample": 3}
    assert downsample(traj, 1) is traj
    with pytest.raises(ValueError, match="factor"):
        downsample(traj, 0)


def test_equality_compares_arrays():
    a = Trajectory(ramp(4), task="Push", robot="Sawyer", source="skill_envs")
    b = Trajectory(ramp(4), task="Push", robot="Sawyer", source="skill_envs", meta={"file": "other"})
    c = Trajectory(ramp(4) + 1, task="Push", robot="Sawyer", source="skill_envs")
    assert a == b
    assert a != c


def test_summary_counts_skips_and_keeps_examples():
    summary = LoadSummary(source="mime")
    for i in range(7):
        summary.skip("invalid", f"demo_{i}")
    summary.skip("bimanual_task", "Task_12/x")
    summary.note("gripper_resampled", "Task_1/y")
    summary.dropped_lines = 3
    assert summary.skipped == {"invalid": 7, "bimanual_task": 1}
    assert summary.total_skipped == 8
    assert summary.examples["invalid"] == [f"demo_{i}" for i in range(5)]
    text = str(summary)
    assert "skipped 7 (invalid)" in text and "dropped 3 lines" in text and "gripper_resampled: 1" in text


def test_segments_are_validated_against_labels():
    def make(segments, labels=(0, 0, 1, 1)):
        return Trajectory(ramp(4), labels=None if labels is None else np.array(labels), segments=segments,
                          task="Push", robot="Sawyer", source="skill_envs")

    traj = make(np.array([0, 1, 2, 2]))  # a new instance of the same skill at step 1
    np.testing.assert_array_equal(traj.segments, [0, 1, 2, 2])
    assert traj.segments.dtype == np.int64 and not traj.segments.flags.writeable
    assert make(None).segments is None and make(np.array([0, 0, 0, 1]), labels=None).segments is not None
    with pytest.raises(DatasetError, match=r"segments have shape \(3,\)"):
        make(np.array([0, 0, 1]))
    with pytest.raises(DatasetError, match="decrease at step 2"):
        make(np.array([0, 1, 0, 1]))
    with pytest.raises(DatasetError, match="label changes at step 2 but the segment index does not"):
        make(np.array([0, 0, 0, 0]))


def test_segments_take_part_in_equality_and_downsampling():
    def make(segments):
        return Trajectory(ramp(6), labels=np.array([0, 0, 0, 1, 1, 1]), segments=np.array(segments),
                          task="Push", robot="Sawyer", source="skill_envs")

    assert make([0, 0, 0, 1, 1, 1]) == make([0, 0, 0, 1, 1, 1])
    assert make([0, 0, 0, 1, 1, 1]) != make([0, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(downsample(make([0, 1, 1, 2, 2, 3]), 2).segments, [0, 1, 2])
