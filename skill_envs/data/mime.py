"""Loaders for the MIME Baxter demonstrations: the raw per-demo text files and the processed array.

Raw layout: ``<root>/Task_<i>/<demo>/joint_angles.txt`` (one Python dict literal per line, joint name ->
angle), ``left_gripper.txt`` and ``right_gripper.txt`` (one number per line, 0-100, scaled to 0-1).

Processing (after the authors' MIME loader):

* keep only joint lines whose key set is the full set (:data:`MIME_JOINT_KEYS`); count the others in
  ``summary.dropped_lines``;
* the full state is 16-D: left arm 7 (:data:`LEFT_ARM_JOINTS`), right arm 7, left gripper, right
  gripper; arms are picked by joint **name**, never by position (the authors' code swaps them in places);
* downsample by 20; a demo is valid when its largest per-step joint change is < 1.0 rad;
* one-handed split: a demo is left-handed when the right arm's largest per-step change is < 0.02 (and
  vice versa); the bimanual tasks 12, 14, 15 are left out. Each one-handed demo gives an 8-D trajectory
  (7 joints + that arm's gripper) for robot ``"BaxterLeft"`` / ``"BaxterRight"``. A demo where neither arm
  moves is, read literally, in both sets and gives both trajectories.

Assumptions about the real files (not verified here; no copy of MIME is reachable):

* the 17 keys are the 14 arm joints plus ``head_nod``, ``head_pan`` and ``torso_t0`` (Baxter's
  ``/robot/joint_states`` names); pass ``expected_keys`` if the real set differs;
* when a gripper file has a different number of lines than the kept joint lines, it is resampled
  linearly over normalised time to the joint length (counted as the note "gripper_resampled");
* task folders ``Task_<i>`` are numbered as in the bimanual list (12, 14, 15).

The processed array ``MIMEDataArray_EEAugmented.npy`` is a pickled object array; see
:func:`load_mime_processed` for why it needs ``trusted=True``.
"""

from __future__ import annotations

import ast
import math
import os
import pickle
import re
from functools import partial
from pathlib import Path
from typing import Callable, Collection, Iterable, Sequence

import numpy as np

from skill_envs.data.trajectory import (
    DatasetError,
    LoadResult,
    LoadSummary,
    Trajectory,
    check_loader_args,
    first_non_finite,
    handle_malformed,
    real_array,
)

ARM_JOINT_SUFFIXES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
LEFT_ARM_JOINTS = tuple(f"left_{j}" for j in ARM_JOINT_SUFFIXES)
RIGHT_ARM_JOINTS = tuple(f"right_{j}" for j in ARM_JOINT_SUFFIXES)
MIME_JOINT_KEYS = frozenset(LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS + ("head_nod", "head_pan", "torso_t0"))
"""Assumed full key set of a ``joint_angles.txt`` line (17 keys); see the module docstring."""

BIMANUAL_TASKS = (12, 14, 15)
DOWNSAMPLE = 20
VALID_MAX_STEP = 1.0
STILL_ARM_MAX_STEP = 0.02

_TASK_FOLDER = re.compile(r"^Task_(\d+)$")


def _text_lines(path: Path):
    """``(line number, text)`` of each line of ``path``, decoded as UTF-8 line by line, so that a byte that is
    not UTF-8 raises :class:`DatasetError` naming the file, the line and the byte."""
    try:
        handle = open(path, "rb")
    except OSError as exc:
        raise DatasetError(f"{path} cannot be read ({exc.strerror or exc})") from exc
    with handle:
        for number, raw in enumerate(handle, start=1):
            try:
                yield number, raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise DatasetError(
                    f"{path}, line {number}: byte {raw[exc.start]:#04x} at column {exc.start + 1} is not UTF-8 "
                    "text; expected a MIME text file (the download or copy may be damaged)"
                ) from None


