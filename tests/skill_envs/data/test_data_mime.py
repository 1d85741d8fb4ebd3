"""MIME raw folders and the processed array: values, the one-handed split, summaries, bad input."""

import numpy as np
import pytest

from dataset_builders import mime_full_states, write_mime_demo, write_mime_processed
from skill_envs.data import DatasetError, load_mime_processed, load_mime_raw

STEPS = 61  # downsampled by 20: steps 0, 20, 40, 60


@pytest.fixture
def mime_root(tmp_path):
    root = tmp_path / "MIME"
    write_mime_demo(root / "Task_1" / "a_left", mime_full_states(STEPS, 0.01, 0.0))
    write_mime_demo(root / "Task_1" / "b_right", mime_full_states(STEPS, 0.0, 0.02))
    write_mime_demo(root / "Task_1" / "c_both", mime_full_states(STEPS, 0.01, 0.01))
    write_mime_demo(root / "Task_2" / "d_jumpy", mime_full_states(STEPS, 0.06, 0.0))  # 1.2 rad per kept step
    write_mime_demo(root / "Task_2" / "e_short", mime_full_states(15, 0.01, 0.0))  # one step after downsampling
    write_mime_demo(root / "Task_12" / "f_bimanual", mime_full_states(STEPS, 0.01, 0.01))
    (root / "notes.txt").write_text("not a task folder")
    return root


def test_one_handed_demos_become_per_arm_trajectories(mime_root):
    result = load_mime_raw(mime_root)
    by_demo = {t.meta["demo"]: t for t in result.trajectories}
    assert sorted(by_demo) == ["a_left", "b_right"]
    kept = mime_full_states(STEPS, 0.01, 0.0)[::20]
    left = by_demo["a_left"]
    assert (left.robot, left.task, left.source, len(left)) == ("BaxterLeft", "Task_1", "mime", 4)
    np.testing.assert_allclose(left.skill_states, np.column_stack([kept[:, :7], kept[:, 14]]), atol=1e-9)
    np.testing.assert_allclose(left.skill_states[:, 0], [0.0, 0.2, 0.4, 0.6], atol=1e-9)
    right = by_demo["b_right"]
    assert right.robot == "BaxterRight"
    expected = mime_full_states(STEPS, 0.0, 0.02)[::20]
    # right arm values start at 10: picked by joint name, although the file lists the right arm first
    np.testing.assert_allclose(right.skill_states, np.column_stack([expected[:, 7:14], expected[:, 15]]), atol=1e-9)
    np.testing.assert_allclose(right.skill_states[:, 0], [10.0, 10.4, 10.8, 11.2], atol=1e-9)
    np.testing.assert_allclose(right.skill_states[:, 7], [1.0, 41 / 61, 21 / 61, 1 / 61], atol=1e-6)


def test_summary_counts_every_skipped_demo(mime_root):
    summary = load_mime_raw(mime_root).summary
    assert summary.loaded == 2
    assert summary.skipped == {"both_arms_move": 1, "invalid": 1, "too_short": 1, "bimanual_task": 1}
    assert summary.examples["invalid"] == ["Task_2/d_jumpy"]
    assert summary.examples["bimanual_task"] == ["Task_12/f_bimanual"]


def test_two_arm_mode_keeps_all_valid_demos_16d(mime_root):
    result = load_mime_raw(mime_root, one_handed=False, tasks=[1, 12])
    assert sorted(t.meta["demo"] for t in result.trajectories) == ["a_left", "b_right", "c_both", "f_bimanual"]
    assert all(t.robot == "Baxter" and t.state_dim == 16 for t in result.trajectories)
    assert result.summary.total_skipped == 0


def test_downsample_is_a_parameter(mime_root):
    result = load_mime_raw(mime_root, tasks=[1], downsample=10)
    left = next(t for t in result.trajectories if t.robot == "BaxterLeft")
    np.testing.assert_allclose(left.skill_states[:, 0], np.arange(7) * 0.1, atol=1e-9)


