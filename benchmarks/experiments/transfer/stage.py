"""The suite's ``transfer`` stage: Table 2's cells (pairs x tasks x seeds) with the suite's skill models and
the table1 stage's translators, their shared policies (and the opt-in SAC + HER baselines) trained first (each
once), then every cell."""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from benchmarks.experiments.table1 import SHIPPED_TRANSLATOR_METHOD, save_best_density
from benchmarks.experiments.transfer.baselines import learnability_settings
from benchmarks.experiments.transfer.cell import Cell
from benchmarks.experiments.transfer.config import BASELINES, NEED_HRL, NEED_SOURCE, CellConfig, TransferBudgets
from benchmarks.experiments.transfer.report import suite_section
from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.paper import PAPER_PAIRS
from skill_envs.common import atomic_write_json, machine_info


def table1_method(spec: str) -> str | None:
    """The table1 method a translator spec names (``"table1:<method>"``; plain ``"table1"`` is density), or
    ``None`` for any other spec (a ``--translator`` value of ``skill-bench transfer``)."""
    if spec == "table1":
        return "density"
    return spec.split(":", 1)[1] if spec.startswith("table1:") else None


@dataclass(frozen=True)
class TransferStage(Stage, TransferBudgets):
    """Table 2 cells through :mod:`benchmarks.experiments.transfer`; the budgets and methods of every cell are
    the :class:`TransferBudgets` fields (the same defaults as ``skill-bench transfer``).

    Each entry of ``translators`` gives every (pair, task, seed) a cell: ``"table1:<method>"`` uses, per pair,
    the table1 stage's translator of that method with the best unsupervised objective over its seeds (as
    ``skill-bench evaluate --ship --ship-method <method>`` picks the shipped one); plain ``"table1"`` is
    ``"table1:density"``; any other value is a ``--translator`` value of ``skill-bench transfer`` (``identity``,
    ``random``, ``label-oracle``, a file). The source and HRL policies do not depend on the translator: the
    cells of one (pair, task, seed) share them, and so do the SAC + HER baselines (``methods`` with ``sac_her`` /
    ``sac_her_joint``, off by default: at 500 episodes joint-space SAC took 10 min on Reach and 23 min on Push per
    (target, task, seed) on the 2-core machine, Slide's 100k low-level steps more) across the pairs with the same
    target."""

    name: ClassVar[str] = "transfer"
    needs: ClassVar[tuple[str, ...]] = ("train-skills", "table1")
    pairs: tuple[tuple[str, str], ...] = PAPER_PAIRS
    """The (source, target) robot pairs."""
    tasks: tuple[str, ...] = ("Reach", "Push", "Slide")
    """The tasks of each pair."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """The training seeds of each (pair, task)."""
    translators: tuple[str, ...] = (f"table1:{SHIPPED_TRANSLATOR_METHOD}",)
    """Default: the method of the shipped translators, so the suite's Table 2 is the one they give."""

    def budgets(self) -> dict[str, Any]:
        """The :class:`TransferBudgets` fields of this stage, as :class:`CellConfig` keywords."""
        return {f.name: getattr(self, f.name) for f in fields(TransferBudgets)}

    def code_config(self) -> dict[str, Any]:
        """The learnability settings the SAC + HER baselines take from code, when the stage runs one (so the
        default stage keeps its key)."""
        return {"sac_baselines": learnability_settings()} if set(self.methods) & set(BASELINES) else {}

    def table1_methods(self) -> list[str]:
        """The table1 methods whose translators the cells use, in ``translators`` order."""
        return [m for m in (table1_method(spec) for spec in self.translators) if m is not None]

    def cell_configs(self, ctx: StageContext) -> list[dict[str, Any]]:
        """The :class:`CellConfig` keywords of every cell: translator by translator, pair by pair, task by task,
        seed by seed."""
        if not self.translators:
            raise ValueError("TransferStage.translators is empty; name at least one (e.g. 'table1:density')")
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        from_table1 = {method: self.table1_translators(ctx, method) for method in self.table1_methods()}
        budgets = {**self.budgets(), "methods": tuple(self.methods)}
        configs = []
        for spec in self.translators:
            method = table1_method(spec)
            for source, target in self.pairs:
                translator = spec
                if method is not None:
                    path = from_table1[method].get(f"{source}-{target}")
                    if path is None:
                        raise ValueError(f"transfer needs the table1 stage's {method} translator for "
                                         f"{source}->{target}; add the pair and that method to the table1 stage, or "
                                         "change TransferStage.translators (table1:<method>, identity, random, a file)")
                    translator = str(path)
                for task in self.tasks:
                    for seed in self.seeds:
                        configs.append(dict(source=source, target=target, task=task, seed=seed,
                                            translator=translator, **budgets, out_dir=str(ctx.dir),
                                            skill_models={r: models[r] for r in (source, target)}))
        return configs

    def table1_translators(self, ctx: StageContext, method: str) -> dict[str, Path]:
        """``Source-Target`` -> the best translator of table1 ``method`` among the table1 stage's seeds, copied
        to ``translators/<Source-Target>/<method>.pt`` in this stage's folder (so Table 2 labels its rows by the
        method; the table1 stage's own files are left as they are)."""
        cells = [ctx.path(ref) for ref in ctx.inputs["table1"].get("cells", [])]
        results = {}
        for path in cells:
            if path.parent.name == method:
                cell = json.loads(path.read_text())
                results[(tuple(cell["pair"]), method, cell["seed"])] = cell
        if not results:
            raise ValueError(f"TransferStage.translators names table1:{method}, but the table1 stage ran no {method!r} "
                             f"cells; add {method!r} to its methods or pick another translator")
        table1_dir = ctx.path(ctx.inputs["table1"]["summary"]).parent
        seeds = sorted({seed for (_, _, seed) in results})
        best = save_best_density(table1_dir, [tuple(p) for p in self.pairs], seeds, results, method=method,
                                 dest_dir=ctx.dir / "translators", dest_name=f"{{pair}}/{method}.pt")
        atomic_write_json(ctx.dir / f"translators_{method}.json", best)
        return {name: Path(entry["file"]) for name, entry in best.items()}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        configs = self.cell_configs(ctx)
        # 1. the HRL policies cells share (Source of one cell is HRL of another) and the SAC + HER baselines of
        # each target, each trained once
        policies: dict[tuple, dict] = {}
        for c in configs:
            wanted = set(c["methods"])
            if wanted & NEED_SOURCE:
                key = (c["source"], c["task"], c["seed"], c["source_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["source"], c["source_episodes"]]})
            if wanted & NEED_HRL:
                key = (c["target"], c["task"], c["seed"], c["hrl_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["target"], c["hrl_episodes"]]})
            for agent in (a for a in BASELINES if a in wanted):
                key = (c["target"], c["task"], c["seed"], c["hrl_episodes"], agent)
                policies.setdefault(key, {"config": c, "baseline": agent})
        jobs = [{**p, "command": ctx.command} for p in policies.values()]
        ctx.executor.map(_transfer_cell, jobs, desc="transfer policies",
                         labels=[f"{k[0]} {k[1]} seed {k[2]} {k[3]} ep" + (f" {k[4]}" if len(k) > 4 else "")
                                 for k in policies])
        # 2. every cell (its policies are now loaded, not trained)
        jobs = [{"config": c, "command": ctx.command} for c in configs]
        done = ctx.executor.map(_transfer_cell, jobs, desc="transfer cells",
                                labels=[f"{c['source']}->{c['target']} {c['task']} seed {c['seed']} "
                                 f"{Path(c['translator']).stem}" for c in configs])
        refs = [ctx.ref(path) for path in done]
        return {"out_dir": ctx.ref(ctx.dir), "cells": refs, "files": refs}

    def headline(self, outputs: dict[str, Any]) -> str:
        return f"{len(outputs['cells'])} cells; see the table2_returns section"

    section_names: ClassVar[tuple[str, ...]] = ("table2_returns",)

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        return {"table2_returns": suite_section(done)}

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        ok = total = solved = compared = 0
        for ref in done.outputs["cells"]:
            methods = done.load(ref)["methods"]
            if "zero_shot" in methods and "hrl" in methods:
                zero_shot, hrl = methods["zero_shot"], methods["hrl"]
                total += 1
                ok += zero_shot["mean_return"] >= hrl["mean_return"]
                if max(zero_shot["success_rate"], hrl["success_rate"]) > 0:  # both at 0%: nothing to compare
                    compared += 1
                    solved += zero_shot["success_rate"] >= hrl["success_rate"]
        if not total:
            return []
        return [["Table 2 cells with zero-shot success >= HRL (cells where either succeeds)", f"{solved} of {compared}",
                 ">= 7 of 9 (full table)"],
                ["Table 2 cells with zero-shot return >= HRL", f"{ok} of {total}", ">= 7 of 9 (full table)"]]


def _transfer_cell(job: dict[str, Any]) -> str:
    """Executor job: one cell (returns its ``results.json`` path), or with ``job["policy"]`` only the shared
    policy ``[robot, episodes]`` of a cell, with ``job["baseline"]`` only its shared baseline (returns ``""``)."""
    cell = Cell(CellConfig(**job["config"]), job["command"], machine_info())
    if job.get("policy"):  # only train (or find) the shared policy; the cell itself runs in phase 2
        robot, episodes = job["policy"]
        cell.policies.policy(robot, episodes)
        return ""
    if job.get("baseline"):
        cell.baselines.baseline(job["baseline"])
        return ""
    cell.run()
    return str(cell.results_path)
