"""Malformed demos in every loader: ``strict=True`` raises DatasetError naming the file, the demo and the field;
``strict=False`` skips exactly that demo, counts it with its reason, and keeps every good one."""

from __future__ import annotations

import pickle
import re

import h5py
import numpy as np
import pytest

from dataset_builders import mime_full_states, roboturk_states, write_mime_demo, write_mime_processed, write_roboturk_task
from skill_envs.data import (
    DatasetError,
    Trajectory,
    load_mime_processed,
    load_mime_raw,
    load_roboturk,
    read_corpus,
    write_corpus,
)

LABELS = ["reach", "grasp", "place"]


def raises_exactly(error_type, call, *patterns):
    """``call()`` raises exactly ``error_type`` (not a subclass) whose message contains every pattern."""
    with pytest.raises(error_type) as info:
        call()
    assert type(info.value) is error_type, f"{type(info.value).__name__}: {info.value}"
    for pattern in patterns:
        assert pattern in str(info.value), f"{pattern!r} not in {str(info.value)!r}"
    return str(info.value)


# ---------------------------------------------------------------------------------- our corpus
def _demo(index: int, steps: int = 6) -> Trajectory:
    return Trajectory(np.linspace(0, 1, steps * 8).reshape(steps, 8) + index, labels=np.arange(steps) % 3,
                      task="Push", robot="Sawyer", source="skill_envs")


def _corpus(tmp_path, n=4):
    path = tmp_path / "corpus.hdf5"
    names = [f"demo_{i}" for i in range(n)]
    return write_corpus(path, [_demo(i) for i in range(n)], robot="Sawyer", env_args={}, label_names=LABELS,
                        masks={"train": names[:-1], "valid": names[-1:]})


def _replace(name, data):
    def edit(handle):
        del handle[f"data/demo_1/{name}"]
        handle["data/demo_1"].create_dataset(name, data=data)
    return edit


def _replace_with_group(name):
    def edit(handle):
        del handle[f"data/demo_1/{name}"]
        handle["data/demo_1"].create_group(name)
    return edit


def _set(name, index, value):
    def edit(handle):
        handle[f"data/demo_1/{name}"][index] = value
    return edit


def _relink(link):
    def edit(handle):
        del handle["data/demo_1"]
        handle["data/demo_1"] = link
    return edit


def _demo_as_dataset(handle):
    del handle["data/demo_1"]
    handle["data"].create_dataset("demo_1", data=np.zeros(3))


def _attr(name, value):
    def edit(handle):
        handle["data/demo_1"].attrs[name] = value
    return edit


BAD_CORPUS_DEMOS = {
    "bytes_states": (_replace("states", np.array([b"abc"] * 6)), "data/demo_1/states has dtype |S3 (bytes)"),
    "bytes_numbers_states": (_replace("states", np.full((6, 8), b"1.5")), "data/demo_1/states has dtype |S3 (bytes)"),
    "compound_states": (_replace("states", np.zeros((6, 8), dtype=[("a", "f8"), ("b", "i4")])),
                        "data/demo_1/states has dtype [('a', '<f8'), ('b', '<i4')] (compound)"),
    "compound_row_states": (_replace("states", np.zeros(6, dtype=[("a", "f8", (8,))])), "(compound)"),
    "complex_states": (_replace("states", np.ones((6, 8)) + 1j), "data/demo_1/states has dtype complex128 (complex)"),
    "bool_states": (_replace("states", np.ones((6, 8), dtype=bool)), "data/demo_1/states has dtype bool (bool)"),
    "group_states": (_replace_with_group("states"), "data/demo_1/states is a Group; expected a dataset"),
    "bytes_actions": (_replace("actions", np.array([b"x"] * 5)), "data/demo_1/actions has dtype |S1 (bytes)"),
    "float_labels": (_replace("labels", np.zeros(6)), "data/demo_1/labels has dtype float64; expected integers"),
    "bytes_labels": (_replace("labels", np.array([b"x"] * 6)), "data/demo_1/labels has dtype |S1 (bytes)"),
    "wrong_width_states": (_replace("states", np.zeros((6, 7))), "demo_1) has shape (6, 7); expected (T >= 1, 8)"),
    "nan_state": (_set("states", (2, 3), np.nan), "demo_1) contains NaN or inf values (first nan at step 2, column 3)"),
    "inf_state": (_set("states", (0, 7), np.inf), "(first inf at step 0, column 7)"),
    "dangling_soft_link": (_relink(h5py.SoftLink("/data/nowhere")), "data/demo_1 cannot be opened"),
    "dangling_external_link": (_relink(h5py.ExternalLink("/nonexistent.h5", "/x")), "data/demo_1 cannot be opened"),
    "demo_is_a_dataset": (_demo_as_dataset, "data/demo_1 is a Dataset; expected a group"),
    "array_task_attr": (_attr("task", np.array([1, 2, 3])), "data/demo_1: attribute 'task' is array([1, 2, 3])"),
    "non_utf8_task_attr": (_attr("task", np.bytes_(b"\xff\xfe")), "attribute 'task' is b'\\xff\\xfe', not UTF-8"),
    "unknown_source_attr": (_attr("source", "youtube"), "demo_1) is unknown; expected one of"),
    "missing_actions": (lambda h: h.__delitem__("data/demo_1/actions"), "data/demo_1: missing dataset 'actions'"),
}


