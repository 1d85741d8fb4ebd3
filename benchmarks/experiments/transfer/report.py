"""The ``table2_returns`` leaderboard section (Table 2 by shaped returns; Table 2 by success is
:mod:`benchmarks.experiments.effect_transfer`'s ``table2``), built from the raw ``results.json`` of every cell under an output
folder, one row per (translator, pair, task):

1. **success** (the primary table): final-step ``is_success`` on the fixed evaluation seeds, the mean over
   training seeds with a 95% bootstrap interval (:func:`benchmarks.harness.stats.success_summary`), the
   zero-shot retention (zero-shot success / source success) and the summary counts against the targets of
   :data:`RETENTION_TARGETS`, :data:`ZERO_SHOT_TARGET` and :data:`FINETUNE_TARGET`; the opt-in SAC + HER baselines
   (:data:`BASELINE_COLUMNS`) get a column each, and fine-tune ≥ both baselines at the HRL budget (HRL and
   SAC + HER) a count, only when some cell ran them;
2. **returns** beside it: mean ± std over seeds, the paper's numbers beside ours, and the return checks
   (zero-shot ≥ HRL, fine-tune ≥ zero-shot, both at the fine-tune budget)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks.experiments.transfer.config import ALL_METHODS, BASELINES, METHODS, PAIRS
from benchmarks.harness.runner import FinishedStage
from benchmarks.harness.sections import commit_label, markdown_table, shown_path, write_section
from benchmarks.harness.stats import success_summary
from benchmarks.paper import PAPER_TABLE2
from skill_envs.common import atomic_copy

TABLE2_TITLE = "Task-strategy transfer (Table 2) by shaped returns, PPO source strategies"
"""Heading of the ``table2_returns`` section."""
TASK_ORDER = ("Reach", "Push", "Slide")
"""Row order of the tasks within a pair."""
SUCCESS_HEADER = ["pair", "task", "translator", "seeds × eval episodes", "Source", "HRL", "Zero-shot",
                  "Zero-shot (open loop)", "Fine-tune", "retention ZS / Source", "ZS ≥ HRL", "FT ≥ HRL"]
"""Columns of the success table (success % with its 95% interval); :data:`BASELINE_COLUMNS` go after HRL and
:data:`BOTH_BASELINES_COLUMN` last when some cell ran them."""
BASELINE_COLUMNS = {"sac_her": "SAC+HER", "sac_her_joint": "SAC+HER (joint space)"}
"""Success-table column of each opt-in baseline (:data:`~benchmarks.experiments.transfer.config.BASELINES`)."""
BOTH_BASELINES_COLUMN = "FT ≥ HRL & SAC+HER"
"""Success-table column of the check fine-tune ≥ both baselines at the HRL budget (shown with ``sac_her``)."""
RETENTION_TARGETS = {"BaxterRight->BaxterLeft": 0.8, "BaxterLeft->Sawyer": 0.6, "BaxterRight->Sawyer": 0.6}
"""Zero-shot success retained (zero-shot / source success) that a translator should reach, per pair."""
ZERO_SHOT_TARGET = 7
"""Cells (of the paper's 9) where zero-shot success should be at least the HRL baseline's."""
FINETUNE_TARGET = 9
"""Cells (of 9) where fine-tuning (50 episodes) should be at least the HRL baseline (500 episodes), and at least
both baselines of that budget (HRL and SAC + HER)."""
BASELINE_TRANSLATORS = ("domain-adversarial", "cyclegan", "state-imitation")
"""The learned baseline translators whose retention ours should at least double."""
HEADER = ["pair", "task", "translator", "seeds", "Source", "HRL", "HRL at the fine-tune budget", "Zero-shot",
          "Zero-shot (open loop)", "Fine-tune", "success HRL / ZS / FT", "episodes to HRL final (HRL / FT)",
          "ZS ≥ HRL", "FT ≥ ZS", "paper S / HRL / ZS / FT"]
"""Columns of Table 2."""
Group = tuple[str, str, str]
"""(translator label, pair, task): the cells of one row."""


def load_cells(out_dir: str | Path) -> list[dict]:
    """Every cell's ``results.json`` under ``out_dir/cells``."""
    return [json.loads(p.read_text()) for p in sorted(Path(out_dir).glob("cells/*/*/*/*/results.json"))]


def _mean_std(values: list[float]) -> str:
    if not values:
        return "–"
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}"


