"""Zero-shot transfer of a source strategy that solves the task: the effect translator against the shipped one.

``skill-bench effect-transfer`` runs, per (task, robot pair, fit seed), one **cell**:

1. the expert data of both robots' skill envs (400 closed-loop + 1000 window episodes by default: the data of
   ``skill-bench learnability --agents bc_mixture``, read from ``<out>/demos`` when a file of the same key is
   there, so a copy of that run's ``demos`` folder is reused);
2. the **source strategy**: a :class:`~agents.skill_clone.MixtureClone` of the source expert's skills on the
   task observation only (the ``observation`` cut to its robot-agnostic part, and the goals: what a strategy
   run on another robot can read), then ``--source-rounds`` rounds of self-imitation on its own robot
   (:func:`agents.success_finetune.self_improve`), scored on its own robot; fitted once per (task, robot, seed)
   under ``<out>/strategies`` and shared by the cells of its other targets;
3. zero-shot on the target robot, closed loop, one source skill per skill step, through
   * ``effect``: :class:`~agents.effect_translator.EffectTranslatedSkillWrapper` (observations in the source's
     frame, the effect-matching translator fitted with the cell's seed on the two robots' data), and ``effect
     (open loop)``: the source strategy's skill sequence on its own robot replayed blind through it (each skill
     translated from the target's state at its step, as the translator needs; the strategy sees nothing);
   * ``density (frame)`` / ``identity (frame)``: the shipped density translator / no translation, with the same
     source-frame observations (:class:`~skill_envs.frames.SourceFrameObservation`),
   * ``density (raw)``: the shipped translator on the target's own coordinates (the harness's zero-shot today),
     and ``density (open loop)``: the source strategy's skill sequence on its own robot replayed through it;
   * ``random (frame)``, ``domain-adv. (frame)``, ``CycleGAN (frame)``: a random rotation, and the Table 1
     baselines trained in the cell on the two robots' closed-loop expert skill sequences;
   * ``state imitation (frame)``: the Table 1 baseline (:mod:`agents.translators.state_imitation`) on the
     source expert's closed-loop skills of the cell (:data:`STATE_IMITATION_SKILLS` of them, decoded from their
     start states), each end-effector path carried onto the target's table through the cell's frame and followed
     there by IK;
   * ``label-oracle (frame)``, with ``--corpus-dir``: a *diagnostic*, not a method (it reads the corpora's true skill
     labels, :mod:`benchmarks.experiments.label_oracle`): the shipped density translation snapped to the nearest
     target corpus skill of the source skill's label; never a row's best baseline;
4. ``--finetune-episodes`` (50): the effect-translated strategy fine-tuned on the target robot
   (:mod:`agents.success_finetune`), written beside the cell (``<cell>.finetune-<hash>.json``), so that a run
   with another budget does not rerun the zero-shot cell.

``--inverse-task other`` fits the effect translator's inverse model on the target's data of the *other*
object task (Push <-> Slide), so that the target robot never saw a demonstration of the scored task;
``--baselines`` reads the paper's HRL baseline (PPO on the target's raw skills, 500 episodes) from a
``skill-bench learnability --agents ppo`` folder; ``--gif`` writes the best cell's source strategy beside its
zero-shot translation. Each cell saves its fitted strategy and translator beside its file.

Success is the final step's ``info["is_success"]`` on ``--eval-episodes`` fixed seeds (1,000,000+); the
**retention** is zero-shot success / the source's own success. Targets (issue 17): retention >= 80% on
BaxterRight -> BaxterLeft and >= 60% on the Sawyer pairs, and at least twice the best baseline's.

Files: ``<out>/cells/<Task>/<Source>-to-<Target>/seed<k>-<key hash>.json`` (a rerun skips cells whose key
matches; beside it ``.strategy.pt``, ``.effect.pt`` and the fine-tuning results), ``<out>/demos/`` (the expert
data); the leaderboard's ``table2`` section. What several cells share is computed once and read back by the rest
(parallel cells wait for the first under a file lock): the source strategy and its run on its own robot under
``<out>/strategies`` (per task, source and seed), the effect translator's halves under ``<out>/translator_parts``
(``f_S`` per task, source and seed; ``g_T`` per task, target, its data and seed: the fits are independent and
seeded, so a translator assembled from them is the one fitted whole, bit for bit). A cell lists what it read back
(``read_back``).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shlex
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from matplotlib.figure import Figure  # the object API: no pyplot backend, safe headless

from agents.demo_sac import WINDOW_SEED_BASE
from agents.effect_translator import (
    EffectTranslatedSkillWrapper,
    EffectTranslator,
    EffectTranslatorConfig,
    EffectTranslatorReport,
    fit_forward_model,
    fit_inverse_model,
    load_effect_translator,
    new_effect_translator,
)
from agents.expert_skills import ExpertSkills
from agents.hrl import evaluate
from agents.skill_clone import MixtureClone, MixtureCloneConfig, fit_mixture_clone, load_mixture_clone
from agents.success_finetune import (
    SELF_IMPROVE_SEED_BASE,
    VALIDATION_SEED_BASE,
    SelfImproveConfig,
    SuccessFinetuneConfig,
    self_improve,
    success_finetune,
)
from agents.transfer import open_loop_actor
from agents.translators import AdversarialConfig, StateImitationConfig, train_state_imitation, train_translator
from agents.translators.tuples import SkillCorpus
from benchmarks.experiments.label_oracle import LabelOracleTranslator
from benchmarks.experiments.learnability.cells import clone_data, clone_data_key, key_hash
from benchmarks.experiments.learnability.config import EVAL_SEED_BASE, JOINT_AGENTS, LearnabilityConfig
from benchmarks.experiments.table1.cells import jsonable
from benchmarks.harness.locks import computed_once, exclusive_lock
from benchmarks.harness.options import add_section_arguments, check_section, split_list
from benchmarks.harness.paths import leaderboard_and_out
from benchmarks.harness.sections import (
    atomic_write_json,
    commit_label,
    markdown_table,
    save_png,
    success_panel,
    write_section,
)
from benchmarks.harness.stats import success_summary
from benchmarks.paper import PAPER_TABLE2
from benchmarks.reports.transfer_gif import record_frames, save_gif, side_by_side
from skill_envs.common import atomic_path, file_sha256, machine_info
from skill_envs.frames import SourceFrameObservation, default_kind, task_layout, task_observations
from skill_envs.registration import low_level_id, skill_id
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import load_skill_model, shipped_model_path
from skill_envs.tasks import TASKS
from skill_envs.translators import (
    IdentityTranslator,
    RandomTranslator,
    load_shipped_translator,
    shipped_translator_path,
)
from skill_envs.wrappers import TranslatedSkillWrapper
from skill_envs.wrappers_task import TaskDictObservationWrapper

SECTION = "table2"
"""The leaderboard section: Table 2 by success (the shaped-return Table 2 of the PPO sources is ``table2_returns``)."""
TITLE = "Task-strategy transfer (Table 2): success rates"
"""The heading of :data:`SECTION` (``--title`` gives another section its own)."""
PAIRS = ("BaxterLeft->Sawyer", "BaxterRight->BaxterLeft", "BaxterRight->Sawyer")
"""The paper's three robot pairs (source -> target)."""
METHODS = ("effect", "effect_open", "density_frame", "identity_frame", "density_raw", "density_open", "random_frame",
           "domain_adversarial_frame", "cyclegan_frame", "state_imitation_frame")
"""Zero-shot methods of a cell (each a baseline of ``effect`` but those of :data:`OWN`). A cell that lacks some (it
ran before they were added) gets them from its saved strategy, its key unchanged."""
OWN = ("effect", "effect_open")
"""The effect translator's own zero-shot runs (closed loop, open loop): not baselines of it."""
DIAGNOSTICS = ("label_oracle_frame",)
"""Zero-shot runs that read what no method may (the corpora's true labels), run where the options name labelled
corpora (``corpus_dir``, ``--corpus-dir``); never a baseline of ``effect``. A cell without them gets them from its
saved strategy when a later run names corpora, its key unchanged."""
LABEL = {"effect": "effect (frame)", "effect_open": "effect (open loop)", "density_frame": "density (frame)",
         "identity_frame": "identity (frame)",
         "density_raw": "density (raw)", "density_open": "density (open loop)", "random_frame": "random (frame)",
         "domain_adversarial_frame": "domain-adv. (frame)", "cyclegan_frame": "CycleGAN (frame)",
         "state_imitation_frame": "state imitation (frame)", "label_oracle_frame": "label-oracle (frame, diagnostic)"}
