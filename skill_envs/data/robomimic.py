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
    describe_dtype,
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
    if path.is_dir():
        raise DatasetError(f"corpus file {path} is a folder; expected a robomimic-layout HDF5 file (e.g. "
                           f"{path / 'sawyer.hdf5'})")
    if not path.is_file():
        raise DatasetError(f"corpus file {path} does not exist; expected a robomimic-layout HDF5 file")
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(
            f"corpus file {path} is not a readable HDF5 file ({exc}); it may be truncated or corrupt"
        ) from exc
    try:
        data = handle.get("data")
    except (KeyError, OSError):  # a dangling link
        data = None
    if not isinstance(data, h5py.Group):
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


def _json_attr(group: h5py.Group, key: str, default: str, path: Path) -> Any:
    """A JSON-encoded attribute of ``group``, decoded; a value that is not JSON raises :class:`DatasetError`."""
    raw = group.attrs.get(key, default)
    try:
        return json.loads(raw)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"corpus file {path}: {group.name.lstrip('/') or '/'}.attrs['{key}'] is "
                           f"{str(raw)[:60]!r}, not JSON ({exc})") from exc


def _check_header(handle: h5py.File, path: Path, robot: str, label_names: Sequence[str]) -> None:
    found_robot = str(handle.attrs.get("robot", ""))
    if found_robot != robot:
        raise DatasetError(f"corpus file {path} holds robot {found_robot!r}; cannot append demos of {robot!r}")
    found_labels = _json_attr(handle["data"], "labels", "[]", path)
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
            env_args=_json_attr(data, "env_args", "{}", path),
            label_names=_json_attr(data, "labels", "[]", path),
            state_min=np.array(handle.attrs["state_min"]) if "state_min" in handle.attrs else None,
            state_max=np.array(handle.attrs["state_max"]) if "state_max" in handle.attrs else None,
            splits=sorted(handle["mask"].keys()) if "mask" in handle else [],
        )


