"""``skill-bench leaderboard runs/NAME [--output leaderboard.md]``: the leaderboard sections of a run folder,
generated from its raw JSON results only (:mod:`benchmarks.harness.leaderboard`; each stage's sections are
written by its class in :data:`benchmarks.suites.STAGES`)."""

from __future__ import annotations

import argparse
import shlex

from benchmarks.harness.leaderboard import DEFAULT_OUTPUT, section_namespace, write_leaderboard, written_sections
from benchmarks.suites import STAGES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench leaderboard``."""
    parser.add_argument("run_dir", help="run folder of `skill-bench run --suite ...` (e.g. runs/quick)")
    parser.add_argument("--output", default=DEFAULT_OUTPUT, help=f"Markdown file (default {DEFAULT_OUTPUT})")
    parser.add_argument("--namespace", default=None,
                        help="section-name prefix (default: the suite's name, none for a paper run; '' for none)")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    namespace = section_namespace(args.run_dir) if args.namespace is None else args.namespace
    path = write_leaderboard(args.run_dir, STAGES, args.output, namespace)
    names = ", ".join(written_sections(path, STAGES, namespace))
    print(f"{path}: sections {names} from {args.run_dir} ({shlex.join(['skill-bench', *argv])})")
    return 0


__all__ = ["add_arguments", "run_from_args"]