ADVERSARIAL = {"domain_adversarial_frame": "domain-adversarial", "cyclegan_frame": "cyclegan"}
"""The Table 1 baselines trained in each cell on the two robots' closed-loop expert skill sequences (no
pairing, no labels; the shipped density translator was trained on the corpora)."""
TRAINED = (*ADVERSARIAL, "state_imitation_frame")
"""The methods whose translator is trained in the cell on its expert data."""
STATE_IMITATION_SKILLS = 300
"""Source skills the cell's state-imitation translator imitates (Table 1's sample size). Measured on 40 Push skills
of BaxterRight followed by BaxterLeft (fit seed 0's cell data, 2-core AMD EPYC): mean end-effector distance from
the source path 0.33 m in the table frame (Table 1's protocol: the right arm's paths lie outside the left arm's
reach), 0.13 m carried through the mirror frame with each orientation reflected as it is (the grip sites' half turn
sends the wrist into a joint limit), 0.007 m with the orientations carried as turns from each robot's home
(:func:`agents.translators.state_imitation.carry_path`; the source arm following its own paths: 0.007 m)."""
RETENTION_TARGET = {"BaxterRight->BaxterLeft": 0.8, "BaxterLeft->Sawyer": 0.6, "BaxterRight->Sawyer": 0.6}
KEY_VERSION = 3
"""3: the fits floor the standard deviations that scale their inputs (:data:`STD_FLOOR`); 1: none."""
STD_FLOOR = {"source_strategy": 1e-3, "translator": 1e-2}
HRL_EPISODES = 500
"""The paper's HRL baseline budget (target-robot episodes)."""
HRL_AGENT = "ppo"
SAC_AGENTS = ("sac_her", "sac_her_joint")
"""The learnability benchmark's standard agents beside HRL (the target robot's other 500-episode baselines):
SB3 SAC + HER in its skill space for :data:`HRL_EPISODES` episodes, and in its joint space for as many low-level
steps; columns of the section where the ``--baselines`` folder holds their cells."""
BASELINE_LABEL = {"ppo": "HRL", "sac_her": "SAC+HER (skill)", "sac_her_joint": "SAC+HER (joint)"}
SOURCE_ROUNDS = 0
"""Default ``--source-rounds`` (0: the source strategy as fitted). With the fits' held-out-NLL weights
(``--source-keep valid``, the cells before it; fit seed 0, 2-core AMD EPYC) the rounds helped: on the 50 validation
seeds Slide-BaxterLeft 28% as fitted, then 38 / 18 / 42% after rounds 1-3 (round 3 kept; 43% on the 100 evaluation
seeds against 25% as fitted), Slide-BaxterRight 34, then 36 / 42 / 58% (46% against 31%), Push-BaxterRight 60, then
82%. With the default fit (:data:`SOURCE_FIT_STEPS` steps, last weights) they did not (session 18: a
``skill-bench effect-transfer`` cell for seed 0, ``runs/si/si.py``, not shipped, for the rest): three rounds of 100
episodes validated Slide-BaxterLeft 78% -> 72 / 74 / 70% (seed 0), 74% -> 62 / 68 / 70% (seed 1), Slide-BaxterRight
76% -> 70 / 64 / 44% (seed 1), round 0 kept each time, at 92-135 s a source; Slide-BaxterRight and Push-BaxterRight
(seed 0) validated 82% and 86% as fitted and ran none."""
SOURCE_LAYOUTS = ("own", "target", "both")
"""``--source-layouts``: the table layouts of the source strategy's expert data. ``own`` (default): the source
robot's; ``target``: the expert's successful episodes on the target robot's layouts placed on the source's table
through the cell's workspace frame (the env's ``layouts_of``; a layout that lands off the source's table is the
source's own); ``both``: its own episodes and those. Source-robot episodes either way: the target robot is never
run for them."""
LAYOUTS_TEXT = {"own": "those episodes, on its own layouts",
                "target": "the successful ones of as many on the target robot's table layouts placed on the source's "
                          "table in the cell's frame, where they fit",
                "both": "those episodes on its own layouts and the successful ones of as many again on the target "
                        "robot's layouts placed on its table in the cell's frame, where they fit"}
"""What the section says of each :data:`SOURCE_LAYOUTS` mode's expert data."""
SOURCE_FIT_STEPS = 30_000
"""Default ``--source-fit-steps``: gradient steps of the source strategy's fit, whose last weights it keeps
(``--source-keep last``). Measured (fit seed 0, 100 evaluation seeds, no self-imitation, 2-core AMD EPYC): see
:data:`SOURCE_KEEP`."""
SOURCE_KEEP = "last"
"""Default ``--source-keep``: ``last`` keeps the fit's last weights; ``valid`` the lowest held-out NLL's (the cells
before it). The source strategy reads the task observation only, and its held-out NLL bottomed out at step
1000-2000 of 10,000 on every source of the paper run while success kept rising. Slide-BaxterLeft: 25% with the
NLL's weights (step 1000), the last of 3,000 / 10,000 / 30,000 steps 52 / 73 / 80%."""
BASELINE_ITERATIONS = 8_000
"""Training iterations of the adversarial baselines (Table 1's budget)."""
OTHER_TASK = {"Push": "Slide", "Slide": "Push"}
"""``--inverse-task other``: the task of the same observation layout whose target data fit ``g_T`` instead."""


def cell_methods(options: dict) -> tuple[str, ...]:
    """The zero-shot runs of a cell under ``options``: :data:`METHODS`, and :data:`DIAGNOSTICS` where the options
    name labelled corpora."""
    return METHODS + (DIAGNOSTICS if options.get("corpus_dir") else ())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tasks", nargs="+", default=["Push"], help="tasks, of Reach, Push, Slide (default Push)")
    parser.add_argument("--pairs", nargs="+", default=list(PAIRS), help="SOURCE->TARGET pairs (default: the "
                                                                       "paper's three)")
    parser.add_argument("--seeds", default="0", help="fit seeds of the source strategy and the translator, e.g. 0,1,2")
    parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation seeds 1000000.. (default 100)")
    parser.add_argument("--fit-steps", type=int, default=10_000, help="gradient steps of every fit (default 10000)")
    parser.add_argument("--expert-episodes", type=int, default=400, help="closed-loop expert episodes per robot")
    parser.add_argument("--window-episodes", type=int, default=1000, help="expert window episodes per robot")
    parser.add_argument("--inverse-task", nargs="+", choices=("same", "other"), default=["same"],
                        help="the target robot's expert data that fit the effect translator's inverse model: of the "
                             "evaluated task (same, default), or of the other object task (other: Push <-> Slide), so "
                             "that the target robot never saw a demonstration of the task it is scored on; both: "
                             "one cell of each (Reach: same only)")
    parser.add_argument("--finetune-episodes", type=int, default=50,
                        help="fine-tune each cell's translated strategy for this many target-robot episodes "
                             "(agents.success_finetune: its successful episodes imitated; 0: no fine-tuning). "
                             "Written beside the cell, so zero-shot cells are not rerun")
    parser.add_argument("--gif", default=None, help="write a GIF (640 px wide) of the source strategy on its robot "
                                                    "beside its zero-shot effect translation, from the cell of the "
                                                    "run with the best effect success, on its first evaluation seed "
                                                    "that both solve")
    parser.add_argument("--baselines", default=None,
                        help="a `skill-bench learnability --agents ppo` output folder: its cells of the target robots "
                             f"({HRL_EPISODES} training episodes, the same evaluation seeds and skill model, raw "
                             "skills) are the paper's HRL baseline column, zero-shot >= HRL counted per row; its "
                             "`sac_her` / `sac_her_joint` cells, where it has them, two more baseline columns "
                             "(SAC + HER in skill space, and in joint space for as many low-level steps)")
    parser.add_argument("--source-fit-steps", type=int, default=SOURCE_FIT_STEPS,
                        help="gradient steps of the source strategy's fit (default %(default)s; the translators' "
                             "fits take --fit-steps)")
    parser.add_argument("--source-keep", choices=("last", "valid"), default=SOURCE_KEEP,
                        help="the source strategy's weights: of its fit's last step (default), or of the check "
                             "with the lowest held-out NLL (valid: the cells before this option)")
    parser.add_argument("--source-rounds", type=int, default=SOURCE_ROUNDS,
                        help="rounds of success-filtered self-imitation of the source strategy on its own robot "
                             f"(agents.success_finetune.self_improve: {SelfImproveConfig().episodes} episodes each, "
                             f"until {SelfImproveConfig().target:.0%} success on validation seeds; default "
                             f"{SOURCE_ROUNDS}; 0: the clone as fitted). Source-robot episodes, never the target's")
    parser.add_argument("--source-layouts", nargs="+", default=["own"], metavar="[PAIR=]MODE",
                        help="table layouts of the source strategy's expert data: the source robot's own (own, "
                             "default), the target robot's placed on the source's table in the cell's frame "
                             "(target), or both sets of episodes (both); the source's success is still scored on "
                             "its own layouts. One MODE for every pair, or SOURCE->TARGET=MODE items for some "
                             "(the other pairs: own), e.g. 'BaxterLeft->Sawyer=both'")
    parser.add_argument("--source-round-episodes", type=int, default=SelfImproveConfig().episodes,
                        help="source-robot episodes per --source-rounds round (default %(default)s)")
    parser.add_argument("--source-validation-episodes", type=int, default=SelfImproveConfig().validation_episodes,
                        help="validation episodes (seeds 7000000..) that pick the best round (default %(default)s)")
    parser.add_argument("--corpus-dir", default=None,
                        help="folder of the robots' labelled corpora <Robot>.hdf5 (skill-bench collect): adds the "
                             "label-oracle diagnostic to every cell (it reads the true skill labels; not a method, "
                             "never a baseline)")
    parser.add_argument("--baseline-iterations", type=int, default=BASELINE_ITERATIONS,
                        help="training iterations of the domain-adversarial and CycleGAN baselines of each cell "
                             f"(default {BASELINE_ITERATIONS:,}, Table 1's)")
    add_section_arguments(parser, SECTION, TITLE)
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: write the section (and --gif) from the cells already under --out")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", default="runs/effect_transfer", help="folder of the cells and the expert data")
    parser.add_argument("--leaderboard", default=None, help="Markdown file whose section is regenerated "
                                                            "(default leaderboard.md)")
    parser.add_argument("--no-leaderboard", action="store_true", help="do not touch any leaderboard file")


def _pair(text: str) -> tuple[str, str]:
    parts = text.split("->")
    if len(parts) != 2 or parts[0] == parts[1] or not set(parts) <= set(ROBOT_NAMES):
        raise ValueError(f"--pairs {text!r}: pass SOURCE->TARGET of two robots of {', '.join(ROBOT_NAMES)}, e.g. "
                         f"{PAIRS[0]}")
    return parts[0], parts[1]


