"""Synthetic skill corpora with a known correspondence, for tests and for checking trainers.

Both robots execute the same directed "skill programs" (label sequences such as reach -> grasp -> lift ->
place -> return). A skill with label ``c`` is ``center_c + cluster_std * noise`` in the target space; the
source corpus is drawn independently (different trajectories, different samples: unpaired) from the same
process and then mapped into its own space by a fixed map ``z_S = scale * z @ R + b`` (``R`` a random
rotation; ``map_kind="affine"`` uses a random well-conditioned matrix instead). The ideal translator is the
inverse map, which :func:`synthetic_pair` returns for reference.

``center_layout="simplex"`` puts the cluster centres at equal distances, so a map that swaps two equally
frequent labels (reach and return: once per trajectory each) matches the single-skill distributions exactly:
only the order of skills (tuples, start / end padding) tells them apart. This is the case the paper's
"without sequence information" ablation is about.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from agents.translators.tuples import SkillCorpus

LABEL_NAMES = ("reach", "grasp", "lift", "place", "push", "return")
PROGRAMS = (
    (0, 1, 2, 3, 5),  # pick and place
    (0, 4, 5),  # push
    (0, 1, 2, 5),  # pick up and return
    (0, 4, 4, 5),  # two pushes
)
PROGRAM_WEIGHTS = (0.4, 0.3, 0.2, 0.1)


@dataclass(frozen=True)
class SyntheticPair:
    """Source and target corpora with a known map between them."""

    source: SkillCorpus
    """Source corpus (labels attached, for metrics)."""
    target: SkillCorpus
    """Target corpus (labels attached, for metrics)."""
    source_to_target: Callable[[np.ndarray], np.ndarray]
    """The ideal translator (inverse of the map that made the source space)."""
    centers: np.ndarray
    """(n_labels, z_dim) cluster centres in the target space."""


def _corpus(
    robot: str, rng: np.random.Generator, n_trajectories: int, centers: np.ndarray, cluster_std: float
) -> SkillCorpus:
    programs = rng.choice(len(PROGRAMS), size=n_trajectories, p=PROGRAM_WEIGHTS)
    labels = [np.asarray(PROGRAMS[p], dtype=np.int64) for p in programs]
    sequences = [centers[lab] + cluster_std * rng.standard_normal((len(lab), centers.shape[1])) for lab in labels]
    return SkillCorpus(robot, tuple(sequences), tuple(labels), LABEL_NAMES)


def synthetic_pair(
    n_trajectories: int = 300,
    z_dim: int = 16,
    cluster_std: float = 0.15,
    center_scale: float = 1.0,
    map_kind: str = "rotation",
    map_scale: float = 1.0,
    center_layout: str = "random",
    seed: int = 0,
    source_robot: str = "SourceBot",
    target_robot: str = "TargetBot",
) -> SyntheticPair:
    """Builds an unpaired source/target pair of labelled skill corpora (see the module docstring)."""
    if map_kind not in ("rotation", "affine"):
        raise ValueError(f"map_kind must be rotation or affine, got {map_kind!r}")
    if center_layout not in ("random", "simplex"):
        raise ValueError(f"center_layout must be random or simplex, got {center_layout!r}")
    rng = np.random.default_rng(seed)
    centers = center_scale * rng.standard_normal((len(LABEL_NAMES), z_dim))
    if center_layout == "simplex":  # equidistant centres: any label permutation is an isometry of the skill set
        basis, _ = np.linalg.qr(rng.standard_normal((z_dim, len(LABEL_NAMES))))
        centers = center_scale * 2.0 * basis.T
    q, r = np.linalg.qr(rng.standard_normal((z_dim, z_dim)))
    matrix = q * np.sign(np.diag(r))
    if map_kind == "affine":
        u, _, vt = np.linalg.svd(rng.standard_normal((z_dim, z_dim)))
        matrix = u @ np.diag(rng.uniform(0.6, 1.4, z_dim)) @ vt
    matrix = map_scale * matrix
    offset = 0.5 * rng.standard_normal(z_dim)
    target = _corpus(target_robot, np.random.default_rng(seed + 1), n_trajectories, centers, cluster_std)
    raw = _corpus(source_robot, np.random.default_rng(seed + 2), n_trajectories, centers, cluster_std)
    source = SkillCorpus(source_robot, tuple(z @ matrix + offset for z in raw.sequences), raw.labels, LABEL_NAMES)
    inverse = np.linalg.inv(matrix)

    def source_to_target(z: np.ndarray) -> np.ndarray:
        return (np.asarray(z) - offset) @ inverse

    return SyntheticPair(source, target, source_to_target, centers)