def read_joint_angles(path: Path, expected_keys: Collection[str] = MIME_JOINT_KEYS) -> tuple[np.ndarray, int]:
    """Parse ``joint_angles.txt`` into ``(T, 14)`` angles (left 7, right 7) and the number of dropped lines.

    Lines whose key set is not ``expected_keys`` are dropped (and counted); blank lines are ignored. A
    line that is not UTF-8 text, not a dict literal of numbers, or holds a NaN / inf angle raises
    :class:`DatasetError` naming the file and line.
    """
    expected = frozenset(expected_keys)
    rows: list[list[float]] = []
    dropped = 0
    for number, line in _text_lines(path):
        if not line.strip():
            continue
        try:
            entry = ast.literal_eval(line.strip())
        except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError) as exc:
            raise DatasetError(
                f"{path}, line {number}: not a Python dict literal ({type(exc).__name__}); "
                f"expected e.g. {{'left_s0': 0.1, ...}}"
            ) from exc
        if not isinstance(entry, dict):
            raise DatasetError(
                f"{path}, line {number}: got a {type(entry).__name__}; expected a dict joint -> angle"
            )
        if frozenset(entry) != expected:
            dropped += 1
            continue
        row = []
        for name in LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS:
            value = entry[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DatasetError(f"{path}, line {number}: joint {name} is {value!r} "
                                   f"({type(value).__name__}); expected a real number (rad)")
            if not math.isfinite(value):
                raise DatasetError(f"{path}, line {number}: joint {name} is {value!r}; expected a finite angle (rad)")
            row.append(float(value))
        rows.append(row)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 14), dropped


def read_gripper(path: Path) -> np.ndarray:
    """Parse a gripper file (one number per line, 0-100) into opening in [0, 1].

    A line that is not UTF-8 text, not a number, or NaN / inf raises :class:`DatasetError` naming the file and line.
    """
    values = []
    for number, line in _text_lines(path):
        if not line.strip():
            continue
        try:
            value = float(line)
        except ValueError as exc:
            raise DatasetError(f"{path}, line {number}: {line.strip()!r} is not a number; expected 0-100") from exc
        if not math.isfinite(value):
            raise DatasetError(f"{path}, line {number}: {line.strip()!r} is not a finite number; expected 0-100")
        values.append(value)
    return np.asarray(values, dtype=np.float64) / 100.0


def _resample(values: np.ndarray, length: int) -> np.ndarray:
    if len(values) == length:
        return values
    return np.interp(np.linspace(0.0, 1.0, length), np.linspace(0.0, 1.0, len(values)), values)


def max_step(states: np.ndarray) -> float:
    """Largest absolute per-step change over all columns (0 for fewer than two steps)."""
    return float(np.abs(np.diff(states, axis=0)).max()) if len(states) > 1 else 0.0


def split_one_handed(full: np.ndarray, still_max_step: float = STILL_ARM_MAX_STEP) -> dict[str, np.ndarray]:
    """One-handed split of a 16-D state sequence: ``{"BaxterLeft": (T, 8), "BaxterRight": (T, 8)}`` subsets.

    A side is returned when the *other* arm's largest per-step change is < ``still_max_step``.
    """
    left, right = full[:, 0:7], full[:, 7:14]
    arms = {}
    if max_step(right) < still_max_step:
        arms["BaxterLeft"] = np.column_stack([left, full[:, 14]])
    if max_step(left) < still_max_step:
        arms["BaxterRight"] = np.column_stack([right, full[:, 15]])
    return arms


def _one_handed_trajectories(full: np.ndarray, task: str, source: str, meta: dict, summary: LoadSummary,
                             item: str, still_max_step: float) -> list[Trajectory]:
    arms = split_one_handed(full, still_max_step)
    if not arms:
        summary.skip("both_arms_move", item)
    return [Trajectory(states, task=task, robot=robot, source=source, meta=dict(meta))
            for robot, states in arms.items()]


def _read_raw_demo(folder: Path, expected_keys, summary: LoadSummary, item: str) -> np.ndarray:
    for name in ("joint_angles.txt", "left_gripper.txt", "right_gripper.txt"):
        if not (folder / name).is_file():
            raise DatasetError(f"{folder / name} does not exist; a MIME demo folder needs joint_angles.txt, "
                               "left_gripper.txt and right_gripper.txt")
    joints, dropped = read_joint_angles(folder / "joint_angles.txt", expected_keys)
    summary.dropped_lines += dropped
    grippers = []
    for side in ("left", "right"):
        gripper = read_gripper(folder / f"{side}_gripper.txt")
        if len(joints) and len(gripper) != len(joints):
            if len(gripper) < 2:
                raise DatasetError(f"{folder / f'{side}_gripper.txt'} has {len(gripper)} values; "
                                   f"expected {len(joints)} (one per kept joint line)")
            summary.note("gripper_resampled", f"{item}/{side}_gripper.txt")
            gripper = _resample(gripper, len(joints))
        grippers.append(gripper[: len(joints)])
    return np.column_stack([joints, grippers[0], grippers[1]]) if len(joints) else np.zeros((0, 16))