def _options(args: argparse.Namespace) -> dict[str, Any]:
    tasks = split_list(args.tasks)
    bad = [t for t in tasks if t not in TASKS]
    if bad or not tasks:
        raise ValueError(f"--tasks {tasks}: expected tasks of {', '.join(TASKS)}")
    try:
        seeds = [int(s) for s in split_list([args.seeds])]
    except ValueError:
        raise ValueError(f"--seeds {args.seeds!r}: pass integers, e.g. --seeds 0,1,2") from None
    if args.finetune_episodes < 0 or args.source_rounds < 0:
        raise ValueError(f"--finetune-episodes {args.finetune_episodes} / --source-rounds {args.source_rounds}; pass "
                         "0 (none) or more")
    for name in ("eval_episodes", "fit_steps", "source_fit_steps", "expert_episodes", "threads",
                 "baseline_iterations", "source_round_episodes", "source_validation_episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} {getattr(args, name)}; pass at least 1")
    if args.window_episodes < 0 or not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--window-episodes {args.window_episodes} / --seeds {seeds}: pass >= 0 windows and "
                         "distinct non-negative seeds")
    check_section(args.section)
    if "other" in args.inverse_task and not set(tasks) & set(OTHER_TASK):
        raise ValueError(f"--inverse-task other with --tasks {tasks}: only {' and '.join(OTHER_TASK)} have another "
                         "task of their observation layout (Reach is run with `same` only); add one or pass "
                         "--inverse-task same")
    return {"tasks": tasks, "pairs": [_pair(p) for p in split_list(args.pairs)], "seeds": seeds,
            "eval_episodes": args.eval_episodes, "fit_steps": args.fit_steps,
            "expert_episodes": args.expert_episodes, "window_episodes": args.window_episodes,
            "finetune_episodes": args.finetune_episodes, "baseline_iterations": args.baseline_iterations,
            "source_fit_steps": args.source_fit_steps, "source_keep": args.source_keep,
            "source_rounds": args.source_rounds, "source_round_episodes": args.source_round_episodes,
            "source_validation_episodes": args.source_validation_episodes,
            "inverse_tasks": list(dict.fromkeys(args.inverse_task)),
            **_corpus_option(args.corpus_dir, [_pair(p) for p in split_list(args.pairs)]),
            **_layouts_option(args.source_layouts, [_pair(p) for p in split_list(args.pairs)])}


def _corpus_option(corpus_dir: str | None, pairs: list[tuple[str, str]]) -> dict[str, Any]:
    """The options entry of ``--corpus-dir``: none without it; the folder, once every pair's corpora are there."""
    if corpus_dir is None:
        return {}
    missing = sorted({str(Path(corpus_dir) / f"{robot}.hdf5") for pair in pairs for robot in pair
                      if not (Path(corpus_dir) / f"{robot}.hdf5").is_file()})
    if missing:
        raise ValueError(f"--corpus-dir {corpus_dir}: no labelled corpus {', '.join(missing)}; collect them with "
                         "`skill-bench collect --robot ROBOT --out DIR/ROBOT.hdf5`, or leave --corpus-dir out")
    return {"corpus_dir": str(corpus_dir)}


def _layouts_option(items: list[str], pairs: list[tuple[str, str]]) -> dict[str, Any]:
    """The options entry of ``--source-layouts``: none for ``own`` everywhere (the keys of the cells before it), a
    mode for every pair, or ``{"SOURCE->TARGET": mode}`` for the pairs named (the others ``own``)."""
    items = split_list(items)
    if len(items) == 1 and "=" not in items[0]:
        _check_layouts(items[0], "--source-layouts")
        return {} if items[0] == "own" else {"source_layouts": items[0]}
    named = [f"{s}->{t}" for s, t in pairs]
    per_pair: dict[str, str] = {}
    for item in items:
        pair, _, mode = item.rpartition("=")
        if not pair:
            raise ValueError(f"--source-layouts {' '.join(items)}: give one MODE for every pair, or only "
                             "SOURCE->TARGET=MODE items, e.g. 'BaxterLeft->Sawyer=both'")
        _check_layouts(mode, f"--source-layouts {item!r}")
        try:
            source, target = _pair(pair)
        except ValueError as err:
            raise ValueError(f"--source-layouts {item!r}: {err}") from None
        if f"{source}->{target}" not in named:
            raise ValueError(f"--source-layouts {item!r}: {source}->{target} is not one of --pairs "
                             f"({', '.join(named)})")
        per_pair[f"{source}->{target}"] = mode
    per_pair = {pair: mode for pair, mode in per_pair.items() if mode != "own"}
    return {"source_layouts": per_pair} if per_pair else {}


def _check_layouts(mode: str, where: str) -> None:
    if mode not in SOURCE_LAYOUTS:
        raise ValueError(f"{where}: {mode!r} is not a layout mode; pass one of {', '.join(SOURCE_LAYOUTS)}")


def _data_config(options: dict, out: str) -> LearnabilityConfig:
    """The learnability settings whose demo data key this cell's expert data share."""
    return LearnabilityConfig(out=out, skill_action="raw", demo_expert_episodes=options["expert_episodes"],
                              demo_window_episodes=options["window_episodes"], demo_clone_steps=10_000)


def source_layouts(options: dict, source: str, target: str) -> str:
    """The ``--source-layouts`` mode (:data:`SOURCE_LAYOUTS`) of the pair ``source -> target``: the options' one
    mode, the pair's entry where they name modes per pair, ``own`` where they name none (options from before it)."""
    layouts = options.get("source_layouts", "own")
    if isinstance(layouts, dict):
        layouts = layouts.get(f"{source}->{target}", "own")
    if layouts not in SOURCE_LAYOUTS:
        raise ValueError(f"source_layouts={layouts!r}; expected one of {', '.join(SOURCE_LAYOUTS)}")
    return layouts


def _layout_config(options: dict, out: str, target: str) -> LearnabilityConfig:
    """The data settings of the source expert's episodes on ``target``'s layouts."""
    return replace(_data_config(options, out), demo_layouts_of=target)


def inverse_task(options: dict, task: str) -> str:
    """The task whose target-robot data fit the effect translator's inverse model (``options["inverse_task"]``:
    one choice of ``--inverse-task``, ``same`` when absent)."""
    return OTHER_TASK[task] if options.get("inverse_task", "same") == "other" else task


def each_cell(options: dict):
    """``(cell options, task, source, target, seed)`` of every cell the options ask for, in run order (``other``
    inverse data only for the tasks that have another task of their layout; the pair's ``--source-layouts`` mode,
    absent for ``own``)."""
    for task in options["tasks"]:
        for choice in [c for c in options["inverse_tasks"] if c == "same" or task in OTHER_TASK]:
            for source, target in options["pairs"]:
                layouts = source_layouts(options, source, target)
                cell = {k: v for k, v in options.items() if k != "source_layouts"}
                cell.update({"inverse_task": choice}, **({"source_layouts": layouts} if layouts != "own" else {}))
                for seed in options["seeds"]:
                    yield dict(cell), task, source, target, seed


def source_config(options: dict) -> SelfImproveConfig | None:
    rounds, default = options.get("source_rounds", 0), SelfImproveConfig()
    if not rounds:
        return None
    return SelfImproveConfig(rounds=rounds, episodes=options.get("source_round_episodes", default.episodes),
                             validation_episodes=options.get("source_validation_episodes",
                                                             default.validation_episodes))


def strategy_key(options: dict, out: str, task: str, source: str, seed: int, target: str) -> dict[str, Any]:
    """What a source strategy depends on (the cells of its task, robot and seed share it, whatever the target,
    unless ``--source-layouts`` puts the target's layouts in its data)."""
    key = {"clone": "MixtureClone, task observation, goal-frame features", "components": MixtureCloneConfig().components,
           "std_floor": STD_FLOOR["source_strategy"]}
    layouts = source_layouts(options, source, target)
    if layouts != "own":  # added later: the keys of cells on the source's own layouts stay as they were
        key["layouts"] = {"mode": layouts, "data": clone_data_key(_layout_config(options, out, target), task, source),
                          "episodes": "successful"}
    improve = source_config(options)
    if improve is not None:  # added later: the keys of cells with the clone as fitted stay as they were
        key["self_improve"] = {**asdict(improve), "seed_base": SELF_IMPROVE_SEED_BASE,
                               "validation_seed_base": VALIDATION_SEED_BASE}
    steps, keep = source_fit(options)
    if keep != "valid" or steps != options["fit_steps"]:  # likewise: the fit of the cells before these options
        key["fit"] = {"steps": steps, "keep": keep}
    return key


def source_fit(options: dict) -> tuple[int, str]:
    """The source strategy's fit: its gradient steps and which weights it keeps (options from before these two
    existed: ``--fit-steps`` steps, the lowest held-out NLL's weights)."""
    return options.get("source_fit_steps") or options["fit_steps"], options.get("source_keep", "valid")


def cell_key(options: dict, out: str, task: str, source: str, target: str, seed: int) -> dict[str, Any]:
    data = _data_config(options, out)
    key = {"version": KEY_VERSION, "task": task, "source": source, "target": target, "seed": int(seed),
            "eval_seeds": [EVAL_SEED_BASE, options["eval_episodes"]], "fit_steps": options["fit_steps"],
            "source_strategy": strategy_key(options, out, task, source, seed, target),
            "translator": {"effect": "agents.effect_translator", "frame": "skill_envs.frames default kind",
                           "std_floor": STD_FLOOR["translator"],
                           "density_sha256": file_sha256(shipped_translator_path(source, target))},
            "data": {robot: clone_data_key(data, task, robot) for robot in (source, target)},
            "skill_models": {robot: file_sha256(shipped_model_path(robot)) for robot in (source, target)}}
    held_out = inverse_task(options, task)
    if held_out != task:  # added later: the keys of same-task cells stay as they were
        key["inverse_data"] = {"task": held_out, "data": clone_data_key(data, held_out, target)}
    iterations = options.get("baseline_iterations", BASELINE_ITERATIONS)
    if iterations != BASELINE_ITERATIONS:  # likewise
        key["baseline_iterations"] = iterations
    return key


def cell_path(out: str, key: dict) -> Path:
    return (Path(out) / "cells" / key["task"] / f"{key['source']}-to-{key['target']}"
            / f"seed{key['seed']}-{key_hash(key)}.json")


def model_paths(cell_file: Path) -> dict[str, Path]:
    """The fitted models a cell saves beside its file: the source strategy and the effect translator."""
    return {"strategy": cell_file.with_suffix(".strategy.pt"), "effect_translator": cell_file.with_suffix(".effect.pt")}


def has_models(cell_file: Path) -> bool:
    return all(f.is_file() for f in model_paths(cell_file).values())


def cell_models(cell_file: Path, key: dict, **env_kwargs) -> tuple[gym.Env, MixtureClone, gym.Env]:
    """A cell's saved models in fresh envs: the source robot's task-observation env, the source strategy, and
    the target robot's env through the saved effect translator (``ValueError`` naming the fix when the cell
    saved none)."""
    files = model_paths(cell_file)
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        raise ValueError(f"{cell_file} has no saved models ({', '.join(missing)} missing): it ran before cells saved "
                         "them; delete the cell file and run it again")
    own = TaskDictObservationWrapper(gym.make(skill_id(key["task"], key["source"]), **env_kwargs))
    strategy = load_mixture_clone(files["strategy"], own.observation_space, own.action_space)
    target = gym.make(skill_id(key["task"], key["target"]), **env_kwargs)
    translated = EffectTranslatedSkillWrapper(target, load_effect_translator(files["effect_translator"], target))
    return own, strategy, translated


