"""``skill-bench speed``: its options, one per :class:`SpeedConfig` field (name, type, default and help from the
field), plus the switches that turn rows off, ``--quick`` and ``--strict``."""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from benchmarks.harness import options
from benchmarks.harness.options import add_config_arguments
from benchmarks.speed.env_speed.config import (
    DEFAULT_NATIVE_NUM_ENVS,
    DEFAULT_SKILL_NATIVE_ENV,
    QUICK_SIZES,
    SIZE_FIELDS,
    SpeedConfig,
)
from benchmarks.speed.env_speed.measurement import run_benchmark

RENAME = {"env_ids": "envs", "async_env_id": "async_env", "native_num_envs": "native_envs",
          "skill_native_env_id": "skill_native_env"}
"""SpeedConfig field -> its option (``--envs``, ``--async-env``, ...)."""


def _overrides() -> dict[str, dict[str, Any]]:
    """Option keywords that differ from the field: the sizes default to None so that ``--quick`` can pick them,
    ``--envs`` defaults to all envs, and the native rows are on by default on the command line."""
    docs = options.field_help(SpeedConfig)
    sizes = {name: {"default": None, "help": f"{docs[name]} (default: {getattr(SpeedConfig, name)}; --quick "
                                             f"{QUICK_SIZES[name]})"} for name in SIZE_FIELDS}
    return {**sizes,
            "env_ids": {"default": None, "metavar": "ID"},
            "async_env_id": {"metavar": "ID"},
            "native_num_envs": {"default": DEFAULT_NATIVE_NUM_ENVS, "metavar": "N"},
            "skill_native_env_id": {"default": DEFAULT_SKILL_NATIVE_ENV, "metavar": "ID"}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``speed`` options (``skill-bench speed``)."""
    group = parser.add_argument_group("env speed")
    add_config_arguments(group, SpeedConfig, rename=RENAME, overrides=_overrides())  # type: ignore[arg-type]
    group.add_argument("--quick", action="store_true", help="small sizes for a smoke run (well under a minute)")
    group.add_argument("--no-async", action="store_true",
                       help="skip the single vs vector env comparisons (async, and the native / sync / skill rows)")
    group.add_argument("--no-native", action="store_true", help="skip the native / sync vector env rows")
    group.add_argument("--no-skill-native", action="store_true", help="skip the native vector skill env row")
    group.add_argument("--no-leaderboard", action="store_true", help="do not touch the leaderboard")
    group.add_argument("--strict", action="store_true", help="exit with status 1 when a target is missed")


def config_from_args(args: argparse.Namespace) -> SpeedConfig:
    """Turn parsed :func:`add_arguments` options into a validated :class:`SpeedConfig`."""
    sizes = {**(QUICK_SIZES if args.quick else {}),
             **{name: getattr(args, name) for name in SIZE_FIELDS if getattr(args, name) is not None}}
    envs = {"env_ids": tuple(args.envs)} if args.envs else {}
    switches = {
        "async_env_id": None if args.no_async else args.async_env,
        "native_num_envs": () if args.no_native or args.no_async else tuple(args.native_envs),
        "skill_native_env_id": None if args.no_skill_native or args.no_async else args.skill_native_env,
        "leaderboard": None if args.no_leaderboard else args.leaderboard,
    }
    config = options.config_from_args(SpeedConfig, args, rename=RENAME, exclude=("env_ids", *SIZE_FIELDS),
                                      **sizes, **envs, **switches)
    return config.validate()


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """``skill-bench speed``: the benchmark with the options of :func:`add_arguments`."""
    return run_and_report(config_from_args(args), command=shlex.join(["skill-bench", *argv]), strict=args.strict)


def run_and_report(config: SpeedConfig, command: str, strict: bool = False) -> int:
    """Run the benchmark; the exit status is 1 only when ``strict`` and a target is missed."""
    result = run_benchmark(config, command=command)
    missed = [k for k, s in result["summary"].items() if not s["met"]]
    if missed:
        print(f"targets missed: {', '.join(missed)} (see {config.out})", file=sys.stderr)
    return 1 if (missed and strict) else 0


__all__ = ["add_arguments", "config_from_args", "run_and_report", "run_from_args"]
