"""``skill-bench train-prior``: fit a robot's state-conditioned skill prior ``p(z | s)`` to its corpus.

The prior belongs to one skill model file (its sha256 is recorded); ``SkillEnv(skill_action="prior")`` acts in
its coordinates. Every field of :class:`agents.state_prior.StatePriorConfig` is an option. Shipping the prior
of the shipped model (the default ``--out``)::

    skill-bench train-prior --robot Sawyer
"""

from __future__ import annotations

import argparse
import json
import shlex

from agents.state_prior import StatePriorConfig, train_state_prior
from benchmarks.harness.options import add_config_arguments, config_from_args
from benchmarks.harness.paths import check_output_path
from skill_envs.robots import ROBOT_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, StatePriorConfig, overrides={"robot": {"choices": list(ROBOT_NAMES)}})


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    config = config_from_args(StatePriorConfig, args)
    if config.out:
        check_output_path(config.out, "--out")
    path, metrics = train_state_prior(config, command=shlex.join(["skill-bench", *argv]))
    summary = {k: v for k, v in metrics.items() if k != "history"}
    print(f"state prior {path}: {json.dumps(summary)}")
    return 0


__all__ = ["add_arguments", "run_from_args"]