def _actor(strategy: MixtureClone) -> Callable:
    """The strategy's deterministic action, in :func:`agents.hrl.evaluate`'s ``act(obs, episode, step)`` form."""
    return lambda obs, episode, step: strategy.predict(obs, deterministic=True)[0]


def _data(config: LearnabilityConfig, task: str, robot: str, env: gym.Env) -> ExpertSkills:
    data, _ = clone_data(config, task, robot, {"clone_data": clone_data_key(config, task, robot)}, env)
    return data


def _task_data(data: ExpertSkills, task_dim: int) -> ExpertSkills:
    observations = task_observations(data.observations, task_dim)
    return ExpertSkills(data.env_id, data.skill_action, observations, data.actions, data.episode, data.seeds,
                        data.successes, data.model_sha256)


def _summary(result: dict) -> dict[str, Any]:
    """What a cell keeps of an :func:`agents.hrl.evaluate` result."""
    return {"success_rate": result["success_rate"], "mean_return": result["mean_return"],
            "successes": result["successes"], "returns": result["returns"]}


def _score(env: gym.Env, act: Callable, seeds: list[int]) -> dict[str, Any]:
    return _summary(evaluate(env, act, seeds))


def skill_sequences(data: ExpertSkills, robot: str) -> SkillCorpus:
    """The skill sequences of ``data``'s closed-loop expert episodes, unlabelled: what the Table 1 baselines
    are trained on in a cell (window pairs are one per low-level step, not a sequence of skills)."""
    closed = np.flatnonzero(np.asarray(data.seeds)[data.episode] < WINDOW_SEED_BASE)
    order = closed[np.argsort(data.episode[closed], kind="stable")]  # each episode's pairs together, in order
    starts = np.unique(data.episode[order], return_index=True)[1]
    sequences = tuple(data.actions[r] for r in np.split(order, starts[1:]) if len(r) > 1)
    if not sequences:
        raise ValueError(f"{data.env_id}: no closed-loop expert episode of two skills or more to train a translator "
                         "on; collect expert episodes (--expert-episodes)")
    return SkillCorpus(robot, sequences)


def zero_shot(methods: list[str], task: str, source: str, target: str, seed: int, act: Callable, seeds: list[int],
              source_skills: list, effect: EffectTranslator | None = None,
              data: tuple[ExpertSkills, ExpertSkills] | None = None,
              iterations: int = BASELINE_ITERATIONS, corpus_dir: str | None = None) -> tuple[dict, dict]:
    """``(results, fits)`` of the zero-shot ``methods`` (of :data:`METHODS`) on the target robot: ``act`` the
    source strategy, ``source_skills`` its skill sequences on its own robot on ``seeds`` (replayed by
    ``density_open``), ``effect`` the cell's effect translator, ``data`` the (source, target) expert data
    the adversarial baselines train on (``iterations``, seeded by ``seed``; their training summaries are
    ``fits``); ``corpus_dir`` the labelled corpora of the label-oracle diagnostic."""
    density = load_shipped_translator(source, target)

    def target_env() -> gym.Env:
        return gym.make(skill_id(task, target))

    def framed(translator) -> gym.Env:
        return SourceFrameObservation(TranslatedSkillWrapper(target_env(), translator), source)

    results, fits, corpora = {}, {}, []
    for method in methods:
        actor = act
        if method in OWN:
            env = EffectTranslatedSkillWrapper(target_env(), effect)
            actor = open_loop_actor(source_skills) if method == "effect_open" else act
        elif method == "density_frame":
            env = framed(density)
        elif method == "identity_frame":
            env = framed(IdentityTranslator(source, target, density.z_dim))
        elif method == "random_frame":
            env = framed(RandomTranslator(source, target, density.z_dim, seed=seed))
        elif method in ("density_raw", "density_open"):
            env = TaskDictObservationWrapper(TranslatedSkillWrapper(target_env(), density))
            actor = open_loop_actor(source_skills) if method == "density_open" else act
        elif method in ADVERSARIAL:
            corpora = corpora or [skill_sequences(data[0], source), skill_sequences(data[1], target)]
            trained = train_translator(ADVERSARIAL[method], *corpora, AdversarialConfig(iterations=iterations, seed=seed))
            fits[method] = jsonable(trained.summary())
            env = framed(trained.translator)
        elif method == "label_oracle_frame":
            if corpus_dir is None:
                raise ValueError("the label-oracle diagnostic needs the robots' labelled corpora: pass --corpus-dir")
            oracle = LabelOracleTranslator(source, target, density.z_dim, base="density", corpus_dir=corpus_dir)
            fits[method] = {"base": "density", "corpora": {robot: file_sha256(Path(corpus_dir) / f"{robot}.hdf5")
                                                           for robot in (source, target)}}
            env = framed(oracle)
        elif method == "state_imitation_frame":
            trained = state_imitation(data[0], source, target, seed)
            fits[method] = jsonable(trained.summary())
            env = framed(trained.translator)
        else:
            raise ValueError(f"unknown zero-shot method {method!r}; known: {', '.join(METHODS)}")
        results[method] = _score(env, actor, seeds)
        env.close()
    return results, fits


def skill_starts(data: ExpertSkills) -> tuple[np.ndarray, np.ndarray]:
    """``(skills, start states)`` of ``data``'s closed-loop expert skill steps: each skill and the robot's skill
    state (arm joints and gripper opening, read from the observation) where it starts."""
    closed = np.flatnonzero(np.asarray(data.seeds)[data.episode] < WINDOW_SEED_BASE)
    if not len(closed):
        raise ValueError(f"{data.env_id}: no closed-loop expert skill step to imitate; collect expert episodes "
                         "(--expert-episodes)")
    env = gym.make(data.env_id)
    _, layout = task_layout(env)
    env.close()
    observation = np.asarray(data.observations["observation"])[closed]
    starts = np.concatenate([observation[:, layout["joint_pos"]], observation[:, layout["gripper_opening"]]], axis=1)
    return np.asarray(data.actions)[closed], starts


def state_imitation(data: ExpertSkills, source: str, target: str, seed: int,
                    n_skills: int = STATE_IMITATION_SKILLS):
    """The cell's state-imitation translator (:func:`agents.translators.train_state_imitation`, the cell's seed) on
    ``n_skills`` of the source expert's closed-loop skills, their paths carried through the cell's frame."""
    skills, starts = skill_starts(data)
    models = [load_skill_model(shipped_model_path(robot), robot) for robot in (source, target)]
    config = StateImitationConfig(n_skills=n_skills, seed=seed, frame=default_kind(source, target))
    return train_state_imitation(*models, skills, starts, config)


def _cell_data(options: dict, out: str, task: str, source: str, target: str) -> tuple[ExpertSkills, ExpertSkills]:
    """The expert data of a cell: the source's of the task, the target's of the task ``g_T`` is fitted on."""
    data_config = _data_config(options, out)
    held_out = inverse_task(options, task)
    found = []
    for robot, robot_task in ((source, task), (target, held_out)):
        env = gym.make(skill_id(robot_task, robot))
        found.append(_data(data_config, robot_task, robot, env))
        env.close()
    return found[0], found[1]


def _strategy_data(options: dict, out: str, key: dict, source_data: ExpertSkills, own: gym.Env) -> ExpertSkills:
    """The expert data the cell's source strategy is fitted on (``--source-layouts``): the source's own
    episodes, its successful episodes on the target's layouts, or both. Only the successful ones: the expert
    fails more there (Slide, BaxterLeft on Sawyer's layouts: 67% closed loop against 92% on its own), and with
    its failures in the data the clone learned them too (Slide BaxterLeft->Sawyer, fit seed 0: zero-shot 43%
    with every episode, 54% with the successful ones; seed 1: 33% / 55%; ``runs/prof/success_only.py``)."""
    layouts = source_layouts(options, key["source"], key["target"])
    if layouts == "own":
        return source_data
    on_target = _data(_layout_config(options, out, key["target"]), key["task"], key["source"], own).successful()
    return on_target if layouts == "target" else source_data.extend(on_target)


def _complete(stored: dict, missing: list[str], options: dict, out: str, path: Path) -> dict:
    """A finished cell given the ``missing`` methods (added to :data:`METHODS` after it ran) from its saved
    strategy; written back, its key unchanged."""
    key = stored["key"]
    start = time.perf_counter()
    own, strategy, translated = cell_models(path, key)
    effect = translated.translator
    translated.close()
    seeds = list(range(key["eval_seeds"][0], key["eval_seeds"][0] + key["eval_seeds"][1]))
    act = _actor(strategy)
    source_run = evaluate(own, act, seeds)
    own.close()
    if source_run["successes"] != stored["results"]["source"]["successes"]:
        raise ValueError(f"{path}: its saved strategy no longer gives the source successes the cell recorded (the "
                           "simulation or the models changed); delete the cell file and run it again")
    data = _cell_data(options, out, key["task"], key["source"], key["target"]) if set(missing) & set(TRAINED) \
        else None
    results, fits = zero_shot(missing, key["task"], key["source"], key["target"], key["seed"], act, seeds,
                              source_run["skills"], effect=effect, data=data,
                              iterations=key.get("baseline_iterations", BASELINE_ITERATIONS),
                              corpus_dir=options.get("corpus_dir"))
    cell = {**stored, "results": {**stored["results"], **results}, "fits": {**stored["fits"], **fits},
            "added_methods": {"methods": missing, "wall_s": time.perf_counter() - start, "machine": machine_info()}}
    atomic_write_json(path, cell)
    return cell


def strategy_path(out: str, key: dict) -> tuple[Path, dict[str, Any]]:
    """Where a cell's source strategy is kept, and what it depends on (the cells of its task, robot and seed share
    it, whatever the target)."""
    shared = {k: key[k] for k in ("version", "task", "source", "seed", "fit_steps", "source_strategy")}
    shared["data"] = key["data"][key["source"]]
    shared["skill_model"] = key["skill_models"][key["source"]]
    folder = Path(out) / "strategies" / f"{key['task']}-{key['source']}"
    return folder / f"seed{key['seed']}-{key_hash(shared)}.pt", shared


