"""Roboturk raw files: column selection, gripper scaling, downsampling, summaries, bad input."""

import numpy as np
import pytest

from dataset_builders import roboturk_states, truncate, write_roboturk_task
from skill_envs.data import DatasetError, load_roboturk

STEPS = 41  # downsampled by 20: steps 0, 20, 40


@pytest.fixture
def roboturk_root(tmp_path):
    root = tmp_path / "roboturk"
    write_roboturk_task(root, "bins-Bread", {1: roboturk_states(STEPS), 2: roboturk_states(STEPS, 1.0),
                                             10: roboturk_states(STEPS, 2.0), 3: roboturk_states(15)})
    write_roboturk_task(root, "pegs-SquareNut", {1: roboturk_states(STEPS, 5.0)})
    (root / "bins-Milk").mkdir()  # a task folder whose download is missing
    return root


def test_sawyer_joints_and_scaled_gripper(roboturk_root):
    result = load_roboturk(roboturk_root)
    first = result.trajectories[0]
    assert (first.robot, first.task, first.source, first.meta["demo"], len(first)) == (
        "Sawyer", "bins-Bread", "roboturk", "demo_1", 3)
    t = np.array([0.0, 20.0, 40.0])[:, None]
    columns = np.array([1, 3, 4, 5, 6, 7, 8])
    np.testing.assert_allclose(first.skill_states[:, :7], 0.001 * columns * t + columns)
    np.testing.assert_allclose(first.skill_states[:, 7], [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(first.actions, np.diff(first.skill_states, axis=0))


def test_demos_numbered_from_one_sort_numerically_and_tasks_come_from_folders(roboturk_root):
    result = load_roboturk(roboturk_root)
    names = [(t.task, t.meta["demo"]) for t in result.trajectories]
    assert names == [("bins-Bread", "demo_1"), ("bins-Bread", "demo_2"), ("bins-Bread", "demo_10"),
                     ("pegs-SquareNut", "demo_1")]
    np.testing.assert_allclose(result.trajectories[2].skill_states[0, 0], 1 + 2.0)


def test_summary_counts_short_demos_and_missing_task_files(roboturk_root):
    summary = load_roboturk(roboturk_root).summary
    assert summary.loaded == 4
    assert summary.skipped == {"too_short": 1, "no_demo_file": 1}
    assert summary.examples["too_short"] == ["bins-Bread/demo_3"]


def test_constant_gripper_becomes_zero_and_is_noted(tmp_path):
    states = roboturk_states(STEPS)
    states[:, 9:11] = 0.02
    write_roboturk_task(tmp_path, "pegs-full", {1: states})
    result = load_roboturk(tmp_path, downsample=10)
    np.testing.assert_array_equal(result.trajectories[0].skill_states[:, 7], np.zeros(5))
    assert result.summary.notes == {"constant_gripper": 1}


def test_named_task_without_file_is_an_error(roboturk_root):
    with pytest.raises(DatasetError) as info:
        load_roboturk(roboturk_root, tasks=["bins-Bread", "bins-Milk"])
    assert str(roboturk_root / "bins-Milk" / "demo.hdf5") in str(info.value)
    assert len(load_roboturk(roboturk_root, tasks=["pegs-SquareNut"])) == 1


def test_missing_root_folder(tmp_path):
    with pytest.raises(DatasetError, match=f"{tmp_path / 'absent'} does not exist; expected <root>/<task>/demo.hdf5"):
        load_roboturk(tmp_path / "absent")


def test_wrong_number_of_columns_names_file_and_demo(tmp_path):
    path = write_roboturk_task(tmp_path, "bins-Can", {1: roboturk_states(STEPS), 2: roboturk_states(STEPS)[:, :9]})
    with pytest.raises(DatasetError) as info:
        load_roboturk(tmp_path)
    message = str(info.value)
    assert f"{path}, data/demo_2: 'states' has shape (41, 9); expected (T, >= 11)" in message
    lenient = load_roboturk(tmp_path, strict=False)
    assert len(lenient) == 1 and lenient.summary.skipped == {"malformed": 1}


def test_truncated_file_names_the_file(tmp_path):
    path = truncate(write_roboturk_task(tmp_path, "bins-Cereal", {1: roboturk_states(400)}), 0.4)
    with pytest.raises(DatasetError) as info:
        load_roboturk(tmp_path)
    assert str(path) in str(info.value) and "corrupt" in str(info.value)
    lenient = load_roboturk(tmp_path, strict=False)
    assert lenient.summary.skipped == {"malformed": 1}