@pytest.mark.parametrize("case", sorted(BAD_CORPUS_DEMOS))
def test_corpus_bad_demo_raises_naming_file_demo_field_or_is_skipped_alone(tmp_path, case):
    edit, expected = BAD_CORPUS_DEMOS[case]
    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        edit(handle)
    before = path.read_bytes()
    message = raises_exactly(DatasetError, lambda: read_corpus(path), expected)
    assert str(path) in message and "demo_1" in message
    lenient = read_corpus(path, strict=False)
    assert [t.meta["demo"] for t in lenient.trajectories] == ["demo_0", "demo_2", "demo_3"]
    assert lenient.summary.skipped == {"malformed": 1} and lenient.summary.loaded == 3
    assert lenient.summary.examples["malformed"][0].startswith("demo_1: ")
    train = read_corpus(path, "train", strict=False)  # the split reader skips the same demo
    assert [t.meta["demo"] for t in train.trajectories] == ["demo_0", "demo_2"]
    assert train.summary.skipped == {"malformed": 1, "not_in_split": 1}
    assert path.read_bytes() == before  # reading never writes


def test_corpus_deleted_demo_is_missing_not_silently_absent(tmp_path):
    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        del handle["data/demo_2"]
    raises_exactly(DatasetError, lambda: read_corpus(path), str(path), "data/demo_2 is missing",
                   "data.attrs['total'] is 4, so demo_0 ... demo_3 should exist")
    raises_exactly(DatasetError, lambda: read_corpus(path, "train"), "data/demo_2 is missing")
    lenient = read_corpus(path, strict=False)
    assert [t.meta["demo"] for t in lenient.trajectories] == ["demo_0", "demo_1", "demo_3"]
    assert lenient.summary.skipped == {"missing": 1}
    # the valid split does not need demo_2: it loads in full, strict or not
    assert [t.meta["demo"] for t in read_corpus(path, "valid").trajectories] == ["demo_3"]


@pytest.mark.parametrize("names, missing", [
    ([b"demo_0", b"demo_7", b"demo_2"], "demo_7"),
    ([b"demo_0", b"demo_x"], "demo_x"),
    ([b"demo_0", b"demo_-1"], "demo_-1"),
])
def test_corpus_mask_naming_a_missing_demo(tmp_path, names, missing):
    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        del handle["mask/train"]
        handle["mask"].create_dataset("train", data=np.array(names))
    raises_exactly(DatasetError, lambda: read_corpus(path, "train"), str(path),
                   f"data/{missing} is missing (mask/train names it)")
    lenient = read_corpus(path, "train", strict=False)
    kept = [n.decode() for n in names if n.decode() != missing]
    assert [t.meta["demo"] for t in lenient.trajectories] == kept
    assert lenient.summary.skipped["missing"] == 1
    assert lenient.summary.examples["missing"][0].startswith(f"{missing}: ")


def test_corpus_mask_entry_that_is_not_utf8(tmp_path):
    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        del handle["mask/train"]
        handle["mask"].create_dataset("train", data=np.array([b"\xff\xfe", b"demo_0"]))
    raises_exactly(DatasetError, lambda: read_corpus(path, "train"), "mask/train[0] is b'\\xff\\xfe', not UTF-8")
    lenient = read_corpus(path, "train", strict=False)
    assert [t.meta["demo"] for t in lenient.trajectories] == ["demo_0"]
    assert lenient.summary.skipped["malformed"] == 1


def _mask_ints(handle):
    del handle["mask/train"]
    handle["mask"].create_dataset("train", data=np.array([0, 1]))


def _mask_group(handle):
    del handle["mask/train"]
    handle["mask"].create_group("train")


