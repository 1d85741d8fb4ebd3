"""A robot's skill space on its corpus: every demo encoded by the robot's frozen skill model, fast and cached.

:func:`encode_trajectories` gives the same skills as ``SkillModel.encode`` called demo by demo (segmenter
cuts, then the segment encoder's mean per segment), batched through ``SkillModel.encode_many`` (packed
sequences, so padding never changes a result): 2,000 demos take seconds instead of minutes.

:func:`load_skill_space` adds a cache: the encoded result is written to ``<cache_dir>/<key>.npz``
(atomically), keyed by the model file's SHA-256 and the corpus path, size and mtime, so re-running a
benchmark on the same model and corpus skips the encoding.

The result, :class:`EncodedCorpus`, keeps per skill its ``z``, the step where it starts, and its majority
ground-truth label (metrics only); :meth:`EncodedCorpus.skill_corpus` turns it into the
:class:`~agents.translators.tuples.SkillCorpus` that translator trainers and metrics read.

    space = load_skill_space("data/Sawyer.hdf5", "Sawyer")        # shipped model
    corpus = space.skill_corpus()                                     # labels attached, for metrics
    corpus.without_labels()                                           # what a trainer may see
"""

from __future__ import annotations

import hashlib
import io
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from agents.translators.tuples import SkillCorpus
from skill_envs.common import atomic_write_bytes, file_sha256
from skill_envs.data import read_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.skills.model import SkillModel, load_skill_model, shipped_model_path

CACHE_VERSION = 1
DEFAULT_CACHE_DIR = Path("runs/cache/skill_spaces")


@dataclass(frozen=True)
class EncodedCorpus:
    """A corpus encoded by a skill model: per trajectory its distinct skills and where they start."""

    robot: str
    """Robot of the corpus and model."""
    z: tuple[np.ndarray, ...]
    """Per trajectory ``(n_i, z_dim)`` float32: its distinct skills, in order."""
    starts: tuple[np.ndarray, ...]
    """Per trajectory ``(n_i,)`` int: the step (index into its skill states) where each skill starts."""
    ends: tuple[np.ndarray, ...]
    """Per trajectory ``(n_i,)`` int: the step where each skill ends (exclusive; the next start)."""
    labels: tuple[np.ndarray, ...] | None
    """Per trajectory ``(n_i,)`` int: each skill's majority ground-truth label (metrics only), or None."""
    demos: tuple[str, ...]
    """Per trajectory its demo name in the corpus (``demo_<k>``)."""
    tasks: tuple[str, ...]
    """Per trajectory its task name."""
    seconds: float = 0.0
    """Wall time of the encoding (0 when read from the cache)."""
    cached: bool = False
    """Whether this came from the cache."""

    def __len__(self) -> int:
        return len(self.z)

    @property
    def n_skills(self) -> int:
        return int(sum(len(z) for z in self.z))

    def skill_corpus(self, with_labels: bool = True) -> SkillCorpus:
        """The :class:`SkillCorpus` of this space (trajectories without skills are dropped)."""
        keep = [i for i, z in enumerate(self.z) if len(z)]
        labels = None
        if with_labels and self.labels is not None:
            labels = tuple(self.labels[i] for i in keep)
        return SkillCorpus(self.robot, tuple(self.z[i] for i in keep), labels, tuple(SKILL_LABELS))


def _segment_label(labels: np.ndarray, begin: int, end: int) -> int:
    segment = np.asarray(labels[begin:end], dtype=np.int64)
    return int(np.bincount(segment).argmax())


