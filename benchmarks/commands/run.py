"""``skill-bench run --suite smoke|quick|paper [--out runs/NAME] [--executor local|ray]``: every benchmark
stage of a suite (:mod:`benchmarks.suites`) as one command.

A run holds an exclusive lock on its folder (``<out>/.suite.lock``: a second run on the same ``--out`` fails
at once) and, holding it, first removes the temporary files that killed runs' atomic writes left there
(:func:`benchmarks.harness.locks.remove_leftover_temp_files`). Independent cells go through the executor
(:mod:`benchmarks.harness.executors`). A summary table is printed at the end, and the leaderboard sections
are written from the run folder's raw JSON (:mod:`benchmarks.harness.leaderboard`).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

import torch

from benchmarks.harness.executors import EXECUTORS, ExecutorError, make_executor
from benchmarks.harness.leaderboard import headline_rows, write_leaderboard
from benchmarks.harness.locks import remove_leftover_temp_files, run_lock
from benchmarks.harness.paths import check_output_path
from benchmarks.harness.runner import StageOutcome, Suite, read_done, run_suite, summary_table
from benchmarks.harness.sections import markdown_table
from benchmarks.suites import STAGES, SUITES, get_suite


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench run``."""
    parser.add_argument("--suite", required=True, choices=list(SUITES), help="which suite")
    parser.add_argument("--out", default=None, help="run folder (default runs/<suite>)")
    parser.add_argument("--executor", default="local", choices=EXECUTORS,
                        help="how independent cells run: local process pool, or Ray tasks (pip install -e '.[ray]')")
    parser.add_argument("--workers", type=int, default=0, help="parallel cells (0: one per usable core)")
    parser.add_argument("--only", nargs="+", default=None, metavar="STAGE",
                        help="run only these stages and the stages they need (cached ones are read back)")
    parser.add_argument("--leaderboard", default=None,
                        help="write the leaderboard sections from the run into this file ('' to skip; default "
                             "leaderboard.md for quick and paper, nothing for smoke)")


def check_run_args(suite: Suite, out_dir: Path, only, leaderboard: str | None) -> None:
    """Refuse ``--only`` names that are not stages of ``suite`` and an ``--out`` / ``--leaderboard`` that cannot
    be written, raising ``ValueError`` naming them, so that a refused run leaves nothing behind."""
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


def _run_locked(suite: Suite, out_dir: Path, pool, command: str, only, leaderboard: str | None) -> int:
    status = 0
    outcomes = []
    try:
        outcomes = run_suite(suite, out_dir, pool, command=command, only=only)
    except (RuntimeError, ValueError, FileNotFoundError) as err:
        print(f"skill-bench run: {err}", file=sys.stderr)
        status = 1
    suite_json = read_done(out_dir / "suite.json") or {"stages": {}}
    if not outcomes:
        outcomes = [_outcome_from_json(n, e) for n, e in suite_json["stages"].items()]
    print(f"\nsuite {suite.name} in {out_dir}:\n")
    print(summary_table(outcomes))
    if status == 0:
        rows = headline_rows(out_dir, STAGES)
        if rows:
            print("\n" + markdown_table(["result", "ours", "target / paper"], rows))
        if leaderboard:
            print(f"\nleaderboard sections -> {write_leaderboard(out_dir, STAGES, leaderboard)}")
        else:
            print(f"\nleaderboard: skill-bench leaderboard {out_dir}")
    return status


def _outcome_from_json(name: str, entry: dict[str, Any]):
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


__all__ = ["add_arguments", "check_run_args", "run", "run_from_args"]