def source_strategy(options: dict, out: str, key: dict, own: gym.Env,
                    data: Callable[[], ExpertSkills]) -> tuple[MixtureClone, dict]:
    """The cell's source strategy and its fit record: fitted on the source expert's task observations with the
    cell's seed, then (``--source-rounds``) improved on its own robot; kept under ``<out>/strategies`` and read
    back by the other cells of its task, robot and seed. ``data()`` gives the expert data; it is called only when
    the strategy is fitted here."""
    path, shared = strategy_path(out, key)
    record_path = path.with_suffix(".json")

    def read() -> tuple[MixtureClone, dict] | None:
        try:
            record = json.loads(record_path.read_text())
            if record.get("key") == shared and path.is_file():
                return load_mixture_clone(path, own.observation_space, own.action_space), record["fit"]
        except (ValueError, OSError, AttributeError, KeyError):
            pass  # none yet, or unreadable: fit it again
        return None

    def compute() -> tuple[MixtureClone, dict]:
        task_data = _task_data(data(), own.task_obs_dim)
        strategy = MixtureClone(own.observation_space, own.action_space,
                                MixtureCloneConfig(std_floor=STD_FLOOR["source_strategy"]))
        steps, keep = source_fit(options)
        fit = {**fit_mixture_clone(strategy, task_data, steps=steps, seed=key["seed"], keep=keep).__dict__}
        improve = source_config(options)
        if improve is not None:
            fit["self_improve"] = asdict(self_improve(strategy, task_data, own, improve, seed=key["seed"]))
        strategy.save(path)
        atomic_write_json(record_path, {"key": shared, "fit": fit})
        return strategy, fit

    # parallel cells of one source: one fits, the rest read it back
    return computed_once(path.parent, f"{path.stem}.lock", read, compute)[0]


def source_run(out: str, key: dict, own: gym.Env, act: Callable, seeds: list[int]) -> tuple[dict[str, Any], bool]:
    """The source strategy's :func:`agents.hrl.evaluate` run on its own robot on the cell's evaluation seeds, and
    whether it was read back: kept beside the strategy (``<strategy>.eval-<hash>.json``) for its other targets'
    cells (the strategy is deterministic, so the run is the same)."""
    path, shared = strategy_path(out, key)
    run_key = {"strategy": shared, "eval_seeds": key["eval_seeds"]}
    file = path.with_name(f"{path.stem}.eval-{key_hash(run_key)}.json")

    def read() -> dict[str, Any] | None:
        try:
            stored = json.loads(file.read_text())
            return stored["run"] if stored.get("key") == run_key else None
        except (ValueError, OSError, AttributeError, KeyError):
            return None  # none yet, or unreadable: run it

    def compute() -> dict[str, Any]:
        run = evaluate(own, act, seeds)
        atomic_write_json(file, {"key": run_key, "run": run})
        return run

    return computed_once(path.parent, f"{file.stem}.lock", read, compute)


PART_FORMAT = "skill_envs.effect_transfer.translator_part/1"


def translator_part_keys(key: dict, config: EffectTranslatorConfig) -> dict[str, dict[str, Any]]:
    """What each half of a cell's effect translator depends on: ``forward`` (``f_S``) the source robot's data and
    the seed, whatever the target; ``inverse`` (``g_T``) the target's data of the task it is fitted on and the
    seed, whatever the source."""
    fits = {k: v for k, v in asdict(config).items() if k != "kind"}  # the workspace map is not part of a fit
    common = {"version": KEY_VERSION, "seed": key["seed"], "config": fits}
    held_out = key.get("inverse_data")
    return {"forward": {**common, "model": "f_S", "task": key["task"], "robot": key["source"],
                        "data": key["data"][key["source"]], "skill_model": key["skill_models"][key["source"]]},
            "inverse": {**common, "model": "g_T", "task": key["task"], "robot": key["target"],
                        "fitted_on": held_out["task"] if held_out else key["task"],
                        "data": held_out["data"] if held_out else key["data"][key["target"]],
                        "skill_model": key["skill_models"][key["target"]]}}


def _translator_part(out: str, part_key: dict, module: torch.nn.Module, fit: Callable[[], dict]) -> tuple[dict, bool]:
    """``module``'s weights and fit report from ``<out>/translator_parts`` when a part of this key is there (read
    back, ``True``), else fitted by ``fit()`` (which returns the report) and kept there."""
    folder = Path(out) / "translator_parts" / f"{part_key['task']}-{part_key['robot']}"
    path = folder / f"{part_key['model']}-seed{part_key['seed']}-{key_hash(part_key)}.pt"

    def read() -> dict | None:
        try:
            stored = torch.load(path, map_location="cpu", weights_only=True)
            if isinstance(stored, dict) and stored.get("format") == PART_FORMAT and stored.get("key") == part_key:
                module.load_state_dict(stored["state"])
                return stored["report"]
        except (OSError, RuntimeError, ValueError, KeyError, EOFError, pickle.UnpicklingError):
            pass  # none yet, or unreadable / of other shapes: fit it again
        return None

    def compute() -> dict:
        report = fit()
        with atomic_path(path) as tmp:
            torch.save({"format": PART_FORMAT, "key": part_key, "state": module.state_dict(), "report": report}, tmp)
        return report

    # parallel cells sharing this half: one fits, the rest read it back
    return computed_once(folder, f"{path.stem}.lock", read, compute)


def effect_translator(options: dict, key: dict, out: str, data: tuple[ExpertSkills, ExpertSkills],
                      envs: tuple[gym.Env, gym.Env]) -> tuple[EffectTranslator, EffectTranslatorReport, list[str]]:
    """The cell's effect translator (:func:`agents.effect_translator.fit_effect_translator`'s, bit for bit): its
    ``f_S`` fitted once per (task, source, seed) and its ``g_T`` once per (task, target, its data, seed), kept under
    ``<out>/translator_parts`` for the other cells that share them; also which halves were read back."""
    config = EffectTranslatorConfig(steps=options["fit_steps"], std_floor=STD_FLOOR["translator"])
    translator = new_effect_translator(*envs, config)
    keys = translator_part_keys(key, config)
    seed = key["seed"]
    forward, forward_read = _translator_part(out, keys["forward"], translator.forward_model,
                                             lambda: fit_forward_model(translator, data[0], envs[0], seed))
    inverse, inverse_read = _translator_part(out, keys["inverse"], translator.inverse,
                                             lambda: asdict(fit_inverse_model(translator, data[1], envs[1], seed)))
    read = [name for name, was in (("forward", forward_read), ("inverse", inverse_read)) if was]
    return translator, EffectTranslatorReport(**forward, inverse=inverse), read


def run_cell(options: dict, out: str, task: str, source: str, target: str, seed: int, command: str) -> tuple[dict, bool]:
    key = cell_key(options, out, task, source, target, seed)
    path = cell_path(out, key)
    if path.is_file():
        try:
            stored = json.loads(path.read_text())
        except ValueError:
            stored = None  # unreadable: run it again
        if stored is not None and stored.get("key") == key:
            missing = [m for m in cell_methods(options) if m not in stored["results"]]
            if not missing:
                return stored, False
            return _complete(stored, missing, options, out, path), True
    start = time.perf_counter()
    source_data, target_data = _cell_data(options, out, task, source, target)
    source_env, target_env = gym.make(skill_id(task, source)), gym.make(skill_id(task, target))
    own = TaskDictObservationWrapper(gym.make(skill_id(task, source)))
    strategy, strategy_fit = source_strategy(options, out, key, own,
                                             lambda: _strategy_data(options, out, key, source_data, own))
    act = _actor(strategy)
    seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + options["eval_episodes"]))
    own_run, run_read = source_run(out, key, own, act, seeds)
    diagnostics = {}
    if source_layouts(options, source, target) != "own":  # the source on the layouts it was given, on its own robot
        on_target = TaskDictObservationWrapper(gym.make(skill_id(task, source), layouts_of=target))
        diagnostics["source_on_target_layouts"] = _summary(evaluate(on_target, act, seeds))
        on_target.close()
    translator, translator_fit, read = effect_translator(options, key, out, (source_data, target_data),
                                                         (source_env, target_env))
    files = model_paths(path)
    strategy.save(files["strategy"])
    translator.save(files["effect_translator"])
    results, fits = zero_shot(list(cell_methods(options)), task, source, target, seed, act, seeds, own_run["skills"],
                              translator, (source_data, target_data),
                              key.get("baseline_iterations", BASELINE_ITERATIONS), options.get("corpus_dir"))
    for env in (source_env, target_env, own):
        env.close()
    cell = {"key": key, "results": {"source": _summary(own_run), **results},
            "fits": {"source_strategy": strategy_fit, "effect_translator": translator_fit.__dict__, **fits},
            "frame": translator.mapping.kind, "inverse_task": inverse_task(options, task),
            "models": {name: file.name for name, file in files.items()},
            "read_back": [*(["source_run"] if run_read else []), *read],  # shared with another cell, not rerun
            **({"diagnostics": diagnostics} if diagnostics else {}),
            "wall_s": time.perf_counter() - start, "machine": machine_info(),
            "command": command}
    atomic_write_json(path, cell)
    return cell, True


def hrl_baseline(folder: str | Path, task: str, robot: str, eval_seeds: list[int],
                 episodes: int = HRL_EPISODES) -> list[dict]:
    """The learnability ``ppo`` cells of ``robot``'s ``task`` skill env under ``folder`` that are the paper's HRL
    baseline of an effect-transfer row (:func:`baseline_cells`)."""
    return baseline_cells(folder, HRL_AGENT, task, robot, eval_seeds, episodes)


