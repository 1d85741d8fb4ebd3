"""The common currency of every demonstration loader: :class:`Trajectory` and :class:`LoadResult`.

A trajectory is a robot's *skill state* over time (for our robots 8-D: 7 arm joint angles + gripper
opening; 16-D for two-arm Baxter data: left 7, right 7, left gripper, right gripper), the skill-learning
*action* (by default the difference of consecutive skill states, ``actions[t] = s[t+1] - s[t]``, so
``T - 1`` rows; a corpus may instead store the env's own per-step actions, ``T`` rows), optional
ground-truth skill labels and skill-instance (segment) indices (used only for evaluation), and where it
came from.

Every loader returns a :class:`LoadResult`: the trajectories plus a :class:`LoadSummary` that counts
everything it skipped and why. A loader never drops data silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

SOURCES = ("skill_envs", "mime", "mime_processed", "roboturk")
"""Where a trajectory came from: our simulator, MIME raw files, the MIME processed array, Roboturk."""

STATE_DIMS = {"Sawyer": 8, "BaxterLeft": 8, "BaxterRight": 8, "Baxter": 16}
"""Skill-state width per robot name ("Baxter" = both arms of two-arm data)."""


class DatasetError(ValueError):
    """A dataset file or folder is missing, unreadable, or not in the expected layout.

    The message names the file (and line or demo) and says what was expected.
    """


def state_differences(skill_states: np.ndarray) -> np.ndarray:
    """Default skill-learning actions: ``s[t+1] - s[t]``, shape ``(T - 1, D)``."""
    states = np.asarray(skill_states, dtype=np.float64)
    return np.diff(states, axis=0)


def _frozen_array(value: Any, dtype: Any) -> np.ndarray:
    array = np.array(value, dtype=dtype, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One demonstration in skill-state space.

    Attributes:
        skill_states: ``(T, D)`` float64, ``D`` = ``STATE_DIMS[robot]`` (8 for one arm, 16 for "Baxter").
        task: task name (e.g. ``"Push"``, ``"Task_3"``, ``"bins-Bread"``).
        robot: ``"Sawyer"``, ``"BaxterLeft"``, ``"BaxterRight"`` or ``"Baxter"`` (two-arm data).
        source: one of :data:`SOURCES`.
        actions: ``(T - 1, A)`` or ``(T, A)`` float64. ``None`` (the default) means
            :func:`state_differences` of the skill states, i.e. ``T - 1`` rows.
        labels: ``(T,)`` int ground-truth skill label per step, or ``None``.
        meta: a small dict, e.g. ``{"file": ..., "demo": ...}``.
        segments: ``(T,)`` int ground-truth skill-instance index per step (non-decreasing), or ``None``.
            It marks the skill boundaries where two consecutive instances share a label (two pushes in a
            row); with labels, a label change is always a segment change.

    Arrays are copied and made read-only. Equality compares task, robot, source and the arrays, not meta.
    """

    skill_states: np.ndarray
    task: str
    robot: str
    source: str
    actions: np.ndarray | None = None
    labels: np.ndarray | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    segments: np.ndarray | None = None

    def __post_init__(self) -> None:
        named = [str(self.meta[key]) for key in ("file", "demo") if key in self.meta]
        where = f" ({', '.join(named)})" if named else ""
        if self.robot not in STATE_DIMS:
            raise DatasetError(
                f"Trajectory robot {self.robot!r}{where} is unknown; expected one of {sorted(STATE_DIMS)}"
            )
        if self.source not in SOURCES:
            raise DatasetError(f"Trajectory source {self.source!r}{where} is unknown; expected one of {SOURCES}")
        states = _frozen_array(real_array(self.skill_states, f"Trajectory skill_states{where}"), np.float64)
        dim = STATE_DIMS[self.robot]
        if states.ndim != 2 or states.shape[0] < 1 or states.shape[1] != dim:
            raise DatasetError(
                f"Trajectory skill_states{where} has shape {states.shape}; "
                f"expected (T >= 1, {dim}) for robot {self.robot!r}"
            )
        bad = first_non_finite(states)
        if bad is not None:
            raise DatasetError(f"Trajectory skill_states{where} contains NaN or inf values (first "
                               f"{states[bad]} at step {bad[0]}, column {bad[1]}); expected finite skill states")
        steps = states.shape[0]
        actions = state_differences(states) if self.actions is None else self.actions
        actions = _frozen_array(real_array(actions, f"Trajectory actions{where}"), np.float64)
        if actions.ndim != 2 or actions.shape[0] not in (steps - 1, steps):
            raise DatasetError(
                f"Trajectory actions{where} have shape {actions.shape}; expected ({steps - 1} or {steps}, A) "
                f"for {steps} skill states"
            )
        labels = self.labels
        if labels is not None:
            raw = np.asarray(labels)
            if raw.shape != (steps,) or not np.issubdtype(raw.dtype, np.integer):
                raise DatasetError(
                    f"Trajectory labels{where} have shape {raw.shape} and dtype {raw.dtype}; "
                    f"expected ({steps},) integers"
                )
            labels = _frozen_array(raw, np.int64)
        segments = self.segments
        if segments is not None:
            segments = _checked_segments(segments, labels, steps, where)
        object.__setattr__(self, "skill_states", states)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "task", str(self.task))
        object.__setattr__(self, "meta", dict(self.meta))

    def __len__(self) -> int:
        return int(self.skill_states.shape[0])

    @property
    def state_dim(self) -> int:
        return int(self.skill_states.shape[1])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trajectory):
            return NotImplemented
        return (
            (self.task, self.robot, self.source) == (other.task, other.robot, other.source)
            and np.array_equal(self.skill_states, other.skill_states)
            and self.actions.shape == other.actions.shape
            and np.array_equal(self.actions, other.actions)
            and _same_optional(self.labels, other.labels)
            and _same_optional(self.segments, other.segments)
        )

    __hash__ = None  # type: ignore[assignment]