def _mask_scalar(handle):
    del handle["mask/train"]
    handle["mask"].create_dataset("train", data=b"demo_0")


def _total(value):
    def edit(handle):
        handle["data"].attrs["total"] = value
    return edit


def _labels_not_json(handle):
    handle["data"].attrs["labels"] = "reach, grasp"


@pytest.mark.parametrize("edit, expected", [
    (_mask_ints, "mask/train has dtype int64 and shape (2,); expected a 1-D dataset of demo names"),
    (_mask_group, "mask/train is a Group; expected a 1-D dataset of demo names"),
    (_mask_scalar, "and shape (); expected a 1-D dataset of demo names"),
    (_total(-3), "data.attrs['total'] is -3; expected the number of demos, an integer >= 0"),
    (_total("many"), "data.attrs['total'] is 'many'"),
    (_total(2.5), "data.attrs['total'] is 2.5"),
], ids=["mask_ints", "mask_group", "mask_scalar", "negative_total", "text_total", "float_total"])
def test_corpus_damaged_header_raises_even_when_lenient(tmp_path, edit, expected):
    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        edit(handle)
    for strict in (True, False):
        raises_exactly(DatasetError, lambda: read_corpus(path, "train", strict=strict), str(path), expected)


def test_corpus_info_with_labels_that_are_not_json(tmp_path):
    from skill_envs.data import CorpusWriter, corpus_info

    path = _corpus(tmp_path)
    with h5py.File(path, "a") as handle:
        _labels_not_json(handle)
    raises_exactly(DatasetError, lambda: corpus_info(path), "data.attrs['labels'] is 'reach, grasp', not JSON")
    raises_exactly(DatasetError, lambda: CorpusWriter(path, robot="Sawyer", env_args={}, label_names=LABELS),
                   "not JSON")


def test_corpus_data_that_is_a_dataset(tmp_path):
    path = tmp_path / "flat.hdf5"
    with h5py.File(path, "w") as handle:
        handle.create_dataset("data", data=np.zeros(3))
    raises_exactly(DatasetError, lambda: read_corpus(path, strict=False), "has no 'data' group")


def test_corpus_several_bad_demos_each_counted_with_its_reason(tmp_path):
    path = _corpus(tmp_path, n=6)
    with h5py.File(path, "a") as handle:
        _set("states", (0, 0), np.nan)(handle)
        del handle["data/demo_3"]
        del handle["data/demo_4/states"]
        handle["data/demo_4"].create_dataset("states", data=np.array([b"x"] * 6))
    lenient = read_corpus(path, strict=False)
    assert [t.meta["demo"] for t in lenient.trajectories] == ["demo_0", "demo_2", "demo_5"]
    assert lenient.summary.skipped == {"malformed": 2, "missing": 1}
    assert [e.split(":")[0] for e in lenient.summary.examples["malformed"]] == ["demo_1", "demo_4"]


# ------------------------------------------------------------------------------------ MIME raw
STEPS = 61


@pytest.fixture
def mime_root(tmp_path):
    root = tmp_path / "MIME"
    for name in ("a_good", "b_bad", "c_good"):
        write_mime_demo(root / "Task_1" / name, mime_full_states(STEPS, 0.01, 0.0))
    return root


def _write(name, content):
    def edit(folder):
        (folder / name).write_bytes(content)
    return edit


def _gripper_line(side, number, text):
    def edit(folder):
        path = folder / f"{side}_gripper.txt"
        lines = path.read_text().splitlines()
        lines[number - 1] = text
        path.write_text("\n".join(lines) + "\n")
    return edit


def _joint_line(number, text):
    def edit(folder):
        path = folder / "joint_angles.txt"
        lines = path.read_text().splitlines()
        lines[number - 1] = text
        path.write_text("\n".join(lines) + "\n")
    return edit


def _joint_value(number, joint, value):
    def edit(folder):
        path = folder / "joint_angles.txt"
        lines = path.read_text().splitlines()
        lines[number - 1] = re.sub(rf"'{joint}': [^,}}]+", f"'{joint}': {value}", lines[number - 1], count=1)
        path.write_text("\n".join(lines) + "\n")
    return edit


def _latin1_joints(folder):
    path = folder / "joint_angles.txt"
    data = path.read_bytes().splitlines(keepends=True)
    data[4] = b"{'left_s0': 0.1, 'caf\xe9': 1}\n"
    path.write_bytes(b"".join(data))


