"""``skill-bench``: the one console script of the benchmark harness, with one subcommand per job.

Every subcommand runs one way: its module (listed in :data:`SUBCOMMANDS`) has an ``add_arguments(parser)``
that declares its options and a ``run_from_args(args, argv) -> int`` that does the work. To add a
subcommand, write those two in its module and add one line to :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from dataclasses import dataclass

TRACEBACK_ENV = "SKILL_BENCH_TRACEBACK"
"""Set to 1 to let an unexpected error (a bug, not a usage or data error) raise with its traceback."""


def _one_line(err: BaseException) -> str:
    """An error as one line: an OS error as 'what: path', any message's line breaks folded."""
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.strerror}: {err.filename}" + (f" -> {err.filename2}" if err.filename2 else "")
    else:
        text = str(err) or type(err).__name__
    return " ".join(text.split())


@dataclass(frozen=True)
class Subcommand:
    """A subcommand: its name, one-line help and module. The module declares the options with
    ``add_arguments(parser)`` and does the work in ``run_from_args(args, argv) -> int`` (the exit status)."""

    name: str
    help: str
    module: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        importlib.import_module(self.module).add_arguments(parser)

    def run(self, args: argparse.Namespace, argv: list[str]) -> int:
        return importlib.import_module(self.module).run_from_args(args, argv)


SUBCOMMANDS: tuple[Subcommand, ...] = (
    # data: corpora, skill models, translators
    Subcommand("collect", "collect a robot's demonstration corpus with the scripted expert (robomimic-layout HDF5, "
               "resumable)", "benchmarks.commands.collect"),
    Subcommand("show-demos", "PNG contact sheet of replayed demos (skill label in the corner) and a skill-label "
               "timeline plot", "benchmarks.commands.show_demos"),
    Subcommand("train-skills", "train a robot's TVI skill model (encoder + low-level policy) on its corpus; resumable",
               "benchmarks.commands.train_skills"),
    Subcommand("train-prior", "fit a robot's state-conditioned skill prior p(z | s) to its corpus (the skill envs' "
               "skill_action='prior')", "benchmarks.commands.train_prior"),
    Subcommand("train-chart", "fit a robot's effect chart (skills addressed by their end-effector effect) on play in "
               "its skill envs (the skill envs' skill_action='effect')", "benchmarks.commands.train_chart"),
    Subcommand("train-translator", "train one translator (density / domain-adversarial / cyclegan / ...) between two "
               "robots' skill spaces", "benchmarks.commands.train_translator"),
    # experiments
    Subcommand("skill-quality", "evaluate skill models: reconstruction in simulation, segmentation, label purity; "
               "plot and leaderboard", "benchmarks.experiments.skill_quality"),
    Subcommand("skill-replay", "encoded expert demos replayed through the skill envs as an agent acts: success beside "
               "the expert's", "benchmarks.experiments.skill_replay"),
    Subcommand("exploration", "how often a uniform random policy in each action space (joint, raw, whitened, prior, "
               "effect) moves the block on Push / Slide", "benchmarks.experiments.exploration"),
    Subcommand("learnability", "SAC+HER and PPO HRL learning the skill envs vs SAC+HER in joint space at equal "
               "low-level steps; resumable", "benchmarks.experiments.learnability"),
    Subcommand("effect-transfer", "zero-shot transfer of a source strategy that solves the task: the effect-matching "
               "translator against the shipped density translator; resumable", "benchmarks.experiments.effect_transfer"),
    Subcommand("evaluate", "Table 1: every translator on the paper's three robot pairs, all metrics, ablations; raw "
               "JSON + leaderboard", "benchmarks.experiments.table1"),
    Subcommand("transfer", "task-strategy transfer (Table 2): one (pair, task, seed) cell, every method through one "
               "evaluation", "benchmarks.experiments.transfer"),
    # speed
    Subcommand("speed", "env step rates vs robosuite, FetchPush and bare mj_step; writes JSON and the leaderboard "
               "section", "benchmarks.speed.env_speed"),
    Subcommand("skill-speed", "skill-latent env step cost: the frozen policy's overhead over the low-level steps it "
               "drives", "benchmarks.speed.skill_env_speed"),
    Subcommand("translator-speed", "density-translator training speed (iterations/s) against a bare MLP anchor, same "
               "run", "benchmarks.speed.translator_speed"),
    Subcommand("expert", "scripted-expert success rate on every low-level env; writes the raw per-episode JSON",
               "benchmarks.speed.expert_success"),
    # reports and suites
    Subcommand("translation-figures", "pictures of translators: skill-space correspondence plot and "
               "source-vs-translated skill strip per pair", "benchmarks.reports.translation_figures"),
    Subcommand("run", "run a benchmark suite (smoke | quick | paper): cached, resumable stages; prints a summary "
               "table", "benchmarks.commands.run"),
    Subcommand("leaderboard", "regenerate leaderboard sections from a run folder's raw JSON results",
               "benchmarks.commands.leaderboard"),
)
"""Every subcommand. A module is imported only when its subcommand is parsed or run, so ``skill-bench --help``
and each command start without importing the others (torch, MuJoCo, SB3 and robosuite among them)."""


# ------------------------------------------------------------------------------------------- main
def _quiet_third_party_notices() -> None:
    """Drop gymnasium-robotics' import-time notice (about its Adroit envs' rewards, which skill_envs does not
    use) so that it does not precede every command's output or error line on stderr."""
    try:
        from farama_notifications import notifications  # present only where gymnasium-robotics installed it
    except ImportError:
        return
    notifications.pop("gymnasium_robotics", None)


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage dump: ``train-skills`` has 30 lines of it)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``skill-bench`` parser with every subcommand of :data:`SUBCOMMANDS`.

    ``command``: declare the options of that subcommand only (the others are listed with their help, and
    their modules are not imported); ``None``: of every subcommand. Importing every module (torch, SB3,
    MuJoCo, the experiments) takes about 3 s on the 2-core machine, so :func:`main` builds only the one it runs.
    """
    parser = _Parser(
        prog="skill-bench",
        description="Benchmarks of skill_envs: cross-robot skill transfer environments.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for sub in SUBCOMMANDS:
        p = subparsers.add_parser(sub.name, help=sub.help, description=sub.help)
        if command is None or sub.name == command:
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
    parser = build_parser(next((a for a in argv if not a.startswith("-")), ""))  # its first word names it
    args = parser.parse_args(argv)
    prefix = f"skill-bench {args.command}: error:"
    try:
        return args._run(args, argv)
    except (ValueError, OSError) as err:  # a one-line message, not a traceback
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
