"""The correspondence plot: a translator's translated source skills among the target skills, in the target's PCA.

Also the figure writer both pictures use (:func:`save_figure`, atomic). Figures are built with matplotlib's
object API (:class:`matplotlib.figure.Figure`, no pyplot backend), so drawing is safe on a headless machine.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from agents.translators.tuples import SkillCorpus
from benchmarks.harness.sections import save_png
from skill_envs.demos import SKILL_LABELS


def save_figure(fig: Figure, path: Path, dpi: int = 110) -> Path:
    """Saves a matplotlib figure as PNG atomically (:func:`skill_envs.common.atomic_path`: a temporary file in
    the same folder, given a new file's mode, then ``os.replace``)."""
    return save_png(fig, path, dpi=dpi)


def pca_basis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``(D,)`` and the first two principal axes ``(2, D)`` of ``points`` (numpy SVD)."""
    mean = points.mean(0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    return mean, vt[:2]


def nearest_index(query: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Index of each query row's nearest reference row (Euclidean, ``torch.cdist``)."""
    q = torch.as_tensor(query, dtype=torch.float32)
    r = torch.as_tensor(reference, dtype=torch.float32)
    return torch.cdist(q, r).argmin(1).numpy()


def label_colour(label: int):
    """The colour of a true label (``tab20``, as in the skill-quality plot)."""
    return matplotlib.colormaps["tab20"](int(label) % 20)


def _legends(ax, source: SkillCorpus, target: SkillCorpus, present: list[int]) -> None:
    """The true-label legend and the marker / line legend, right of the axes."""
    names = list(target.label_names or source.label_names or SKILL_LABELS)
    label_handles = [Line2D([], [], ls="", marker="s", ms=6, color=label_colour(k),
                            label=names[k] if k < len(names) else str(k)) for k in present]
    kind_handles = [
        Line2D([], [], ls="", marker="o", ms=3, color="0.3", label=f"{target.robot} skill"),
        Line2D([], [], ls="", marker="x", ms=5, color="0.3", label=f"translated {source.robot} skill"),
        Line2D([], [], color="0.35", lw=0.8, label="nearest: same label"),
        Line2D([], [], color="tab:red", lw=0.8, label="nearest: other label"),
    ]
    first = ax.legend(handles=label_handles, title="true label", fontsize=7, title_fontsize=8,
                      loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(first)
    ax.legend(handles=kind_handles, fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0))


def correspondence_plot(source: SkillCorpus, target: SkillCorpus, translated: np.ndarray, accuracy: float,
                        title: str, out: Path, seed: int = 0, points: int = 1500, lines: int = 60) -> Path:
    """Writes the skill-space correspondence PNG (see :mod:`benchmarks.reports.translation_figures`) and returns
    its path."""
    z_t, y_t = target.skills(), target.skill_labels()
    y_s = source.skill_labels()
    rng = np.random.default_rng(seed)
    show_t = rng.choice(len(z_t), min(points, len(z_t)), replace=False)
    show_s = rng.choice(len(translated), min(points, len(translated)), replace=False)
    linked = show_s[rng.choice(len(show_s), min(lines, len(show_s)), replace=False)]
    nearest = nearest_index(translated[linked], z_t)  # in the full skill space, like label_accuracy
    mean, axes2 = pca_basis(z_t)
    xy_t, xy_s = (z_t - mean) @ axes2.T, (translated - mean) @ axes2.T

    fig = Figure(figsize=(9.0, 6.2))
    ax = fig.subplots()
    for i, j in zip(linked, nearest):
        same = y_s[i] == y_t[j]
        ax.plot([xy_s[i, 0], xy_t[j, 0]], [xy_s[i, 1], xy_t[j, 1]], lw=0.8, zorder=4,
                color="0.35" if same else "tab:red", alpha=0.8)
    ax.scatter(xy_t[show_t, 0], xy_t[show_t, 1], s=5, c=[label_colour(y) for y in y_t[show_t]], alpha=0.6,
               linewidths=0, zorder=2)
    ax.scatter(xy_s[show_s, 0], xy_s[show_s, 1], s=14, marker="x", c=[label_colour(y) for y in y_s[show_s]],
               linewidths=0.7, alpha=0.85, zorder=3)
    _legends(ax, source, target, sorted(set(np.unique(y_t[show_t])) | set(np.unique(y_s[show_s]))))
    ax.set_title(f"{title}\nlabel accuracy {accuracy:.3f} (all {len(translated)} translated skills); "
                 f"{len(show_t)} + {len(show_s)} points, {len(linked)} links shown", fontsize=9)
    ax.set_xlabel(f"PC 1 of {target.robot} skills")
    ax.set_ylabel(f"PC 2 of {target.robot} skills")
    fig.tight_layout()
    return save_figure(fig, out)
