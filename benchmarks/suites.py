"""``skill-bench run --suite smoke|quick|paper [--out runs/NAME] [--executor local|ray]``: every benchmark
stage as one command.

A suite is data: a :class:`~benchmarks.runner.Suite` of stage specs, each a frozen dataclass whose fields
are its config (see :data:`SUITES`). Stages, in order, each a cached, resumable step of
:mod:`benchmarks.runner` (re-running skips what is done; a killed run resumes):

=============  ==================================================================================
collect        demo corpora per robot (:mod:`benchmarks.collect`), or corpora already on disk (quick)
train-skills   a TVI skill model per robot (:mod:`agents.tvi.train`), or the shipped models (quick)
skill-quality  reconstruction / segmentation / purity per robot (:mod:`benchmarks.skill_quality`)
table1         distribution matching per (pair, method, seed) (:mod:`benchmarks.table1`)
transfer       Table 2 per (pair, task, seed) (:mod:`benchmarks.transfer`), with table1's translators
speed          env step rates (:mod:`benchmarks.env_speed`), skill-env overhead, translator speed
=============  ==================================================================================

A run holds an exclusive lock on its folder (``<out>/.suite.lock``: a second run on the same ``--out`` fails
at once) and, holding it, first removes the temporary files that killed runs' atomic writes left there
(:func:`remove_leftover_temp_files`).

Independent cells (robots, pairs x methods x seeds, pairs x tasks x seeds) go through the executor
(:mod:`benchmarks.executors`). A summary table is printed at the end; ``skill-bench leaderboard runs/NAME``
writes the leaderboard sections from the run folder's raw JSON (:mod:`benchmarks.leaderboard`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import shlex
import sys
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from benchmarks.executors import EXECUTORS, ExecutorError, make_executor
from benchmarks.leaderboard_sections import atomic_write_json
from benchmarks.runner import Stage, StageContext, Suite, summary_table
from benchmarks.table1 import SHIPPED_TRANSLATOR_METHOD

PAPER_PAIRS = (("BaxterRight", "BaxterLeft"), ("BaxterLeft", "Sawyer"), ("BaxterRight", "Sawyer"))
ALL_ROBOTS = ("Sawyer", "BaxterLeft", "BaxterRight")
SHIPPED_CORPUS = "shipped-model-corpus"
"""A :attr:`CollectStage.reuse` entry: the corpus named in the shipped skill model's provenance."""


