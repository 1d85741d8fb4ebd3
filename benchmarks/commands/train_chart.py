"""``skill-bench train-chart``: fit a robot's effect chart (skills addressed by their effect) on play in its
skill envs.

The chart belongs to one skill model file (its sha256 is recorded); ``SkillEnv(skill_action="effect")`` acts
through it. Every field of :class:`agents.effect_chart.EffectChartConfig` is an option. Shipping the chart of
the shipped model (the default ``--out``)::

    skill-bench train-chart --robot Sawyer --workers 2
"""

from __future__ import annotations

import argparse
import json
import shlex

from agents.effect_chart import EffectChartConfig, train_effect_chart
from benchmarks.harness.options import add_config_arguments, config_from_args
from benchmarks.harness.paths import check_output_path
from skill_envs.robots import ROBOT_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, EffectChartConfig, overrides={"robot": {"choices": list(ROBOT_NAMES)}})


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    config = config_from_args(EffectChartConfig, args)
    if config.out:
        check_output_path(config.out, "--out")
    path, metrics = train_effect_chart(config, command=shlex.join(["skill-bench", *argv]))
    summary = {k: v for k, v in metrics.items() if k != "history"}
    print(f"effect chart {path}: {json.dumps(summary)}")
    return 0


__all__ = ["add_arguments", "run_from_args"]
