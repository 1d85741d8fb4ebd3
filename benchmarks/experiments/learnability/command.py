"""``skill-bench learnability``: its options (the fields of :class:`LearnabilityConfig`) and its run."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

from benchmarks.experiments.learnability.cells import run
from benchmarks.experiments.learnability.config import (
    SECTION,
    SKILL_ACTIONS,
    TITLE,
    LearnabilityConfig,
    check_config,
    parse_env,
)
from benchmarks.experiments.learnability.report import write_report
from benchmarks.harness import options
from benchmarks.harness.locks import exclusive_lock
from benchmarks.harness.options import robot_items, split_list
from benchmarks.harness.paths import leaderboard_and_out
from skill_envs.registration import skill_id

_BY_HAND = ("skill_models", "state_priors", "effect_charts")
"""Fields whose option is declared by hand (``dict`` fields: ``--skill-model ROBOT=PATH``, repeatable)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench learnability``: the fields of :class:`LearnabilityConfig`, and where the section
    goes."""
    options.add_config_arguments(parser, LearnabilityConfig, exclude=_BY_HAND, overrides={
        "envs": {"metavar": "ID"}, "seeds": {"type": str}, "skill_action": {"choices": SKILL_ACTIONS}})
    parser.add_argument(options.flag("skill_model"), action="append", default=[], metavar="ROBOT=PATH",
                        help=options.field_help(LearnabilityConfig)["skill_models"])
    parser.add_argument(options.flag("state_prior"), action="append", default=[], metavar="ROBOT=PATH",
                        help=options.field_help(LearnabilityConfig)["state_priors"])
    parser.add_argument(options.flag("effect_chart"), action="append", default=[], metavar="ROBOT=PATH",
                        help=options.field_help(LearnabilityConfig)["effect_charts"])
    options.add_section_arguments(parser, SECTION, TITLE)
    parser.add_argument("--leaderboard", default=None, help="Markdown file whose section is regenerated "
                                                            "(default leaderboard.md)")
    parser.add_argument("--no-leaderboard", action="store_true", help="do not touch any leaderboard file")
    parser.add_argument("--figure", default=None, metavar="PNG",
                        help="where the learning curves go, linked from the section (default <out>/curves.png; "
                             "e.g. docs/figures/learnability/NAME.png for a committed leaderboard)")


def _seeds(values) -> tuple[int, ...]:
    seeds = []
    for text in split_list(values):
        try:
            seeds.append(int(text))
        except ValueError:
            raise ValueError(f"--seeds {text!r} is not an integer; pass e.g. --seeds 0,1,2") from None
    return tuple(seeds)


def config_from_args(args: argparse.Namespace) -> LearnabilityConfig:
    """The checked config of the parsed options (``ValueError`` naming the option otherwise)."""
    models = robot_items(args.skill_model, "--skill-model")
    priors = robot_items(args.state_prior, "--state-prior")
    charts = robot_items(args.effect_chart, "--effect-chart")
    seeds = _seeds(args.seeds)
    envs = [skill_id(*parse_env(e)) for e in (args.envs or [])]  # a low-level id names its skill twin
    if len(set(envs)) != len(envs):
        raise ValueError(f"--envs names an env twice: {args.envs}")
    config = options.config_from_args(LearnabilityConfig, args, exclude=_BY_HAND, envs=tuple(envs),
                                      agents=tuple(split_list(args.agents)), seeds=seeds, skill_models=models,
                                      state_priors=priors, effect_charts=charts)
    check_config(config)
    return config


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Run every missing cell under one lock on ``--out``, then draw the curves and write the section."""
    if args.no_leaderboard and args.leaderboard is not None:
        raise ValueError("--leaderboard and --no-leaderboard contradict each other; pass one")
    options.check_section(args.section)
    if args.figure is not None and Path(args.figure).suffix.lower() != ".png":
        raise ValueError(f"--figure {args.figure}: the curves are a PNG; pass a path ending in .png")
    config = config_from_args(args)  # every option checked before a folder is made
    leaderboard = leaderboard_and_out(args)
    command = shlex.join(["skill-bench", *argv])

    def busy(holder: str, path: str) -> Exception:
        return ValueError(f"another skill-bench learnability run holds {path} ({holder}); wait for it or pass "
                          "another --out")

    with exclusive_lock(Path(config.out) / ".learnability.lock", busy):
        start = time.perf_counter()
        run(config, command=command)
        png, _ = write_report(config, command, leaderboard, args.section, args.title, args.figure)
    print(f"learnability: {time.perf_counter() - start:.0f} s; cells under {config.out}/cells"
          + (f", curves {png}" if png else "") + (f", section '{args.section}' of {leaderboard}" if leaderboard else ""))
    return 0


__all__ = ["add_arguments", "config_from_args", "run_from_args"]
