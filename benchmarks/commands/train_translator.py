"""Train one skill translator for one robot pair and write it to a file.

``skill-bench train-translator --source BaxterLeft --target Sawyer --method density --out runs/t.pt``
encodes both robots' corpora with their skill models (:mod:`benchmarks.experiments.skill_spaces`, cached), trains
``--method`` (``density``, ``density-entropy``, ``density-backward`` -- the shipped variant --,
``domain-adversarial``, ``cyclegan``, ``state-imitation``; see :mod:`benchmarks.experiments.table1` for the
settings) on the unlabelled skill spaces, evaluates the Table 1 metrics with the ground-truth labels, and saves
the translator (``Translator.save``) with its training summary and metrics as metadata. Load it with
``skill_envs.translators.load_translator(path)``.
"""

from __future__ import annotations

import argparse
import shlex
import time
from dataclasses import asdict
from pathlib import Path

import torch

from benchmarks.experiments.table1 import (
    MAIN_METHODS,
    add_common_arguments,
    chosen_objective,
    jsonable,
    load_spaces,
    settings_from_args,
    train_method,
)
from benchmarks.experiments.translation_metrics import MetricsConfig, evaluate_translator
from skill_envs.skills.model import ROBOTS

METHODS = tuple(m for m in MAIN_METHODS if m not in ("identity", "random"))
"""Table 1's trained methods; ``density-backward`` is the variant the package ships (``make_translator("density")``)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench train-translator``."""
    parser.add_argument("--source", required=True, choices=ROBOTS, help="source robot")
    parser.add_argument("--target", required=True, choices=ROBOTS, help="target robot")
    parser.add_argument("--method", default="density", choices=METHODS,
                        help="translator trainer: density is the paper's objective; density-backward is the variant "
                             "the package ships for its pairs (Table 1 has both)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (restart i uses seed * 1000 + i)")
    parser.add_argument("--out", required=True, help="translator file to write")
    add_common_arguments(parser)


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Trains, evaluates, saves; prints the metrics."""
    if args.source == args.target:
        raise ValueError(f"--source and --target are both {args.source}; pick two different robots")
    settings = settings_from_args(args)  # checks every option (--threads >= 1 too) before anything runs
    torch.set_num_threads(args.threads)
    spaces, models, corpora, hashes = load_spaces([args.source, args.target], args, settings)
    started = time.perf_counter()
    translator, training, _ = train_method(args.method, spaces[args.source], spaces[args.target], settings,
                                           args.seed, models, corpora)
    seconds = time.perf_counter() - started
    metrics = evaluate_translator(translator, spaces[args.source].skill_corpus(), spaces[args.target].skill_corpus(),
                                  MetricsConfig(kernel_std=settings.kernel_std, n_kernels=settings.n_kernels,
                                                seed=args.seed))
    pair = (args.source, args.target)
    metadata = jsonable({
        "method": args.method, "seed": args.seed, "pair": list(pair), "settings": asdict(settings),
        "skill_models": {r: {"path": models[r], "sha256": hashes[r]} for r in pair},
        "objective": chosen_objective(training), "training": training, "metrics": metrics, "train_seconds": seconds,
        "command": shlex.join(["skill-bench", *argv]),
    })
    path = translator.save(Path(args.out), metadata=metadata)
    print(f"{args.source}->{args.target} {args.method}: label accuracy {metrics['label_accuracy']:.3f} "
          f"(50 labelled: {metrics['label_accuracy_50']:.3f}), L_f NLL {metrics['forward_nll']:.2f}, "
          f"L_b NLL {metrics['backward_nll']:.2f}, Chamfer {metrics['chamfer_distance']:.2f} "
          f"({seconds:.0f} s) -> {path}")
    return 0