def _joints_is_a_directory(folder):
    (folder / "joint_angles.txt").unlink()
    (folder / "joint_angles.txt").mkdir()


BAD_MIME_DEMOS = {
    "non_utf8_joint_file": (_latin1_joints, "joint_angles.txt, line 5: byte 0xe9 at column 22 is not UTF-8"),
    "binary_gripper_file": (_write("left_gripper.txt", b"\x89PNG\r\n\x1a\n\x00\x00"),
                            "left_gripper.txt, line 1: byte 0x89 at column 1 is not UTF-8"),
    "nan_gripper": (_gripper_line("left", 3, "nan"), "left_gripper.txt, line 3: 'nan' is not a finite number; "
                                                     "expected 0-100"),
    "inf_gripper": (_gripper_line("right", 10, "inf"), "right_gripper.txt, line 10: 'inf' is not a finite number"),
    "negative_inf_gripper": (_gripper_line("right", 1, "-Infinity"), "line 1: '-Infinity' is not a finite number"),
    "word_gripper": (_gripper_line("left", 2, "open"), "left_gripper.txt, line 2: 'open' is not a number"),
    "inf_joint": (_joint_value(7, "left_e0", "1e999"), "joint_angles.txt, line 7: joint left_e0 is inf; "
                                                       "expected a finite angle"),
    "string_joint": (_joint_value(2, "right_w1", "'0.5'"), "line 2: joint right_w1 is '0.5' (str); expected a real"),
    "bool_joint": (_joint_value(2, "right_w1", "True"), "line 2: joint right_w1 is True (bool)"),
    "complex_joint": (_joint_value(3, "left_s0", "1j"), "line 3: joint left_s0 is 1j (complex)"),
    "unhashable_key": (_joint_line(4, "{[1]: 2}"), "line 4: not a Python dict literal (TypeError)"),
    "code_in_line": (_joint_line(4, "__import__('os').system('true')"), "line 4: not a Python dict literal"),
    "joint_file_is_a_directory": (_joints_is_a_directory, "joint_angles.txt does not exist"),
}


@pytest.mark.parametrize("case", sorted(BAD_MIME_DEMOS))
def test_mime_raw_bad_demo_raises_naming_file_and_line_or_is_skipped_alone(mime_root, case):
    edit, expected = BAD_MIME_DEMOS[case]
    edit(mime_root / "Task_1" / "b_bad")
    message = raises_exactly(DatasetError, lambda: load_mime_raw(mime_root), expected)
    assert str(mime_root / "Task_1" / "b_bad") in message
    lenient = load_mime_raw(mime_root, strict=False)
    assert sorted(t.meta["demo"] for t in lenient.trajectories) == ["a_good", "c_good"]
    assert lenient.summary.skipped == {"malformed": 1}
    assert lenient.summary.examples["malformed"][0].startswith("Task_1/b_bad: ")


@pytest.mark.parametrize("kwargs, expected", [
    ({"downsample": 0}, "downsample=0; expected an integer >= 1"),
    ({"downsample": -2}, "downsample=-2"),
    ({"downsample": 2.5}, "downsample=2.5"),
    ({"downsample": True}, "downsample=True"),
    ({"tasks": 1}, "tasks=1; expected None or a list of task ints"),
    ({"tasks": "1"}, "tasks='1'; expected None or a list of task ints"),
    ({"tasks": ["Task_1"]}, "tasks has ['Task_1'], not ints"),
])
def test_mime_raw_arguments(mime_root, kwargs, expected):
    raises_exactly(ValueError, lambda: load_mime_raw(mime_root, **kwargs), expected)


# ------------------------------------------------------------------------------ MIME processed
def _entry(demo=None, **overrides):
    demo = mime_full_states(4, 0.1, 0.0) if demo is None else demo
    return {"demo": demo, "is_valid": True, "task_id": 3, "demonstration_date": "2018-05-01", **overrides}


def _with_nan(row, column):
    demo = mime_full_states(4, 0.1, 0.0)
    demo[row, column] = np.nan
    return demo