def _same_optional(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _checked_segments(segments: Any, labels: np.ndarray | None, steps: int, where: str) -> np.ndarray:
    """``segments`` as a read-only int64 array, after checking its shape, order and agreement with labels."""
    raw = np.asarray(segments)
    if raw.shape != (steps,) or not np.issubdtype(raw.dtype, np.integer):
        raise DatasetError(
            f"Trajectory segments{where} have shape {raw.shape} and dtype {raw.dtype}; expected ({steps},) integers"
        )
    if np.any(np.diff(raw) < 0):
        step = int(np.flatnonzero(np.diff(raw) < 0)[0]) + 1
        raise DatasetError(f"Trajectory segments{where} decrease at step {step}; expected non-decreasing indices")
    if labels is not None:
        unmarked = np.flatnonzero((np.diff(labels) != 0) & (np.diff(raw) == 0))
        if unmarked.size:
            step = int(unmarked[0]) + 1
            raise DatasetError(
                f"Trajectory segments{where}: the label changes at step {step} but the segment index does not; "
                "expected a new segment at every label change"
            )
    return _frozen_array(raw, np.int64)


def downsample(traj: Trajectory, factor: int) -> Trajectory:
    """Keep every ``factor``-th step (``states[::factor]``, starting at step 0).

    Labels and segments are subsampled the same way; actions are recomputed as the differences of the kept states
    (per-step env actions do not survive subsampling). ``meta["downsample"]`` records the total factor.
    """
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ValueError(f"downsample factor must be an integer >= 1, got {factor!r}")
    if factor == 1:
        return traj
    meta = dict(traj.meta)
    meta["downsample"] = int(meta.get("downsample", 1)) * int(factor)
    return Trajectory(
        skill_states=traj.skill_states[::factor],
        task=traj.task,
        robot=traj.robot,
        source=traj.source,
        labels=None if traj.labels is None else traj.labels[::factor],
        meta=meta,
        segments=None if traj.segments is None else traj.segments[::factor],
    )


@dataclass
class LoadSummary:
    """What a loader read, and everything it left out, with reasons.

    Attributes:
        source: the loader's source name.
        loaded: number of trajectories returned.
        skipped: reason -> number of demos skipped for that reason.
        dropped_lines: lines of text files left out (e.g. MIME joint lines without the full key set).
        notes: reason -> count of adjustments that kept the demo (e.g. a resampled gripper signal).
        examples: reason -> the first few item names (file/demo) skipped or adjusted for that reason.
    """

    source: str
    loaded: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    dropped_lines: int = 0
    notes: dict[str, int] = field(default_factory=dict)
    examples: dict[str, list[str]] = field(default_factory=dict)

    max_examples = 5

    def skip(self, reason: str, item: str) -> None:
        """Count one demo skipped for ``reason`` (``item`` names it)."""
        self.skipped[reason] = self.skipped.get(reason, 0) + 1
        self._example(reason, item)

    def note(self, reason: str, item: str) -> None:
        """Count one adjustment that kept the demo."""
        self.notes[reason] = self.notes.get(reason, 0) + 1
        self._example(reason, item)

    def _example(self, reason: str, item: str) -> None:
        kept = self.examples.setdefault(reason, [])
        if len(kept) < self.max_examples:
            kept.append(item)

    @property
    def total_skipped(self) -> int:
        return sum(self.skipped.values())

    def __str__(self) -> str:
        parts = [f"{self.source}: loaded {self.loaded}"]
        parts += [f"skipped {n} ({reason})" for reason, n in sorted(self.skipped.items())]
        if self.dropped_lines:
            parts.append(f"dropped {self.dropped_lines} lines")
        parts += [f"{reason}: {n}" for reason, n in sorted(self.notes.items())]
        return ", ".join(parts)


@dataclass(frozen=True)
class LoadResult:
    """A loader's answer: the trajectories and the :class:`LoadSummary` of what was left out."""

    trajectories: list[Trajectory]
    summary: LoadSummary

    def __len__(self) -> int:
        return len(self.trajectories)


def handle_malformed(summary: LoadSummary, strict: bool, error: DatasetError, item: str,
                     reason: str = "malformed") -> None:
    """Raise ``error`` when ``strict``; otherwise count ``item`` as skipped for ``reason`` ("malformed", or
    "missing" for a demo the file promises but lacks); the example kept names the item and the error."""
    if strict:
        raise error
    summary.skip(reason, f"{item}: {error}")


def real_array(value: Any, where: str) -> np.ndarray:
    """``value`` as a float64 array, refusing what a plain conversion would silently get wrong.

    Only ints and floats pass. Strings / bytes (``np.asarray(b"1.5", float)`` would parse them), complex
    numbers (the imaginary part would be dropped), booleans, compound (record) and object dtypes raise
    :class:`DatasetError` naming ``where`` and the dtype found.
    """
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:  # e.g. ragged nested lists
        raise DatasetError(f"{where}: not an array of numbers ({exc})") from exc
    if array.dtype.kind not in "iuf":
        raise DatasetError(f"{where} has dtype {describe_dtype(array.dtype)}; expected real numbers (float or int)")
    return array.astype(np.float64, copy=False)


def describe_dtype(dtype: np.dtype) -> str:
    """``dtype`` in words for an error message, e.g. ``"[('a', '<f8'), ('b', '<i4')] (compound)"``."""
    kind = {"S": "bytes", "U": "text", "O": "objects", "c": "complex", "b": "bool", "V": "raw bytes",
            "M": "datetime", "m": "timedelta"}.get(dtype.kind, "")
    if dtype.names:
        kind = "compound"
    return f"{dtype} ({kind})" if kind else str(dtype)


def first_non_finite(array: np.ndarray) -> tuple[int, int] | None:
    """``(step, column)`` of the first NaN / inf in a 2-D array, or ``None``."""
    bad = np.argwhere(~np.isfinite(array))
    return None if bad.size == 0 else (int(bad[0][0]), int(bad[0][1]) if bad.shape[1] > 1 else 0)


def check_loader_args(downsample: Any, tasks: Any, task_type: type, example: str) -> None:
    """Refuse loader arguments that would be silently misread: ``downsample`` must be an int >= 1 (0 is a
    zero slice step, a float a TypeError deep inside); ``tasks`` ``None`` or a list of ``task_type`` (a bare
    string would be read as a list of its characters)."""
    if isinstance(downsample, (bool, np.bool_)) or not isinstance(downsample, (int, np.integer)) or downsample < 1:
        raise ValueError(f"downsample={downsample!r}; expected an integer >= 1 (1 keeps every step)")
    if tasks is None:
        return
    if isinstance(tasks, (str, bytes)) or not hasattr(tasks, "__iter__"):
        raise ValueError(f"tasks={tasks!r}; expected None or a list of task {task_type.__name__}s, e.g. {example}")
    wrong = [t for t in tasks if not isinstance(t, task_type) or isinstance(t, bool)]
    if wrong:
        raise ValueError(f"tasks has {wrong[:3]}, not {task_type.__name__}s; expected e.g. {example}")