def baseline_cells(folder: str | Path, agent: str, task: str, robot: str, eval_seeds: list[int],
                   episodes: int = HRL_EPISODES) -> list[dict]:
    """The learnability cells of ``agent`` on ``robot``'s ``task`` under ``folder`` that are a target-robot baseline
    of an effect-transfer row: ``episodes`` training episodes (the paper's :data:`HRL_EPISODES`; a joint-space agent:
    as many episodes' low-level steps, on the low-level env), the same evaluation seeds, and for a skill-space agent
    raw skills of the shipped skill model; one per training seed."""
    joint = agent in JOINT_AGENTS
    found, model = {}, None if joint else file_sha256(shipped_model_path(robot))
    for file in sorted((Path(folder) / "cells" / f"{task}-{robot}" / agent).glob("seed*.json")):
        try:
            cell = json.loads(file.read_text())
            key = cell["key"]
        except (OSError, ValueError, KeyError):
            continue  # unreadable or foreign: not a baseline
        space = (key.get("env") == low_level_id(task, robot) if joint else
                 key.get("skill_action") == "raw" and key.get("skill_model_sha256") == model)
        if key.get("episodes") == episodes and key.get("eval_seeds") == list(eval_seeds) and space:
            found.setdefault(key["seed"], cell)
    return [found[seed] for seed in sorted(found)]


def _target_baselines(cells: list[dict], baselines: str | None,
                      hrl_episodes: int) -> dict[tuple[str, str, str, tuple[int, ...]], list[dict]]:
    """The baseline cells (:func:`baseline_cells`) of HRL and :data:`SAC_AGENTS` for every row's task, target
    robot and evaluation seeds, each read once: ``{(agent, task, target, eval_seeds): cells}`` (empty without
    ``baselines``)."""
    if not baselines:
        return {}
    rows = {(c["key"]["task"], c["key"]["target"], tuple(c["key"]["eval_seeds"])) for c in cells}
    return {(agent, task, target, seeds): baseline_cells(baselines, agent, task, target, list(seeds), hrl_episodes)
            for agent in (HRL_AGENT, *SAC_AGENTS) for task, target, seeds in rows}


def _sac_columns(found: dict[tuple, list[dict]]) -> tuple[str, ...]:
    """The :data:`SAC_AGENTS` with a cell of some row's target in ``found`` (their section columns)."""
    return tuple(agent for agent in SAC_AGENTS if any(v for k, v in found.items() if k[0] == agent))


def finetune_config(options: dict) -> SuccessFinetuneConfig:
    return SuccessFinetuneConfig(episodes=options["finetune_episodes"])


def finetune_path(cell_file: Path, config: SuccessFinetuneConfig) -> Path:
    """Where a cell's fine-tuning result lies: beside the cell, keyed by the cell and the fine-tuning config."""
    key = {"cell": cell_file.name, "finetune": asdict(config), "version": 1}
    return cell_file.with_name(f"{cell_file.stem}.finetune-{key_hash(key)}.json")


def run_finetune(options: dict, out: str, cell: dict, command: str) -> tuple[dict, bool]:
    """The cell's translated strategy fine-tuned on the target robot (``--finetune-episodes`` episodes through
    the cell's effect translator), scored on the cell's evaluation seeds; read back when done before."""
    cell_file = cell_path(out, cell["key"])
    config = finetune_config(options)
    path = finetune_path(cell_file, config)
    if path.is_file():
        try:
            return json.loads(path.read_text()), False
        except ValueError:
            pass  # unreadable: run it again
    start = time.perf_counter()
    key = cell["key"]
    own, strategy, env = cell_models(cell_file, key)
    source_env = gym.make(skill_id(key["task"], key["source"]))
    data = _task_data(_data(_data_config(options, out), key["task"], key["source"], source_env), own.task_obs_dim)
    report = success_finetune(strategy, data, env, config, seed=key["seed"])
    seeds = list(range(key["eval_seeds"][0], key["eval_seeds"][0] + key["eval_seeds"][1]))
    result = {"cell": cell_file.name, "config": asdict(config), "finetune": _score(env, _actor(strategy), seeds),
              "report": asdict(report), "wall_s": time.perf_counter() - start, "machine": machine_info(),
              "command": command}
    for e in (own, source_env, env):
        e.close()
    atomic_write_json(path, result)
    return result, True


def layout_mode(cell: dict) -> str:
    """The ``--source-layouts`` mode a cell's source strategy was fitted with (``own`` for the cells before it)."""
    return cell["key"].get("source_strategy", {}).get("layouts", {}).get("mode", "own")


def _rows(cells: list[dict], found: dict[tuple, list[dict]], with_layouts: bool = False,
          ) -> tuple[list[list[str]], list[list[str]], list[list[str]], dict[str, int]]:
    """The section's rows (one per task, pair, ``g_T`` data and source layouts, over the fit seeds; with their
    ``--source-layouts`` column when ``with_layouts``, and a column per SAC agent with cells in ``found``, the
    target-robot baselines of :func:`_target_baselines`), the baseline table's rows, the returns table's rows and
    the counts against the targets (``ft_all``: fine-tune >= every target-robot baseline of the row, HRL and SAC +
    HER, of ``ft_all_compared`` rows with them all)."""
    sac, columns = _sac_columns(found), _zero_shot_columns(cells)
    groups: dict[tuple[str, str, str, str, str], list[dict]] = {}
    for cell in cells:
        k = cell["key"]
        held_out = k.get("inverse_data", {}).get("task", k["task"])
        groups.setdefault((k["task"], k["source"], k["target"], held_out, layout_mode(cell)), []).append(cell)
    rows, baseline_rows, return_rows, met, doubled, ahead, compared = [], [], [], 0, 0, 0, 0
    tuned_ahead = tuned_rows = ft_hrl = ft_compared = ft_all = ft_all_compared = 0
    for (task, source, target, held_out, layouts), group in groups.items():
        pair = f"{source}->{target}"
        present = [m for m in METHODS + DIAGNOSTICS if all(m in c["results"] for c in group)]  # older cells: fewer
        stats = {m: success_summary([c["results"][m]["successes"] for c in group]) for m in ("source", *present)}
        retention = {m: stats[m]["mean"] / stats["source"]["mean"] if stats["source"]["mean"] else 0.0
                     for m in present}
        best = max((m for m in present if m not in OWN + DIAGNOSTICS),
                   key=lambda m: (retention[m], -METHODS.index(m)))
        target_ok = retention["effect"] >= RETENTION_TARGET[pair]
        twice = retention["effect"] >= 2 * retention[best]
        met, doubled = met + target_ok, doubled + twice
        seeds = tuple(group[0]["key"]["eval_seeds"])
        hrl = found.get((HRL_AGENT, task, target, seeds), [])
        tuned = [c["finetune"]["finetune"]["successes"] for c in group if "finetune" in c]
        tuned_stats = success_summary(tuned) if len(tuned) == len(group) else None
        if tuned_stats:
            tuned_ahead, tuned_rows = tuned_ahead + (tuned_stats["mean"] >= stats["effect"]["mean"]), tuned_rows + 1
        if hrl:
            hrl_stats = success_summary([c["eval"]["successes"] for c in hrl])
            zs_ahead = stats["effect"]["mean"] >= hrl_stats["mean"]
            ahead, compared = ahead + zs_ahead, compared + 1
            hrl_cells = [f"{_interval(hrl_stats)} ({_seeds(len(hrl))})",
                         "✓" if zs_ahead else "✗"]
            if tuned_stats:
                ft_hrl, ft_compared = ft_hrl + (tuned_stats["mean"] >= hrl_stats["mean"]), ft_compared + 1
        else:
            hrl_cells = ["—", "—"]
        others = {agent: found[(agent, task, target, seeds)] for agent in sac}
        other_stats = {agent: success_summary([c["eval"]["successes"] for c in found])
                       for agent, found in others.items() if found}
        sac_cells = [f"{_interval(other_stats[a])} ({_seeds(len(others[a]))})" if a in other_stats else "—"
                     for a in sac]
        if tuned_stats and hrl and len(other_stats) == len(sac):
            best_baseline = max([hrl_stats["mean"], *(v["mean"] for v in other_stats.values())])
            ft_all, ft_all_compared = ft_all + (tuned_stats["mean"] >= best_baseline), ft_all_compared + 1
        data_label = "same task" if held_out == task else f"{held_out} (held out)"
        improved = [c.get("fits", {}).get("source_strategy", {}).get("self_improve") for c in group]
        own_episodes = (" / ".join(f"{r['episodes']}" for r in improved) if all(improved) else "0")
        rows.append([task, pair, group[0]["frame"], data_label, *([layouts] if with_layouts else []), str(len(group)),
                     _interval(stats["source"]),
                     own_episodes,
                     _interval(stats["effect"]),
                     f"{retention['effect']:.0%} (≥{RETENTION_TARGET[pair]:.0%} {'✓' if target_ok else '✗'})",
                     f"{LABEL[best]}: {retention[best]:.0%} ({'✓' if twice else '✗'} ≥ 2×)",
                     _interval(tuned_stats) if tuned_stats else "—", *hrl_cells, *sac_cells])
        baseline_rows.append([task, pair, data_label, *(_interval(stats[m]) if m in stats else "—" for m in columns)])
        mean = lambda values: f"{np.mean(values):.1f}"
        paper = PAPER_TABLE2.get((pair, task))
        return_rows.append([task, pair, data_label, mean([c["results"]["source"]["mean_return"] for c in group]),
                            mean([c["mean_return"] for c in hrl]) if hrl else "—",
                            mean([c["results"]["effect"]["mean_return"] for c in group]),
                            mean([c["finetune"]["finetune"]["mean_return"] for c in group]) if tuned_stats else "—",
                            " / ".join(f"{paper[k]:.1f}" for k in ("source", "hrl", "zero_shot", "finetune"))
                            if paper else "—"])
    counts = {"rows": len(rows), "met": met, "doubled": doubled, "ahead": ahead, "compared": compared,
              "tuned_ahead": tuned_ahead, "tuned_rows": tuned_rows, "ft_hrl": ft_hrl, "ft_compared": ft_compared,
              "ft_all": ft_all, "ft_all_compared": ft_all_compared}
    return rows, baseline_rows, return_rows, counts


def _zero_shot_columns(cells: list[dict]) -> tuple[str, ...]:
    """The zero-shot table's columns: every method, and the diagnostics some cell ran."""
    return METHODS + tuple(m for m in DIAGNOSTICS if any(m in c["results"] for c in cells))