def load_mime_raw(
    root: str | os.PathLike,
    *,
    downsample: int = DOWNSAMPLE,
    one_handed: bool = True,
    tasks: Sequence[int] | None = None,
    bimanual_tasks: Sequence[int] = BIMANUAL_TASKS,
    valid_max_step: float = VALID_MAX_STEP,
    still_max_step: float = STILL_ARM_MAX_STEP,
    expected_keys: Collection[str] = MIME_JOINT_KEYS,
    strict: bool = True,
) -> LoadResult:
    """Load raw MIME demos from ``root`` (folders ``Task_<i>/<demo>/``).

    With ``one_handed=True`` (default) returns 8-D ``"BaxterLeft"`` / ``"BaxterRight"`` trajectories of the
    one-handed demos of the non-bimanual tasks; with ``one_handed=False``, 16-D ``"Baxter"`` trajectories of
    every valid demo. ``tasks`` restricts to those task numbers. Skipped demos are counted by reason:
    "bimanual_task", "invalid" (a per-step joint change >= ``valid_max_step``), "both_arms_move",
    "too_short" (fewer than 2 steps after downsampling), "malformed" (only with ``strict=False``;
    otherwise a malformed demo raises :class:`DatasetError`).
    """
    check_loader_args(downsample, tasks, int, "tasks=[1, 3]")
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"MIME root folder {root} does not exist; expected folders Task_<i>/<demo>/")
    task_folders = sorted(
        ((int(m.group(1)), p) for p in root.iterdir() if p.is_dir() and (m := _TASK_FOLDER.match(p.name))),
    )
    if not task_folders:
        raise DatasetError(f"MIME root folder {root} has no Task_<i> folders")
    summary = LoadSummary(source="mime")

    def demos():
        for task_id, task_folder in task_folders:
            if tasks is not None and task_id not in tasks:
                continue
            for demo_folder in sorted(p for p in task_folder.iterdir() if p.is_dir()):
                item = f"{task_folder.name}/{demo_folder.name}"
                if one_handed and task_id in bimanual_tasks:
                    summary.skip("bimanual_task", item)
                    continue
                yield item, partial(_raw_demo, demo_folder, task_id, downsample, one_handed, valid_max_step,
                                    still_max_step, expected_keys, summary, item)

    return _gathered(demos(), summary, strict)


def _raw_demo(demo_folder: Path, task_id: int, downsample: int, one_handed: bool, valid_max_step: float,
              still_max_step: float, expected_keys: Collection[str], summary: LoadSummary,
              item: str) -> list[Trajectory]:
    """The trajectories of one raw demo folder (none when it is skipped and counted)."""
    task = demo_folder.parent.name
    full = _read_raw_demo(demo_folder, expected_keys, summary, item)[::downsample]
    if len(full) < 2:
        summary.skip("too_short", item)
        return []
    if max_step(full[:, :14]) >= valid_max_step:
        summary.skip("invalid", item)
        return []
    meta = {"file": str(demo_folder), "demo": demo_folder.name, "task_id": task_id, "downsample": downsample}
    if one_handed:
        return _one_handed_trajectories(full, task, "mime", meta, summary, item, still_max_step)
    return [Trajectory(full, task=task, robot="Baxter", source="mime", meta=meta)]


def _gathered(demos: Iterable[tuple[str, Callable[[], list[Trajectory]]]], summary: LoadSummary,
              strict: bool) -> LoadResult:
    """Every ``(item, read)`` demo's trajectories; a malformed one raises, or with ``strict=False`` is counted."""
    trajectories: list[Trajectory] = []
    for item, read in demos:
        try:
            trajectories += read()
        except DatasetError as exc:
            handle_malformed(summary, strict, exc, item)
    summary.loaded = len(trajectories)
    return LoadResult(trajectories, summary)


