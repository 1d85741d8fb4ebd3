"""Our robomimic-layout corpus: round trip, chunked appends, splits, atomic writes, bad files."""

import json

import h5py
import numpy as np
import pytest

from dataset_builders import truncate
from skill_envs.data import (
    CorpusDemo,
    CorpusWriter,
    DatasetError,
    Trajectory,
    corpus_info,
    existing_demo_count,
    read_corpus,
    write_corpus,
)
from skill_envs.data import robomimic

LABELS = ["reach", "grasp", "place"]
ENV_ARGS = {"env_name": "SkillEnvs/Push-Sawyer-v0", "env_kwargs": {"max_episode_steps": 50}}


def make_demo(index: int, steps: int = 6, env_actions: bool = False) -> CorpusDemo:
    states = np.linspace(0, 1, steps * 8).reshape(steps, 8) + index
    traj = Trajectory(
        states,
        actions=np.full((steps, 8), 0.1 * index) if env_actions else None,
        labels=np.arange(steps) % 3,
        segments=np.arange(steps),
        task="Push",
        robot="Sawyer",
        source="skill_envs",
    )
    obs = {"observation": np.arange(steps * 4, dtype=np.float64).reshape(steps, 4) + index}
    return CorpusDemo(traj, obs=obs, rewards=-np.arange(len(traj.actions), dtype=np.float64))


def write(path, demos, **kwargs):
    return write_corpus(path, demos, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS, seed=7, **kwargs)


def test_round_trip_returns_equal_trajectories(tmp_path):
    demos = [make_demo(0), make_demo(1, steps=9, env_actions=True), make_demo(2, steps=2)]
    path = write(tmp_path / "corpus.hdf5", demos)
    result = read_corpus(path)
    assert [t for t in result.trajectories] == [d.trajectory for d in demos]
    assert result.summary.loaded == 3 and result.summary.total_skipped == 0
    assert result.trajectories[1].meta == {"file": str(path), "demo": "demo_1"}


def test_file_layout_follows_robomimic_plus_labels_and_stats(tmp_path):
    demos = [make_demo(0), make_demo(3)]
    path = write(tmp_path / "corpus.hdf5", demos)
    with h5py.File(path, "r") as handle:
        data = handle["data"]
        assert data.attrs["total"] == 2
        assert json.loads(data.attrs["env_args"]) == ENV_ARGS
        assert json.loads(data.attrs["labels"]) == LABELS
        assert handle.attrs["robot"] == "Sawyer" and handle.attrs["seed"] == 7
        demo = data["demo_1"]
        assert demo.attrs["num_samples"] == 6
        np.testing.assert_array_equal(demo["obs/observation"][()], demos[1].obs["observation"])
        np.testing.assert_array_equal(demo["rewards"][()], -np.arange(5.0))
        np.testing.assert_array_equal(demo["dones"][()], [0, 0, 0, 0, 1])
        np.testing.assert_array_equal(demo["labels"][()], [0, 1, 2, 0, 1, 2])
        np.testing.assert_array_equal(demo["segments"][()], np.arange(6))
    info = corpus_info(path)
    all_states = np.concatenate([d.trajectory.skill_states for d in demos])
    np.testing.assert_allclose(info.state_min, all_states.min(axis=0))
    np.testing.assert_allclose(info.state_max, all_states.max(axis=0))
    assert (info.robot, info.seed, info.total, info.label_names) == ("Sawyer", 7, 2, LABELS)


def test_writer_appends_chunks_and_resumes(tmp_path):
    path = tmp_path / "corpus.hdf5"
    assert existing_demo_count(path) == 0
    writer = CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS, seed=1)
    assert writer.append([make_demo(0), make_demo(1)]) == 2
    # an interrupted collector reopens the file and continues from the committed count
    resumed = CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS, seed=1)
    assert resumed.count == existing_demo_count(path) == 2
    assert resumed.append([make_demo(i) for i in range(2, 5)]) == 5
    result = read_corpus(path)
    assert result.trajectories == [make_demo(i).trajectory for i in range(5)]
    info = corpus_info(path)
    np.testing.assert_allclose(info.state_min, np.linspace(0, 1, 48).reshape(6, 8).min(axis=0))
    np.testing.assert_allclose(info.state_max, np.linspace(0, 1, 48).reshape(6, 8).max(axis=0) + 4)


def test_writer_refuses_a_corpus_of_another_robot_or_label_set(tmp_path):
    path = write(tmp_path / "corpus.hdf5", [make_demo(0)])
    with pytest.raises(DatasetError, match="holds robot 'Sawyer'"):
        CorpusWriter(path, robot="BaxterLeft", env_args=ENV_ARGS, label_names=LABELS)
    with pytest.raises(DatasetError, match="names labels"):
        CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=["reach"])
    writer = CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS)
    wrong = Trajectory(np.zeros((3, 8)), task="Push", robot="BaxterLeft", source="skill_envs")
    with pytest.raises(DatasetError, match="robot 'BaxterLeft'"):
        writer.append([wrong])
    assert existing_demo_count(path) == 1


