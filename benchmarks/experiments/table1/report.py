"""The ``table1`` and ``table1_ablations`` leaderboard sections and the label-accuracy plot, from the cells.

``skill-bench evaluate`` and the suites' table1 stage write the same sections through :func:`table1_body` and
:func:`ablation_body`; :func:`suite_sections` reads a finished stage's cell files back for the leaderboard.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot backend, so plotting is safe headless

from benchmarks.experiments.table1.cells import read_cells
from benchmarks.experiments.table1.methods import (
    ABLATIONS,
    METHOD_NAMES,
    TARGET_ACCURACY,
    TARGET_MARGIN,
    VARIANTS,
    Table1Settings,
)
from benchmarks.harness.runner import FinishedStage
from benchmarks.harness.sections import commit_label, markdown_table, save_png
from benchmarks.paper import PAPER_TABLE1

METRIC_COLUMNS = (("forward_nll", ".1f", 1.0), ("backward_nll", ".1f", 1.0), ("chamfer_distance", ".2f", 1.0),
                  ("cycle_error", ".2f", 1.0), ("label_accuracy", ".1f", 100.0), ("label_accuracy_50", ".1f", 100.0),
                  ("supervised_z_error", ".2f", 1.0))
"""The metric columns of both tables: (metric, format, scale)."""
METRIC_HEADER = ["L_f (NLL)", "L_b (NLL)", "Chamfer", "cycle err.", "label acc. % (all)", "label acc. % (50)",
                 "sup. z err."]
"""Their headers."""
HEADLINE_METHODS = ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan")
"""The methods whose label accuracy the suite's headline table gives."""


