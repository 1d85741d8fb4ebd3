"""``skill-bench evaluate --table 1``: every (pair, method, seed) cell, the best translators, the sections."""

from __future__ import annotations

import argparse
import shlex
from dataclasses import asdict
from pathlib import Path

import torch

from benchmarks.experiments.table1.cells import jsonable, pair_name, run_cell
from benchmarks.experiments.table1.inputs import (
    add_common_arguments,
    add_settings_arguments,
    load_spaces,
    parse_pairs,
    parse_seeds,
    settings_from_args,
)
from benchmarks.experiments.table1.methods import (
    MAIN_METHODS,
    PAIRS,
    SHIPPED_TRANSLATOR_METHOD,
    VARIANTS,
    known_methods,
    with_ablations,
)
from benchmarks.experiments.table1.report import ablation_body, table1_body
from benchmarks.experiments.table1.ship import save_best_density, write_translator_card
from benchmarks.harness.paths import check_output_path
from benchmarks.harness.sections import write_section
from skill_envs.common import atomic_write_json, machine_info


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench evaluate --table 1``."""
    parser.add_argument("--table", type=int, choices=(1,), default=1, help="which paper table (1)")
    add_common_arguments(parser)
    parser.add_argument("--pairs", default=",".join(pair_name(p) for p in PAIRS),
                        help="comma-separated Source-Target pairs")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument("--methods", default=",".join(MAIN_METHODS), help="comma-separated methods")
    parser.add_argument("--ablations", action=argparse.BooleanOptionalAction, default=True,
                        help="also run the appendix A.3 ablations")
    add_settings_arguments(parser, evaluate=True)
    parser.add_argument("--out", default="runs/table1", help="run folder (raw JSON cells, translators)")
    parser.add_argument("--leaderboard", default="leaderboard.md", help="leaderboard file ('' to skip)")
    parser.add_argument("--ship", action="store_true",
                        help="copy each pair's best density translator into skill_envs/translators_data")
    parser.add_argument("--ship-method", default=SHIPPED_TRANSLATOR_METHOD, choices=["density", *VARIANTS],
                        help="which density method's translators --ship copies (default: the shipped one's)")


def _methods(text: str) -> list[str]:
    """``--methods`` as a list of known methods (``ValueError`` naming the unknown ones, or an empty list)."""
    methods = [m for m in text.split(",") if m]
    unknown = set(methods) - set(known_methods())
    if unknown:
        raise ValueError(f"unknown --methods {sorted(unknown)}; known: {known_methods()}")
    if not methods:
        raise ValueError(f"--methods {text!r}: no methods; known: {known_methods()}")
    return methods


def _print_cell(pair, method: str, seed: int, cell: dict, computed: bool) -> None:
    m = cell["metrics"]
    state = f"{cell['train_seconds']:.0f} s" if computed else "done before"
    extra = ""
    if "restart_metrics" in cell:
        extra = (" restarts acc [" + ", ".join(f"{r['label_accuracy']:.3f}" for r in cell["restart_metrics"])
                 + "] objective [" + ", ".join(f"{o:.2f}" for o in cell["training"]["objectives"])
                 + f"] chosen {cell['training']['best_restart']}")
    print(f"{pair_name(pair)} {method:>20} seed {seed}: acc {m['label_accuracy']:.3f} "
          f"acc50 {m['label_accuracy_50']:.3f} L_f {m['forward_nll']:.1f} L_b {m['backward_nll']:.1f} "
          f"chamfer {m['chamfer_distance']:.2f} zerr {m['supervised_z_error']:.2f} ({state}){extra}",
          flush=True)


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Runs (or resumes) Table 1 and its ablations; writes cells, translators and the leaderboard sections."""
    settings = settings_from_args(args)  # every option is checked before anything is read or written
    pairs = parse_pairs(args.pairs)
    if not pairs:
        raise ValueError(f"--pairs {args.pairs!r}: no pairs; expected comma-separated Source-Target pairs, e.g. "
                         f"{pair_name(PAIRS[0])}")
    seeds = parse_seeds(args.seeds)
    methods = _methods(args.methods)
    check_output_path(args.out, "--out", folder=True)
    if args.leaderboard:
        check_output_path(args.leaderboard, "--leaderboard", name="leaderboard.md")
    torch.set_num_threads(args.threads)
    all_methods = with_ablations(methods, args.ablations)
    robots = sorted({r for p in pairs for r in p})
    out = Path(args.out)
    spaces, models, corpora, hashes = load_spaces(robots, args, settings)
    results = {}
    for pair in pairs:
        for seed in seeds:
            for method in all_methods:
                cell, computed = run_cell(out, pair, method, seed, spaces, settings, models, corpora, hashes)
                results[(pair, method, seed)] = cell
                _print_cell(pair, method, seed, cell, computed)
    best = save_best_density(out, pairs, seeds, results, ship=args.ship, method=args.ship_method)
    command = shlex.join(["skill-bench", *argv])
    if args.ship:
        print(f"card {write_translator_card(best, command, machine_info())}")
    summary = {"command": command, "settings": asdict(settings), "pairs": [list(p) for p in pairs], "seeds": seeds,
               "methods": all_methods, "best_density": best,
               "skill_spaces": {r: {"skills": s.n_skills, "trajectories": len(s), "model": models[r],
                                    "sha256": hashes[r], "corpus": corpora[r]} for r, s in spaces.items()}}
    atomic_write_json(out / "summary.json", jsonable(summary))
    if args.leaderboard:
        write_section(args.leaderboard, "table1", table1_body(results, pairs, methods, seeds, command, settings,
                                                              machine_info(), summary["skill_spaces"]))
        if args.ablations:
            write_section(args.leaderboard, "table1_ablations", ablation_body(results, pairs, seeds, command))
    return 0