BAD_PROCESSED_ENTRIES = {
    "nan_joint": (_entry(_with_nan(2, 3)), "entry 1: 'demo' holds nan at step 2, column 3 (left e1)"),
    "nan_right_gripper": (_entry(_with_nan(0, 15)), "at step 0, column 15 (right gripper)"),
    "complex_demo": (_entry(mime_full_states(4, 0.1, 0.0) + 0.5j), "entry 1: 'demo' has dtype complex128 (complex)"),
    "string_demo": (_entry(np.full((4, 16), "0.1")), "entry 1: 'demo' has dtype <U3 (text)"),
    "ragged_demo": (_entry(np.array([np.zeros(16), np.zeros(3)], dtype=object)),
                    "entry 1: 'demo' has dtype object (objects)"),
    "wrong_width": (_entry(np.zeros((4, 14))), "entry 1: 'demo' has shape (4, 14); expected (T, 16)"),
    "not_a_dict": ([1, 2, 3], "entry 1: expected a dict with a 'demo' array, got a list"),
    "no_demo_key": ({"is_valid": True}, "entry 1: expected a dict with a 'demo' array"),
    "text_task_id": (_entry(task_id="three"), "entry 1: 'task_id' is 'three' (str); expected an integer"),
    "array_is_valid": (_entry(is_valid=np.array([True, False])), "entry 1: 'is_valid' is array([ True, False])"),
}


@pytest.mark.parametrize("case", sorted(BAD_PROCESSED_ENTRIES))
def test_mime_processed_bad_entry_raises_naming_it_or_is_skipped_alone(tmp_path, case):
    bad, expected = BAD_PROCESSED_ENTRIES[case]
    path = write_mime_processed(tmp_path / "MIMEDataArray_EEAugmented.npy", [_entry(), bad, _entry(task_id=4)])
    raises_exactly(DatasetError, lambda: load_mime_processed(path, trusted=True), str(path), expected)
    lenient = load_mime_processed(path, trusted=True, strict=False)
    assert [t.meta["demo"] for t in lenient.trajectories] == ["0", "2"]
    assert lenient.summary.skipped == {"malformed": 1}
    assert lenient.summary.examples["malformed"][0].startswith("MIMEDataArray_EEAugmented.npy[1]: ")


def test_mime_processed_integral_float_task_id_still_loads(tmp_path):
    path = write_mime_processed(tmp_path / "a.npy", [_entry(task_id=np.float64(7.0))])
    (traj,) = load_mime_processed(path, trusted=True).trajectories
    assert traj.task == "Task_7"


@pytest.mark.parametrize("content, expected", [
    (b"\x93NUMPY garbage", "is not a readable .npy file"),
    (pickle.dumps({"demo": 1}), "holds a pickled dict, not a .npy array"),
])
def test_mime_processed_unreadable_file(tmp_path, content, expected):
    path = tmp_path / "bad.npy"
    path.write_bytes(content)
    for strict in (True, False):
        raises_exactly(DatasetError, lambda: load_mime_processed(path, trusted=True, strict=strict), expected)


def test_mime_processed_downsample_zero(tmp_path):
    path = write_mime_processed(tmp_path / "a.npy", [_entry()])
    raises_exactly(ValueError, lambda: load_mime_processed(path, trusted=True, downsample=0), "downsample=0")


# ------------------------------------------------------------------------------------ Roboturk
ROBOTURK_STEPS = 41


def _roboturk(tmp_path, bad):
    root = tmp_path / "roboturk"
    path = write_roboturk_task(root, "bins-Bread", {1: roboturk_states(ROBOTURK_STEPS), 2: roboturk_states(ROBOTURK_STEPS),
                                                    3: roboturk_states(ROBOTURK_STEPS, 1.0)})
    write_roboturk_task(root, "pegs-full", {1: roboturk_states(ROBOTURK_STEPS, 2.0)})
    with h5py.File(path, "a") as handle:
        bad(handle)
    return root, path


def _turk_replace(data):
    def edit(handle):
        del handle["data/demo_2/states"]
        handle["data/demo_2"].create_dataset("states", data=data)
    return edit


def _turk_value(index, value):
    def edit(handle):
        handle["data/demo_2/states"][index] = value
    return edit


def _turk_relink(handle):
    del handle["data/demo_2"]
    handle["data/demo_2"] = h5py.SoftLink("/data/gone")


def _turk_states_group(handle):
    del handle["data/demo_2/states"]
    handle["data/demo_2"].create_group("states")


def _turk_demo_dataset(handle):
    del handle["data/demo_2"]
    handle["data"].create_dataset("demo_2", data=np.zeros(4))