def _mean_std(values: list[float | None], fmt: str, scale: float = 1.0) -> str:
    vals = [v * scale for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return "—"
    if len(vals) == 1:
        return format(vals[0], fmt)
    return f"{format(float(np.mean(vals)), fmt)} ± {format(float(np.std(vals)), fmt)}"


def _row(cells: list[dict], key: str = "metrics") -> list[str]:
    return [_mean_std([c[key].get(name) for c in cells], fmt, scale) for name, fmt, scale in METRIC_COLUMNS]


def _cells(results: dict, pair, method: str, seeds) -> list[dict]:
    return [results[(pair, method, s)] for s in seeds if (pair, method, s) in results]


def _pair_label(pair) -> str:
    return f"{pair[0]}→{pair[1]}"


# ------------------------------------------------------------------------------------------ table 1
def _main_rows(results: dict, pairs, methods, seeds) -> list[list[str]]:
    rows = []
    for pair in pairs:
        for method in methods:
            cells = _cells(results, pair, method, seeds)
            if cells:
                paper = PAPER_TABLE1.get(tuple(pair), {}).get(method)
                paper_text = " / ".join(f"{v:g}" for v in paper) if paper else ""
                rows.append([_pair_label(pair), METHOD_NAMES.get(method, method), *_row(cells), paper_text])
    return rows


def _restart_rows(results: dict, pairs, methods, seeds) -> list[list[str]]:
    """Per density cell: each restart's objective and (reported only) label accuracy, and the one chosen."""
    rows = []
    for pair in pairs:
        for method in [m for m in methods if m == "density" or m in VARIANTS]:
            for c in _cells(results, pair, method, seeds):
                objectives = c["training"]["objectives"]
                accs = [m["label_accuracy"] for m in c.get("restart_metrics", [c["metrics"]])]
                best = c["training"]["best_restart"]
                name = METHOD_NAMES[method].removesuffix(", not in the paper")
                rows.append([_pair_label(pair), name, str(c["seed"]), ", ".join(f"{o:.2f}" for o in objectives),
                             ", ".join(f"{100 * a:.1f}" for a in accs), str(best), f"{100 * accs[best]:.1f}",
                             f"{100 * max(accs):.1f}", f"{100 * float(np.mean(accs)):.1f}"])
    return rows


def _target_checks(results: dict, pairs, seeds) -> list[str]:
    """Per pair and density method run with both adversarial baselines: the target accuracy and margin met?"""
    checks = []
    for pair in pairs:
        for ours_method in ("density", *VARIANTS):
            acc = {m: [c["metrics"]["label_accuracy"] for c in _cells(results, pair, m, seeds)]
                   for m in (ours_method, "domain-adversarial", "cyclegan")}
            if not all(acc.values()):
                continue
            ours = float(np.mean(acc[ours_method]))
            margin = ours - max(float(np.mean(acc["domain-adversarial"])), float(np.mean(acc["cyclegan"])))
            chance = float(np.mean([c["metrics"]["chance_accuracy"] for c in _cells(results, pair, ours_method,
                                                                                      seeds)]))
            checks.append(f"{_pair_label(pair)}: {ours_method} {100 * ours:.1f}% (majority-label chance "
                          f"{100 * chance:.1f}%) ({'meets' if ours >= TARGET_ACCURACY else 'misses'} >= 80%), "
                          f"{100 * margin:+.1f} points over the better adversarial baseline "
                          f"({'meets' if margin >= TARGET_MARGIN else 'misses'} >= 40)")
    return checks


def _provenance(command: str, seeds, settings: Table1Settings, machine: dict, spaces_info: dict) -> str:
    commit = commit_label(machine)
    skills = "; ".join(f"{r}: {v['skills']} skills from {v['trajectories']} demos, model {v['model']}"
                       for r, v in spaces_info.items())
    backward = VARIANTS["density-backward"]
    return (f"Generated by `{command}` on {machine.get('date', '?')}; commit {commit}; "
            f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs. Seeds {list(seeds)}; "
            f"{settings.iterations} iterations, density restarts {settings.restarts} (chosen by each variant's own "
            f"unsupervised objective: L_f + L_b, or L_b alone for density-backward), Adam {settings.learning_rate:g} "
            f"(density-backward: {backward['learning_rate']:g}, {backward['n_kernels']} kernels), kernel std "
            f"{settings.kernel_std:g}, {settings.n_kernels} kernels; state imitation on {settings.imitation_skills} "
            f"skills. Skill spaces: {skills}.")


def table1_body(results: dict, pairs, methods, seeds, command: str, settings: Table1Settings,
                machine: dict, spaces_info: dict) -> str:
    """The ``table1`` section: one row per (pair, method) with the paper's numbers, our targets, the restarts."""
    header = ["pair", "method", *METRIC_HEADER, "paper: L_f / L_b / Chamfer / cycle / acc. % / z err."]
    rows = _main_rows(results, pairs, methods, seeds)
    checks = _target_checks(results, pairs, seeds)
    restart_rows = _restart_rows(results, pairs, methods, seeds)
    return (
        "## Table 1: skill-tuple distribution matching\n\n"
        + _provenance(command, seeds, settings, machine, spaces_info) + "\n\n"
        "Lower is better except label accuracy. L_f / L_b are negative log-likelihoods of our GMMs (32-D "
        "tuples, kernel std above), so their scale differs from the paper's; label accuracy (all): every source "
        "skill takes the label of its nearest target skill; (50): 50 labelled skills per robot, as in the paper. "
        "Mean ± std over seeds; the paper's numbers are in the last column.\n\n"
        + markdown_table(header, rows) + "\n\n"
        + ("Target (this project's): density label accuracy >= 80% on each pair and >= 40 points above "
           "domain-adversarial and CycleGAN.\n\n" + "\n".join(f"- {c}" for c in checks) + "\n\n" if checks else "")
        + ("Density restarts (label accuracy % of each restart; labels are never used for the choice):\n\n"
           + markdown_table(["pair", "method", "seed", "objective per restart", "label acc. % per restart", "chosen",
                             "chosen acc.", "best acc.", "mean acc."], restart_rows) + "\n" if restart_rows else "")
    )


# ---------------------------------------------------------------------------------------- ablations
def _mean(cells: list[dict], key: str, metrics: str = "metrics") -> float:
    return float(np.mean([c[metrics][key] for c in cells]))


def _verdict(method: str, cells: list[dict], full: list[dict]) -> str:
    """Whether an ablation (or identity) reproduces the paper's finding against the full method's restart 0,
    and what the paper expects."""
    def worse(key: str) -> bool:
        return _mean(cells, key) > _mean(full, key, "restart0_metrics")

    worse_acc = _mean(cells, "label_accuracy") < _mean(full, "label_accuracy", "restart0_metrics")
    if method == "density-no-forward":
        return (f"{'yes' if worse_acc and worse('forward_nll') else 'no'}: "
                "expects worse L_f (unrealistic translations) and accuracy")
    if method == "density-no-backward":
        return (f"{'yes' if worse_acc and worse('backward_nll') else 'no'}: "
                "expects worse L_b (target modes uncovered) and accuracy")
    if method == "density-no-sequence":
        return f"{'yes' if worse_acc else 'no'}: expects lower accuracy (context-blind swaps)"
    return (f"{'yes' if worse_acc else 'no'}: identity = unfrozen/shared-space reference, "
            "expects no useful correspondence")


def ablation_body(results: dict, pairs, seeds, command: str) -> str:
    """The ``table1_ablations`` section: each ablation against the full method's restart 0 (same init)."""
    header = ["pair", "variant", *METRIC_HEADER, "paper's finding reproduced?"]
    rows = []
    for pair in pairs:
        full = _cells(results, pair, "density", seeds)
        if not full:
            continue
        name = _pair_label(pair)
        rows.append([name, "full, restart 0 (same init as the ablations)", *_row(full, "restart0_metrics"), ""])
        rows.append([name, "full, chosen restart", *_row(full), ""])
        for method in (*ABLATIONS, "identity"):
            cells = _cells(results, pair, method, seeds)
            if cells:
                rows.append([name, METHOD_NAMES[method], *_row(cells), _verdict(method, cells, full)])
    return ("## Table 1 ablations (appendix A.3)\n\n"
            f"Generated by `{command}`. Seeds {list(seeds)}. Each ablation removes one component and keeps the "
            "rest; it trains with the ablation restarts given (see the raw JSON) from the same seeds, so "
            "'full, restart 0' is its like-for-like reference. The paper gives no numbers for these, only "
            "findings.\n\n" + markdown_table(header, rows) + "\n")


# ------------------------------------------------------------------------------------------- plot
def label_accuracy_plot(results: dict, pairs, methods, seeds, out: Path) -> Path | None:
    """Bar chart: label accuracy per pair and method, mean ± std over seeds, the paper's as markers."""
    if not results:
        return None
    fig = Figure(figsize=(1.6 + 2.2 * len(pairs), 3.4), dpi=100)
    ax = fig.subplots()
    width = 0.8 / max(1, len(methods))
    for j, method in enumerate(methods):
        means, stds, paper = [], [], []
        for pair in pairs:
            values = [c["metrics"]["label_accuracy"] for c in _cells(results, pair, method, seeds)]
            values = [100 * v for v in values if v is not None and math.isfinite(v)]
            means.append(np.mean(values) if values else np.nan)
            stds.append(np.std(values) if values else 0.0)
            ref = PAPER_TABLE1.get(tuple(pair), {}).get(method)
            paper.append(ref[4] if ref else np.nan)
        x = np.arange(len(pairs)) + (j - (len(methods) - 1) / 2) * width
        ax.bar(x, means, width, yerr=stds, label=METHOD_NAMES.get(method, method), capsize=2)
        ax.plot(x, paper, "k_", ms=10, mew=2)
    ax.set_xticks(np.arange(len(pairs)), [_pair_label(p) for p in pairs], fontsize=8)
    ax.set_ylabel("label accuracy % (all skills)")
    ax.set_title("Table 1 label accuracy (bars: ours, mean ± std over seeds; black ticks: paper)", fontsize=8)
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    save_png(fig, out)
    return out


# ------------------------------------------------------------------------------------------ suites
def suite_inputs(done: FinishedStage) -> tuple[dict[str, Any], list[tuple[str, str]], dict[tuple, dict]]:
    """The table1 stage's summary, pairs and ``{(pair, method, seed): cell}`` from its raw files."""
    summary = done.load(done.outputs["summary"])
    pairs = [tuple(p) for p in summary["pairs"]]
    return summary, pairs, read_cells(done.dir, pairs, summary["all_methods"], summary["seeds"])


def suite_sections(done: FinishedStage) -> dict[str, str]:
    """``table1`` (and ``table1_ablations``) of a suite run, through the writers ``skill-bench evaluate`` uses."""
    summary, pairs, results = suite_inputs(done)
    settings = Table1Settings(**summary["settings"])
    body = table1_body(results, pairs, summary["methods"], summary["seeds"], summary["command"], settings,
                       done.machine, summary["skill_spaces"])
    plot = label_accuracy_plot(results, pairs, summary["methods"], summary["seeds"],
                               done.dir / "plots" / "label_accuracy.png")
    if plot is not None:
        body = body.rstrip("\n") + f"\n\n![Table 1 label accuracy]({done.image(plot)})\n"
    sections = {"table1": body}
    if summary.get("ablations"):
        sections["table1_ablations"] = ablation_body(results, pairs, summary["seeds"], summary["command"])
    return sections


def suite_headline_rows(done: FinishedStage) -> list[list[str]]:
    """The suite's headline rows: label accuracy of our density methods and the adversarial baselines."""
    _, pairs, results = suite_inputs(done)
    rows = []
    for pair in pairs:
        for method in HEADLINE_METHODS:
            values = [c["metrics"]["label_accuracy"] for (p, m, _), c in results.items() if p == pair and m == method]
            if values:
                paper = PAPER_TABLE1.get(pair, {}).get(method)
                ours = method.startswith("density")
                values = [100 * v for v in values if v is not None]
                mean = f"{np.mean(values):.1f}%" + (f" ± {np.std(values):.1f}" if len(values) > 1 else "")
                rows.append([f"Table 1 {pair[0]}→{pair[1]} {method} label acc.", mean,
                             (">= 80%" if ours else "") + ("; " if ours and paper else "")
                             + (f"paper {paper[4]}%" if paper else "")])
    return rows
