"""Our own demonstration corpus: robomimic-layout HDF5, written atomically, appendable in chunks.

Layout (``h5py``)::

    /                     attrs: robot, seed, state_min (D,), state_max (D,), format ("skill_envs-robomimic-v1")
    /data                 attrs: total (int), env_args (JSON: {"env_name": ..., "env_kwargs": {...}}),
                                 labels (JSON list of skill-class names, label i = labels[i])
    /data/demo_<i>        attrs: num_samples (= T, the number of skill states), task, source
        states            (T, D)  skill states
        actions           (T - 1 or T, A)
        rewards, dones    (len(actions),)
        labels            (T,) int, only when the trajectory has labels
        segments          (T,) int skill-instance index per state (non-decreasing), only when the
                          trajectory has them (corpora written before it existed have none: they load
                          with ``Trajectory.segments = None``)
        obs/<key>         (T, ...) e.g. obs/observation, the env observation
    /mask/<split>         demo names (bytes), e.g. mask/train, mask/valid

Demos are numbered from 0. ``state_min`` / ``state_max`` are the per-dimension min / max of all demos'
skill states (the min-max normalisation statistics of skill learning).

Every write goes to a temporary file in the same folder and is committed with ``os.replace``, so a write
that fails midway leaves the previous file intact. :class:`CorpusWriter` appends a chunk of demos by
copying the current file to the temporary one, adding the chunk and committing: a collector can write in
chunks and, after an interruption, resume from :func:`existing_demo_count` (each append costs one copy
of the file, fine for corpora of a few thousand demos).
"""

from __future__ import annotations

import json
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import h5py
import numpy as np

from skill_envs.data.trajectory import (
    DatasetError,
    LoadResult,
    LoadSummary,
    Trajectory,
    handle_malformed,
)

FORMAT = "skill_envs-robomimic-v1"


@dataclass(frozen=True)
class CorpusDemo:
    """A trajectory plus what the corpus stores beside it.

    ``rewards`` and ``dones`` default to zeros (``dones[-1] = 1``), one per action; ``attrs`` are scalar
    attributes of the demo's group (e.g. its env id, seed and success).
    """

    trajectory: Trajectory
    obs: Mapping[str, np.ndarray] = field(default_factory=dict)
    rewards: np.ndarray | None = None
    dones: np.ndarray | None = None
    attrs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CorpusInfo:
    """A corpus file's header: what :func:`corpus_info` reads without loading demos."""

    robot: str
    seed: int | None
    total: int
    env_args: dict[str, Any]
    label_names: list[str]
    state_min: np.ndarray | None
    state_max: np.ndarray | None
    splits: list[str]


def _as_demo(item: CorpusDemo | Trajectory) -> CorpusDemo:
    return item if isinstance(item, CorpusDemo) else CorpusDemo(item)