def test_splits_select_demos_and_count_the_rest(tmp_path):
    path = write(tmp_path / "corpus.hdf5", [make_demo(i) for i in range(4)],
                 masks={"train": ["demo_0", "demo_2", "demo_3"], "valid": ["demo_1"]})
    train = read_corpus(path, split="train")
    assert [t.meta["demo"] for t in train.trajectories] == ["demo_0", "demo_2", "demo_3"]
    assert train.summary.skipped == {"not_in_split": 1}
    assert len(read_corpus(path, split="valid")) == 1
    with pytest.raises(DatasetError, match=r"no mask/test; available splits: \['train', 'valid'\]"):
        read_corpus(path, split="test")
    writer = CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS)
    writer.set_masks({"valid": ["demo_0"]})
    assert [t.meta["demo"] for t in read_corpus(path, split="valid").trajectories] == ["demo_0"]
    with pytest.raises(DatasetError, match="not in the corpus"):
        writer.set_masks({"valid": ["demo_9"]})


def test_failed_append_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = write(tmp_path / "corpus.hdf5", [make_demo(0)])
    before = path.read_bytes()
    real_write_demo = robomimic._write_demo
    calls = []

    def fail_on_second(data, index, demo):
        calls.append(index)
        if len(calls) == 2:
            raise RuntimeError("killed midway")
        real_write_demo(data, index, demo)

    monkeypatch.setattr(robomimic, "_write_demo", fail_on_second)
    writer = CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS)
    with pytest.raises(RuntimeError, match="killed midway"):
        writer.append([make_demo(1), make_demo(2)])
    assert calls == [1, 2]
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corpus.hdf5"]
    calls.clear()
    with pytest.raises(RuntimeError):
        write(path, [make_demo(5), make_demo(6)])
    assert read_corpus(path).trajectories == [make_demo(0).trajectory]


def test_truncated_file_error_names_the_file(tmp_path):
    path = truncate(write(tmp_path / "corpus.hdf5", [make_demo(0), make_demo(1)]), 0.3)
    with pytest.raises(DatasetError) as info:
        read_corpus(path)
    assert str(path) in str(info.value) and "truncated or corrupt" in str(info.value)


def test_missing_file_and_missing_data_group(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        read_corpus(tmp_path / "nope.hdf5")
    other = tmp_path / "other.hdf5"
    with h5py.File(other, "w") as handle:
        handle.create_group("something")
    with pytest.raises(DatasetError, match="no 'data' group"):
        read_corpus(other)


def test_malformed_demo_raises_or_is_counted(tmp_path):
    path = write(tmp_path / "corpus.hdf5", [make_demo(0), make_demo(1)])
    with h5py.File(path, "a") as handle:
        del handle["data/demo_1/states"]
        handle["data/demo_1"].create_dataset("states", data=np.zeros((6, 7)))
    with pytest.raises(DatasetError) as info:
        read_corpus(path)
    message = str(info.value)
    assert str(path) in message and "demo_1" in message and "expected (T >= 1, 8)" in message
    lenient = read_corpus(path, strict=False)
    assert len(lenient) == 1 and lenient.summary.skipped == {"malformed": 1}


def test_segments_round_trip_where_instances_share_a_label(tmp_path):
    traj = Trajectory(np.zeros((6, 8)), labels=[2, 2, 2, 2, 5, 5], segments=[0, 0, 1, 1, 2, 2], task="Push",
                      robot="Sawyer", source="skill_envs")
    (back,) = read_corpus(write(tmp_path / "corpus.hdf5", [traj])).trajectories
    assert back == traj
    np.testing.assert_array_equal(back.segments, [0, 0, 1, 1, 2, 2])


def test_corpus_written_before_segments_existed_still_loads(tmp_path):
    path = write(tmp_path / "old.hdf5", [make_demo(0), make_demo(1)])
    with h5py.File(path, "a") as handle:  # the older layout: labels, no segments
        for name in ("demo_0", "demo_1"):
            del handle[f"data/{name}/segments"]
    result = read_corpus(path)
    assert len(result) == 2 and result.summary.total_skipped == 0
    assert all(t.segments is None for t in result.trajectories)
    np.testing.assert_array_equal(result.trajectories[1].labels, [0, 1, 2, 0, 1, 2])
    # appending new demos (with segments) to an old corpus keeps both readable
    CorpusWriter(path, robot="Sawyer", env_args=ENV_ARGS, label_names=LABELS).append([make_demo(2)])
    assert [t.segments is None for t in read_corpus(path).trajectories] == [True, True, False]