def copy_figures(groups: dict[Group, list[dict]], figures: str | Path) -> list[str]:
    """Copies each (translator, pair, task)'s lowest-seed learning curves and GIF into ``figures`` (atomically,
    as ``<S>-to-<T>_<Task>[_<translator>]_curves.png`` / ``.gif``); Markdown link lines for the section."""
    lines = []
    figures = Path(figures)
    figures.mkdir(parents=True, exist_ok=True)
    for (tr, pair, task), runs in groups.items():
        first = min(runs, key=lambda r: r["cell"]["seed"])
        stem = f"{first['cell']['source']}-to-{first['cell']['target']}_{task}" + ("" if tr == "density" else f"_{tr}")
        links = []
        for key, suffix, what in (("curves_png", "_curves.png", "learning curves"),
                                  ("gif", ".gif", "GIF: source strategy beside its zero-shot translation")):
            src = first.get(key)
            if src and Path(src).is_file():
                dest = atomic_copy(src, figures / f"{stem}{suffix}")
                links.append(f"[{what}]({dest.as_posix()})")
        if links:
            where = f"{pair.replace('->', '→')} {task} ({tr}, seed {first['cell']['seed']})"
            lines.append(f"- {where}: " + ", ".join(links))
    return lines


@dataclass
class _Checks:
    """One translator's rows of Table 2: pass / fail of each summary check, and the zero-shot means."""

    zs: list[bool] = field(default_factory=list)
    """Zero-shot ≥ HRL, per row."""
    ft: list[bool] = field(default_factory=list)
    """Fine-tune ≥ zero-shot, per row."""
    same: list[bool] = field(default_factory=list)
    """Fine-tune ≥ HRL at the fine-tune budget, per row."""
    zs_same: list[bool] = field(default_factory=list)
    """Zero-shot ≥ HRL at the fine-tune budget, per row."""
    zero_shot: list[float] = field(default_factory=list)
    """Mean zero-shot return of each row."""


def _order(key: Group) -> tuple:
    """Rows by translator, then the paper's pair order, then task order."""
    pair_order = {p: i for i, p in enumerate(PAIRS)}
    task_order = {t: i for i, t in enumerate(TASK_ORDER)}
    return key[0], pair_order.get(key[1], 9), key[1], task_order.get(key[2], 9)


def _budget(cfg: dict) -> tuple:
    """(source, HRL, fine-tune, value-warm-up, eval) episodes of a cell's stored config."""
    return (cfg["source_episodes"], cfg["hrl_episodes"], cfg["finetune_episodes"],
            cfg.get("finetune_value_warmup", 0) and cfg["finetune_value_warmup"] * cfg["episodes_per_update"],
            cfg["eval_episodes"])


def _curve_values(runs: list[dict], method: str, episodes: int) -> list[float]:
    """The mean returns of ``method``'s learning-curve points at ``episodes``, one per cell that has one."""
    return [p["mean_return"] for r in runs if method in r["methods"]
            for p in r["methods"][method].get("curve", []) if p["episodes"] == episodes]