def load_mime_processed(
    path: str | os.PathLike,
    *,
    trusted: bool = False,
    downsample: int = 1,
    one_handed: bool = False,
    bimanual_task_ids: Sequence[int] = (),
    still_max_step: float = STILL_ARM_MAX_STEP,
    strict: bool = True,
) -> LoadResult:
    """Load ``MIMEDataArray_EEAugmented.npy``: an object array of dicts with ``demo`` (T x 16), ``is_valid``,
    ``task_id`` (0-19), ``demonstration_date``, ``endeffector_trajectory``.

    **Security:** the file is a pickle (``np.load(..., allow_pickle=True)``), and unpickling runs
    arbitrary code. Only load a file from a source you trust, and say so by passing ``trusted=True``;
    without it this function refuses.

    Returns 16-D ``"Baxter"`` trajectories (left 7, right 7, left gripper, right gripper, the layout
    documented for the array; its columns carry no names to check). ``downsample`` defaults to 1: the
    array is assumed to hold already processed demos. ``one_handed=True`` applies the one-handed split
    (8-D per-arm trajectories) after leaving out ``bimanual_task_ids`` (numbered like ``task_id``).
    Demos with ``is_valid`` false are counted as "invalid".
    """
    check_loader_args(downsample, None, int, "")
    path = Path(path)
    if not trusted:
        raise DatasetError(
            f"refusing to unpickle {path}: the MIME processed array needs allow_pickle=True, which can run "
            "arbitrary code; pass trusted=True only for a file from a source you trust"
        )
    if not path.is_file():
        raise DatasetError(f"MIME processed array {path} does not exist; expected MIMEDataArray_EEAugmented.npy")
    try:
        array = np.load(path, allow_pickle=True)
    except (OSError, ValueError, EOFError, pickle.UnpicklingError, ImportError, AttributeError) as exc:
        raise DatasetError(f"{path} is not a readable .npy file ({exc}); it may be truncated or corrupt") from exc
    summary = LoadSummary(source="mime_processed")
    if not isinstance(array, np.ndarray):
        raise DatasetError(f"{path} holds a pickled {type(array).__name__}, not a .npy array; expected "
                           "MIMEDataArray_EEAugmented.npy (an object array of dicts)")
    entries = np.asarray(array, dtype=object).reshape(-1)
    items = [f"{path.name}[{index}]" for index in range(len(entries))]
    return _gathered(((item, partial(_processed_entry, path, index, entry, downsample, one_handed, bimanual_task_ids,
                                     still_max_step, summary, item))
                      for index, (item, entry) in enumerate(zip(items, entries))), summary, strict)


_PROCESSED_COLUMNS = [f"{arm} {j}" for arm in ("left", "right") for j in ARM_JOINT_SUFFIXES] + [
    "left gripper", "right gripper"]


def _processed_entry(path: Path, index: int, entry, downsample: int, one_handed: bool,
                     bimanual_task_ids: Sequence[int], still_max_step: float, summary: LoadSummary,
                     item: str) -> list[Trajectory]:
    """The trajectories of entry ``index`` of the processed array (none when it is skipped and counted).

    A malformed entry raises :class:`DatasetError` naming the file, the entry and the field.
    """
    where = f"{path}, entry {index}"
    if not isinstance(entry, dict) or "demo" not in entry:
        raise DatasetError(f"{where}: expected a dict with a 'demo' array, got a {type(entry).__name__}")
    demo = real_array(entry["demo"], f"{where}: 'demo'")
    if demo.ndim != 2 or demo.shape[1] != 16:
        raise DatasetError(f"{where}: 'demo' has shape {demo.shape}; expected (T, 16) "
                           "(left 7, right 7, left gripper, right gripper)")
    bad = first_non_finite(demo)
    if bad is not None:
        raise DatasetError(f"{where}: 'demo' holds {demo[bad]} at step {bad[0]}, column {bad[1]} "
                           f"({_PROCESSED_COLUMNS[bad[1]]}); expected finite joint angles and gripper openings")
    try:
        valid = bool(entry.get("is_valid", True))
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{where}: 'is_valid' is {entry.get('is_valid')!r}; expected True or False") from exc
    raw_task = entry.get("task_id", -1)
    if isinstance(raw_task, (float, np.floating)) and float(raw_task).is_integer():
        raw_task = int(raw_task)
    if isinstance(raw_task, (bool, np.bool_)) or not isinstance(raw_task, (int, np.integer)):
        raise DatasetError(f"{where}: 'task_id' is {raw_task!r} ({type(raw_task).__name__}); expected an integer "
                           "task number (0-19)")
    task_id = int(raw_task)
    if not valid:
        summary.skip("invalid", item)
        return []
    if one_handed and task_id in bimanual_task_ids:
        summary.skip("bimanual_task", item)
        return []
    demo = demo[::downsample]
    if len(demo) < 2:
        summary.skip("too_short", item)
        return []
    meta = {"file": str(path), "demo": str(index), "task_id": task_id,
            "demonstration_date": str(entry.get("demonstration_date", ""))}
    task = f"Task_{task_id}"
    if one_handed:
        return _one_handed_trajectories(demo, task, "mime_processed", meta, summary, item, still_max_step)
    return [Trajectory(demo, task=task, robot="Baxter", source="mime_processed", meta=meta)]