# ------------------------------------------------------------------------------------------ collect
@dataclass(frozen=True)
class CollectStage(Stage):
    """Demo corpora of the robots (or existing corpora, when ``reuse`` finds one)."""

    name: ClassVar[str] = "collect"
    robots: tuple[str, ...] = ALL_ROBOTS
    """Robots to collect for."""
    demos: int = 2000
    """Demos per robot (when collecting)."""
    seed: int = 0
    """Demo ``i`` uses env seed ``seed + i``."""
    tasks: tuple[str, ...] | None = None
    """Tasks cycled over (None: Reach, Push, Slide and the robot's directed tasks)."""
    chunk: int = 50
    """Demos per atomic commit."""
    workers: int = 0
    """Collection worker processes (0: one per core)."""
    reuse: tuple[str, ...] = ()
    """Existing corpora to use instead of collecting, first found wins: path patterns with ``{robot}``, or
    ``shipped-model-corpus`` (the corpus the shipped skill model was trained on)."""

    def _reusable(self, robot: str) -> Path | None:
        for pattern in self.reuse:
            if pattern == SHIPPED_CORPUS:
                corpus = _shipped_model_corpus(robot)
                if corpus is not None and corpus.is_file():
                    return corpus.resolve()
            elif Path(pattern.format(robot=robot)).is_file():
                return Path(pattern.format(robot=robot)).resolve()
        return None

    def external_inputs(self) -> list[Path]:
        return [p for p in (self._reusable(r) for r in self.robots) if p is not None]

    def run(self, ctx: StageContext) -> dict[str, Any]:
        from benchmarks.collect import CollectConfig, collect, summarize

        corpora = {}
        for robot in self.robots:
            existing = self._reusable(robot)
            if existing is not None:
                summary, collected = summarize(str(existing)), False
            else:
                config = CollectConfig(robot=robot, demos=self.demos, out=str(ctx.dir / f"{robot}.hdf5"),
                                       seed=self.seed, tasks=self.tasks, workers=self.workers, chunk=self.chunk)
                summary, collected = collect(config), True
            corpora[robot] = {"path": ctx.ref(summary["path"]), "demos": summary["demos"], "collected": collected,
                              "success_rate": summary["success_rate"]}
        atomic_write_json(ctx.dir / "corpora.json", corpora)
        return {"corpora": corpora, "files": [ctx.ref(ctx.dir / "corpora.json")]
                + [c["path"] for c in corpora.values() if c["collected"]]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "; ".join(f"{r}: {c['demos']} demos ({'collected' if c['collected'] else 'existing'}), expert "
                         f"{np.mean(list(c['success_rate'].values())):.0%}" for r, c in outputs["corpora"].items())


def _shipped_model_corpus(robot: str) -> Path | None:
    """The corpus path recorded in the shipped model's provenance (None when there is no model or record)."""
    from skill_envs.skills.model import shipped_model_path

    path = shipped_model_path(robot)
    if not path.is_file():
        return None
    import torch

    blob = torch.load(path, map_location="cpu", weights_only=True)  # tensors and plain data only: runs no code
    corpus = (blob.get("provenance") or {}).get("corpus") if isinstance(blob, dict) else None
    return Path(corpus) if corpus else None


# ------------------------------------------------------------------------------------- train-skills
@dataclass(frozen=True)
class TrainSkillsStage(Stage):
    """A TVI skill model per robot (``shipped=True``: the package's shipped models, nothing trained)."""

    name: ClassVar[str] = "train-skills"
    needs: ClassVar[tuple[str, ...]] = ("collect",)
    robots: tuple[str, ...] = ALL_ROBOTS
    shipped: bool = False
    """Use the shipped models instead of training."""
    recipe: str = "shipped"
    """``agents.tvi.train.RECIPES`` entry to train with: ``shipped`` (how the package's models were made) or
    ``paper``; the fields below that are not ``None`` override it."""
    seed: int = 0
    pretrain_iterations: int | None = None
    joint_iterations: int | None = None
    batch_size: int | None = None
    checkpoint_every: int | None = None
    valid_every: int | None = None
    log_every: int | None = None

    def external_inputs(self) -> list[Path]:
        if not self.shipped:
            return []
        from skill_envs.skills.model import shipped_model_path

        paths = [shipped_model_path(r) for r in self.robots]
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise FileNotFoundError(f"the suite uses the shipped skill models, but {missing} are missing: train "
                                    "them (skill-bench train-skills ... --out <that path>) or run --suite smoke, "
                                    "which trains its own")
        return paths

    def code_config(self) -> dict[str, Any]:
        from agents.tvi.train import RECIPES

        return {} if self.shipped else {"recipe": RECIPES[self.recipe]}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        from benchmarks.transfer import file_sha256

        if self.shipped:
            models = {r: str(p) for r, p in zip(self.robots, self.external_inputs())}
        else:
            corpora = ctx.inputs["collect"]["corpora"]
            sizes = {k: getattr(self, k) for k in ("pretrain_iterations", "joint_iterations", "batch_size",
                                                    "checkpoint_every", "valid_every", "log_every")
                     if getattr(self, k) is not None}
            jobs = [{"corpus": str(ctx.path(corpora[r]["path"])), "out": str(ctx.dir / r / f"{r}.pt"),
                     "run_dir": str(ctx.dir / r), "seed": self.seed, **sizes, "command": ctx.command,
                     "recipe": self.recipe}
                    for r in self.robots]
            paths = ctx.executor.map(_train_skills_cell, jobs, desc="train-skills", labels=list(self.robots))
            models = dict(zip(self.robots, paths))
        out = {r: {"path": ctx.ref(p), "sha256": file_sha256(p), "shipped": self.shipped} for r, p in models.items()}
        return {"models": out, "files": [m["path"] for m in out.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return ", ".join(f"{r}: {'shipped' if m['shipped'] else 'trained'} {m['sha256'][:8]}"
                         for r, m in outputs["models"].items())


def _train_skills_cell(job: dict[str, Any]) -> str:
    from agents.tvi.train import recipe_config, train

    job = dict(job)
    command, recipe = job.pop("command"), job.pop("recipe")
    config, segmentation = recipe_config(recipe, **job)
    return str(train(config, command=command, segmentation=segmentation))


# ------------------------------------------------------------------------------------ skill-quality
@dataclass(frozen=True)
class SkillQualityStage(Stage):
    """:mod:`benchmarks.skill_quality` per robot on its corpus's held-out demos."""

    name: ClassVar[str] = "skill-quality"
    needs: ClassVar[tuple[str, ...]] = ("collect", "train-skills")
    robots: tuple[str, ...] = ALL_ROBOTS
    demos: int = 30
    """Held-out demos reconstructed in simulation per robot."""
    seed: int = 0
    strip: bool = True
    """Also render the PNG strip of decoded skills."""

    def run(self, ctx: StageContext) -> dict[str, Any]:
        corpora, models = ctx.inputs["collect"]["corpora"], ctx.inputs["train-skills"]["models"]
        jobs = [{"robot": r, "data": str(ctx.path(corpora[r]["path"])), "model": str(ctx.path(models[r]["path"])),
                 "demos": self.demos, "out": str(ctx.dir / r), "seed": self.seed, "strip": self.strip}
                for r in self.robots]
        ctx.executor.map(_skill_quality_cell, jobs, desc="skill-quality", labels=list(self.robots))
        results = {r: {"json": ctx.ref(ctx.dir / r / f"{r}.json"), "plot": ctx.ref(ctx.dir / r / "skill_space.png")}
                   for r in self.robots}
        return {"robots": results, "files": [v["json"] for v in results.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "see the skill_quality section"


def _skill_quality_cell(job: dict[str, Any]) -> str:
    from benchmarks import skill_quality

    argv = ["--robot", job["robot"], "--data", job["data"], "--model", job["model"], "--demos", str(job["demos"]),
            "--out", job["out"], "--leaderboard", "", "--seed", str(job["seed"]),
            "--strip" if job["strip"] else "--no-strip"]
    parser = argparse.ArgumentParser(prog="skill-bench skill-quality")
    skill_quality.add_arguments(parser)  # the command's own defaults for every option the stage leaves out
    skill_quality.run_from_args(parser.parse_args(argv), ["skill-quality", *argv])
    return str(Path(job["out"]) / f"{job['robot']}.json")


# ------------------------------------------------------------------------------------------- table1
@dataclass(frozen=True)
class Table1Stage(Stage):
    """The paper's Table 1 (and ablations) per (pair, method, seed), through :mod:`benchmarks.table1`."""

    name: ClassVar[str] = "table1"
    needs: ClassVar[tuple[str, ...]] = ("collect", "train-skills")
    pairs: tuple[tuple[str, str], ...] = PAPER_PAIRS
    seeds: tuple[int, ...] = (0, 1, 2)
    methods: tuple[str, ...] = ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan",
                                "state-imitation", "identity", "random")
    ablations: bool = True
    iterations: int = 8000
    restarts: int = 3
    ablation_restarts: int = 1
    learning_rate: float = 1e-4
    kernel_std: float = 0.5
    n_kernels: int = 500
    imitation_skills: int = 300
    n_labelled: int = 50
    split: str | None = None
    max_trajectories: int | None = None

    def settings(self):
        """The :class:`~benchmarks.table1.Table1Settings` of this stage (its same-named fields)."""
        from dataclasses import fields

        from benchmarks.table1 import Table1Settings

        return Table1Settings(**{f.name: getattr(self, f.name) for f in fields(Table1Settings)})

    def all_methods(self) -> list[str]:
        """The methods plus, with ablations, the ablation variants and identity (as ``table1`` runs them)."""
        from benchmarks.table1 import ABLATIONS

        methods = list(self.methods) + [m for m in ABLATIONS if self.ablations and m not in self.methods]
        if self.ablations and "identity" not in methods:
            methods.append("identity")
        return methods

    def code_config(self) -> dict[str, Any]:
        """The overrides of the density variants and ablations this stage runs (they live in table1's code)."""
        from benchmarks.table1 import ABLATIONS, VARIANTS

        return {m: (VARIANTS | ABLATIONS)[m] for m in self.all_methods() if m in VARIANTS or m in ABLATIONS}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        from benchmarks import table1
        from benchmarks.skill_spaces import file_sha256, load_skill_space

        corpora = {r: str(ctx.path(c["path"])) for r, c in ctx.inputs["collect"]["corpora"].items()}
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        settings = self.settings()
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
        done = ctx.executor.map(_table1_cell, jobs, desc="table1", labels=[f"{p[0]}-{p[1]} {m} seed {s}"
                                                                         for p, m, s in cells])
        results = {cell: result for cell, result in zip(cells, done)}
        best = table1.save_best_density(ctx.dir, [tuple(p) for p in self.pairs], list(self.seeds), results)
        info = {r: {"skills": s.n_skills, "trajectories": len(s), "model": models[r], "sha256": hashes[r],
                    "corpus": corpora[r]} for r, s in spaces.items()}
        summary = {"command": ctx.command, "settings": asdict(settings), "pairs": [list(p) for p in self.pairs],
                   "seeds": list(self.seeds), "methods": list(self.methods), "all_methods": self.all_methods(),
                   "ablations": self.ablations, "best_density": best, "skill_spaces": info}
        atomic_write_json(ctx.dir / "summary.json", table1._jsonable(summary))
        cell_refs = [ctx.ref(table1.cell_path(ctx.dir, p, m, s)) for p, m, s in cells]
        translators = {f"{p[0]}->{p[1]}": ctx.ref(ctx.dir / "translators" / f"{p[0]}-{p[1]}.pt")
                       for p in self.pairs if f"{p[0]}-{p[1]}" in best}
        accuracy = {f"{p[0]}->{p[1]}": float(np.mean([results[(tuple(p), "density", s)]["metrics"]["label_accuracy"]
                                                      for s in self.seeds]))
                    for p in self.pairs if "density" in self.methods}
        return {"summary": ctx.ref(ctx.dir / "summary.json"), "cells": cell_refs, "translators": translators,
                "density_label_accuracy": accuracy,
                "files": [ctx.ref(ctx.dir / "summary.json"), *cell_refs, *translators.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        accuracy = outputs.get("density_label_accuracy", {})
        return "density label acc. " + ", ".join(f"{p} {100 * a:.1f}%" for p, a in accuracy.items()) if accuracy else ""


def _table1_cell(job: dict[str, Any]) -> dict[str, Any]:
    from benchmarks import table1
    from benchmarks.skill_spaces import load_skill_space

    settings = table1.Table1Settings(**job["settings"])
    pair = tuple(job["pair"])
    spaces = {r: load_skill_space(job["corpora"][r], r, job["models"][r], split=settings.split,
                                  max_trajectories=settings.max_trajectories, cache_dir=job["cache"]) for r in pair}
    cell, _ = table1.run_cell(Path(job["out"]), pair, job["method"], job["seed"], spaces, settings, job["models"],
                              job["corpora"], job["hashes"])
    return table1._jsonable(cell)


# ----------------------------------------------------------------------------------------- transfer
@dataclass(frozen=True)
class TransferStage(Stage):
    """Table 2 cells through :mod:`benchmarks.transfer`.

    ``translator="table1:<method>"`` uses, per pair, the table1 stage's translator of that method with the
    best unsupervised objective over its seeds (as ``skill-bench evaluate --ship --ship-method <method>``
    picks the shipped one); plain ``"table1"`` is ``"table1:density"``. Any other value is a
    ``--translator`` value of ``skill-bench transfer``."""

    name: ClassVar[str] = "transfer"
    needs: ClassVar[tuple[str, ...]] = ("train-skills", "table1")
    pairs: tuple[tuple[str, str], ...] = PAPER_PAIRS
    tasks: tuple[str, ...] = ("Reach", "Push", "Slide")
    seeds: tuple[int, ...] = (0, 1, 2)
    translator: str = f"table1:{SHIPPED_TRANSLATOR_METHOD}"
    """Default: the method of the shipped translators, so the suite's Table 2 is the one they give."""
    source_episodes: int = 500
    hrl_episodes: int = 500
    finetune_episodes: int = 50
    finetune_value_warmup: int = 0
    eval_episodes: int = 10
    episodes_per_update: int = 10
    hrl_curve_every: int = 50
    finetune_curve_every: int = 10
    methods: tuple[str, ...] = ("source", "hrl", "zero_shot", "zero_shot_open_loop", "finetune")

    def cell_configs(self, ctx: StageContext) -> list[dict[str, Any]]:
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        translators = self.table1_translators(ctx)
        configs = []
        for source, target in self.pairs:
            translator = self.translator
            if self.table1_method() is not None:
                path = translators.get(f"{source}-{target}")
                if path is None:
                    raise ValueError(f"transfer needs the table1 stage's {self.table1_method()} translator for "
                                     f"{source}->{target}; add the pair and that method to the table1 stage, or "
                                     f"set TransferStage.translator (table1:<method>, identity, random, a file)")
                translator = str(path)
            for task in self.tasks:
                for seed in self.seeds:
                    configs.append(dict(
                        source=source, target=target, task=task, seed=seed, translator=translator,
                        skill_models={r: models[r] for r in (source, target)}, source_episodes=self.source_episodes,
                        hrl_episodes=self.hrl_episodes, finetune_episodes=self.finetune_episodes,
                        finetune_value_warmup=self.finetune_value_warmup, eval_episodes=self.eval_episodes,
                        episodes_per_update=self.episodes_per_update,
                        hrl_curve_every=self.hrl_curve_every, finetune_curve_every=self.finetune_curve_every,
                        out_dir=str(ctx.dir), methods=tuple(self.methods)))
        return configs

    def table1_method(self) -> str | None:
        """The table1 method whose translators the cells use (``None``: ``translator`` names one itself)."""
        if self.translator == "table1":
            return "density"
        return self.translator.split(":", 1)[1] if self.translator.startswith("table1:") else None

    def table1_translators(self, ctx: StageContext) -> dict[str, Path]:
        """``Source-Target`` -> the best translator of :meth:`table1_method` among the table1 stage's seeds,
        copied to ``translators/<Source-Target>/<method>.pt`` in this stage's folder (so Table 2 labels its
        rows by the method; the table1 stage's own files are left as they are)."""
        from benchmarks import table1

        method = self.table1_method()
        if method is None:
            return {}
        cells = [ctx.path(ref) for ref in ctx.inputs["table1"].get("cells", [])]
        results = {}
        for path in cells:
            if path.parent.name == method:
                cell = json.loads(path.read_text())
                results[(tuple(cell["pair"]), method, cell["seed"])] = cell
        if not results:
            raise ValueError(f"TransferStage.translator={self.translator!r}: the table1 stage ran no {method!r} cells; "
                             f"add {method!r} to its methods or pick another translator")
        table1_dir = ctx.path(ctx.inputs["table1"]["summary"]).parent
        seeds = sorted({seed for (_, _, seed) in results})
        best = table1.save_best_density(table1_dir, [tuple(p) for p in self.pairs], seeds, results, method=method,
                                        dest_dir=ctx.dir / "translators", dest_name=f"{{pair}}/{method}.pt")
        atomic_write_json(ctx.dir / "translators.json", best)
        return {name: Path(entry["file"]) for name, entry in best.items()}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        configs = self.cell_configs(ctx)
        # 1. the HRL policies cells share (Source of one cell is HRL of another), each trained once
        policies: dict[tuple, dict] = {}
        for c in configs:
            wanted = set(c["methods"])
            if wanted & {"source", "zero_shot", "zero_shot_open_loop", "finetune"}:
                key = (c["source"], c["task"], c["seed"], c["source_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["source"], c["source_episodes"]]})
            if wanted & {"hrl", "finetune"}:
                key = (c["target"], c["task"], c["seed"], c["hrl_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["target"], c["hrl_episodes"]]})
        jobs = [{**p, "command": ctx.command} for p in policies.values()]
        ctx.executor.map(_transfer_cell, jobs, desc="transfer policies",
                         labels=[f"{r} {t} seed {s} {e} ep" for r, t, s, e in policies])
        # 2. every cell (its policies are now loaded, not trained)
        jobs = [{"config": c, "command": ctx.command} for c in configs]
        done = ctx.executor.map(_transfer_cell, jobs, desc="transfer cells",
                                labels=[f"{c['source']}->{c['target']} {c['task']} seed {c['seed']}" for c in configs])
        refs = [ctx.ref(path) for path in done]
        return {"out_dir": ctx.ref(ctx.dir), "cells": refs, "files": refs}

    def headline(self, outputs: dict[str, Any]) -> str:
        return f"{len(outputs['cells'])} cells; see the table2 section"


def _transfer_cell(job: dict[str, Any]) -> str:
    from benchmarks.env_speed import machine_info
    from benchmarks.transfer import Cell, CellConfig

    cell = Cell(CellConfig(**job["config"]), job["command"], machine_info())
    if job.get("policy"):  # only train (or find) the shared policy; the cell itself runs in phase 2
        robot, episodes = job["policy"]
        cell.policy(robot, episodes)
        return ""
    cell.run()
    return str(cell.results_path)


# -------------------------------------------------------------------------------------------- speed
@dataclass(frozen=True)
class SpeedStage(Stage):
    """Env step rates (:mod:`benchmarks.env_speed`), skill-env overhead and translator training speed."""

    name: ClassVar[str] = "speed"
    env_ids: tuple[str, ...] | None = None
    """Low-level envs measured (None: all 9)."""
    steps: int = 2000
    robosuite_steps: int = 500
    warmup: int = 100
    repeats: int = 3
    robosuite: bool = True
    fetch: bool = True
    bare: bool = True
    async_env_id: str | None = "SkillEnvs/Push-Sawyer-v0"
    skill_env_ids: tuple[str, ...] = ()
    """Skill-latent envs for the policy-overhead benchmark (shipped models; empty: skipped)."""
    skill_rounds: int = 5
    skill_steps: int = 40
    translator_iterations: int = 0
    """Density-translator iterations timed (0: skipped)."""

    def run(self, ctx: StageContext) -> dict[str, Any]:
        from benchmarks.env_speed import SpeedConfig, machine_info, run_benchmark

        overrides = {} if self.env_ids is None else {"env_ids": tuple(self.env_ids)}
        config = SpeedConfig(steps=self.steps, robosuite_steps=self.robosuite_steps, warmup=self.warmup,
                             repeats=self.repeats, robosuite=self.robosuite, fetch=self.fetch, bare=self.bare,
                             async_env_id=self.async_env_id, out=ctx.dir / "env_speed.json", leaderboard=None,
                             progress=False, **overrides)
        run_benchmark(config, command=ctx.command)
        files = [ctx.ref(ctx.dir / "env_speed.json")]
        out: dict[str, Any] = {"env_speed": files[0]}
        if self.skill_env_ids:
            from benchmarks import skill_env_speed

            results = skill_env_speed.measure(list(self.skill_env_ids), self.skill_rounds, self.skill_steps)
            atomic_write_json(ctx.dir / "skill_env_speed.json", {
                "command": ctx.command, "machine": machine_info(), "target": skill_env_speed.TARGET,
                "rounds": self.skill_rounds, "skills": self.skill_steps, "results": results})
            out["skill_env_speed"] = ctx.ref(ctx.dir / "skill_env_speed.json")
            files.append(out["skill_env_speed"])
        if self.translator_iterations:
            from benchmarks import translator_speed

            report = translator_speed.measure(self.translator_iterations)
            atomic_write_json(ctx.dir / "translator_speed.json", {"command": ctx.command, **report})
            out["translator_speed"] = ctx.ref(ctx.dir / "translator_speed.json")
            files.append(out["translator_speed"])
        return {**out, "files": files}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "see the env_speed section"


# ------------------------------------------------------------------------------------------- suites
def smoke_suite() -> Suite:
    """Every stage with tiny sizes, on its own tiny corpora and models (CI; about a minute on 2 cores)."""
    robots = ("BaxterRight", "Sawyer")
    return Suite("smoke", "every stage with tiny sizes, its own corpora and models", (
        CollectStage(robots=robots, demos=6, chunk=3, workers=1),
        TrainSkillsStage(robots=robots, pretrain_iterations=30, joint_iterations=6, batch_size=4,
                         checkpoint_every=6, valid_every=15, log_every=5),
        SkillQualityStage(robots=robots, demos=1, strip=False),
        Table1Stage(pairs=(robots,), seeds=(0,), methods=("density", SHIPPED_TRANSLATOR_METHOD, "domain-adversarial",
                                                          "cyclegan", "identity", "random"),
                    ablations=True, iterations=20, restarts=2, n_kernels=50, imitation_skills=2),
        TransferStage(pairs=(robots,), tasks=("Reach",), seeds=(0,), source_episodes=2, hrl_episodes=4,
                      finetune_episodes=2, eval_episodes=2, episodes_per_update=2, hrl_curve_every=2,
                      finetune_curve_every=2),
        SpeedStage(env_ids=("SkillEnvs/Reach-Sawyer-v0",), steps=100, warmup=10, repeats=1, robosuite=False,
                   fetch=False, async_env_id=None),
    ))


def quick_suite() -> Suite:
    """The README's main job: shipped skill models and corpora already on disk (or a small collection),
    Table 1 on the three pairs with one seed, Table 2's 9 cells with reduced budgets (one seed), the reduced
    env speed benchmark."""
    return Suite("quick", "shipped skill models, Table 1 on 3 pairs (1 seed), reduced Table 2, env speed", (
        CollectStage(demos=100, reuse=(SHIPPED_CORPUS, "data/{robot}.hdf5", "data/v0_{robot}.hdf5")),
        TrainSkillsStage(shipped=True),
        SkillQualityStage(demos=10),
        Table1Stage(seeds=(0,), methods=("density", "density-entropy", "density-backward", "domain-adversarial",
                                          "cyclegan", "identity", "random"),
                    ablations=False, iterations=2000, restarts=2, max_trajectories=600),
        TransferStage(seeds=(0,), source_episodes=50, hrl_episodes=50, finetune_episodes=20,
                      eval_episodes=5, hrl_curve_every=10, finetune_curve_every=10),
        SpeedStage(steps=300, robosuite_steps=100, warmup=20, repeats=1,
                   skill_env_ids=("SkillEnvs/Push-Sawyer-Skill-v0", "SkillEnvs/Push-BaxterLeft-Skill-v0"),
                   skill_rounds=3, skill_steps=20),
    ))


def paper_suite() -> Suite:
    """The full protocol: 2,000 demos per robot, full TVI, all Table 1 methods + ablations and Table 2, 3 seeds."""
    return Suite("paper", "the paper's full protocol, 3 seeds", (
        CollectStage(demos=2000),
        TrainSkillsStage(),
        SkillQualityStage(demos=30),
        Table1Stage(),
        TransferStage(),
        SpeedStage(skill_env_ids=("SkillEnvs/Push-Sawyer-Skill-v0", "SkillEnvs/Push-BaxterLeft-Skill-v0"),
                   translator_iterations=8000),
    ))


SUITES = {"smoke": smoke_suite, "quick": quick_suite, "paper": paper_suite}
"""Suite name -> builder (a builder, so the defaults are read when the suite is made)."""


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; expected one of {list(SUITES)}")
    return SUITES[name]()


# ---------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench run``."""
    parser.add_argument("--suite", required=True, choices=list(SUITES), help="which suite")
    parser.add_argument("--out", default=None, help="run folder (default runs/<suite>)")
    parser.add_argument("--executor", default="local", choices=EXECUTORS,
                        help="how independent cells run: local process pool, or Ray tasks (pip install -e '.[ray]')")
    parser.add_argument("--workers", type=int, default=0, help="parallel cells (0: one per usable core)")
    parser.add_argument("--only", nargs="+", default=None, metavar="STAGE",
                        help="stop after these stages (the stages they need still run)")
    parser.add_argument("--leaderboard", default=None,
                        help="write the leaderboard sections from the run into this file ('' to skip; default "
                             "leaderboard.md for quick and paper, nothing for smoke)")


def check_run_args(suite: Suite, out_dir: Path, only, leaderboard: str | None) -> None:
    """Refuse ``--only`` names that are not stages of ``suite`` and an ``--out`` / ``--leaderboard`` that cannot
    be written, raising ``ValueError`` naming them, so that a refused run leaves nothing behind."""
    from benchmarks.cli import check_output_path

    names = [stage.name for stage in suite.stages]
    if only is not None:
        if isinstance(only, str) or not only:
            raise ValueError(f"--only {only!r}: expected one or more stage names of suite {suite.name!r}: {names}")
        unknown = [name for name in only if name not in names]
        if unknown:
            raise ValueError(f"--only {' '.join(map(str, unknown))}: not a stage of suite {suite.name!r}; its stages, "
                             f"in order: {names}")
    check_output_path(out_dir, "--out", folder=True)
    if leaderboard:
        check_output_path(leaderboard, "--leaderboard", name="leaderboard.md")


def run(suite_name: str, out: str | None = None, executor: str = "local", workers: int = 0,
        command: str = "", only=None, leaderboard: str | None = None) -> int:
    """Runs a suite, prints its summary table; returns 0, or 1 when a stage failed."""
    import torch

    torch.set_num_threads(1)
    suite = get_suite(suite_name)
    out_dir = Path(out or f"runs/{suite_name}")
    check_run_args(suite, out_dir, only, leaderboard)  # before any folder, file or worker exists
    try:
        pool = make_executor(executor, workers)  # writes nothing
    except ExecutorError as err:
        raise ValueError(str(err)) from err
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with run_lock(out_dir):
            removed = remove_leftover_temp_files(out_dir)
            if removed:
                print(f"skill-bench run: removed {len(removed)} temporary file(s) of killed runs' writes in "
                      f"{out_dir}: {', '.join(str(p.relative_to(out_dir)) for p in removed[:5])}"
                      f"{', ...' if len(removed) > 5 else ''}", file=sys.stderr)
            return _run_locked(suite, out_dir, pool, command, only, leaderboard)
    finally:
        pool.close()


RUN_LOCK = ".suite.lock"
"""The file in a run folder whose ``flock`` a suite run holds (a second run on the folder fails at once)."""


@contextlib.contextmanager
def run_lock(out_dir: Path) -> Iterator[str]:
    """Hold the exclusive lock of run folder ``out_dir`` (``<out_dir>/.suite.lock``) for a suite run."""
    from benchmarks.collect import exclusive_lock

    def busy(holder: str, path: str) -> ValueError:
        return ValueError(f"{out_dir} is in use by another suite run ({holder}), which holds the lock {path}: wait "
                          "for it to finish (re-running then resumes after it), or pass another --out")

    with exclusive_lock(out_dir / RUN_LOCK, busy) as path:
        yield path


_TEMP_NAMES = re.compile(
    r"^\.(.+\.tmp"                       # mkstemp(prefix=".<name>.", suffix=".tmp") and ".<name>.tmp" partials
    r"|.+\.tmp-\d+"                      # a corpus commit: ".<name>.tmp-<pid>"
    r"|.+\.tmp\.png"                     # a figure: ".<stem>.tmp.png"
    r"|.+\.(pt|zip|json|hdf5|npz|png|md)\.[a-z0-9_]{8}"  # mkstemp(prefix=".<name>.") of a model / checkpoint
    r"|.+\.[a-z0-9_]{8}\.png)$"           # mkstemp(prefix=".<stem>.", suffix=".png")
)
"""Names of the temporary files the atomic writers (``tempfile.mkstemp`` beside the target, then
``os.replace``) leave when their process is killed between the two."""


def remove_leftover_temp_files(out_dir: Path) -> list[Path]:
    """Remove what killed runs' atomic writes left in run folder ``out_dir`` (any depth): the hidden
    temporary files of :data:`_TEMP_NAMES`; returns them. Call it holding :func:`run_lock`: no other suite
    run writes there then, so every such file is a leftover."""
    removed = []
    for candidate in sorted(out_dir.rglob(".*")):
        if candidate.is_file() and not candidate.is_symlink() and _TEMP_NAMES.match(candidate.name):
            with contextlib.suppress(FileNotFoundError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def _run_locked(suite: Suite, out_dir: Path, pool, command: str, only, leaderboard: str | None) -> int:
    status = 0
    outcomes = []
    try:
        from benchmarks import runner

        outcomes = runner.run_suite(suite, out_dir, pool, command=command, only=only)
    except (RuntimeError, ValueError, FileNotFoundError) as err:
        print(f"skill-bench run: {err}", file=sys.stderr)
        status = 1
    from benchmarks.runner import load_stage_outputs, read_done

    suite_json = read_done(out_dir / "suite.json") or {"stages": {}}
    if not outcomes:
        outcomes = [_outcome_from_json(n, e) for n, e in suite_json["stages"].items()]
    print(f"\nsuite {suite.name} in {out_dir}:\n")
    print(summary_table(outcomes))
    if status == 0:
        from benchmarks.leaderboard import headline_rows

        rows = headline_rows(load_stage_outputs(out_dir), out_dir)
        if rows:
            from benchmarks.leaderboard_sections import markdown_table

            print("\n" + markdown_table(["result", "ours", "target / paper"], rows))
        if leaderboard:
            from benchmarks.leaderboard import write_leaderboard

            print(f"\nleaderboard sections -> {write_leaderboard(out_dir, leaderboard)}")
        else:
            print(f"\nleaderboard: skill-bench leaderboard {out_dir}")
    return status


def _outcome_from_json(name: str, entry: dict[str, Any]):
    from benchmarks.runner import StageOutcome

    return StageOutcome(name, entry["key"], entry["dir"], entry["status"], entry["seconds"],
                        headline=entry.get("headline", ""), error=entry.get("error", ""))


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    return run(args.suite, args.out, args.executor, args.workers, shlex.join(["skill-bench", *argv]), args.only,
               _leaderboard_for(args.suite, args.leaderboard))


def _leaderboard_for(suite: str, requested: str | None) -> str | None:
    """The leaderboard file a suite run writes: the one asked for, else leaderboard.md except for smoke."""
    if requested is None:
        return None if suite == "smoke" else "leaderboard.md"
    return requested or None


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.suites --suite smoke ...`` (the same as ``skill-bench run``)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.suites", description=__doc__.splitlines()[0])
    add_arguments(parser)
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        return run_from_args(parser.parse_args(argv), ["run", *argv])
    except ValueError as err:
        parser.exit(2, f"skill-bench run: error: {err}\n")


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["CollectStage", "SUITES", "SkillQualityStage", "SpeedStage", "Table1Stage", "TrainSkillsStage",
           "TransferStage", "get_suite", "paper_suite", "quick_suite", "run", "smoke_suite"]
