"""``skill-bench transfer``: its options are :class:`CellConfig`'s fields (name, type, default and help from
the field and its docstring, through :mod:`benchmarks.harness.options`), ``--pair`` for source and target,
``--skill-model`` for the skill models, then the options of the ``table2_returns`` section it writes."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import time

import torch

from benchmarks.experiments.transfer.cell import run_cell
from benchmarks.experiments.transfer.config import ALL_METHODS, PAIRS, CellConfig, CellSpec, parse_pair
from benchmarks.experiments.transfer.report import TABLE2_TITLE, write_table2
from benchmarks.harness import options
from benchmarks.harness.options import robot_items
from skill_envs.common import machine_info
from skill_envs.tasks import TASKS

_BY_HAND = ("source", "target", "skill_models")
"""CellConfig fields with an option of another shape: ``--pair`` (source and target), ``--skill-model``."""
_OVERRIDES = {
    "task": {"choices": sorted(TASKS)},
    "finetune_value_warmup": {"metavar": "ROLLOUTS"},
    "methods": {"choices": ALL_METHODS},
    "gif": {"action": "store_true"},
}
"""argparse keywords beyond the field's own: choices, a metavar, ``--gif`` as a plain switch."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pair", help=f"SOURCE->TARGET, e.g. {PAIRS[2]} (paper pairs: {', '.join(PAIRS)})")
    options.add_config_arguments(parser, CellSpec, exclude=_BY_HAND, overrides=_OVERRIDES)
    parser.add_argument("--skill-model", action="append", default=[], metavar="ROBOT=PATH",
                        help="skill model file for a robot instead of the shipped one (repeatable)")
    options.add_config_arguments(parser, CellConfig, exclude=[f.name for f in dataclasses.fields(CellSpec)],
                                 overrides=_OVERRIDES)
    parser.add_argument("--leaderboard", default="leaderboard.md", help="write the table2_returns section here ('' to skip)")
    parser.add_argument("--table-only", action="store_true", help="only rebuild the table2_returns section from the JSONs")
    parser.add_argument("--table-translator", default=None, help="only cells of this translator label in table2_returns")
    parser.add_argument("--section", default="table2_returns",
                        help="leaderboard section written (another name keeps the main table2_returns, e.g. for a table "
                             "with another source budget)")
    parser.add_argument("--title", default=TABLE2_TITLE, help="heading of the written section")
    parser.add_argument("--figures", default=None,
                        help="copy each table row's curves / GIF here and link them in the section "
                             "(e.g. docs/figures/transfer)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")


def config_from_args(args: argparse.Namespace) -> CellConfig:
    if not args.pair or not args.task:
        raise ValueError("--pair and --task are required (unless --table-only)")
    source, target = parse_pair(args.pair)
    return options.config_from_args(CellConfig, args, source=source, target=target,
                                    skill_models=robot_items(args.skill_model, "--skill-model"))


def _print_results(results: dict, seconds: float) -> None:
    """Each method's return and success, episodes to reach the HRL final return, the figure and time."""
    for name in ALL_METHODS:
        m = results["methods"].get(name)
        if m is not None:
            budget = f"; {m['train_episodes']} episodes, {m['low_level_steps']} low-level steps" \
                if "low_level_steps" in m else ""
            print(f"{name:>20}: return {m['mean_return']:8.2f} ± {m['std_return']:.2f}  "
                  f"success {m['success_rate']:.0%}  ({m.get('wall_s', 0):.1f} s{budget})")
    reach = results.get("episodes_to_reach_hrl_final")
    if reach:
        print(f"episodes to reach HRL final return {reach['threshold_hrl_final_return']:.2f}: "
              f"HRL {reach.get('hrl')}, fine-tune {reach.get('finetune')}")
    print(f"{results.get('curves_png', '')}  ({seconds:.1f} s; skipped {results['timings']['last_run_skipped']})")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    torch.set_num_threads(max(1, args.threads))
    command = shlex.join(["skill-bench", *argv])
    if not args.table_only:
        config = config_from_args(args)
        start = time.perf_counter()
        results = run_cell(config, command=command, machine=machine_info())
        _print_results(results, time.perf_counter() - start)
    if args.leaderboard:
        path = write_table2(args.out_dir, args.leaderboard, args.table_translator, args.figures, args.section,
                            args.title)
        print(f"{args.section} -> {path}")
    return 0
