"""Loader for the raw Roboturk Sawyer demonstrations: ``<root>/<task>/demo.hdf5``.

Per demo ``data/demo_<k>/states`` (demos numbered from 1). The 8-D skill state is the 7 Sawyer arm
joints ``states[:, [1, 3, 4, 5, 6, 7, 8]]`` (column 2 is the head pan) plus the gripper opening
``states[:, 10] - states[:, 9]``, min-max scaled per demo to [-1, 1] (a constant gripper becomes 0,
noted as "constant_gripper"). Scaling uses the full-rate demo; then every 20th step is kept. The task
name is the folder name (:data:`ROBOTURK_TASKS`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import h5py
import numpy as np

from skill_envs.data.trajectory import (
    DatasetError,
    LoadResult,
    LoadSummary,
    Trajectory,
    check_loader_args,
    describe_dtype,
    first_non_finite,
    handle_malformed,
)

ROBOTURK_TASKS = ("bins-Bread", "bins-Can", "bins-Cereal", "bins-full", "bins-Milk", "pegs-full",
                  "pegs-RoundNut", "pegs-SquareNut")
SAWYER_JOINT_COLUMNS = (1, 3, 4, 5, 6, 7, 8)
GRIPPER_COLUMNS = (9, 10)
DOWNSAMPLE = 20


def roboturk_skill_states(states: np.ndarray) -> tuple[np.ndarray, bool]:
    """``(T, >= 11)`` raw states -> ``(T, 8)`` skill states; also whether the gripper was constant."""
    joints = states[:, list(SAWYER_JOINT_COLUMNS)]
    gripper = states[:, GRIPPER_COLUMNS[1]] - states[:, GRIPPER_COLUMNS[0]]
    low, high = gripper.min(), gripper.max()
    constant = bool(high - low <= 0.0)
    scaled = np.zeros_like(gripper) if constant else 2.0 * (gripper - low) / (high - low) - 1.0
    return np.column_stack([joints, scaled]), constant


def _demo_number(name: str) -> int:
    try:
        return int(name.rsplit("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def _read_states(data: h5py.Group, path: Path, name: str) -> np.ndarray:
    """``data/<name>/states`` as float64, checked: a group with a numeric 2-D dataset, wide enough, finite
    where the skill state reads it. Anything else raises :class:`DatasetError` naming the file, demo and field."""
    where = f"{path}, data/{name}"
    try:
        group = data[name]
        if not isinstance(group, h5py.Group):
            raise DatasetError(f"{where} is a {type(group).__name__}; expected a group holding 'states'")
        if "states" not in group:
            raise DatasetError(f"{where}: missing dataset 'states'")
        dataset = group["states"]
    except (KeyError, OSError) as exc:
        raise DatasetError(f"{where} cannot be opened ({exc}); a dangling link or a damaged file?") from exc
    if not isinstance(dataset, h5py.Dataset):
        raise DatasetError(f"{where}/states is a {type(dataset).__name__}; expected a (T, >= 11) dataset")
    if dataset.dtype.kind not in "iuf":
        raise DatasetError(f"{where}/states has dtype {describe_dtype(dataset.dtype)}; expected real numbers "
                           "(float or int)")
    try:
        states = np.asarray(dataset[()], dtype=np.float64)
    except OSError as exc:
        raise DatasetError(f"{where}: unreadable 'states' ({exc}); file truncated?") from exc
    if states.ndim != 2 or states.shape[1] <= max(GRIPPER_COLUMNS):
        raise DatasetError(
            f"{where}: 'states' has shape {states.shape}; expected (T, >= 11) with Sawyer "
            f"joints at columns {list(SAWYER_JOINT_COLUMNS)} and gripper fingers at {list(GRIPPER_COLUMNS)}"
        )
    used = list(SAWYER_JOINT_COLUMNS + GRIPPER_COLUMNS)
    bad = first_non_finite(states[:, used])
    if bad is not None:
        step, column = bad[0], used[bad[1]]
        raise DatasetError(f"{where}: 'states' holds {states[step, column]} at step {step}, column {column}; "
                           "expected finite joint angles and finger positions")
    return states


def _load_task_file(path: Path, task: str, downsample: int, summary: LoadSummary, strict: bool) -> list[Trajectory]:
    """The trajectories of one task file. A file that cannot be opened raises; a bad demo inside it is
    raised (``strict``) or skipped and counted on its own, keeping the file's other demos."""
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(f"{path} is not a readable HDF5 file ({exc}); it may be truncated or corrupt") from exc
    trajectories = []
    with handle:
        try:
            data = handle.get("data")
        except (KeyError, OSError):  # a dangling link
            data = None
        if not isinstance(data, h5py.Group):
            raise DatasetError(f"{path} has no 'data' group; expected data/demo_<k>/states")
        names = sorted((n for n in data if n.startswith("demo_")), key=lambda n: (_demo_number(n), n))
        for name in names:
            item = f"{task}/{name}"
            try:
                states = _read_states(data, path, name)
            except DatasetError as exc:
                handle_malformed(summary, strict, exc, item)
                continue
            if len(states) == 0:
                summary.skip("too_short", item)
                continue
            skill, constant = roboturk_skill_states(states)
            skill = skill[::downsample]
            if len(skill) < 2:
                summary.skip("too_short", item)
                continue
            if constant:
                summary.note("constant_gripper", item)
            meta = {"file": str(path), "demo": name, "downsample": downsample}
            trajectories.append(Trajectory(skill, task=task, robot="Sawyer", source="roboturk", meta=meta))
    return trajectories


def load_roboturk(
    root: str | os.PathLike,
    *,
    tasks: Sequence[str] | None = None,
    downsample: int = DOWNSAMPLE,
    strict: bool = True,
) -> LoadResult:
    """Load Roboturk demos from ``root``.

    ``tasks=None`` reads every subfolder that holds a ``demo.hdf5`` (subfolders without one are counted
    as "no_demo_file"); naming ``tasks`` explicitly makes a missing one an error. Skipped demos are
    counted by reason: "too_short" (fewer than 2 steps after downsampling), "malformed" (only with
    ``strict=False``; otherwise a malformed demo or file raises :class:`DatasetError`).
    """
    check_loader_args(downsample, tasks, str, "tasks=['bins-Bread']")
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"Roboturk root folder {root} does not exist; expected <root>/<task>/demo.hdf5 "
                           f"for tasks such as {', '.join(ROBOTURK_TASKS[:3])}")
    summary = LoadSummary(source="roboturk")
    if tasks is None:
        folders = sorted(p for p in root.iterdir() if p.is_dir())
        for folder in folders:
            if not (folder / "demo.hdf5").is_file():
                summary.skip("no_demo_file", folder.name)
        folders = [f for f in folders if (f / "demo.hdf5").is_file()]
    else:
        folders = [root / task for task in tasks]
        for folder in folders:
            if not (folder / "demo.hdf5").is_file():
                raise DatasetError(f"{folder / 'demo.hdf5'} does not exist; expected one demo.hdf5 per task folder")
    trajectories: list[Trajectory] = []
    for folder in folders:
        try:
            trajectories += _load_task_file(folder / "demo.hdf5", folder.name, downsample, summary, strict)
        except DatasetError as exc:
            handle_malformed(summary, strict, exc, folder.name)
    summary.loaded = len(trajectories)
    return LoadResult(trajectories, summary)