def _interval(stats: dict[str, float]) -> str:
    """``51% [45%, 55%]``: a success summary's mean and 95% interval."""
    return f"{stats['mean']:.0%} [{stats['low']:.0%}, {stats['high']:.0%}]"


def _layout_rows(cells: list[dict]) -> list[list[str]]:
    """Rows of the cells with ``--source-layouts`` (their ``source_on_target_layouts`` diagnostic): the source
    on its own layouts, on the target's layouts placed on its table, and the effect zero-shot over the latter."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for cell in cells:
        if "source_on_target_layouts" in cell.get("diagnostics", {}):
            k = cell["key"]
            groups.setdefault((k["task"], k["source"], k["target"]), []).append(cell)
    rows = []
    for (task, source, target), group in groups.items():
        own, placed, effect = (success_summary([c[part][name]["successes"] for c in group])
                               for part, name in (("results", "source"), ("diagnostics", "source_on_target_layouts"),
                                                  ("results", "effect")))
        kept = f"{effect['mean'] / placed['mean']:.0%}" if placed["mean"] else "—"
        rows.append([task, f"{source}->{target}", group[0]["key"]["source_strategy"]["layouts"]["mode"],
                     str(len(group)), _interval(own), _interval(placed), _interval(effect), kept])
    return rows


def summary_counts(cells: list[dict], baselines: str | None = None, hrl_episodes: int = HRL_EPISODES) -> dict[str, int]:
    """The section's counts against the targets: ``rows``, ``met`` (retention target), ``doubled`` (>= 2x
    the best baseline's retention), ``ahead`` of ``compared`` (zero-shot >= HRL), and the fine-tune counts."""
    return _rows(cells, _target_baselines(cells, baselines, hrl_episodes))[3]


def section(cells: list[dict], command: str, out: str, baselines: str | None = None,
            hrl_episodes: int = HRL_EPISODES, figure: str | None = None, title: str = TITLE) -> str:
    head = f"## {title}\n\n"
    if not cells:
        return head + f"No finished cells under `{out}` yet (`{command}`).\n"
    modes = sorted({layout_mode(c) for c in cells})
    with_layouts = modes != ["own"]
    found = _target_baselines(cells, baselines, hrl_episodes)
    sac = _sac_columns(found)
    rows, baseline_rows, return_rows, counts = _rows(cells, found, with_layouts)
    budget = next((c["finetune"]["config"]["episodes"] for c in cells if "finetune" in c), None)
    sac_headers = [{"sac_her": f"SAC+HER on the target (skill, {hrl_episodes} ep.)",
                    "sac_her_joint": "SAC+HER on the target (joint, same low-level steps)"}[a] for a in sac]
    table = markdown_table(["task", "pair", "frame", "g_T data", *(["source layouts"] if with_layouts else []),
                            "seeds", "source (own robot)",
                            "source's own episodes", LABEL["effect"], "effect retention", "best baseline: retention",
                            f"fine-tune ({budget or '—'} ep.)", f"HRL on the target (PPO, {hrl_episodes} ep.)",
                            "effect ≥ HRL", *sac_headers], rows,
                           "llll" + "l" * with_layouts + "lrrrrlrrl" + "r" * len(sac))
    columns = _zero_shot_columns(cells)
    baseline_table = markdown_table(["task", "pair", "g_T data", *(LABEL[m] for m in columns)], baseline_rows,
                                    "lll" + "r" * len(columns))
    return_table = markdown_table(["task", "pair", "g_T data", "source (own robot)", "HRL", LABEL["effect"],
                                   "fine-tune", "paper S / HRL / ZS / FT"], return_rows, "lllrrrrl")
    layout_rows = _layout_rows(cells)
    layout_table = ("" if not layout_rows else
                    "\n\nThe source strategy on its own robot, on its own layouts and on the target robot's layouts "
                    "placed on its table (the same evaluation seeds; layouts that would land off its table are its "
                    "own), beside the effect zero-shot on the target: what translation keeps of what the source can "
                    "do on those layouts:\n\n" + markdown_table(
                        ["task", "pair", "source layouts", "seeds", "source (own layouts)",
                         "source (target's layouts)", LABEL["effect"], "effect / source (target's layouts)"],
                        layout_rows, "lllrrrrr"))
    machine = cells[0]["machine"]
    first = cells[0]["key"]
    improve = first.get("source_strategy", {}).get("self_improve")
    improve_text = (f", then up to {improve['rounds']} rounds of self-imitation on its own robot "
                    f"(`agents.success_finetune.self_improve`: {improve['episodes']} episodes a round, the successful "
                    f"ones imitated, the best round by {improve['validation_episodes']} validation seeds (7000000+), "
                    f"stopping at {improve['target']:.0%}; *source's own episodes*: those rounds' and validations' "
                    "episodes per fit seed, never counted against the target robot)" if improve else "")
    data = first["data"][first["source"]]
    fit = first.get("source_strategy", {}).get("fit")
    fit_text = (f"{fit['steps']:,} steps, the cell's seed, the last step's weights" if fit and fit["keep"] == "last" else
                f"{(fit or {}).get('steps', first['fit_steps']):,} steps, the cell's seed, the weights of the check "
                "with the lowest held-out NLL")
    layouts_text = ("" if not with_layouts else
                    " (*source layouts*, a column of the table: "
                    + "; ".join(f"`{m}`: {LAYOUTS_TEXT[m]}" for m in modes)
                    + "; `--source-layouts`; still source-robot episodes)")
    commits = ", ".join(dict.fromkeys(commit_label(c["machine"]) for c in cells))
    hrl_text = (f" **HRL**: the paper's baseline on the target robot, PPO on its raw skills for {hrl_episodes} "
                f"episodes (`skill-bench learnability --agents ppo` cells under `{baselines}`, mean over their "
                "training seeds, the same evaluation seeds)." if baselines else
                " **HRL**: not given (pass `--baselines` a `skill-bench learnability --agents ppo` folder).")
    sac_text = ("" if not sac else
                " **SAC+HER on the target**: the learnability benchmark's standard agents on the target robot "
                f"(`skill-bench learnability --agents {','.join(sac)}` cells under the same folder: SB3 SAC + "
                "`HerReplayBuffer` with SB3's defaults, in its raw skill space for "
                f"{hrl_episodes} episodes and in its joint space for as many low-level steps; mean over their "
                "training seeds, the same evaluation seeds; — where a row's target has none).")
    c = counts
    all_text = (f", ≥ every target-robot baseline (HRL, {', '.join(BASELINE_LABEL[a] for a in sac)}) in "
                f"{c['ft_all']} of {c['ft_all_compared']}" if sac else "")
    summary = (f"**Retention target met in {c['met']} of {c['rows']} rows; ≥ 2× the best baseline in {c['doubled']} "
               f"of {c['rows']}; effect zero-shot ≥ HRL in {c['ahead']} of {c['compared']} rows with an HRL baseline; "
               f"fine-tune ≥ zero-shot in {c['tuned_ahead']} of {c['tuned_rows']} fine-tuned rows, ≥ HRL in "
               f"{c['ft_hrl']} of {c['ft_compared']}{all_text}.**")
    tuned_text = (f" **fine-tune**: the translated strategy after {budget} target-robot episodes "
                  "(`agents.success_finetune`: it samples its skills, the pairs of the episodes that succeed are "
                  "imitated beside its original data, 2,000 Adam steps from its own weights; the translator "
                  "unchanged), scored like zero-shot." if budget else "")
    return (head + f"Generated by `{command}` from the cell files under `{out}`; commits of the cells: {commits}; "
            f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs, "
            f"{machine.get('date', '?')}. The source strategy is a mixture clone (`agents.skill_clone`) of the source "
            "robot's scripted expert choosing skills, on the **task observation only** (task part + goals), fitted "
            f"on {data['expert_episodes']} closed-loop + {data.get('window_episodes', 0)} window expert episodes"
            f"{layouts_text} ({fit_text}){improve_text}; it never trains on the target robot. "
            "Zero-shot: closed "
            "loop on the target robot, one source skill per skill step. **effect**: `agents.effect_translator` (the "
            "source skill's end-effector / gripper effect by a forward model of the source, the target skill of "
            "that effect by an inverse model of the target, both fitted on each robot's own expert data; *g_T "
            "data*: the target's data of the scored task, or of the other object task, so that the target robot "
            "never saw a demonstration of the task it is scored on) with observations in the source's frame "
            "(`skill_envs.frames`: shift, or mirror between the arms of one robot); **density**: the shipped "
            "translator; **effect (open loop)**: the source strategy's skill sequence on its own robot (same "
            "evaluation seed) replayed blind through the effect translator, each skill translated from the target's "
            "state at its step; "
            "**identity**: none; **random**: a fixed random rotation of the skill (`RandomTranslator`, "
            "the cell's seed); **domain-adv.** / **CycleGAN**: the Table 1 baselines (`agents.translators`, "
            f"{first.get('baseline_iterations', BASELINE_ITERATIONS):,} iterations, the cell's seed) trained on the "
            "two robots' closed-loop expert skill sequences of the cell "
            "(unpaired, unlabelled); **state imitation**: the Table 1 baseline (`agents.translators.state_imitation`) "
            f"on {STATE_IMITATION_SKILLS} of the cell's closed-loop source expert skills, each decoded from its start "
            "state on the source robot, its end-effector path carried onto the target's table through the cell's "
            "frame (orientations as turns from home) and followed there by IK, the target's states encoded, and a "
            "regression translator fitted on the pairs (the cell's seed); "
            + ("**label-oracle (frame, diagnostic)**: not a method and never a baseline (it reads the corpora's true "
               "skill labels, `benchmarks.experiments.label_oracle`): the shipped density translation snapped to the "
               "target corpus skill nearest to it among those of the source skill's label; "
               if "label_oracle_frame" in columns else "") +
            "*(frame)*: the same source-frame observations, *(raw)*: the target's own "
            "coordinates, *(open loop)*: the source strategy's skill sequence on its own robot (same evaluation "
            f"seed) translated and replayed blind, as the paper's zero-shot.{tuned_text}{hrl_text}{sac_text} "
            f"Success: final-step `is_success` on {first['eval_seeds'][1]} "
            f"fixed seeds ({first['eval_seeds'][0]}+), mean over fit seeds [95% percentile bootstrap; over episodes with one "
            "seed]. **retention** = zero-shot / source success; targets (issue 17): ≥ 80% on "
            "BaxterRight->BaxterLeft, ≥ 60% on the Sawyer pairs, ≥ 2× the best baseline's; zero-shot ≥ HRL in at "
            f"least 7 of 9 cells.\n\n{summary}\n\n" + table
            + (f"\n\nSuccess against target-robot episodes (HRL from scratch vs the translated strategy, zero-shot "
               f"and fine-tuned):\n\n![Table 2 success curves]({figure})" if figure else "")
            + layout_table
            + "\n\nZero-shot success through every translator "
            "(the baselines of the retention column; the same strategy, cells and evaluation seeds):\n\n"
            + baseline_table + "\n\nMean episode return beside the paper's (its Table 2: source / HRL / zero-shot / "
            "fine-tune; its envs, rewards and horizons, not ours, so only the order within a row compares; our "
            "returns are the shaped rewards of `skill_envs.tasks`):\n\n" + return_table + "\n")