def test_lines_without_the_full_key_set_are_dropped_and_counted(tmp_path):
    partial = repr({f"left_{j}": 9.0 for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")})
    root = tmp_path / "MIME"
    full = mime_full_states(STEPS, 0.01, 0.0)
    write_mime_demo(root / "Task_3" / "demo", full, extra_lines={5: partial, 30: partial, 40: ""})
    result = load_mime_raw(root)
    assert result.summary.dropped_lines == 2
    np.testing.assert_allclose(result.trajectories[0].skill_states[:, :7], full[::20, :7], atol=1e-9)


def test_gripper_with_another_length_is_resampled_and_noted(tmp_path):
    root = tmp_path / "MIME"
    folder = write_mime_demo(root / "Task_3" / "demo", mime_full_states(STEPS, 0.01, 0.0))
    (folder / "left_gripper.txt").write_text("0\n100\n")
    result = load_mime_raw(root)
    np.testing.assert_allclose(result.trajectories[0].skill_states[:, 7], [0, 1 / 3, 2 / 3, 1.0], atol=1e-9)
    assert result.summary.notes == {"gripper_resampled": 1}


def test_malformed_line_error_names_file_and_line(tmp_path):
    root = tmp_path / "MIME"
    folder = write_mime_demo(root / "Task_3" / "demo", mime_full_states(STEPS, 0.01, 0.0),
                             extra_lines={2: "{'left_s0': 0.1, 'left_s1': __import__('os')}"})
    with pytest.raises(DatasetError) as info:
        load_mime_raw(root)
    assert f"{folder / 'joint_angles.txt'}, line 3: not a Python dict literal" in str(info.value)
    lenient = load_mime_raw(root, strict=False)
    assert len(lenient) == 0 and lenient.summary.skipped == {"malformed": 1}


def test_non_dict_line_and_bad_gripper_value(tmp_path):
    root = tmp_path / "MIME"
    folder = write_mime_demo(root / "Task_3" / "demo", mime_full_states(STEPS, 0.01, 0.0), extra_lines={0: "[1, 2]"})
    with pytest.raises(DatasetError, match="line 1: got a list; expected a dict"):
        load_mime_raw(root)
    write_mime_demo(folder, mime_full_states(STEPS, 0.01, 0.0))
    (folder / "right_gripper.txt").write_text("10\nopen\n")
    with pytest.raises(DatasetError, match=r"right_gripper.txt, line 2: 'open' is not a number"):
        load_mime_raw(root)


def test_missing_folders_and_files(tmp_path):
    with pytest.raises(DatasetError, match=f"{tmp_path / 'absent'} does not exist"):
        load_mime_raw(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="no Task_<i> folders"):
        load_mime_raw(tmp_path / "empty")
    folder = write_mime_demo(tmp_path / "MIME" / "Task_1" / "demo", mime_full_states(STEPS, 0.01, 0.0))
    (folder / "left_gripper.txt").unlink()
    with pytest.raises(DatasetError, match="left_gripper.txt does not exist"):
        load_mime_raw(tmp_path / "MIME")


def processed_entry(full, task_id=0, is_valid=True):
    return {"demo": full, "is_valid": is_valid, "task_id": task_id, "demonstration_date": "2018-05-01",
            "endeffector_trajectory": np.zeros((len(full), 16))}


def test_processed_array_needs_explicit_trust(tmp_path):
    path = write_mime_processed(tmp_path / "MIMEDataArray_EEAugmented.npy", [processed_entry(mime_full_states(4, 0.1, 0))])
    with pytest.raises(DatasetError, match="pass trusted=True only for a file from a source you trust"):
        load_mime_processed(path)


def test_processed_array_loads_and_counts_invalid(tmp_path):
    left = mime_full_states(4, 0.1, 0.0)
    entries = [processed_entry(left, 3), processed_entry(mime_full_states(4, 0.1, 0.1), 5, is_valid=False),
               processed_entry(mime_full_states(1, 0.1, 0.1), 6)]
    path = write_mime_processed(tmp_path / "MIMEDataArray_EEAugmented.npy", entries)
    result = load_mime_processed(path, trusted=True)
    assert result.summary.skipped == {"invalid": 1, "too_short": 1}
    (traj,) = result.trajectories
    assert (traj.robot, traj.task, traj.source, traj.meta["task_id"]) == ("Baxter", "Task_3", "mime_processed", 3)
    np.testing.assert_array_equal(traj.skill_states, left)
    (arm,) = load_mime_processed(path, trusted=True, one_handed=True).trajectories
    assert arm.robot == "BaxterLeft"
    np.testing.assert_array_equal(arm.skill_states, np.column_stack([left[:, :7], left[:, 14]]))


def test_processed_array_bad_entries(tmp_path):
    path = write_mime_processed(tmp_path / "a.npy", [processed_entry(mime_full_states(4, 0.1, 0)),
                                                processed_entry(np.zeros((4, 14)))])
    with pytest.raises(DatasetError, match=r"entry 1: 'demo' has shape \(4, 14\); expected \(T, 16\)"):
        load_mime_processed(path, trusted=True)
    assert load_mime_processed(path, trusted=True, strict=False).summary.skipped == {"malformed": 1}
    corrupt = tmp_path / "corrupt.npy"
    corrupt.write_bytes(path.read_bytes()[:60])
    with pytest.raises(DatasetError, match="corrupt.npy is not a readable .npy file"):
        load_mime_processed(corrupt, trusted=True)
