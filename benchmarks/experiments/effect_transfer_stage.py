"""The suites' ``effect-transfer`` stage: Table 2 by success, the cells of ``skill-bench effect-transfer``.

Each (task, pair, fit seed, ``g_T`` data) is one cell of :mod:`benchmarks.experiments.effect_transfer`: the
source strategy that solves the task on its own robot, its zero-shot success on the target robot through the
effect translator and every baseline translator, and its fine-tuning. The stage first collects the expert data
of every (task, robot) its cells read, one after the other in this process (each collection runs its own
workers), then runs the cells on the suite's executor (each cell resumes from its own file, so a killed run
loses at most the cells in flight). Beside them it trains the paper's HRL baseline on each target robot
(learnability ``ppo`` cells, ``hrl_seeds``, under the stage's ``hrl`` folder), and SB3 SAC + HER there in skill and
joint space (``sac_her`` / ``sac_her_joint`` cells, ``sac_seeds`` / ``sac_joint_seeds``), and draws the success
curves of HRL against the translated strategy (``curves.png``). Its section is ``table2``, Table 2 by success
(``quick.table2`` in a quick run). It uses the shipped skill models and translators (their hashes are in every
cell's key and in the stage's), as ``skill-bench effect-transfer`` does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import torch

from benchmarks.experiments import effect_transfer as et
from benchmarks.experiments.learnability import cells as learnability
from benchmarks.experiments.learnability.config import LearnabilityConfig
from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.paper import PAPER_PAIRS
from skill_envs.registration import skill_id
from skill_envs.skills.model import shipped_model_path
from skill_envs.translators import shipped_translator_path

HRL_FOLDER = "hrl"


@dataclass(frozen=True)
class EffectTransferStage(Stage):
    """The cells of ``skill-bench effect-transfer`` with these options (its defaults: the full Table 2)."""

    name: ClassVar[str] = "effect-transfer"
    tasks: tuple[str, ...] = ("Reach", "Push", "Slide")
    pairs: tuple[tuple[str, str], ...] = PAPER_PAIRS
    seeds: tuple[int, ...] = (0, 1, 2)
    inverse_tasks: tuple[str, ...] = ("same",)
    """``g_T`` on the target's data of the scored task (the 27 cells of the full Table 2); ``("same", "other")``
    adds the held-out rows, ``g_T`` on the other object task's data (Push <-> Slide), as ``skill-bench
    effect-transfer --inverse-task same other`` does."""
    eval_episodes: int = 100
    fit_steps: int = 10_000
    expert_episodes: int = 400
    window_episodes: int = 1000
    finetune_episodes: int = 50
    baseline_iterations: int = et.BASELINE_ITERATIONS
    source_fit_steps: int = et.SOURCE_FIT_STEPS
    """Gradient steps of the source strategy's fit (``--source-fit-steps``)."""
    source_keep: str = et.SOURCE_KEEP
    """Which weights of that fit the source strategy keeps (``--source-keep``)."""
    source_rounds: int = et.SOURCE_ROUNDS
    """Rounds of the source strategy's self-improvement on its own robot (``--source-rounds``)."""
    source_layouts: tuple[tuple[str, str], ...] = ()
    """``("SOURCE->TARGET", mode)`` per pair whose source strategy is fitted on other table layouts than its own
    (``--source-layouts PAIR=MODE``, :data:`~benchmarks.experiments.effect_transfer.SOURCE_LAYOUTS`); the other
    pairs' on their own."""
    source_round_episodes: int = 100
    source_validation_episodes: int = 50
    hrl_seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds of the paper's HRL baseline on each target robot and task: learnability ``ppo`` cells (PPO on
    the raw skills, the same evaluation seeds) under the stage's ``hrl`` folder; () for none."""
    hrl_episodes: int = et.HRL_EPISODES
    """The HRL baseline's target-robot episodes (the paper's 500)."""
    sac_seeds: tuple[int, ...] = ()
    """Training seeds of SB3 SAC + HER in each target robot's raw skill space for ``hrl_episodes`` episodes
    (learnability ``sac_her`` cells beside the HRL ones); () for none."""
    sac_joint_seeds: tuple[int, ...] = ()
    """Training seeds of SB3 SAC + HER in each target robot's joint space for as many low-level steps (learnability
    ``sac_her_joint`` cells); () for none."""
    label_oracle: bool = False
    """Add the label-oracle diagnostic to every cell (``--corpus-dir``): it reads the labelled corpora of the suite's
    ``collect`` stage, which the stage then needs."""

    @property
    def needs(self) -> tuple[str, ...]:  # type: ignore[override]  # the corpora only for the label-oracle diagnostic
        return ("collect",) if self.label_oracle else ()

    def options(self) -> dict[str, Any]:
        """The options dict of :mod:`~benchmarks.experiments.effect_transfer` (as its command builds it)."""
        return {"tasks": list(self.tasks), "pairs": [tuple(p) for p in self.pairs], "seeds": list(self.seeds),
                "eval_episodes": self.eval_episodes, "fit_steps": self.fit_steps,
                "expert_episodes": self.expert_episodes, "window_episodes": self.window_episodes,
                "finetune_episodes": self.finetune_episodes, "baseline_iterations": self.baseline_iterations,
                "inverse_tasks": list(self.inverse_tasks), "source_fit_steps": self.source_fit_steps,
                "source_keep": self.source_keep, "source_rounds": self.source_rounds,
                "source_round_episodes": self.source_round_episodes,
                "source_validation_episodes": self.source_validation_episodes,
                **({"source_layouts": dict(self.source_layouts)} if self.source_layouts else {})}

    def external_inputs(self) -> list[Path]:
        robots = sorted({r for pair in self.pairs for r in pair})
        return ([shipped_model_path(r) for r in robots]
                + [shipped_translator_path(source, target) for source, target in self.pairs])

    def datasets(self) -> list[tuple[str, str]]:
        """The (task, robot) expert data the cells read, in first-use order."""
        found: dict[tuple[str, str], None] = {}
        for options, task, source, target, _ in et.each_cell(self.options()):
            found[(task, source)] = found[(et.inverse_task(options, task), target)] = None
        return list(found)

    def run(self, ctx: StageContext) -> dict[str, Any]:
        options, out = self.options(), str(ctx.dir)
        if self.label_oracle:
            options["corpus_dir"] = str(corpus_folder(ctx, sorted({r for pair in self.pairs for r in pair})))
        config = et._data_config(options, out)
        for task, robot in self.datasets():
            env = gym.make(skill_id(task, robot))
            et._data(config, task, robot, env)
            env.close()
        cells = list(et.each_cell(options))
        jobs = [{"options": o, "out": out, "cell": [task, source, target, seed], "command": ctx.command}
                for o, task, source, target, seed in cells]
        labels = [f"{task} {source}->{target} seed {seed} (g_T {et.inverse_task(o, task)})"
                  for o, task, source, target, seed in cells]
        hrl = self.hrl_cells()
        jobs += [{"hrl": self.hrl_config(ctx.dir), "cell": [task, robot, agent, seed], "command": ctx.command}
                 for task, robot, agent, seed in hrl]
        labels += [f"{et.BASELINE_LABEL[agent]} {task} {robot} seed {seed}" for task, robot, agent, seed in hrl]
        paths = ctx.executor.map(_stage_cell, jobs, desc="effect-transfer cells", labels=labels)
        cell_paths, hrl_paths = [Path(p) for p in paths[: len(cells)]], paths[len(cells):]
        config = et.finetune_config(options)
        refs = [ctx.ref(p) for p in cell_paths]
        tuned = [ctx.ref(f) for f in (et.finetune_path(p, config) for p in cell_paths) if f.is_file()]
        hrl_refs = [ctx.ref(p) for p in hrl_paths]
        png = et.plot_curves([et.cell_with_finetune(p, config) for p in cell_paths],
                             str(ctx.dir / HRL_FOLDER) if hrl else None, ctx.dir / "curves.png", self.hrl_episodes)
        curves = [ctx.ref(png)] if png else []
        return {"out_dir": ctx.ref(ctx.dir), "cells": refs, "finetune": tuned, "hrl_dir": ctx.ref(ctx.dir / HRL_FOLDER),
                "hrl": hrl_refs, "hrl_episodes": self.hrl_episodes, "curves": curves, "command": ctx.command,
                "files": refs + tuned + hrl_refs + curves}

    def hrl_cells(self) -> list[tuple[str, str, str, int]]:
        """(task, target robot, agent, seed) of the target-robot baselines' cells: HRL (``ppo``), then SAC + HER
        in skill and joint space (:data:`~benchmarks.experiments.effect_transfer.SAC_AGENTS`)."""
        targets = list(dict.fromkeys(target for _, target in self.pairs))
        seeds = {et.HRL_AGENT: self.hrl_seeds, "sac_her": self.sac_seeds, "sac_her_joint": self.sac_joint_seeds}
        return [(task, robot, agent, seed) for agent, agent_seeds in seeds.items() for task in self.tasks
                for robot in targets for seed in agent_seeds]

    def hrl_config(self, folder: Path) -> LearnabilityConfig:
        """The learnability settings of the HRL cells (``skill-bench learnability --agents ppo --skill-action raw``
        with the stage's episodes and evaluation seeds; their curve every 100 episodes, or halfway in a shorter
        run)."""
        every = min(100, max(1, self.hrl_episodes // 2))
        return LearnabilityConfig(agents=("ppo",), episodes=self.hrl_episodes, eval_episodes=self.eval_episodes,
                                  curve_every=every, curve_episodes=min(20, self.eval_episodes), skill_action="raw",
                                  out=str(Path(folder) / HRL_FOLDER), threads=1,
                                  ppo_episodes_per_update=min(10, self.hrl_episodes))

    def headline(self, outputs: dict[str, Any]) -> str:
        return f"{len(outputs['cells'])} cells, {len(outputs.get('hrl', []))} HRL cells; see the table2 section"

    section_names: ClassVar[tuple[str, ...]] = (et.SECTION,)

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        cells = _cells(done)
        command = done.outputs.get("command") or (cells[0].get("command", "skill-bench run") if cells else
                                                   "skill-bench run")  # stages of before it kept the command
        figure = next((done.image(done.path(ref)) for ref in done.outputs.get("curves", [])), None)
        return {et.SECTION: et.section(cells, command, str(done.path(done.outputs["out_dir"])), **_hrl(done),
                                       figure=figure)}

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        summary = et.summary_counts(_cells(done), **_hrl(done))
        if not summary["rows"]:
            return []
        return [["effect-transfer rows meeting the retention target", f"{summary['met']} of {summary['rows']}",
                 "all (>= 80% BaxterRight->BaxterLeft, >= 60% Sawyer pairs)"],
                ["effect-transfer rows with >= 2x the best baseline's retention",
                 f"{summary['doubled']} of {summary['rows']}", "all"]] + (
                [["effect-transfer rows with zero-shot >= HRL", f"{summary['ahead']} of {summary['compared']}",
                  ">= 7 of 9"],
                 ["effect-transfer rows with fine-tune >= HRL", f"{summary['ft_hrl']} of {summary['ft_compared']}",
                  "all"]] if summary["compared"] else []) + (
                [["effect-transfer rows with fine-tune >= every target-robot baseline (HRL, SAC+HER)",
                  f"{summary['ft_all']} of {summary['ft_all_compared']}", "all"]] if summary["ft_all_compared"] else [])


def _hrl(done: FinishedStage) -> dict[str, Any]:
    """The HRL baseline arguments of :func:`~benchmarks.experiments.effect_transfer.section` for a finished stage
    (none for a stage that ran none)."""
    if not done.outputs.get("hrl"):
        return {}
    return {"baselines": str(done.path(done.outputs["hrl_dir"])), "hrl_episodes": done.outputs["hrl_episodes"]}


def _cells(done: FinishedStage) -> list[dict]:
    """The stage's cells, each with its fine-tuning result when it has one."""
    tuned = {}
    for ref in done.outputs.get("finetune", []):
        result = done.load(ref)
        tuned[result["cell"]] = result
    cells = []
    for ref in done.outputs["cells"]:
        cell = done.load(ref)
        name = Path(ref).name
        if name in tuned:
            cell["finetune"] = tuned[name]
        cells.append(cell)
    return cells


def corpus_folder(ctx: StageContext, robots: list[str]) -> Path:
    """A folder of ``<Robot>.hdf5`` links to the ``collect`` stage's corpora of ``robots`` (found or collected, in
    whatever folders), the ``corpus_dir`` of the label-oracle diagnostic."""
    corpora = ctx.inputs["collect"]["corpora"]
    missing = [r for r in robots if r not in corpora]
    if missing:
        raise ValueError(f"the label-oracle diagnostic needs the corpora of {', '.join(missing)}: add them to the "
                         "suite's collect stage (robots=...), or set label_oracle=False")
    folder = ctx.dir / "corpora"
    folder.mkdir(parents=True, exist_ok=True)
    for robot in robots:
        link, corpus = folder / f"{robot}.hdf5", ctx.path(corpora[robot]["path"]).resolve()
        if not (link.is_symlink() and link.resolve() == corpus):
            tmp = folder / f".{robot}.hdf5.tmp"
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(corpus)
            tmp.replace(link)
    return folder


def _stage_cell(job: dict[str, Any]) -> str:
    """Executor job: one cell and its fine-tuning (:func:`~benchmarks.experiments.effect_transfer.run_one`), or
    one target-robot baseline cell, HRL or SAC + HER (:func:`benchmarks.experiments.learnability.cells.run_cell`);
    the cell file's path."""
    if "hrl" in job:
        config, (task, robot, agent, seed) = job["hrl"], job["cell"]
        torch.set_num_threads(config.threads)
        cell, _ = learnability.run_cell(config, task, robot, agent, seed, command=job["command"])
        return str(learnability.cell_path(config.out, cell["key"]))
    return str(et.run_one(job["options"], job["out"], *job["cell"], job["command"], log=lambda line: None))


__all__ = ["EffectTransferStage"]

