"""A cell's learning-curve figure: HRL (from scratch) and Fine-tune (from the translated source) on the target
robot, against the target episodes they trained, with the Zero-shot and Source returns as lines. The GIF of
a cell is :mod:`benchmarks.reports.transfer_gif`'s."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot backend, so plotting is safe headless

from benchmarks.experiments.transfer.config import CellConfig
from benchmarks.harness.sections import save_png

CURVES = (("hrl", "tab:blue", "HRL (from scratch)"), ("finetune", "tab:red", "Fine-tune (from translated source)"))
"""Method, colour and legend of each learning curve."""


def plot_curves(methods: dict[str, dict], config: CellConfig, translator_label: str, path: Path) -> Path | None:
    """Writes the figure of ``methods`` (a cell's stored results) to ``path`` (atomically): success (left, the
    primary metric) and mean return (right) of HRL and Fine-tune against the target episodes, with the
    Zero-shot and Source results as lines; None (and no file) when the cell has neither learning curve."""
    if "hrl" not in methods and "finetune" not in methods:
        return None
    c = config
    fig = Figure(figsize=(10, 3.6), dpi=100)
    success_ax, return_ax = fig.subplots(1, 2)
    curve_seeds = set()
    for name, color, label in CURVES:
        if name not in methods:
            continue
        curve = sorted(methods[name]["curve"], key=lambda p: p["episodes"])
        curve_seeds |= {len(p.get("seeds", ())) for p in curve}
        x = [p["episodes"] for p in curve]
        success_ax.plot(x, [p["success_rate"] for p in curve], "o-", color=color, label=label, ms=3)
        y = np.array([p["mean_return"] for p in curve])
        sd = np.array([p["std_return"] for p in curve])
        return_ax.plot(x, y, "o-", color=color, label=label, ms=3)
        return_ax.fill_between(x, y - sd, y + sd, color=color, alpha=0.15)
    for key, ax in (("success_rate", success_ax), ("mean_return", return_ax)):
        if "zero_shot" in methods:
            ax.axhline(methods["zero_shot"][key], color="tab:red", ls=":", lw=1, label="Zero-shot")
        if "source" in methods:
            ax.axhline(methods["source"][key], color="gray", ls="--", lw=1, label=f"Source ({c.source})")
        ax.set_xlabel(f"target-robot ({c.target}) training episodes")
    points = "/".join(str(n) for n in sorted(curve_seeds - {0})) or str(len(c.curve_seeds))
    success_ax.set_ylabel(f"success (final step; curve {points} eps)")
    success_ax.set_ylim(-0.03, 1.03)
    return_ax.set_ylabel("mean return")
    fig.suptitle(f"{c.task}, {c.pair}, seed {c.seed}, translator {translator_label}; lines: final results on "
                 f"{c.eval_episodes} eval episodes", fontsize=9)
    success_ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)
