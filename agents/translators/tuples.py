"""Skill corpora and skill-tuple spaces (paper section 3.3, Algorithm 1).

A trajectory's skills are its distinct per-segment ``z`` values. Its skill tuples are the consecutive pairs
``(z_i, z_{i+1})``, padded with ``(0, z_1)`` at the start and ``(z_n, 0)`` at the end, so a trajectory of
``n`` skills gives ``n + 1`` tuples. Ground-truth labels travel beside the skills for the metrics only:
the trainers in this package read ``SkillCorpus.robot`` and ``SkillCorpus.sequences``, never ``labels``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

PAD_LABEL = -1


@dataclass(frozen=True)
class SkillTuples:
    """A skill-tuple space: ``tuples`` (N, 2D), which halves are padding, and per-half labels if known."""

    tuples: np.ndarray
    """(N, 2 * z_dim) float: ``(z_i, z_{i+1})`` with zeros for the start / end padding."""
    pad: np.ndarray
    """(N, 2) bool: True where that half of the tuple is padding."""
    trajectory: np.ndarray
    """(N,) int: the index of the trajectory each tuple comes from."""
    labels: np.ndarray | None = None
    """(N, 2) int labels of the two skills (``PAD_LABEL`` at padding), or None."""

    @property
    def z_dim(self) -> int:
        """Skill dimension (half the tuple width)."""
        return self.tuples.shape[1] // 2

    def __len__(self) -> int:
        return len(self.tuples)


def skill_tuples(
    z_sequences: Sequence[np.ndarray], labels: Sequence[np.ndarray] | None = None
) -> SkillTuples:
    """Builds the skill-tuple space of per-trajectory skill sequences (each ``(n_i, D)``, distinct skills).

    ``labels``, if given, is one ``(n_i,)`` int array per trajectory; the result then carries per-tuple
    ``(label_i, label_{i+1})`` pairs. Empty trajectories contribute nothing.
    """
    if labels is not None and len(labels) != len(z_sequences):
        raise ValueError(f"skill_tuples: {len(z_sequences)} z sequences but {len(labels)} label sequences")
    dims = {np.asarray(z).shape[-1] for z in z_sequences if np.asarray(z).size}
    if len(dims) > 1:
        raise ValueError(f"skill_tuples: z sequences have different skill dimensions {sorted(dims)}")
    if not dims:
        raise ValueError("skill_tuples: no skills (all z sequences are empty)")
    (dim,) = dims
    tuples, pads, trajectories, pair_labels = [], [], [], []
    for index, z in enumerate(z_sequences):
        z = np.asarray(z, dtype=np.float64)
        if z.size == 0:
            continue
        if z.ndim != 2 or not np.all(np.isfinite(z)):
            raise ValueError(f"skill_tuples: trajectory {index} must be a finite (n, {dim}) array, got {z.shape}")
        zero = np.zeros((1, dim))
        padded = np.concatenate([zero, z, zero])
        tuples.append(np.concatenate([padded[:-1], padded[1:]], axis=1))
        pad = np.zeros((len(z) + 1, 2), dtype=bool)
        pad[0, 0] = pad[-1, 1] = True
        pads.append(pad)
        trajectories.append(np.full(len(z) + 1, index))
        if labels is not None:
            lab = np.asarray(labels[index], dtype=np.int64)
            if lab.shape != (len(z),):
                raise ValueError(f"skill_tuples: trajectory {index} has {len(z)} skills but labels {lab.shape}")
            padded_lab = np.concatenate([[PAD_LABEL], lab, [PAD_LABEL]])
            pair_labels.append(np.stack([padded_lab[:-1], padded_lab[1:]], axis=1))
    return SkillTuples(
        tuples=np.concatenate(tuples),
        pad=np.concatenate(pads),
        trajectory=np.concatenate(trajectories),
        labels=np.concatenate(pair_labels) if labels is not None else None,
    )


def segment_skills(
    z_per_step: np.ndarray, labels_per_step: np.ndarray | None = None, atol: float = 0.0
) -> tuple[np.ndarray, np.ndarray | None]:
    """Collapses a per-timestep ``z`` sequence (repeating over each segment) to its distinct skills.

    A new skill starts where ``z`` changes by more than ``atol`` (max-abs). Each skill's label is the most
    frequent per-step label of its segment.
    """
    z = np.asarray(z_per_step, dtype=np.float64)
    if z.ndim != 2 or len(z) == 0:
        raise ValueError(f"segment_skills: expected a (T, D) array with T >= 1, got shape {z.shape}")
    change = np.abs(np.diff(z, axis=0)).max(axis=1) > atol
    starts = np.concatenate([[0], np.nonzero(change)[0] + 1])
    skills = z[starts]
    if labels_per_step is None:
        return skills, None
    lab = np.asarray(labels_per_step, dtype=np.int64)
    if lab.shape != (len(z),):
        raise ValueError(f"segment_skills: {len(z)} steps but labels of shape {lab.shape}")
    ends = np.concatenate([starts[1:], [len(z)]])
    majority = [np.bincount(lab[a:b] - lab[a:b].min()).argmax() + lab[a:b].min() for a, b in zip(starts, ends)]
    return skills, np.asarray(majority, dtype=np.int64)


@dataclass(frozen=True)
class SkillCorpus:
    """One robot's encoded corpus: per-trajectory distinct skills, and (for metrics only) their labels."""

    robot: str
    """Robot name, e.g. ``"Sawyer"``."""
    sequences: tuple[np.ndarray, ...]
    """One ``(n_i, z_dim)`` array of distinct per-segment skills per trajectory."""
    labels: tuple[np.ndarray, ...] | None = None
    """One ``(n_i,)`` int array of ground-truth skill labels per trajectory (metrics only), or None."""
    label_names: tuple[str, ...] | None = None
    """Names of the label ids, if known."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "sequences", tuple(np.asarray(z, dtype=np.float64) for z in self.sequences))
        if self.labels is not None:
            object.__setattr__(self, "labels", tuple(np.asarray(lab, dtype=np.int64) for lab in self.labels))
            if len(self.labels) != len(self.sequences):
                raise ValueError(
                    f"SkillCorpus({self.robot}): {len(self.sequences)} sequences but {len(self.labels)} label arrays"
                )
        if not self.sequences:
            raise ValueError(f"SkillCorpus({self.robot}): no trajectories")

    @property
    def z_dim(self) -> int:
        """Skill dimension."""
        return self.sequences[0].shape[1]

    def skills(self) -> np.ndarray:
        """All skills, ``(N, z_dim)``, trajectories concatenated."""
        return np.concatenate(self.sequences)

    def skill_labels(self) -> np.ndarray | None:
        """Labels of :meth:`skills`, ``(N,)``, or None."""
        return None if self.labels is None else np.concatenate(self.labels)

    def tuples(self, with_labels: bool = False) -> SkillTuples:
        """The skill-tuple space (labels attached only when asked for, for metrics)."""
        return skill_tuples(self.sequences, self.labels if with_labels else None)

    def without_labels(self) -> "SkillCorpus":
        """The same corpus with labels removed (what a trainer may see)."""
        return SkillCorpus(self.robot, self.sequences)