def _row(key: Group, runs: list[dict], ok: _Checks) -> list[str]:
    """The Table 2 row of one group's cells (sorted by seed); adds its checks to ``ok``."""
    tr, pair, task = key
    values = {m: [r["methods"][m]["mean_return"] for r in runs if m in r["methods"]] for m in METHODS}
    success = {m: [r["methods"][m]["success_rate"] for r in runs if m in r["methods"]] for m in METHODS}
    reach = [r.get("episodes_to_reach_hrl_final", {}) for r in runs]
    means = {m: float(np.mean(v)) if v else None for m, v in values.items()}
    if means["zero_shot"] is not None:
        ok.zero_shot.append(means["zero_shot"])
    budget = runs[0]["config"]["finetune_episodes"]
    hrl_same = _curve_values(runs, "hrl", budget)
    # compared on the learning curves' own evaluation seeds: fine-tune's curve at its budget and at 0 episodes
    # (the zero-shot policy); the final numbers when a cell has no curve
    for method, passed, at in (("finetune", ok.same, budget), ("zero_shot", ok.zs_same, 0)):
        mine = _curve_values(runs, "finetune", at) or ([means[method]] if means[method] is not None else [])
        if hrl_same and mine and means[method] is not None:  # a cell run without the method is not counted
            passed.append(float(np.mean(mine)) >= float(np.mean(hrl_same)))
    check_zs = check_ft = "–"
    if means["zero_shot"] is not None and means["hrl"] is not None:
        ok.zs.append(means["zero_shot"] >= means["hrl"])
        check_zs = "✓" if ok.zs[-1] else "✗"
    if means["finetune"] is not None and means["zero_shot"] is not None:
        ok.ft.append(means["finetune"] >= means["zero_shot"])
        check_ft = "✓" if ok.ft[-1] else "✗"
    paper = PAPER_TABLE2.get((pair, task))
    paper_text = " / ".join(f"{paper[m]:.1f}" for m in ("source", "hrl", "zero_shot", "finetune")) if paper else "–"
    ft_reach = [x.get("finetune") for x in reach if "finetune" in x]
    hrl_reach = [x.get("hrl") for x in reach if "hrl" in x]
    return [
        pair, task, tr, str(len(runs)),
        _mean_std(values["source"]), _mean_std(values["hrl"]), _mean_std(hrl_same), _mean_std(values["zero_shot"]),
        _mean_std(values["zero_shot_open_loop"]), _mean_std(values["finetune"]),
        " / ".join(f"{np.mean(success[m]):.0%}" if success[m] else "–" for m in ("hrl", "zero_shot", "finetune")),
        _reach_text(hrl_reach, runs[0]["config"]["hrl_episodes"]) + " / "
        + _reach_text(ft_reach, runs[0]["config"]["finetune_episodes"]),
        check_zs, check_ft, paper_text,
    ]


def method_success(runs: list[dict], method: str) -> dict | None:
    """:func:`~benchmarks.harness.stats.success_summary` of ``method`` over a row's cells (one per training
    seed); ``None`` when no cell ran it."""
    per_seed = [r["methods"][method]["successes"] for r in runs if method in r["methods"]]
    return success_summary(per_seed) if per_seed else None


def _pct_interval(stats: dict | None) -> str:
    return "–" if stats is None else f"{stats['mean']:.0%} [{stats['low']:.0%}, {stats['high']:.0%}]"


def retention(stats: dict[str, dict | None]) -> float | None:
    """Zero-shot success / source success (``None`` when either is missing or the source never succeeds)."""
    source, zero_shot = stats.get("source"), stats.get("zero_shot")
    if source is None or zero_shot is None or source["mean"] <= 0:
        return None
    return zero_shot["mean"] / source["mean"]


@dataclass
class _SuccessChecks:
    """One translator's rows of the success table: each row's retention and its checks."""

    retention: dict[tuple[str, str], float | None] = field(default_factory=dict)
    """(pair, task) -> retention."""
    retention_ok: list[bool] = field(default_factory=list)
    """Retention ≥ the pair's target, per row with a retention."""
    zs: list[bool] = field(default_factory=list)
    """Zero-shot success ≥ HRL success, per row."""
    ft: list[bool] = field(default_factory=list)
    """Fine-tune success ≥ HRL success, per row."""
    ft_both: list[bool] = field(default_factory=list)
    """Fine-tune success ≥ both HRL's and SAC + HER's (the baselines at the HRL budget), per row."""
    hrl_budgets: set[int] = field(default_factory=set)
    """The HRL budgets (episodes) of the rows."""
    ran: set[str] = field(default_factory=set)
    """The methods some row ran."""


def _mark(passed: bool | None) -> str:
    return "–" if passed is None else ("✓" if passed else "✗")


def finetune_beats_both(stats: dict[str, dict | None]) -> bool | None:
    """Fine-tune success ≥ both baselines at the HRL budget (HRL and SAC + HER); ``None`` (not counted) when a
    row lacks one of the three or all three are at 0% (nothing solved)."""
    rates = [stats.get(m) for m in ("finetune", "hrl", "sac_her")]
    if any(r is None for r in rates) or not max(r["mean"] for r in rates):
        return None
    finetune, hrl, sac_her = (r["mean"] for r in rates)
    return finetune >= hrl and finetune >= sac_her


