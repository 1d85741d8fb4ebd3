"""The suites' table1 stage: every (pair, method, seed) cell on the collect and train-skills stages' outputs."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from benchmarks.experiments.skill_spaces import load_skill_space
from benchmarks.experiments.table1.cells import cell_path, jsonable, pair_name, run_cell
from benchmarks.experiments.table1.methods import (
    ABLATIONS,
    MAIN_METHODS,
    PAIRS,
    VARIANTS,
    Table1Settings,
    with_ablations,
)
from benchmarks.experiments.table1.report import suite_headline_rows, suite_sections
from benchmarks.experiments.table1.ship import save_best_density
from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from skill_envs.common import atomic_write_json, file_sha256


@dataclass(frozen=True)
class Table1Stage(Stage):
    """The paper's Table 1 (and ablations) per (pair, method, seed), through :mod:`benchmarks.experiments.table1`."""

    name: ClassVar[str] = "table1"
    needs: ClassVar[tuple[str, ...]] = ("collect", "train-skills")
    section_names: ClassVar[tuple[str, ...]] = ("table1", "table1_ablations")
    pairs: tuple[tuple[str, str], ...] = PAIRS
    """Robot pairs (source, target)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds of every cell."""
    methods: tuple[str, ...] = MAIN_METHODS
    """Table 1 methods run."""
    ablations: bool = True
    """Also run the appendix A.3 ablations (and identity, their reference)."""
    settings: Table1Settings = field(default_factory=Table1Settings)
    """Training and metric settings shared by every cell."""

    def all_methods(self) -> list[str]:
        """The methods plus, with ablations, the ablation variants and identity (as ``table1`` runs them)."""
        return with_ablations(self.methods, self.ablations)

    def code_config(self) -> dict[str, Any]:
        """The overrides of the density variants and ablations this stage runs (they live in table1's code)."""
        return {m: (VARIANTS | ABLATIONS)[m] for m in self.all_methods() if m in VARIANTS or m in ABLATIONS}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        corpora = {r: str(ctx.path(c["path"])) for r, c in ctx.inputs["collect"]["corpora"].items()}
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        settings = self.settings
        robots = sorted({r for p in self.pairs for r in p})
        cache = ctx.dir / "cache"
        spaces = {}
        for robot in robots:  # encoded here once; the cells read the cache
            spaces[robot] = load_skill_space(corpora[robot], robot, models[robot], split=settings.split,
                                             max_trajectories=settings.max_trajectories, cache_dir=cache)
        hashes = {r: file_sha256(models[r]) for r in robots}
        cells = [(tuple(p), m, s) for p in self.pairs for s in self.seeds for m in self.all_methods()]
        jobs = [{"out": str(ctx.dir), "pair": p, "method": m, "seed": s, "settings": asdict(settings),
                 "models": models, "corpora": corpora, "hashes": hashes, "cache": str(cache)} for p, m, s in cells]
        done = ctx.executor.map(table1_cell, jobs, desc="table1",
                                labels=[f"{pair_name(p)} {m} seed {s}" for p, m, s in cells])
        results = {cell: result for cell, result in zip(cells, done)}
        best = save_best_density(ctx.dir, [tuple(p) for p in self.pairs], list(self.seeds), results)
        info = {r: {"skills": s.n_skills, "trajectories": len(s), "model": models[r], "sha256": hashes[r],
                    "corpus": corpora[r]} for r, s in spaces.items()}
        summary = {"command": ctx.command, "settings": asdict(settings), "pairs": [list(p) for p in self.pairs],
                   "seeds": list(self.seeds), "methods": list(self.methods), "all_methods": self.all_methods(),
                   "ablations": self.ablations, "best_density": best, "skill_spaces": info}
        atomic_write_json(ctx.dir / "summary.json", jsonable(summary))
        cell_refs = [ctx.ref(cell_path(ctx.dir, p, m, s)) for p, m, s in cells]
        translators = {f"{p[0]}->{p[1]}": ctx.ref(ctx.dir / "translators" / f"{pair_name(p)}.pt")
                       for p in self.pairs if pair_name(p) in best}
        accuracy = {f"{p[0]}->{p[1]}": float(np.mean([results[(tuple(p), "density", s)]["metrics"]["label_accuracy"]
                                                      for s in self.seeds]))
                    for p in self.pairs if "density" in self.methods}
        return {"summary": ctx.ref(ctx.dir / "summary.json"), "cells": cell_refs, "translators": translators,
                "density_label_accuracy": accuracy,
                "files": [ctx.ref(ctx.dir / "summary.json"), *cell_refs, *translators.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        accuracy = outputs.get("density_label_accuracy", {})
        return "density label acc. " + ", ".join(f"{p} {100 * a:.1f}%" for p, a in accuracy.items()) if accuracy else ""

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        return suite_sections(done)

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        return suite_headline_rows(done)


def table1_cell(job: dict[str, Any]) -> dict[str, Any]:
    """One cell of the stage, run by an executor worker from a JSON-ready job (it reads the encoded spaces from
    the stage's cache)."""
    settings = Table1Settings(**job["settings"])
    pair = tuple(job["pair"])
    spaces = {r: load_skill_space(job["corpora"][r], r, job["models"][r], split=settings.split,
                                  max_trajectories=settings.max_trajectories, cache_dir=job["cache"]) for r in pair}
    cell, _ = run_cell(Path(job["out"]), pair, job["method"], job["seed"], spaces, settings, job["models"],
                       job["corpora"], job["hashes"])
    return jsonable(cell)