BAD_ROBOTURK_DEMOS = {
    "nan_joint": (_turk_value((5, 3), np.nan), "data/demo_2: 'states' holds nan at step 5, column 3"),
    "inf_finger": (_turk_value((40, 10), -np.inf), "holds -inf at step 40, column 10"),
    "bytes_states": (_turk_replace(np.array([b"abc"] * 4)), "data/demo_2/states has dtype |S3 (bytes)"),
    "compound_states": (_turk_replace(np.zeros((4, 12), dtype=[("a", "f8"), ("b", "i4")])), "(compound)"),
    "complex_states": (_turk_replace(roboturk_states(ROBOTURK_STEPS) + 1j), "has dtype complex128 (complex)"),
    "narrow_states": (_turk_replace(np.zeros((41, 9))), "'states' has shape (41, 9); expected (T, >= 11)"),
    "one_d_states": (_turk_replace(np.zeros(41)), "'states' has shape (41,)"),
    "states_group": (_turk_states_group, "data/demo_2/states is a Group"),
    "demo_dataset": (_turk_demo_dataset, "data/demo_2 is a Dataset; expected a group"),
    "dangling_link": (_turk_relink, "data/demo_2 cannot be opened"),
    "no_states": (lambda h: h.__delitem__("data/demo_2/states"), "data/demo_2: missing dataset 'states'"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROBOTURK_DEMOS))
def test_roboturk_bad_demo_does_not_drop_the_task_files_good_demos(tmp_path, case):
    bad, expected = BAD_ROBOTURK_DEMOS[case]
    root, path = _roboturk(tmp_path, bad)
    raises_exactly(DatasetError, lambda: load_roboturk(root), f"{path}, data/demo_2", expected)
    lenient = load_roboturk(root, strict=False)
    assert [(t.task, t.meta["demo"]) for t in lenient.trajectories] == [
        ("bins-Bread", "demo_1"), ("bins-Bread", "demo_3"), ("pegs-full", "demo_1")]
    assert lenient.summary.skipped == {"malformed": 1}
    assert lenient.summary.examples["malformed"][0].startswith("bins-Bread/demo_2: ")


def test_roboturk_nan_in_a_column_the_skill_state_does_not_read_is_harmless(tmp_path):
    root, _ = _roboturk(tmp_path, _turk_value((5, 2), np.nan))  # column 2 is the head pan
    assert len(load_roboturk(root)) == 4


def test_roboturk_data_that_is_not_a_group_fails_only_that_file_when_lenient(tmp_path):
    root = tmp_path / "roboturk"
    write_roboturk_task(root, "pegs-full", {1: roboturk_states(ROBOTURK_STEPS)})
    (root / "bins-Can").mkdir()
    with h5py.File(root / "bins-Can" / "demo.hdf5", "w") as handle:
        handle.create_dataset("data", data=np.zeros(3))
    raises_exactly(DatasetError, lambda: load_roboturk(root), "bins-Can/demo.hdf5 has no 'data' group")
    lenient = load_roboturk(root, strict=False)
    assert [t.task for t in lenient.trajectories] == ["pegs-full"]
    assert lenient.summary.skipped == {"malformed": 1}


@pytest.mark.parametrize("kwargs, expected", [
    ({"downsample": 0}, "downsample=0; expected an integer >= 1"),
    ({"downsample": 1.5}, "downsample=1.5"),
    ({"tasks": "bins-Bread"}, "tasks='bins-Bread'; expected None or a list of task strs"),
    ({"tasks": [3]}, "tasks has [3], not strs"),
])
def test_roboturk_arguments(tmp_path, kwargs, expected):
    root, _ = _roboturk(tmp_path, lambda handle: None)
    raises_exactly(ValueError, lambda: load_roboturk(root, **kwargs), expected)


# ---------------------------------------------------------------------------------- Trajectory
@pytest.mark.parametrize("states, expected", [
    (np.zeros((3, 8)) + 1j, "Trajectory skill_states has dtype complex128 (complex)"),
    (np.full((3, 8), "0.5"), "Trajectory skill_states has dtype <U3 (text)"),
    (np.full((3, 8), b"0.5"), "Trajectory skill_states has dtype |S3 (bytes)"),
    (np.ones((3, 8), dtype=bool), "Trajectory skill_states has dtype bool (bool)"),
])
def test_trajectory_refuses_what_a_float_conversion_would_misread(states, expected):
    raises_exactly(DatasetError, lambda: Trajectory(states, task="Push", robot="Sawyer", source="skill_envs"),
                   expected, "expected real numbers")


def test_trajectory_complex_actions_are_refused():
    raises_exactly(DatasetError, lambda: Trajectory(np.zeros((3, 8)), actions=np.zeros((2, 8)) + 1j, task="Push",
                                                    robot="Sawyer", source="skill_envs"),
                   "Trajectory actions has dtype complex128")
