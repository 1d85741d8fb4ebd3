"""``skill-bench``: the one console script of the benchmark harness, with one subcommand per job.

Implemented: ``speed`` (:mod:`benchmarks.env_speed`), ``expert`` (:mod:`benchmarks.expert_success`),
``collect`` (:mod:`benchmarks.collect`), ``show-demos`` (:mod:`benchmarks.show_demos`), ``train-skills``
(:mod:`benchmarks.train_skills`) and ``skill-quality`` (:mod:`benchmarks.skill_quality`). To add a
subcommand, give its module an ``add_arguments(parser)`` that declares its options and a
``run_from_args(args, argv) -> int`` that does the work, and list it in :data:`SUBCOMMANDS` with
:func:`_module_runner`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable


def _arguments_of(module: str) -> Callable[[argparse.ArgumentParser], None]:
    """Declares a subcommand's options with ``benchmarks.<module>.add_arguments`` (imported when called)."""

    def add_arguments(parser: argparse.ArgumentParser) -> None:
        importlib.import_module(f"benchmarks.{module}").add_arguments(parser)

    return add_arguments


class UsageError(Exception):
    """A subcommand's options are invalid; :func:`main` prints the message and exits with status 2."""


TRACEBACK_ENV = "SKILL_BENCH_TRACEBACK"
"""Set to 1 to let an unexpected error (a bug, not a usage or data error) raise with its traceback."""


def check_output_path(path: str | os.PathLike, option: str, *, folder: bool = False, name: str = "out") -> Path:
    """``path`` checked as where a command will write a file (or, ``folder=True``, a folder); returns it.

    Raises ``ValueError`` naming ``option`` (e.g. ``--out``) before anything is written when the path is a
    folder where a file is wanted (or a file where a folder is), lies under a file, or its nearest existing
    folder is not writable. ``name`` is the file name the message suggests inside a folder given for a file.
    """
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} is a file; expected a folder (pass a new or existing folder path)")
    if not folder and path.is_dir():
        raise ValueError(f"{option} {path} is a folder; expected a file path, e.g. {path / name}")
    ancestor = path if folder and path.is_dir() else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{option} {path} lies under {ancestor}, which is a file, not a folder")
    try:  # a real write, as the run will do (the permission bits say yes to root, even on a read-only mount)
        with tempfile.TemporaryFile(dir=ancestor):  # no name in the folder on Linux (O_TMPFILE), removed at once
            pass
    except OSError as exc:
        raise ValueError(f"{option} {path}: the folder {ancestor} is not writable ({exc.strerror or exc}); pass a "
                         "path in a folder you can write") from None
    return path


def _one_line(err: BaseException) -> str:
    """An error as one line: an OS error as 'what: path', any message's line breaks folded."""
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.strerror}: {err.filename}" + (f" -> {err.filename2}" if err.filename2 else "")
    else:
        text = str(err) or type(err).__name__
    return " ".join(text.split())