@contextmanager
def _atomic_h5(path: Path, copy_existing: bool) -> Iterator[h5py.File]:
    """Open a temporary copy next to ``path``; replace ``path`` with it only if the block succeeds."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        if copy_existing:
            shutil.copyfile(path, tmp)
        with h5py.File(tmp, "a" if copy_existing else "w") as handle:
            yield handle
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _open_for_reading(path: Path) -> h5py.File:
    if not path.is_file():
        raise DatasetError(f"corpus file {path} does not exist; expected a robomimic-layout HDF5 file")
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(
            f"corpus file {path} is not a readable HDF5 file ({exc}); it may be truncated or corrupt"
        ) from exc
    if "data" not in handle:
        handle.close()
        raise DatasetError(f"corpus file {path} has no 'data' group; expected the robomimic layout")
    return handle


def _write_header(handle: h5py.File, robot: str, env_args: Mapping[str, Any], label_names: Sequence[str],
                  seed: int | None, attrs: Mapping[str, Any] | None) -> None:
    handle.attrs["format"] = FORMAT
    handle.attrs["robot"] = robot
    handle.attrs["seed"] = -1 if seed is None else int(seed)
    for key, value in (attrs or {}).items():
        handle.attrs[key] = value
    data = handle.create_group("data")
    data.attrs["total"] = 0
    data.attrs["env_args"] = json.dumps(dict(env_args))
    data.attrs["labels"] = json.dumps(list(label_names))


def _check_header(handle: h5py.File, path: Path, robot: str, label_names: Sequence[str]) -> None:
    found_robot = str(handle.attrs.get("robot", ""))
    if found_robot != robot:
        raise DatasetError(f"corpus file {path} holds robot {found_robot!r}; cannot append demos of {robot!r}")
    found_labels = json.loads(handle["data"].attrs.get("labels", "[]"))
    if found_labels != list(label_names):
        raise DatasetError(f"corpus file {path} names labels {found_labels}; cannot append with {list(label_names)}")


def _write_demo(data: h5py.Group, index: int, demo: CorpusDemo) -> None:
    traj = demo.trajectory
    steps = len(traj)
    group = data.create_group(f"demo_{index}")
    group.attrs["num_samples"] = steps
    group.attrs["task"] = traj.task
    group.attrs["source"] = traj.source
    for key, value in demo.attrs.items():
        group.attrs[key] = value
    group.create_dataset("states", data=traj.skill_states)
    group.create_dataset("actions", data=traj.actions)
    n_actions = traj.actions.shape[0]
    rewards = np.zeros(n_actions) if demo.rewards is None else np.asarray(demo.rewards, dtype=np.float64)
    if demo.dones is None:
        dones = np.zeros(n_actions, dtype=np.int64)
        dones[-1:] = 1
    else:
        dones = np.asarray(demo.dones, dtype=np.int64)
    for name, values in (("rewards", rewards), ("dones", dones)):
        if values.shape != (n_actions,):
            raise DatasetError(
                f"demo_{index}: {name} has shape {values.shape}; expected ({n_actions},), one per action"
            )
        group.create_dataset(name, data=values)
    if traj.labels is not None:
        group.create_dataset("labels", data=traj.labels)
    if traj.segments is not None:
        group.create_dataset("segments", data=traj.segments.astype(np.int32))
    obs = group.create_group("obs")
    for key, values in demo.obs.items():
        values = np.asarray(values)
        if values.shape[:1] != (steps,):
            raise DatasetError(f"demo_{index}: obs/{key} has shape {values.shape}; expected ({steps}, ...)")
        obs.create_dataset(key, data=values)


def _append_demos(handle: h5py.File, demos: Sequence[CorpusDemo | Trajectory], robot: str) -> int:
    data = handle["data"]
    start = int(data.attrs["total"])
    low = handle.attrs.get("state_min")
    high = handle.attrs.get("state_max")
    for offset, item in enumerate(demos):
        demo = _as_demo(item)
        if demo.trajectory.robot != robot:
            raise DatasetError(
                f"demo {offset} of the chunk is for robot {demo.trajectory.robot!r}; the corpus is {robot!r}"
            )
        _write_demo(data, start + offset, demo)
        states = demo.trajectory.skill_states
        low = states.min(axis=0) if low is None else np.minimum(low, states.min(axis=0))
        high = states.max(axis=0) if high is None else np.maximum(high, states.max(axis=0))
    total = start + len(demos)
    data.attrs["total"] = total
    if low is not None:
        handle.attrs["state_min"] = np.asarray(low, dtype=np.float64)
        handle.attrs["state_max"] = np.asarray(high, dtype=np.float64)
    return total


def _write_masks(handle: h5py.File, masks: Mapping[str, Sequence[str]]) -> None:
    names = set(handle["data"].keys())
    group = handle.require_group("mask")
    for split, demos in masks.items():
        unknown = sorted(set(demos) - names)
        if unknown:
            raise DatasetError(f"mask/{split} names demos not in the corpus: {unknown[:5]}")
        if split in group:
            del group[split]
        group.create_dataset(split, data=np.array([name.encode() for name in demos], dtype="S"))


def write_corpus(
    path: str | os.PathLike,
    demos: Sequence[CorpusDemo | Trajectory],
    *,
    robot: str,
    env_args: Mapping[str, Any],
    label_names: Sequence[str] = (),
    seed: int | None = None,
    masks: Mapping[str, Sequence[str]] | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> Path:
    """Write a fresh corpus of ``demos`` to ``path`` atomically (replacing any file there).

    ``masks`` maps split names (``"train"``, ``"valid"``) to demo names (``"demo_0"``, ...); ``attrs`` are
    extra file attributes. Returns the path.
    """
    path = Path(path)
    with _atomic_h5(path, copy_existing=False) as handle:
        _write_header(handle, robot, env_args, label_names, seed, attrs)
        _append_demos(handle, demos, robot)
        if masks:
            _write_masks(handle, masks)
    return path


def existing_demo_count(path: str | os.PathLike) -> int:
    """Number of demos already committed to the corpus at ``path`` (0 when there is no file)."""
    path = Path(path)
    if not path.exists():
        return 0
    with _open_for_reading(path) as handle:
        data = handle["data"]
        total = int(data.attrs.get("total", -1))
        present = sum(1 for name in data if name.startswith("demo_"))
        if total != present:
            raise DatasetError(f"corpus file {path}: data.attrs['total'] is {total} but it holds {present} demos")
        return total


class CorpusWriter:
    """Append demos to a corpus in chunks; each :meth:`append` is one atomic commit.

    Example::

        writer = CorpusWriter("demos/Sawyer.hdf5", robot="Sawyer", env_args={"env_name": "Push"})
        start = writer.count          # resume: demos already committed
        for chunk in chunks(start):
            writer.append(chunk)
        writer.set_masks({"train": [...], "valid": [...]})
    """

    def __init__(self, path: str | os.PathLike, *, robot: str, env_args: Mapping[str, Any],
                 label_names: Sequence[str] = (), seed: int | None = None,
                 attrs: Mapping[str, Any] | None = None) -> None:
        self.path = Path(path)
        self.robot = robot
        self.env_args = dict(env_args)
        self.label_names = list(label_names)
        self.seed = seed
        self.attrs = dict(attrs or {})
        if self.path.exists():
            with _open_for_reading(self.path) as handle:
                _check_header(handle, self.path, robot, self.label_names)

    @property
    def count(self) -> int:
        """Demos committed so far."""
        return existing_demo_count(self.path)

    def append(self, demos: Sequence[CorpusDemo | Trajectory]) -> int:
        """Commit ``demos`` after the existing ones; returns the new total."""
        exists = self.path.exists()
        with _atomic_h5(self.path, copy_existing=exists) as handle:
            if exists:
                _check_header(handle, self.path, self.robot, self.label_names)
            else:
                _write_header(handle, self.robot, self.env_args, self.label_names, self.seed, self.attrs)
            return _append_demos(handle, demos, self.robot)

    def set_masks(self, masks: Mapping[str, Sequence[str]]) -> None:
        """Write (or overwrite) ``mask/<split>`` lists, atomically."""
        with _atomic_h5(self.path, copy_existing=True) as handle:
            _write_masks(handle, masks)


def corpus_info(path: str | os.PathLike) -> CorpusInfo:
    """Read a corpus file's header (robot, seed, totals, normalisation stats, label names, splits)."""
    path = Path(path)
    with _open_for_reading(path) as handle:
        data = handle["data"]
        seed = int(handle.attrs.get("seed", -1))
        return CorpusInfo(
            robot=str(handle.attrs.get("robot", "")),
            seed=None if seed < 0 else seed,
            total=int(data.attrs.get("total", 0)),
            env_args=json.loads(data.attrs.get("env_args", "{}")),
            label_names=json.loads(data.attrs.get("labels", "[]")),
            state_min=np.array(handle.attrs["state_min"]) if "state_min" in handle.attrs else None,
            state_max=np.array(handle.attrs["state_max"]) if "state_max" in handle.attrs else None,
            splits=sorted(handle["mask"].keys()) if "mask" in handle else [],
        )