def _success_row(key: Group, runs: list[dict], ok: _SuccessChecks, baselines: tuple[str, ...] = ()) -> list[str]:
    """The success-table row of one group's cells, with a column per ``baselines`` (and the fine-tune ≥ both
    check with ``sac_her``); adds its checks to ``ok``."""
    tr, pair, task = key
    stats = {m: method_success(runs, m) for m in ALL_METHODS}
    ok.ran |= {m for m, v in stats.items() if v is not None}
    ok.hrl_budgets |= {r["config"]["hrl_episodes"] for r in runs}
    kept = retention(stats)
    ok.retention[(pair, task)] = kept
    if kept is not None and pair in RETENTION_TARGETS:
        ok.retention_ok.append(kept >= RETENTION_TARGETS[pair])
    checks = {}
    for name, method, passed in (("zs", "zero_shot", ok.zs), ("ft", "finetune", ok.ft)):
        checks[name] = None
        if stats[method] is not None and stats["hrl"] is not None and max(stats[method]["mean"], stats["hrl"]["mean"]):
            checks[name] = stats[method]["mean"] >= stats["hrl"]["mean"]  # both at 0%: nothing solved, not counted
            passed.append(checks[name])
    both = finetune_beats_both(stats)
    if both is not None:
        ok.ft_both.append(both)
    episodes = {len(r["methods"][m]["successes"]) for r in runs for m in ALL_METHODS if m in r["methods"]}
    target = RETENTION_TARGETS.get(pair)
    columns = [m for m in ALL_METHODS if m in METHODS or m in baselines]
    return [pair, task, tr, f"{len(runs)} × {'/'.join(map(str, sorted(episodes)))}",
            *(_pct_interval(stats[m]) for m in columns),
            "–" if kept is None else f"{kept:.0%}" + (f" {_mark(kept >= target)}" if target is not None else ""),
            _mark(checks["zs"]), _mark(checks["ft"]), *([_mark(both)] if "sac_her" in baselines else [])]


def success_header(baselines: tuple[str, ...] = ()) -> list[str]:
    """:data:`SUCCESS_HEADER` with a column per baseline in ``baselines`` after HRL (and
    :data:`BOTH_BASELINES_COLUMN` last with ``sac_her``)."""
    header = list(SUCCESS_HEADER)
    at = header.index("HRL") + 1
    header[at:at] = [BASELINE_COLUMNS[b] for b in BASELINES if b in baselines]
    return header + ([BOTH_BASELINES_COLUMN] if "sac_her" in baselines else [])


def _doubling(checks: dict[str, _SuccessChecks], tr: str) -> tuple[int, int] | None:
    """(rows where ``tr``'s retention is ≥ twice the best baseline translator's, rows compared); ``None``
    without a baseline translator in the table."""
    baselines = [checks[b] for b in BASELINE_TRANSLATORS if b in checks and b != tr]
    if not baselines:
        return None
    wins = total = 0
    for cell, kept in checks[tr].retention.items():
        best = [b.retention.get(cell) for b in baselines if b.retention.get(cell) is not None]
        if kept is None or not best:
            continue
        total += 1
        wins += kept >= 2 * max(best)
    return wins, total


def _success_summary_text(checks: dict[str, _SuccessChecks], tr: str) -> str:
    ok = checks[tr]
    text = (f"retention ≥ target (80% BaxterRight→BaxterLeft, 60% the Sawyer pairs) in {sum(ok.retention_ok)} "
            f"of {len(ok.retention_ok)} rows; zero-shot ≥ HRL in {sum(ok.zs)} of {len(ok.zs)} (target: ≥ "
            f"{ZERO_SHOT_TARGET} of 9)")
    if "finetune" in ok.ran:
        text += f"; fine-tune ≥ HRL in {sum(ok.ft)} of {len(ok.ft)} (target: {FINETUNE_TARGET} of 9)"
    if {"finetune", "sac_her"} <= ok.ran:
        budget = f"{next(iter(ok.hrl_budgets))}-episode" if len(ok.hrl_budgets) == 1 else "HRL-budget"
        text += (f"; fine-tune ≥ both {budget} baselines (SAC+HER and HRL) in {sum(ok.ft_both)} of "
                 f"{len(ok.ft_both)} (target: {FINETUNE_TARGET} of 9)")
    doubling = _doubling(checks, tr)
    if doubling is not None and tr not in BASELINE_TRANSLATORS:
        text += f"; retention ≥ 2 × the best baseline translator's in {doubling[0]} of {doubling[1]}"
    return text + "."