def _seeds(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def plot_curves(cells: list[dict], baselines: str | None, path: str | Path,
                hrl_episodes: int = HRL_EPISODES) -> Path | None:
    """Success against target-robot episodes, one panel per (task, pair, ``g_T`` data): the HRL baseline's learning curve from
    scratch (mean over its training seeds, min..max band; its curve points are scored on the first 20 evaluation
    seeds, the last on all), the translated strategy at 0 episodes (effect zero-shot) and after fine-tuning (mean
    over fit seeds), the source's own success as a dashed line; written atomically. ``None`` without cells."""
    groups: dict[tuple[str, str, str, str], list[dict]] = {}
    for cell in cells:
        k = cell["key"]
        groups.setdefault((k["task"], k["source"], k["target"], k.get("inverse_data", {}).get("task", k["task"])),
                          []).append(cell)
    if not groups:
        return None
    cols = min(3, len(groups))
    rows = -(-len(groups) // cols)
    fig = Figure(figsize=(4.0 * cols, 2.8 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, ((task, source, target, held_out), group) in zip(axes.flat, groups.items()):
        hrl = hrl_baseline(baselines, task, target, group[0]["key"]["eval_seeds"], hrl_episodes) if baselines else []
        curves = [c["curve"] for c in hrl if len(c.get("curve", [])) > 1]
        if curves:
            n = min(len(c) for c in curves)
            x = [p["episodes"] for p in curves[0][:n]]
            y = np.array([[p["success_rate"] for p in c[:n]] for c in curves])
            ax.plot(x, y.mean(0), marker="o", ms=3, color="tab:grey", label=f"HRL from scratch ({_seeds(len(curves))})")
            if len(curves) > 1:
                ax.fill_between(x, y.min(0), y.max(0), color="tab:grey", alpha=0.2)
        zero = np.mean([np.mean(c["results"]["effect"]["successes"]) for c in group])
        tuned = [c["finetune"] for c in group if "finetune" in c]
        if len(tuned) == len(group):
            budget = tuned[0]["config"]["episodes"]
            ax.plot([0, budget], [zero, np.mean([np.mean(t["finetune"]["successes"]) for t in tuned])], marker="s", ms=4,
                    color="tab:blue", label=f"translated: zero-shot, fine-tune ({_seeds(len(group))})")
        else:
            ax.plot([0], [zero], marker="s", ms=4, color="tab:blue", label=f"translated zero-shot ({_seeds(len(group))})")
        ax.axhline(np.mean([np.mean(c["results"]["source"]["successes"]) for c in group]), color="tab:green", lw=0.9,
                   ls="--", label="source on its own robot")
        title = f"{task} {source}->{target}" + (f" (g_T on {held_out})" if held_out != task else "")
        success_panel(ax, title, "target-robot episodes", legend="center right")
    for ax in list(axes.flat)[len(groups):]:
        ax.set_visible(False)
    fig.tight_layout()
    return save_png(fig, Path(path), dpi=90)


def write_effect_gif(cell_file: str | Path, path: str | Path, *, every: int = 4, width: int = 320,
                     height: int = 240) -> tuple[Path, int]:
    """The GIF of one cell: its saved source strategy on the source robot (left) and, through its saved effect
    translator, on the target robot (right), on the cell's first evaluation seed that both solved. Each episode
    is replayed and must end as the cell recorded it (``RuntimeError`` otherwise: the models or the simulation
    changed since). Returns the GIF's path and the seed."""
    cell_file = Path(cell_file)
    cell = json.loads(cell_file.read_text())
    key, results = cell["key"], cell["results"]
    both = [i for i, (a, b) in enumerate(zip(results["source"]["successes"], results["effect"]["successes"]))
            if a and b]
    if not both:
        raise ValueError(f"{cell_file}: no evaluation seed is solved by both the source strategy and its translation")
    seed = key["eval_seeds"][0] + both[0]
    task, source, target = key["task"], key["source"], key["target"]
    own, strategy, translated = cell_models(cell_file, key, render_mode="rgb_array", width=width, height=height)
    act = _actor(strategy)
    runs = []
    try:
        for env in (own, translated):
            infos: list[dict] = []
            frames, total = record_frames(env, act, seed, every, infos)
            runs.append((frames, total, bool(infos[-1].get("is_success", False))))
    finally:
        own.close()
        translated.close()
    if not (runs[0][2] and runs[1][2]):
        raise RuntimeError(f"{cell_file}, seed {seed}: the cell recorded a success on both robots, the replay gives "
                           f"source {runs[0][2]}, zero-shot {runs[1][2]}; rerun the cell")
    frames = side_by_side(runs[0][0], runs[1][0], (f"{source} (source) {task}, seed {seed}: success",
                                                   f"{target} zero-shot, effect translator: success"))
    return save_gif(frames, path), seed


def best_cell_file(cells: list[dict], out: str) -> Path | None:
    """The file of the cell with the best effect success that saved its models (None if none did)."""
    ranked = sorted(cells, key=lambda c: -c["results"]["effect"]["success_rate"])
    for cell in ranked:
        file = cell_path(out, cell["key"])
        if has_models(file):
            return file
    return None


def cell_with_finetune(path: Path, config: SuccessFinetuneConfig | None) -> dict:
    """A cell file's contents, with its fine-tuning result under ``finetune`` where ``config``'s file exists."""
    cell = json.loads(path.read_text())
    tuned = finetune_path(path, config) if config is not None else None
    if tuned is not None and tuned.is_file():
        cell["finetune"] = json.loads(tuned.read_text())
    return cell


def matching_cells(options: dict, out: str) -> list[dict]:
    config = finetune_config(options) if options.get("finetune_episodes") else None
    found = []
    for cell_options, task, source, target, seed in each_cell(options):
        path = cell_path(out, cell_key(cell_options, out, task, source, target, seed))
        if path.is_file():
            found.append(cell_with_finetune(path, config))
    return found


def run_one(options: dict, out: str, task: str, source: str, target: str, seed: int, command: str,
            log: Callable[[str], None] = lambda line: print(line, flush=True)) -> Path:
    """One cell and its fine-tuning (each read back when done before), a line of results each; the cell's
    file."""
    cell, ran = run_cell(options, out, task, source, target, seed, command)
    r = cell["results"]
    how = f"{cell['wall_s']:.0f} s" if ran else "done before, skipped"
    log(f"{task} {source}->{target} seed {seed} (g_T on {inverse_task(options, task)}): source "
        f"{r['source']['success_rate']:.0%}"
        + "".join(f" ({v['success_rate']:.0%} on the target's layouts)" for v in cell.get("diagnostics", {}).values())
        + ", " + ", ".join(f"{LABEL[m]} {r[m]['success_rate']:.0%}" for m in cell_methods(options)) + f" ({how})")
    if options["finetune_episodes"]:
        tuned, ran = run_finetune(options, out, cell, command)
        report = tuned["report"]
        how = f"{tuned['wall_s']:.0f} s" if ran else "done before, skipped"
        log(f"  fine-tune, {len(report['seeds'])} target episodes ({int(sum(report['successes']))} successful): "
            f"{tuned['finetune']['success_rate']:.0%} ({how})")
    return cell_path(out, cell["key"])


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    options = _options(args)  # every option checked before a folder is made
    leaderboard = leaderboard_and_out(args)
    command = shlex.join(["skill-bench", *argv])
    torch.set_num_threads(args.threads)

    def busy(holder: str, path: str) -> Exception:
        return ValueError(f"another skill-bench effect-transfer run holds {path} ({holder}); wait or pass another --out")

    with exclusive_lock(Path(args.out) / ".effect_transfer.lock", busy):
        start = time.perf_counter()
        if not args.report_only:
            for cell_options, task, source, target, seed in each_cell(options):
                run_one(cell_options, args.out, task, source, target, seed, command)
        cells = matching_cells(options, args.out)
        png = plot_curves(cells, args.baselines, Path(args.out) / "curves.png")
        link = None
        if png is not None:
            base = Path(leaderboard).resolve().parent if leaderboard else Path.cwd()
            link = Path(os.path.relpath(png.resolve(), base)).as_posix()
        text = section(cells, command, args.out, args.baselines, figure=link, title=args.title)
        if leaderboard:
            write_section(leaderboard, args.section, text)
        if args.gif:
            file = best_cell_file(cells, args.out)
            if file is None:
                raise ValueError(f"--gif {args.gif}: no cell of this run under {args.out} saved its models; rerun "
                                 "one (delete its file) with this version")
            gif, seed = write_effect_gif(file, args.gif)
            print(f"effect-transfer: {gif} from {file} (evaluation seed {seed})")
    print(f"effect-transfer: {time.perf_counter() - start:.0f} s; cells under {args.out}/cells"
          + (f", section '{args.section}' of {leaderboard}" if leaderboard else ""))
    return 0


__all__ = [
    "DIAGNOSTICS",
    "METHODS",
    "PAIRS",
    "SECTION",
    "add_arguments",
    "best_cell_file",
    "cell_key",
    "cell_methods",
    "hrl_baseline",
    "model_paths",
    "run_cell",
    "run_from_args",
    "run_one",
    "section",
    "summary_counts",
    "write_effect_gif",
    "zero_shot",
]
