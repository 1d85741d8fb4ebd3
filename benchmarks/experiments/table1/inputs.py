"""What the Table 1 commands read: corpus and skill-model paths per robot, pairs, seeds, the shared settings.

Shared by ``skill-bench evaluate``, ``skill-bench train-translator`` and ``skill-bench translation-figures``.
The settings options are built from :class:`~benchmarks.experiments.table1.methods.Table1Settings` (name,
type, default and help from each field and its docstring).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import fields

from benchmarks.experiments.skill_spaces import DEFAULT_CACHE_DIR, EncodedCorpus, load_skill_space, resolve_model_path
from benchmarks.experiments.table1.methods import Table1Settings
from benchmarks.harness.options import add_config_arguments, config_from_args, robot_items
from skill_envs.common import file_sha256
from skill_envs.skills.model import ROBOTS

NOT_OPTIONS = ("n_kernels", "n_labelled")
"""Settings no command exposes (the paper's values)."""
EVALUATE_ONLY = ("ablation_restarts",)
"""Settings only ``skill-bench evaluate`` exposes (``train-translator`` runs no ablations)."""


def add_corpus_arguments(parser: argparse.ArgumentParser) -> None:
    """``--data`` / ``--model ROBOT=PATH``: each robot's corpus and skill model (read by
    :func:`benchmarks.harness.options.robot_items`)."""
    parser.add_argument("--data", action="append", metavar="ROBOT=PATH",
                        help="corpus of a robot (repeatable; default data/<Robot>.hdf5)")
    parser.add_argument("--model", action="append", metavar="ROBOT=PATH",
                        help="skill model file of a robot (repeatable; default the shipped model)")


def add_settings_arguments(parser: argparse.ArgumentParser, evaluate: bool = False) -> None:
    """The :class:`Table1Settings` options (``evaluate``: only those only ``skill-bench evaluate`` has)."""
    names = {f.name for f in fields(Table1Settings)}
    shown = set(EVALUATE_ONLY) if evaluate else names - set(EVALUATE_ONLY) - set(NOT_OPTIONS)
    add_config_arguments(parser, Table1Settings, exclude=names - shown)


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``evaluate --table 1`` and ``train-translator``."""
    add_corpus_arguments(parser)
    add_settings_arguments(parser)
    parser.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR), help="encoded skill-space cache ('' off)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")


def _check_int(option: str, value, low: int, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{option} {value!r}: expected an integer >= {low}")


def _check_positive(option: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{option} {value!r}: expected a finite number > 0")


def check_common_args(args: argparse.Namespace) -> None:
    """The options of :func:`add_common_arguments` checked, naming the option, value and range: counts >= 1
    (``--max-trajectories`` too, when given), the learning rate and kernel std finite and > 0."""
    for option, name in (("--iterations", "iterations"), ("--restarts", "restarts"),
                         ("--imitation-skills", "imitation_skills"), ("--threads", "threads")):
        _check_int(option, getattr(args, name), 1)
    _check_int("--ablation-restarts", getattr(args, "ablation_restarts", 1), 1)
    _check_int("--max-trajectories", args.max_trajectories, 1, allow_none=True)
    _check_positive("--learning-rate", args.learning_rate)
    _check_positive("--kernel-std", args.kernel_std)


def settings_from_args(args: argparse.Namespace) -> Table1Settings:
    """The checked :class:`Table1Settings` of the parsed options (fields without an option keep their default)."""
    check_common_args(args)
    absent = [f.name for f in fields(Table1Settings) if not hasattr(args, f.name)]
    return config_from_args(Table1Settings, args, exclude=absent)


def parse_seeds(text: str) -> list[int]:
    """``--seeds 0,1,2`` -> ``[0, 1, 2]``; anything but distinct integers >= 0 raises ``ValueError`` naming it."""
    seeds = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if not item.isdigit():
            raise ValueError(f"--seeds {text!r}: {item!r} is not an integer >= 0; expected comma-separated seeds, "
                             "e.g. 0,1,2")
        if int(item) in seeds:
            raise ValueError(f"--seeds {text!r}: seed {int(item)} is given twice")
        seeds.append(int(item))
    if not seeds:
        raise ValueError(f"--seeds {text!r}: no seeds; expected comma-separated seeds, e.g. 0,1,2")
    return seeds


def parse_pairs(text: str) -> list[tuple[str, str]]:
    """``--pairs BaxterRight-Sawyer,...`` -> ``[("BaxterRight", "Sawyer"), ...]`` (two different known robots)."""
    pairs = []
    for item in [p for p in text.split(",") if p]:
        source, sep, target = item.partition("-")
        if not sep or source not in ROBOTS or target not in ROBOTS or source == target:
            raise ValueError(f"--pairs item {item!r}: expected Source-Target with two different robots of {ROBOTS}")
        pairs.append((source, target))
    return pairs


def load_spaces(robots, args: argparse.Namespace, settings: Table1Settings
                ) -> tuple[dict[str, EncodedCorpus], dict[str, str], dict[str, str], dict[str, str]]:
    """Encoded skill spaces, model paths, corpus paths and model hashes of ``robots``."""
    corpora = robot_items(args.data, "--data", "data/{robot}.hdf5")
    given = robot_items(args.model, "--model")
    models = {r: str(resolve_model_path(r, given.get(r))) for r in robots}
    spaces, hashes = {}, {}
    for robot in robots:
        started = time.perf_counter()
        spaces[robot] = load_skill_space(corpora[robot], robot, models[robot], split=settings.split,
                                         max_trajectories=settings.max_trajectories,
                                         cache_dir=args.cache_dir or None)
        hashes[robot] = file_sha256(models[robot])
        how = "cache" if spaces[robot].cached else f"encoded in {spaces[robot].seconds:.1f} s"
        print(f"{robot}: {spaces[robot].n_skills} skills from {len(spaces[robot])} demos "
              f"({how}, {time.perf_counter() - started:.1f} s)")
    return spaces, models, {r: corpora[r] for r in robots}, hashes
