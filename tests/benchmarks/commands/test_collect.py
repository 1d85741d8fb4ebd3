"""Corpus collection: deterministic in its config, resumable, labelled, readable by the corpus loader."""

import h5py
import numpy as np
import pytest

from benchmarks.commands.collect import CollectConfig, collect, robot_tasks
from skill_envs.data import DatasetError, read_corpus
from skill_envs.demos import SKILL_LABELS


def _states(path):
    with h5py.File(path, "r") as handle:
        data = handle["data"]
        return [data[f"demo_{i}/states"][()] for i in range(int(data.attrs["total"]))]


def test_collection_is_resumable_and_independent_of_workers(tmp_path):
    whole = CollectConfig(robot="BaxterLeft", demos=6, out=str(tmp_path / "whole.hdf5"), workers=2, chunk=4)
    summary = collect(whole)
    assert summary["demos"] == 6 and set(summary["success_rate"]) == set(robot_tasks("BaxterLeft")[:6])

    part = CollectConfig(robot="BaxterLeft", demos=4, out=str(tmp_path / "resumed.hdf5"), workers=1, chunk=3)
    collect(part)  # as if interrupted after 4 committed demos
    part.demos = 6
    collect(part)
    a, b = _states(whole.out), _states(part.out)
    assert len(a) == len(b) == 6
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_corpus_content(tmp_path):
    config = CollectConfig(robot="Sawyer", demos=3, out=str(tmp_path / "sawyer.hdf5"), workers=1)
    collect(config)
    result = read_corpus(config.out)
    assert [t.task for t in result.trajectories] == ["Reach", "Push", "Slide"]  # robot_tasks starts with them
    for traj in result.trajectories:
        assert traj.skill_states.shape[1] == 8 and traj.robot == "Sawyer"
        assert traj.labels is not None and set(np.unique(traj.labels)) <= set(range(len(SKILL_LABELS)))
        assert len(np.unique(traj.labels)) >= 2  # a task is a sequence of several skills
        # per-state skill-instance indices: 0, 1, ... with a new one at every label change
        assert traj.segments is not None and traj.segments.shape == traj.labels.shape
        assert traj.segments[0] == 0 and set(np.diff(traj.segments).tolist()) <= {0, 1}
        assert np.all(np.diff(traj.segments)[np.diff(traj.labels) != 0] == 1)
    with h5py.File(config.out, "r") as handle:
        demo = handle["data/demo_1"]
        assert demo.attrs["env_id"] == "SkillEnvs/Push-Sawyer-v0" and demo.attrs["seed"] == 1
        assert demo["obs/observation"].shape == (demo["states"].shape[0], 42)
        assert demo["actions"].shape == (demo["states"].shape[0] - 1, 8)
        assert list(handle["mask/valid"][()]) == [b"demo_0"]
        assert demo["segments"].shape == demo["labels"].shape


def test_chunks_grow_with_the_corpus():
    from benchmarks.commands.collect import chunk_size

    assert [chunk_size(50, n) for n in (0, 50, 200, 400, 1000)] == [50, 50, 50, 100, 250]


def test_resuming_with_another_seed_is_refused(tmp_path):
    config = CollectConfig(robot="Sawyer", demos=1, out=str(tmp_path / "c.hdf5"), workers=1, tasks=("Reach",))
    collect(config)
    config.seed, config.demos = 7, 2
    with pytest.raises(DatasetError, match="seed 0"):
        collect(config)


def test_show_demos_replays_the_corpus_exactly(tmp_path):
    from benchmarks.commands.show_demos import ShowConfig, show

    config = CollectConfig(robot="BaxterRight", demos=1, out=str(tmp_path / "br.hdf5"), workers=1, tasks=("Reach",))
    collect(config)
    paths = show(ShowConfig(robot="BaxterRight", data=config.out, out=str(tmp_path / "show"), demos=1, frames=2,
                            width=64, height=48))  # raises if the replay does not match the stored states
    for path in paths.values():
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="BaxterRight"):
        show(ShowConfig(robot="Sawyer", data=config.out, out=str(tmp_path / "x")))


def test_directed_programs_are_collected_and_replayed(tmp_path):
    from benchmarks.commands.show_demos import ShowConfig, show

    task = robot_tasks("Sawyer")[3]  # the first directed skill program
    config = CollectConfig(robot="Sawyer", demos=1, out=str(tmp_path / "p.hdf5"), workers=1, tasks=(task,))
    collect(config)
    (traj,) = read_corpus(config.out).trajectories
    assert traj.task == task and len(np.unique(traj.labels)) >= 2
    show(ShowConfig(robot="Sawyer", data=config.out, out=str(tmp_path / "show"), demos=1, frames=2,
                    width=48, height=32))  # the replay must reproduce the stored states