@torch.no_grad()
def encode_trajectories(model: SkillModel, skill_states: Sequence[np.ndarray],
                        batch_size: int = 64) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(z (n_i, z_dim), starts (n_i,)), ...]``: the distinct skills of each trajectory and their start steps.

    Batched through ``SkillModel.encode_many`` (packed sequences: the same cuts and ``z`` as
    ``model.encode`` one trajectory at a time). Trajectories shorter than 2 states get no skills.
    """
    usable = [i for i, states in enumerate(skill_states) if len(states) >= 2]
    encoded = model.encode_many([skill_states[i] for i in usable], batch_size=batch_size) if usable else []
    out = [(np.zeros((0, model.z_dim), np.float32), np.zeros(0, np.int64)) for _ in skill_states]
    for i, (z, starts) in zip(usable, encoded):
        out[i] = (np.asarray(z[starts], dtype=np.float32), np.asarray(starts, dtype=np.int64))
    return out


def encode_corpus(model: SkillModel, trajectories: Sequence) -> EncodedCorpus:
    """Encodes corpus trajectories (``skill_envs.data.Trajectory``) into an :class:`EncodedCorpus`."""
    started = time.perf_counter()
    encoded = encode_trajectories(model, [t.skill_states for t in trajectories])
    has_labels = all(t.labels is not None for t in trajectories)
    zs, starts, ends, labels = [], [], [], []
    for traj, (z, s) in zip(trajectories, encoded):
        e = np.append(s[1:], len(traj) - 1).astype(np.int64) if len(s) else np.zeros(0, dtype=np.int64)
        zs.append(z)
        starts.append(s.astype(np.int64))
        ends.append(e)
        if has_labels:
            labels.append(np.array([_segment_label(traj.labels, a, b) for a, b in zip(s, e)], dtype=np.int64))
    return EncodedCorpus(
        robot=model.robot,
        z=tuple(zs),
        starts=tuple(starts),
        ends=tuple(ends),
        labels=tuple(labels) if has_labels else None,
        demos=tuple(str(t.meta.get("demo", i)) for i, t in enumerate(trajectories)),
        tasks=tuple(t.task for t in trajectories),
        seconds=time.perf_counter() - started,
    )


# ------------------------------------------------------------------------------------------ cache
def cache_key(model_path: str | os.PathLike, corpus_path: str | os.PathLike, split: str | None,
              max_trajectories: int | None) -> str:
    """Key of an encoded corpus: model file hash, corpus path + size + mtime, split, trajectory cap."""
    corpus = Path(corpus_path).resolve()
    stat = corpus.stat()
    text = "|".join([f"v{CACHE_VERSION}", file_sha256(model_path), str(corpus), str(stat.st_size),
                     str(stat.st_mtime_ns), str(split), str(max_trajectories)])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _flatten(space: EncodedCorpus) -> dict[str, np.ndarray]:
    counts = np.array([len(z) for z in space.z], dtype=np.int64)
    z_dim = space.z[0].shape[1] if space.z else 0
    out = {
        "robot": np.array(space.robot),
        "counts": counts,
        "z": np.concatenate(space.z) if counts.sum() else np.zeros((0, z_dim), np.float32),
        "starts": np.concatenate(space.starts) if counts.sum() else np.zeros(0, np.int64),
        "ends": np.concatenate(space.ends) if counts.sum() else np.zeros(0, np.int64),
        "demos": np.array(space.demos),
        "tasks": np.array(space.tasks),
        "version": np.array(CACHE_VERSION),
    }
    if space.labels is not None:
        out["labels"] = np.concatenate(space.labels) if counts.sum() else np.zeros(0, np.int64)
    return out


def _unflatten(arrays) -> EncodedCorpus:
    bounds = np.cumsum(np.concatenate([[0], arrays["counts"]]))
    split = lambda a: tuple(a[b:e] for b, e in zip(bounds[:-1], bounds[1:]))  # noqa: E731
    return EncodedCorpus(
        robot=str(arrays["robot"]),
        z=split(arrays["z"]),
        starts=split(arrays["starts"]),
        ends=split(arrays["ends"]),
        labels=split(arrays["labels"]) if "labels" in arrays else None,
        demos=tuple(str(d) for d in arrays["demos"]),
        tasks=tuple(str(t) for t in arrays["tasks"]),
        cached=True,
    )


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``arrays`` as an ``.npz`` at ``path``, written atomically (a cache entry is never seen half written)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def resolve_model_path(robot: str, model: str | os.PathLike | None) -> Path:
    """The model file for ``robot``: ``model`` if given, else the shipped one."""
    return Path(model) if model is not None else shipped_model_path(robot)


def load_skill_space(
    corpus_path: str | os.PathLike,
    robot: str,
    model: str | os.PathLike | None = None,
    *,
    split: str | None = None,
    max_trajectories: int | None = None,
    cache_dir: str | os.PathLike | None = DEFAULT_CACHE_DIR,
) -> EncodedCorpus:
    """The encoded skill space of ``robot``'s corpus (cached under ``cache_dir``; ``None``: no cache).

    ``model`` is a skill model file (default: the shipped model of ``robot``); ``split`` a corpus split
    (``train`` / ``valid``; default all demos); ``max_trajectories`` keeps the first that many demos.
    """
    model_path = resolve_model_path(robot, model)
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"{robot}_{cache_key(model_path, corpus_path, split, max_trajectories)}.npz"
        if path.is_file():
            try:
                with np.load(path, allow_pickle=False) as arrays:
                    if int(arrays["version"]) == CACHE_VERSION and str(arrays["robot"]) == robot:
                        return _unflatten(arrays)
            except (OSError, KeyError, ValueError):
                pass  # unreadable cache entry: encode again and overwrite it
    skill_model = load_skill_model(model_path, robot)
    trajectories = read_corpus(corpus_path, split=split).trajectories
    if max_trajectories is not None:
        trajectories = trajectories[:max_trajectories]
    if not trajectories:
        raise ValueError(f"corpus {corpus_path} (split {split!r}) has no demos to encode")
    space = encode_corpus(skill_model, trajectories)
    if path is not None:
        _write_npz(path, _flatten(space))
    return space


def start_states(corpus_path: str | os.PathLike, space: EncodedCorpus, picks: Sequence[tuple[int, int]],
                 split: str | None = None) -> np.ndarray:
    """Skill states ``(len(picks), D)`` where the picked skills ``(trajectory, skill)`` start."""
    wanted = {space.demos[i] for i, _ in picks}
    states = {t.meta["demo"]: t.skill_states for t in read_corpus(corpus_path, split=split).trajectories
              if t.meta.get("demo") in wanted}
    return np.stack([states[space.demos[i]][space.starts[i][k]] for i, k in picks])


__all__ = [
    "DEFAULT_CACHE_DIR",
    "EncodedCorpus",
    "cache_key",
    "encode_corpus",
    "encode_trajectories",
    "load_skill_space",
    "resolve_model_path",
    "start_states",
]