def success_lines(groups: dict[Group, list[dict]]) -> list[str]:
    """The success table and its summary lines (one per translator)."""
    checks: dict[str, _SuccessChecks] = {}
    baselines = tuple(b for b in BASELINES if any(b in r["methods"] for runs in groups.values() for r in runs))
    rows = [_success_row(key, sorted(groups[key], key=lambda r: r["cell"]["seed"]),
                         checks.setdefault(key[0], _SuccessChecks()), baselines)
            for key in sorted(groups, key=_order)]
    header = success_header(baselines)
    checks_shown = 2 + ("sac_her" in baselines)  # the ✓ / ✗ columns at the end
    over = {"seeds" if len(runs) > 1 else "episodes" for runs in groups.values()}
    lines = ["### Success (final-step `is_success` on the fixed evaluation seeds)", "",
             "Mean over training seeds of each seed's success rate, with a 95% percentile bootstrap interval "
             + ("over training seeds" if over == {"seeds"} else "over training seeds (rows with one seed: over "
                "its evaluation episodes)")
             + " (10,000 resamples, seed 0). Retention = zero-shot success / source success (✓: at least the "
               "pair's target; – where the source never succeeds). A check where both methods are at 0% is "
               "not counted (–): neither solved the task."
             + (" SAC+HER: the learnability benchmark's SB3 SAC + HER on the target robot (its strongest measured settings, `transfer.baselines.STRONGEST_SAC`; it observes "
                "the robot's proprioception too), in the target's skill space for the HRL budget's episodes; "
                "joint space: on the target's low-level env for the same low-level steps. Both depend on neither "
                "the source nor the translator (one run per target, task and seed). Fine-tune ≥ both baselines "
                "(HRL and SAC+HER) is not counted where all three are at 0%." if baselines else ""), "",
             markdown_table(header, rows, "llll" + "r" * (len(header) - 4 - checks_shown) + "l" * checks_shown)
             if rows else "(no cells yet)", ""]
    lines += [f"- `{tr}`: " + _success_summary_text(checks, tr) for tr in checks]
    return lines


def table2_section(out_dir: str | Path, translator: str | None = None, figures: str | Path | None = None,
                   title: str = TABLE2_TITLE) -> str:
    """The ``table2_returns`` leaderboard section built from the raw JSONs (one row per translator, pair, task); with
    ``figures``, each row's curves and GIF are copied there and linked (:func:`copy_figures`). ``title`` heads
    it (another title for a second table, e.g. one with another source budget)."""
    cells = [r for r in load_cells(out_dir) if translator is None or r["cell"]["translator"] == translator]
    groups: dict[Group, list[dict]] = {}
    for r in cells:
        groups.setdefault((r["cell"]["translator"], r["cell"]["pair"], r["cell"]["task"]), []).append(r)
    checks: dict[str, _Checks] = {}
    rows = [_row(key, sorted(groups[key], key=lambda r: r["cell"]["seed"]), checks.setdefault(key[0], _Checks()))
            for key in sorted(groups, key=_order)]
    budget_text = "; ".join(f"source {s}, HRL {h}, fine-tune {f} episodes"
                            + (f" (the first {w} train the value net only)" if w else "") + f", {e} eval episodes"
                            for s, h, f, w, e in sorted({_budget(r["config"]) for r in cells}))
    commits = {commit_label(r.get("machine", {})) for r in cells}
    lines = [
        f"## {title}",
        "",
        (f"Generated from `{out_dir}/cells/*/*/*/*/results.json` by `skill-bench transfer --table-only` (or after a "
         f"cell); commits {', '.join(sorted(commits)) or '–'}. Budgets: {budget_text or '–'} "
         "(paper: 500 / 50 / 10). "
         "Returns: mean ± std over seeds of each seed's mean return over the fixed evaluation seeds. Our rewards "
         "are the shaped rewards of our Reach/Push/Slide tasks, so their scale is not the paper's (its numbers "
         "are beside ours for the pattern, not the value). 'episodes to HRL final' = target "
         "episodes until the learning curve first reaches the HRL baseline's final return (median over seeds; "
         "'>N' = never within the budget)."),
        "",
        *success_lines(groups),
        "",
        "### Returns (the paper's numbers beside ours)",
        "",
        markdown_table(HEADER, rows, "llllrrrrrrrrrrl") if rows else "(no cells yet)",
        "",
    ]
    if len(checks) <= 1:
        lines.append(_checks_text(next(iter(checks.values()), _Checks())))
    else:  # one line per translator; the mean zero-shot return is over that translator's rows
        lines += [f"- `{tr}`: " + _checks_text(ok) + (f" Mean zero-shot return over its rows: "
                                                      f"{np.mean(ok.zero_shot):.2f}." if ok.zero_shot else "")
                  for tr, ok in checks.items()]
    if figures is not None:
        links = copy_figures({k: groups[k] for k in sorted(groups, key=_order)}, figures)
        if links:
            lines += ["", (f"Figures (copied into `{Path(figures).as_posix()}` from each row's lowest-seed cell "
                           "folder):"), "", *links]
    return "\n".join(lines) + "\n"