def _demo_index(name: str) -> int:
    try:
        return int(name.rsplit("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def _read_demo(group: h5py.Group, path: Path, name: str, robot: str) -> Trajectory:
    for key in ("states", "actions"):
        if key not in group:
            raise DatasetError(f"corpus file {path}, data/{name}: missing dataset '{key}'")
    try:
        return Trajectory(
            skill_states=group["states"][()],
            actions=group["actions"][()],
            labels=group["labels"][()] if "labels" in group else None,
            segments=group["segments"][()] if "segments" in group else None,
            task=str(group.attrs.get("task", "")),
            robot=robot,
            source=str(group.attrs.get("source", "skill_envs")),
            meta={"file": str(path), "demo": name},
        )
    except OSError as exc:
        raise DatasetError(f"corpus file {path}, data/{name}: unreadable data ({exc}); file truncated?") from exc


def read_corpus(path: str | os.PathLike, split: str | None = None, *, strict: bool = True) -> LoadResult:
    """Read a corpus written by :func:`write_corpus` / :class:`CorpusWriter`.

    ``split`` keeps only the demos named in ``mask/<split>`` (the rest are counted as "not_in_split").
    A malformed demo raises :class:`DatasetError` naming the file and demo; with ``strict=False`` it is
    skipped and counted as "malformed" instead.
    """
    path = Path(path)
    summary = LoadSummary(source="skill_envs")
    trajectories: list[Trajectory] = []
    with _open_for_reading(path) as handle:
        robot = str(handle.attrs.get("robot", ""))
        data = handle["data"]
        names = sorted((n for n in data if n.startswith("demo_")), key=_demo_index)
        keep = None
        if split is not None:
            splits = sorted(handle["mask"].keys()) if "mask" in handle else []
            if split not in splits:
                raise DatasetError(f"corpus file {path} has no mask/{split}; available splits: {splits}")
            keep = {n.decode() if isinstance(n, bytes) else str(n) for n in handle["mask"][split][()]}
        for name in names:
            if keep is not None and name not in keep:
                summary.skip("not_in_split", name)
                continue
            try:
                trajectories.append(_read_demo(data[name], path, name, robot))
            except DatasetError as exc:
                handle_malformed(summary, strict, exc, name)
    summary.loaded = len(trajectories)
    return LoadResult(trajectories, summary)