def _demo_index(name: str) -> int:
    try:
        return int(name.rsplit("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def _text_attr(group: h5py.Group, key: str, default: str, where: str) -> str:
    value = group.attrs.get(key, default)
    if isinstance(value, bytes):
        try:
            value = value.decode("utf-8")
        except UnicodeDecodeError:
            raise DatasetError(f"{where}: attribute '{key}' is {value[:40]!r}, not UTF-8 text") from None
    if not isinstance(value, str):
        raise DatasetError(f"{where}: attribute '{key}' is {value!r} ({type(value).__name__}); expected a string")
    return value


def _member(parent: h5py.Group, key: str, where: str, kind: type, expected: str):
    """``parent[key]``, checked to open and to be a ``kind`` (``h5py.Dataset`` / ``h5py.Group``)."""
    try:
        item = parent[key]
    except (KeyError, OSError) as exc:
        raise DatasetError(f"{where} cannot be opened ({exc}); a dangling link or a damaged file?") from exc
    if not isinstance(item, kind):
        raise DatasetError(f"{where} is a {type(item).__name__}; expected {expected}")
    return item


def _dataset(group: h5py.Group, key: str, where: str, kinds: str, expected: str) -> np.ndarray | None:
    """``group[key]`` read as an array (``None`` when absent), after checking it is a dataset of ``kinds``."""
    if key not in group:
        return None
    item = _member(group, key, f"{where}/{key}", h5py.Dataset, f"a dataset of {expected}")
    if item.dtype.kind not in kinds:
        raise DatasetError(f"{where}/{key} has dtype {describe_dtype(item.dtype)}; expected {expected}")
    try:
        return item[()]
    except OSError as exc:
        raise DatasetError(f"{where}/{key}: unreadable data ({exc}); file truncated?") from exc


def _read_demo(data: h5py.Group, path: Path, name: str, robot: str) -> Trajectory:
    where = f"corpus file {path}, data/{name}"
    group = _member(data, name, where, h5py.Group, "a group holding 'states' and 'actions'")
    real, integers = "real numbers (float or int)", "integers"
    arrays = {key: _dataset(group, key, where, kinds, expected)
              for key, kinds, expected in (("states", "iuf", real), ("actions", "iuf", real),
                                           ("labels", "iu", integers), ("segments", "iu", integers))}
    for key in ("states", "actions"):
        if arrays[key] is None:
            raise DatasetError(f"{where}: missing dataset '{key}'")
    return Trajectory(
        skill_states=arrays["states"],
        actions=arrays["actions"],
        labels=arrays["labels"],
        segments=arrays["segments"],
        task=_text_attr(group, "task", "", where),
        robot=robot,
        source=_text_attr(group, "source", "skill_envs", where),
        meta={"file": str(path), "demo": name},
    )


def _read_mask(handle: h5py.File, path: Path, split: str, summary: LoadSummary, strict: bool) -> set[str]:
    """The demo names of ``mask/<split>``; an entry that is not UTF-8 text is malformed (raised or counted)."""
    masks = handle.get("mask")
    splits = sorted(masks.keys()) if isinstance(masks, h5py.Group) else []
    if split not in splits:
        raise DatasetError(f"corpus file {path} has no mask/{split}; available splits: {splits}")
    item = masks[split]
    expected = "a 1-D dataset of demo names such as b'demo_0'"
    if not isinstance(item, h5py.Dataset):
        raise DatasetError(f"corpus file {path}: mask/{split} is a {type(item).__name__}; expected {expected}")
    if item.dtype.kind not in "SOU" or item.ndim != 1:
        raise DatasetError(f"corpus file {path}: mask/{split} has dtype {describe_dtype(item.dtype)} and shape "
                           f"{item.shape}; expected {expected}")
    keep = set()
    for index, raw in enumerate(item[()]):
        where = f"mask/{split}[{index}]"
        try:
            if isinstance(raw, bytes):
                raw = raw.decode("utf-8")
            if not isinstance(raw, str):
                raise DatasetError(f"corpus file {path}: {where} is {raw!r}; expected a demo name such as 'demo_0'")
        except UnicodeDecodeError:
            handle_malformed(summary, strict, DatasetError(
                f"corpus file {path}: {where} is {raw[:40]!r}, not UTF-8 text; expected a demo name such as "
                "'demo_0'"), where)
            continue
        keep.add(raw)
    return keep


def _declared_total(data: h5py.Group, path: Path) -> int | None:
    """``data.attrs['total']`` (``None`` when absent), checked to be an integer >= 0."""
    if "total" not in data.attrs:
        return None
    value = data.attrs["total"]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise DatasetError(f"corpus file {path}: data.attrs['total'] is {value!r}; expected the number of demos, "
                           "an integer >= 0")
    return int(value)


def read_corpus(path: str | os.PathLike, split: str | None = None, *, strict: bool = True) -> LoadResult:
    """Read a corpus written by :func:`write_corpus` / :class:`CorpusWriter`.

    ``split`` keeps only the demos named in ``mask/<split>`` (the rest are counted as "not_in_split").
    A malformed demo (a states / actions / labels dataset of the wrong dtype or shape, NaN states, labels
    outside the corpus's label names, ...) raises :class:`DatasetError` naming the file, the demo and the
    field; with ``strict=False`` exactly that demo is skipped and counted as "malformed". A demo the file
    promises but lacks (``data.attrs['total']`` counts it, or the split's mask names it) is "missing" the
    same way. A damaged header (no ``data`` group, a bad ``total``, a mask that is not a list of names)
    raises whatever ``strict``: no demo can be trusted to be the one asked for.
    """
    path = Path(path)
    summary = LoadSummary(source="skill_envs")
    trajectories: list[Trajectory] = []
    with _open_for_reading(path) as handle:
        robot = str(handle.attrs.get("robot", ""))
        data = handle["data"]
        total = _declared_total(data, path)
        present = [n for n in data if n.startswith("demo_")]
        keep = None if split is None else _read_mask(handle, path, split, summary, strict)
        counted = {f"demo_{i}" for i in range(total or 0)}
        for name in sorted(set(present) | counted | (keep or set()), key=lambda n: (_demo_index(n), n)):
            if keep is not None and name not in keep:
                summary.skip("not_in_split", name)
                continue
            if name not in present:
                why = (f"data.attrs['total'] is {total}, so demo_0 ... demo_{total - 1} should exist"
                       if name in counted else f"mask/{split} names it")
                handle_malformed(summary, strict, DatasetError(
                    f"corpus file {path}: data/{name} is missing ({why}); the file was edited or damaged after it "
                    "was written: re-collect it, or pass strict=False to skip the demo"), name, reason="missing")
                continue
            try:
                trajectories.append(_read_demo(data, path, name, robot))
            except DatasetError as exc:
                handle_malformed(summary, strict, exc, name)
    summary.loaded = len(trajectories)
    return LoadResult(trajectories, summary)