def _checks_text(ok: _Checks) -> str:
    """The summary sentence of one translator's rows of Table 2."""
    zs_ok, ft_ok, same_ok, zs_same_ok = ok.zs, ok.ft, ok.same, ok.zs_same
    return (f"Zero-shot ≥ HRL in {sum(zs_ok)} of {len(zs_ok)} cells (target: ≥ 7 of 9)"
            + (f"; fine-tune ≥ zero-shot in {sum(ft_ok)} of {len(ft_ok)} (target: 9 of 9)." if ft_ok else ".")
            + (f" At the same number of target episodes (the fine-tune budget), fine-tune ≥ HRL in {sum(same_ok)} "
               f"of {len(same_ok)}." if same_ok else "")
            + (f" With no target episodes, zero-shot ≥ HRL at the fine-tune budget in {sum(zs_same_ok)} of "
               f"{len(zs_same_ok)}." if zs_same_ok else ""))


def _reach_text(values: list, budget: int) -> str:
    """Median episodes over seeds; a seed that never reached counts as ``>budget``."""
    if not values:
        return "–"
    never = sum(v is None for v in values)
    if never * 2 >= len(values) + (len(values) % 2 == 0):  # the median is a 'never'
        return f">{budget}"
    known = sorted(v for v in values if v is not None) + [float("inf")] * never
    return str(int(known[(len(known) - 1) // 2]))


def write_table2(out_dir: str | Path, leaderboard: str | Path, translator: str | None = None,
                 figures: str | Path | None = None, section: str = "table2_returns", title: str = TABLE2_TITLE) -> Path:
    """Writes :func:`table2_section` into the ``section`` markers of ``leaderboard``."""
    return write_section(leaderboard, section, table2_section(out_dir, translator, figures, title))


def suite_section(done: FinishedStage) -> str:
    """``table2_returns`` of a suite run through :func:`table2_section`, plus each cell's learning curves."""
    out_dir = done.path(done.outputs["out_dir"])
    body = table2_section(shown_path(out_dir)).rstrip("\n")  # the writer globs this path and prints it
    images, gifs = [], []
    for ref in done.outputs["cells"]:
        cell = done.load(ref)
        c = cell["cell"]
        curves = cell.get("curves_png")
        if curves and Path(curves).is_file():
            images.append(f"![{c['pair']} {c['task']} seed {c['seed']}]({done.image(curves)})")
        gif = cell.get("gif")  # written by `skill-bench transfer ... --gif` on the suite's cell folder
        if gif and Path(gif).is_file():
            gifs.append(f"- {c['pair'].replace('->', '→')} {c['task']} (seed {c['seed']}): "
                        f"[source strategy beside its zero-shot translation]({done.image(gif)})")
    if images:
        body += "\n\nLearning curves (HRL vs fine-tune):\n\n" + " ".join(images)
    if gifs:
        body += "\n\nGIFs:\n\n" + "\n".join(gifs)
    return body + "\n"