@dataclass(frozen=True)
class Subcommand:
    """A subcommand: its name, one-line help, option declarer and runner (returns the exit status)."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, list[str]], int]


# ------------------------------------------------------------------------------------------ speed
def _run_speed(args: argparse.Namespace, argv: list[str]) -> int:
    from benchmarks.env_speed import ConfigError, config_from_args, run_and_report

    try:
        config = config_from_args(args)
    except ConfigError as err:
        raise UsageError(str(err)) from err
    return run_and_report(config, command=shlex.join(["skill-bench", *argv]), strict=args.strict)


# ----------------------------------------------------------------------------------------- expert
def _run_expert(args: argparse.Namespace, argv: list[str]) -> int:
    from benchmarks.expert_success import run

    try:
        run(args, command=shlex.join(["skill-bench", *argv]))
    except ValueError as err:
        raise UsageError(str(err)) from err
    return 0


# ---------------------------------------------------------------------------------------- collect
def _run_collect(args: argparse.Namespace, argv: list[str]) -> int:
    from benchmarks.collect import collect, config_from_args

    try:
        summary = collect(config_from_args(args))
    except ValueError as err:  # DatasetError is a ValueError
        raise UsageError(str(err)) from err
    rates = ", ".join(f"{task} {rate:.1%}" for task, rate in summary["success_rate"].items())
    print(f"{summary['path']}: {summary['demos']} demos; expert success {rates}")
    return 0


# ------------------------------------------------------------------------------------- show-demos
def _run_show_demos(args: argparse.Namespace, argv: list[str]) -> int:
    from benchmarks.show_demos import config_from_args, show

    try:
        paths = show(config_from_args(args))
    except (ValueError, FileNotFoundError) as err:
        raise UsageError(str(err)) from err
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


# ------------------------------------------------------------------------ run_from_args modules
def _module_runner(module: str) -> Callable[[argparse.Namespace, list[str]], int]:
    """Runs ``benchmarks.<module>.run_from_args(args, argv)``; its ValueErrors become usage errors."""

    def run(args: argparse.Namespace, argv: list[str]) -> int:
        try:
            return importlib.import_module(f"benchmarks.{module}").run_from_args(args, argv)
        except (ValueError, FileNotFoundError) as err:
            raise UsageError(str(err)) from err

    return run


SUBCOMMANDS: tuple[Subcommand, ...] = (
    Subcommand(
        "speed",
        "env step rates vs robosuite, FetchPush and bare mj_step; writes JSON and the leaderboard section",
        _arguments_of("env_speed"),
        _run_speed,
    ),
    Subcommand(
        "expert",
        "scripted-expert success rate on every low-level env; writes the raw per-episode JSON",
        _arguments_of("expert_success"),
        _run_expert,
    ),
    Subcommand(
        "collect",
        "collect a robot's demonstration corpus with the scripted expert (robomimic-layout HDF5, resumable)",
        _arguments_of("collect"),
        _run_collect,
    ),
    Subcommand(
        "show-demos",
        "PNG contact sheet of replayed demos (skill label in the corner) and a skill-label timeline plot",
        _arguments_of("show_demos"),
        _run_show_demos,
    ),
    Subcommand(
        "train-skills",
        "train a robot's TVI skill model (encoder + low-level policy) on its corpus; resumable",
        _arguments_of("train_skills"),
        _module_runner("train_skills"),
    ),
    Subcommand(
        "skill-quality",
        "evaluate skill models: reconstruction in simulation, segmentation, label purity; plot and leaderboard",
        _arguments_of("skill_quality"),
        _module_runner("skill_quality"),
    ),
    Subcommand(
        "skill-replay",
        "encoded expert demos replayed through the skill envs as an agent acts: success beside the expert's",
        _arguments_of("skill_replay"),
        _module_runner("skill_replay"),
    ),
    Subcommand(
        "learnability",
        "SAC+HER and PPO HRL learning the skill envs vs SAC+HER in joint space at equal low-level steps; resumable",
        _arguments_of("learnability"),
        _module_runner("learnability"),
    ),
    Subcommand(
        "skill-speed",
        "skill-latent env step cost: the frozen policy's overhead over the low-level steps it drives",
        _arguments_of("skill_env_speed"),
        _module_runner("skill_env_speed"),
    ),
    Subcommand(
        "translator-speed",
        "density-translator training speed (iterations/s) against a bare MLP anchor, same run",
        _arguments_of("translator_speed"),
        _module_runner("translator_speed"),
    ),
    Subcommand(
        "train-translator",
        "train one translator (density / domain-adversarial / cyclegan / ...) between two robots' skill spaces",
        _arguments_of("train_translator"),
        _module_runner("train_translator"),
    ),
    Subcommand(
        "evaluate",
        "Table 1: every translator on the paper's three robot pairs, all metrics, ablations; raw JSON + leaderboard",
        _arguments_of("table1"),
        _module_runner("table1"),
    ),
    Subcommand(
        "translation-figures",
        "pictures of translators: skill-space correspondence plot and source-vs-translated skill strip per pair",
        _arguments_of("translation_figures"),
        _module_runner("translation_figures"),
    ),
    Subcommand(
        "run",
        "run a benchmark suite (smoke | quick | paper): cached, resumable stages; prints a summary table",
        _arguments_of("suites"),
        _module_runner("suites"),
    ),
    Subcommand(
        "leaderboard",
        "regenerate leaderboard sections from a run folder's raw JSON results",
        _arguments_of("leaderboard"),
        _module_runner("leaderboard"),
    ),
    Subcommand(
        "transfer",
        "task-strategy transfer (Table 2): one (pair, task, seed) cell, every method through one evaluation",
        _arguments_of("transfer"),
        _module_runner("transfer"),
    ),
)


# ------------------------------------------------------------------------------------------- main
def _quiet_third_party_notices() -> None:
    """Drop gymnasium-robotics' import-time notice (about its Adroit envs' rewards, which skill_envs does not
    use) so that it does not precede every command's output or error line on stderr."""
    try:
        from farama_notifications import notifications
    except ImportError:
        return
    notifications.pop("gymnasium_robotics", None)


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage dump: ``train-skills`` has 30 lines of it)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``skill-bench`` parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = _Parser(
        prog="skill-bench",
        description="Benchmarks of skill_envs: cross-robot skill transfer environments.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for sub in SUBCOMMANDS:
        p = subparsers.add_parser(sub.name, help=sub.help, description=sub.help)
        sub.add_arguments(p)
        p.set_defaults(_run=sub.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the chosen subcommand and return its exit status.

    Every error ends the run with one line on stderr, ``skill-bench <command>: error: <message>``, and exit
    status 2, never a traceback: usage errors, bad values and data (``ValueError``, ``DatasetError``, ...),
    files that cannot be read or written (``OSError``), and, as an "internal error", anything else (set
    ``SKILL_BENCH_TRACEBACK=1`` to get that one's traceback). Ctrl-C exits with status 130.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    _quiet_third_party_notices()
    parser = build_parser()
    args = parser.parse_args(argv)
    prefix = f"skill-bench {args.command}: error:"
    try:
        return args._run(args, argv)
    except (UsageError, ValueError, OSError) as err:  # a one-line message, not a traceback
        parser.exit(2, f"{prefix} {_one_line(err)}\n")
    except KeyboardInterrupt:
        parser.exit(130, f"skill-bench {args.command}: interrupted\n")
    except Exception as err:
        if os.environ.get(TRACEBACK_ENV, "") not in ("", "0"):
            raise
        parser.exit(2, f"{prefix} internal error, {type(err).__name__}: {_one_line(err)} (set {TRACEBACK_ENV}=1 "
                       "for the traceback)\n")


if __name__ == "__main__":
    sys.exit(main())
