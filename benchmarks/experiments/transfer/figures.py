"""A cell's learning-curve figure: HRL (from scratch) and Fine-tune (from the translated source) on the target
robot, against the target episodes they trained, with the Zero-shot and Source returns as lines. The GIF of
a cell is :mod:`benchmarks.reports.transfer_gif`'s."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot backend, so plotting is safe headless

from benchmarks.experiments.transfer.config import CellConfig
from skill_envs.common import atomic_path

CURVES = (("hrl", "tab:blue", "HRL (from scratch)"), ("finetune", "tab:red", "Fine-tune (from translated source)"))
"""Method, colour and legend of each learning curve."""


def plot_curves(methods: dict[str, dict], config: CellConfig, translator_label: str, path: Path) -> Path | None:
    """Writes the figure of ``methods`` (a cell's stored results) to ``path`` (atomically); None (and no file)
    when the cell has neither learning curve."""
    if "hrl" not in methods and "finetune" not in methods:
        return None
    c = config
    fig = Figure(figsize=(6, 3.6), dpi=100)
    ax = fig.subplots()
    for name, color, label in CURVES:
        if name not in methods:
            continue
        curve = sorted(methods[name]["curve"], key=lambda p: p["episodes"])
        x = [p["episodes"] for p in curve]
        y = np.array([p["mean_return"] for p in curve])
        sd = np.array([p["std_return"] for p in curve])
        ax.plot(x, y, "o-", color=color, label=label, ms=3)
        ax.fill_between(x, y - sd, y + sd, color=color, alpha=0.15)
    if "zero_shot" in methods:
        ax.axhline(methods["zero_shot"]["mean_return"], color="tab:red", ls=":", lw=1, label="Zero-shot")
    if "source" in methods:
        ax.axhline(methods["source"]["mean_return"], color="gray", ls="--", lw=1, label=f"Source ({c.source})")
    ax.set_xlabel(f"target-robot ({c.target}) training episodes")
    ax.set_ylabel(f"mean return, {c.eval_episodes} eval episodes")
    ax.set_title(f"{c.task}, {c.pair}, seed {c.seed}, translator {translator_label}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path, suffix=".tmp.png") as tmp:  # a temp name the leftover cleaner (harness.locks) knows
        fig.savefig(tmp)
    return path
