"""The paper's Table 1 on our skill spaces: skill-tuple distribution matching across robot pairs.

``skill-bench evaluate --table 1`` encodes each robot's corpus with its frozen skill model
(:mod:`benchmarks.experiments.skill_spaces`, cached), then for every domain pair, method and seed trains a translator on
the *unlabelled* skill spaces and computes every Table 1 metric with the ground-truth labels
(:func:`benchmarks.experiments.translation_metrics.evaluate_translator`):

* methods: ``density`` (ours; ``--restarts`` runs chosen by the unsupervised objective; each restart's
  objective and label accuracy are recorded so the choice's effect is visible), ``domain-adversarial``,
  ``cyclegan``, ``state-imitation`` (simulated decoding + IK, :mod:`agents.translators.state_imitation`),
  ``identity`` and ``random`` references;
* ablations (appendix A.3): ``density-no-forward`` (without ``L_f``), ``density-no-backward`` (without
  ``L_b``), ``density-no-sequence`` (single-skill GMMs); the identity translator stands for the
  "unfrozen skill spaces" ablation. Ablations run ``--ablation-restarts`` restarts (default 1) and are
  compared with the density method's restart 0 of the same seed (same initialisation).

Raw results: one JSON per (pair, method, seed) under ``--out``/cells, written atomically; a cell whose JSON
exists with the same settings is skipped, so an interrupted run resumes. Every trained translator is saved
beside its cell; the best density translator of each pair (highest unsupervised objective over seeds) is
copied to ``--out``/translators/<Source>-<Target>.pt, and ``--ship`` copies those into the package
(``skill_envs/translators_data``), where ``make_translator("density", ...)`` finds them. The ``table1`` and
``table1_ablations`` sections of the leaderboard are built from the cell files, with the paper's numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import shutil
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from agents.translators import AdversarialConfig, DensityConfig, train_translator
from agents.translators.density import restart_seed
from agents.translators.state_imitation import StateImitationConfig, train_state_imitation
from benchmarks.paper import PAPER_PAIRS, PAPER_TABLE1
from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.harness.sections import atomic_write_json, atomic_write_text, markdown_table, write_section
from benchmarks.experiments.skill_spaces import DEFAULT_CACHE_DIR, EncodedCorpus, file_sha256, load_skill_space, resolve_model_path
from benchmarks.experiments.skill_spaces import start_states as corpus_start_states
from benchmarks.experiments.translation_metrics import MetricsConfig, evaluate_translator
from skill_envs.skills.model import ROBOTS, load_skill_model
from skill_envs.translators import Translator, make_translator, shipped_translator_path

PAIRS = PAPER_PAIRS
MAIN_METHODS = ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan", "state-imitation",
                "identity", "random")
VARIANTS = {"density-entropy": {"forward_entropy": True},
            "density-backward": {"use_forward": False, "learning_rate": 1e-3, "n_kernels": 2000}}
"""Our variants of the density method (not the paper's), trained with the same restarts."""
SHIPPED_TRANSLATOR_METHOD = "density-backward"
"""The method of the translators shipped in ``skill_envs/translators_data`` (the best Table 1 method on our
corpora); the suites' Table 2 uses the same one."""
ABLATIONS = {
    "density-no-forward": {"use_forward": False},
    "density-no-backward": {"use_backward": False},
    "density-no-sequence": {"use_sequence": False},
}
METHOD_NAMES = {"density": "Ours (density)", "density-entropy": "Ours (density) + entropy term, not in the paper",
                "density-backward": "Ours (density), L_b only, lr 1e-3, 2000 kernels, not in the paper",
                "domain-adversarial": "DomAd", "cyclegan": "CycleGAN",
                "state-imitation": "State Im", "identity": "identity", "random": "random",
                "density-no-forward": "without L_f", "density-no-backward": "without L_b",
                "density-no-sequence": "without sequence (single skills)"}
TARGET_ACCURACY, TARGET_MARGIN = 0.80, 0.40


@dataclass(frozen=True)
class Table1Settings:
    """Training and metric settings shared by every cell (defaults: the paper's)."""

    iterations: int = 8000
    """Training iterations of density, domain-adversarial and CycleGAN."""
    restarts: int = 3
    """Density restarts (chosen by the unsupervised objective)."""
    ablation_restarts: int = 1
    """Restarts of each ablation."""
    learning_rate: float = 1e-4
    """Adam learning rate of density and the adversarial translators."""
    kernel_std: float = 0.5
    """GMM kernel std (training and the L_f / L_b metrics); the authors' 0.5."""
    n_kernels: int = 500
    """Kernels per GMM."""
    imitation_skills: int = 300
    """Source skills decoded and imitated by state-based imitation."""
    n_labelled: int = 50
    """Labelled skills per robot for the few-label accuracy."""
    split: str | None = None
    """Corpus split encoded (None: all demos)."""
    max_trajectories: int | None = None
    """Keep the first that many demos of each corpus (tests, quick runs)."""


# ------------------------------------------------------------------------------------------ training
def train_method(method: str, source: EncodedCorpus, target: EncodedCorpus, settings: Table1Settings, seed: int,
                 models: dict[str, str], corpora: dict[str, str]) -> tuple[Translator, dict[str, Any], list]:
    """Trains (or builds) ``method`` for ``source.robot -> target.robot``; (translator, training summary,
    per-restart translators)."""
    src, tgt = source.skill_corpus(with_labels=False), target.skill_corpus(with_labels=False)
    robots = {"source_robot": source.robot, "target_robot": target.robot, "z_dim": src.z_dim}
    if method == "identity":
        return make_translator("identity", **robots), {"method": method}, []
    if method == "random":
        return make_translator("random", **robots, seed=seed), {"method": method, "seed": seed}, []
    if is_density(method):
        config = density_config(method, settings, seed)
        result = train_translator("density", src, tgt, config)
    elif method in ("domain-adversarial", "cyclegan"):
        config = AdversarialConfig(iterations=settings.iterations, learning_rate=settings.learning_rate, seed=seed)
        result = train_translator(method, src, tgt, config)
    elif method == "state-imitation":
        rng = np.random.default_rng(seed)
        skills = [(i, k) for i, z in enumerate(source.z) for k in range(len(z))]
        picks = [skills[j] for j in np.sort(rng.choice(len(skills), min(settings.imitation_skills, len(skills)),
                                                       replace=False))]
        z = np.stack([source.z[i][k] for i, k in picks])
        states = corpus_start_states(corpora[source.robot], source, picks, settings.split)
        config = StateImitationConfig(n_skills=len(picks), seed=seed)
        result = train_state_imitation(load_skill_model(models[source.robot], source.robot),
                                       load_skill_model(models[target.robot], target.robot), z, states, config)
    else:
        raise ValueError(f"unknown Table 1 method {method!r}; known: {[*MAIN_METHODS, *ABLATIONS]}")
    return result.translator, result.summary() | {"terms": [r.terms for r in result.restarts]}, \
        [r.translator for r in result.restarts]


# ------------------------------------------------------------------------------------------- cells
def _pair_name(pair: tuple[str, str]) -> str:
    return f"{pair[0]}-{pair[1]}"


def cell_path(out: Path, pair: tuple[str, str], method: str, seed: int) -> Path:
    return out / "cells" / _pair_name(pair) / method / f"seed{seed}.json"


def translator_path(out: Path, pair: tuple[str, str], method: str, seed: int) -> Path:
    return out / "cells" / _pair_name(pair) / method / f"seed{seed}.pt"


def _fingerprint(method: str, settings: Table1Settings, model_hashes: dict[str, str], pair) -> dict[str, Any]:
    return {"method": method, "settings": asdict(settings), "models": {r: model_hashes[r] for r in pair}}


def is_density(method: str) -> bool:
    """Whether ``method`` is the density translator, one of our variants or an ablation."""
    return method == "density" or method in ABLATIONS or method in VARIANTS


def density_config(method: str, settings: Table1Settings, seed: int) -> DensityConfig:
    """The :class:`DensityConfig` of a density ``method``: the shared settings, then its own overrides."""
    main = method == "density" or method in VARIANTS
    options = dict(iterations=settings.iterations, learning_rate=settings.learning_rate,
                   kernel_std=settings.kernel_std, n_kernels=settings.n_kernels, seed=seed,
                   n_restarts=settings.restarts if main else settings.ablation_restarts)
    return DensityConfig(**(options | ABLATIONS.get(method, {}) | VARIANTS.get(method, {})))


def _density_cell_current(cell: dict, method: str, settings: Table1Settings, seed: int) -> bool:
    """Whether a cached density cell was trained with today's config and restart seeds (the fingerprint holds
    the shared settings only: a changed variant or ablation, or the old overlapping restart seeds of seeds 1
    and 2, is caught here and the cell recomputed)."""
    if not is_density(method):
        return True
    config = density_config(method, settings, seed)
    training = cell.get("training", {})
    return (training.get("config") == json.loads(json.dumps(asdict(config)))
            and training.get("seeds") == [restart_seed(seed, i) for i in range(config.n_restarts)])


def run_cell(out: Path, pair, method: str, seed: int, spaces: dict[str, EncodedCorpus], settings: Table1Settings,
             models: dict[str, str], corpora: dict[str, str], model_hashes: dict[str, str]) -> tuple[dict, bool]:
    """Trains and evaluates one (pair, method, seed) cell, or reads it back when already done.

    Returns (the cell's raw result, whether it was computed now).
    """
    path = cell_path(out, pair, method, seed)
    fingerprint = _fingerprint(method, settings, model_hashes, pair)
    if path.is_file():
        try:
            done = json.loads(path.read_text())
            if (done.get("fingerprint") == fingerprint and translator_path(out, pair, method, seed).is_file()
                    and _density_cell_current(done, method, settings, seed)):
                return done, False
            print(f"  {path}: settings or models changed; recomputing")
        except (json.JSONDecodeError, OSError):
            print(f"  {path}: unreadable; recomputing")
    torch.manual_seed(seed)  # nothing should use the global RNG; this makes sure of it if something does
    source, target = spaces[pair[0]], spaces[pair[1]]
    started = time.perf_counter()
    translator, training, restarts = train_method(method, source, target, settings, seed, models, corpora)
    seconds = time.perf_counter() - started
    src_l, tgt_l = source.skill_corpus(), target.skill_corpus()
    metrics_config = MetricsConfig(kernel_std=settings.kernel_std, n_kernels=settings.n_kernels,
                                   n_labelled=settings.n_labelled, seed=seed)
    cell = {
        "pair": list(pair), "method": method, "seed": seed, "fingerprint": fingerprint,
        "metrics": evaluate_translator(translator, src_l, tgt_l, metrics_config),
        "training": training, "train_seconds": seconds,
        "skills": {"source": source.n_skills, "target": target.n_skills},
    }
    if len(restarts) > 1:  # labels for reporting only: how much the unsupervised choice matters
        cell["restart_metrics"] = [evaluate_translator(t, src_l, tgt_l, metrics_config) for t in restarts]
    if is_density(method):
        cell["restart0_metrics"] = (cell["restart_metrics"][0] if len(restarts) > 1 else cell["metrics"])
    translator.save(translator_path(out, pair, method, seed),
                    metadata={"method": method, "seed": seed, "pair": list(pair), "settings": asdict(settings),
                              "skill_models": {r: {"path": models[r], "sha256": model_hashes[r]} for r in pair},
                              "objective": _objective(training)})
    atomic_write_json(path, _jsonable(cell))
    return cell, True


def _objective(training: dict[str, Any]) -> float | None:
    objectives = training.get("objectives")
    if not objectives:
        return None
    value = objectives[training.get("best_restart", 0)]
    return None if value is None or not math.isfinite(value) else float(value)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ------------------------------------------------------------------------------------------ tables
def _mean_std(values: list[float | None], fmt: str, scale: float = 1.0) -> str:
    vals = [v * scale for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return "—"
    if len(vals) == 1:
        return format(vals[0], fmt)
    return f"{format(float(np.mean(vals)), fmt)} ± {format(float(np.std(vals)), fmt)}"


METRIC_COLUMNS = (("forward_nll", ".1f", 1.0), ("backward_nll", ".1f", 1.0), ("chamfer_distance", ".2f", 1.0),
                  ("cycle_error", ".2f", 1.0), ("label_accuracy", ".1f", 100.0), ("label_accuracy_50", ".1f", 100.0),
                  ("supervised_z_error", ".2f", 1.0))


def _row(cells: list[dict], key: str = "metrics") -> list[str]:
    return [_mean_std([c[key].get(name) for c in cells], fmt, scale) for name, fmt, scale in METRIC_COLUMNS]


def table1_body(results: dict, pairs, methods, seeds, command: str, settings: Table1Settings,
                machine: dict, spaces_info: dict) -> str:
    header = ["pair", "method", "L_f (NLL)", "L_b (NLL)", "Chamfer", "cycle err.", "label acc. % (all)",
              "label acc. % (50)", "sup. z err.", "paper: L_f / L_b / Chamfer / cycle / acc. % / z err."]
    rows, checks, restart_rows = [], [], []
    for pair in pairs:
        for method in methods:
            cells = [results[(pair, method, s)] for s in seeds if (pair, method, s) in results]
            if not cells:
                continue
            paper = PAPER_TABLE1.get(tuple(pair), {}).get(method)
            paper_text = " / ".join(f"{v:g}" for v in paper) if paper else ""
            rows.append([f"{pair[0]}→{pair[1]}", METHOD_NAMES.get(method, method), *_row(cells), paper_text])
            if method == "density" or method in VARIANTS:
                for c in cells:
                    objectives = c["training"]["objectives"]
                    accs = [m["label_accuracy"] for m in c.get("restart_metrics", [c["metrics"]])]
                    best = c["training"]["best_restart"]
                    name = METHOD_NAMES[method].removesuffix(", not in the paper")
                    restart_rows.append([f"{pair[0]}→{pair[1]}", name, str(c["seed"]),
                                         ", ".join(f"{o:.2f}" for o in objectives),
                                         ", ".join(f"{100 * a:.1f}" for a in accs), str(best),
                                         f"{100 * accs[best]:.1f}", f"{100 * max(accs):.1f}",
                                         f"{100 * float(np.mean(accs)):.1f}"])
        for ours_method in ("density", *VARIANTS):
            acc = {m: [results[(pair, m, s)]["metrics"]["label_accuracy"] for s in seeds if (pair, m, s) in results]
                   for m in (ours_method, "domain-adversarial", "cyclegan")}
            if not all(acc.values()):
                continue
            ours = float(np.mean(acc[ours_method]))
            margin = ours - max(float(np.mean(acc["domain-adversarial"])), float(np.mean(acc["cyclegan"])))
            chance = float(np.mean([results[(pair, ours_method, s)]["metrics"]["chance_accuracy"]
                                    for s in seeds if (pair, ours_method, s) in results]))
            checks.append(f"{pair[0]}→{pair[1]}: {ours_method} {100 * ours:.1f}% (majority-label chance {100 * chance:.1f}%) "
                          f"({'meets' if ours >= TARGET_ACCURACY else 'misses'} >= 80%), "
                          f"{100 * margin:+.1f} points over the better adversarial baseline "
                          f"({'meets' if margin >= TARGET_MARGIN else 'misses'} >= 40)")
    commit = (machine.get("git_commit") or "unknown")[:10] + (" (dirty)" if machine.get("git_dirty") else "")
    skills = "; ".join(f"{r}: {v['skills']} skills from {v['trajectories']} demos, model {v['model']}"
                       for r, v in spaces_info.items())
    body = (
        "## Table 1: skill-tuple distribution matching\n\n"
        f"Generated by `{command}` on {machine.get('date', '?')}; commit {commit}; {machine.get('cpu_model', '?')}, "
        f"{machine.get('cpus_usable', '?')} usable CPUs. Seeds {list(seeds)}; {settings.iterations} iterations, "
        f"density restarts {settings.restarts} (chosen by each variant's own unsupervised objective: L_f + L_b, "
        f"or L_b alone for density-backward), Adam {settings.learning_rate:g} (density-backward: "
        f"{VARIANTS['density-backward']['learning_rate']:g}, {VARIANTS['density-backward']['n_kernels']} kernels), "
        f"kernel std {settings.kernel_std:g}, {settings.n_kernels} kernels; state "
        f"imitation on {settings.imitation_skills} skills. Skill spaces: {skills}.\n\n"
        "Lower is better except label accuracy. L_f / L_b are negative log-likelihoods of our GMMs (32-D "
        "tuples, kernel std above), so their scale differs from the paper's; label accuracy (all): every source "
        "skill takes the label of its nearest target skill; (50): 50 labelled skills per robot, as in the paper. "
        "Mean ± std over seeds; the paper's numbers are in the last column.\n\n"
        + markdown_table(header, rows) + "\n\n"
        + ("Target (DESIGN.md): density label accuracy >= 80% on each pair and >= 40 points above "
           "domain-adversarial and CycleGAN.\n\n" + "\n".join(f"- {c}" for c in checks) + "\n\n" if checks else "")
        + ("Density restarts (label accuracy % of each restart; labels are never used for the choice):\n\n"
           + markdown_table(["pair", "method", "seed", "objective per restart", "label acc. % per restart", "chosen",
                             "chosen acc.", "best acc.", "mean acc."], restart_rows) + "\n" if restart_rows else "")
    )
    return body


def ablation_body(results: dict, pairs, seeds, command: str) -> str:
    header = ["pair", "variant", "L_f (NLL)", "L_b (NLL)", "Chamfer", "cycle err.", "label acc. % (all)",
              "label acc. % (50)", "sup. z err.", "paper's finding reproduced?"]
    rows = []
    for pair in pairs:
        full = [results[(pair, "density", s)] for s in seeds if (pair, "density", s) in results]
        if not full:
            continue
        name = f"{pair[0]}→{pair[1]}"
        rows.append([name, "full, restart 0 (same init as the ablations)", *_row(full, "restart0_metrics"), ""])
        rows.append([name, "full, chosen restart", *_row(full), ""])
        base = lambda key: float(np.mean([c["restart0_metrics"][key] for c in full]))  # noqa: E731
        for method in (*ABLATIONS, "identity"):
            cells = [results[(pair, method, s)] for s in seeds if (pair, method, s) in results]
            if not cells:
                continue
            mean = lambda key: float(np.mean([c["metrics"][key] for c in cells]))  # noqa: E731
            worse_acc = mean("label_accuracy") < base("label_accuracy")
            if method == "density-no-forward":
                verdict = (f"{'yes' if worse_acc and mean('forward_nll') > base('forward_nll') else 'no'}: "
                           "expects worse L_f (unrealistic translations) and accuracy")
            elif method == "density-no-backward":
                verdict = (f"{'yes' if worse_acc and mean('backward_nll') > base('backward_nll') else 'no'}: "
                           "expects worse L_b (target modes uncovered) and accuracy")
            elif method == "density-no-sequence":
                verdict = f"{'yes' if worse_acc else 'no'}: expects lower accuracy (context-blind swaps)"
            else:
                verdict = (f"{'yes' if worse_acc else 'no'}: identity = unfrozen/shared-space reference, "
                           "expects no useful correspondence")
            rows.append([name, METHOD_NAMES[method], *_row(cells), verdict])
    return ("## Table 1 ablations (appendix A.3)\n\n"
            f"Generated by `{command}`. Seeds {list(seeds)}. Each ablation removes one component and keeps the "
            "rest; it trains with the ablation restarts given (see the raw JSON) from the same seeds, so "
            "'full, restart 0' is its like-for-like reference. The paper gives no numbers for these, only "
            "findings.\n\n" + markdown_table(header, rows) + "\n")


# ------------------------------------------------------------------------------------------ driver
def _robot_paths(items: list[str] | None, default: str | None, what: str) -> dict[str, str]:
    paths = {} if default is None else {r: default.format(robot=r) for r in ROBOTS}
    for item in items or []:
        robot, sep, path = item.partition("=")
        if not sep or robot not in ROBOTS:
            raise ValueError(f"--{what} {item!r}: expected ROBOT=PATH with ROBOT one of {list(ROBOTS)}")
        paths[robot] = path
    return paths


def add_corpus_arguments(parser: argparse.ArgumentParser) -> None:
    """``--data`` / ``--model ROBOT=PATH``: each robot's corpus and skill model (read by :func:`_robot_paths`)."""
    parser.add_argument("--data", action="append", metavar="ROBOT=PATH",
                        help="corpus of a robot (repeatable; default data/<Robot>.hdf5)")
    parser.add_argument("--model", action="append", metavar="ROBOT=PATH",
                        help="skill model file of a robot (repeatable; default the shipped model)")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``evaluate --table 1`` and ``train-translator``."""
    add_corpus_arguments(parser)
    parser.add_argument("--iterations", type=int, default=8000, help="training iterations")
    parser.add_argument("--restarts", type=int, default=3, help="density restarts (chosen by its objective)")
    parser.add_argument("--learning-rate", type=float, default=1e-4, help="Adam learning rate")
    parser.add_argument("--kernel-std", type=float, default=0.5,
                        help="GMM kernel std (authors' code 0.5; the paper's variance 0.5 is std 0.707)")
    parser.add_argument("--imitation-skills", type=int, default=300, help="skills imitated by state-imitation")
    parser.add_argument("--split", default=None, help="corpus split to encode (default: all demos)")
    parser.add_argument("--max-trajectories", type=int, default=None, help="first N demos of each corpus")
    parser.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR), help="encoded skill-space cache ('' off)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench evaluate --table 1``."""
    parser.add_argument("--table", type=int, choices=(1,), default=1, help="which paper table (1)")
    add_common_arguments(parser)
    parser.add_argument("--pairs", default=",".join(_pair_name(p) for p in PAIRS),
                        help="comma-separated Source-Target pairs")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument("--methods", default=",".join(MAIN_METHODS), help="comma-separated methods")
    parser.add_argument("--ablations", action=argparse.BooleanOptionalAction, default=True,
                        help="also run the appendix A.3 ablations")
    parser.add_argument("--ablation-restarts", type=int, default=1, help="restarts of each ablation")
    parser.add_argument("--out", default="runs/table1", help="run folder (raw JSON cells, translators)")
    parser.add_argument("--leaderboard", default="leaderboard.md", help="leaderboard file ('' to skip)")
    parser.add_argument("--ship", action="store_true",
                        help="copy each pair's best density translator into skill_envs/translators_data")
    parser.add_argument("--ship-method", default=SHIPPED_TRANSLATOR_METHOD, choices=["density", *VARIANTS],
                        help="which density method's translators --ship copies (default: the shipped one's)")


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


def settings_from_args(args: argparse.Namespace) -> Table1Settings:
    check_common_args(args)
    return Table1Settings(iterations=args.iterations, restarts=args.restarts,
                          ablation_restarts=getattr(args, "ablation_restarts", 1), learning_rate=args.learning_rate,
                          kernel_std=args.kernel_std, imitation_skills=args.imitation_skills, split=args.split,
                          max_trajectories=args.max_trajectories)


def load_spaces(robots, args: argparse.Namespace, settings: Table1Settings):
    """Encoded skill spaces, model paths, corpus paths and model hashes of ``robots``."""
    corpora = _robot_paths(args.data, "data/{robot}.hdf5", "data")
    given = _robot_paths(args.model, None, "model")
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


def _parse_pairs(text: str) -> list[tuple[str, str]]:
    pairs = []
    for item in [p for p in text.split(",") if p]:
        source, sep, target = item.partition("-")
        if not sep or source not in ROBOTS or target not in ROBOTS or source == target:
            raise ValueError(f"--pairs item {item!r}: expected Source-Target with two different robots of {ROBOTS}")
        pairs.append((source, target))
    return pairs


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Runs (or resumes) Table 1 and its ablations; writes cells, translators and the leaderboard sections."""
    from skill_envs.common import machine_info

    settings = settings_from_args(args)  # every option is checked before anything is read or written
    pairs = _parse_pairs(args.pairs)
    if not pairs:
        raise ValueError(f"--pairs {args.pairs!r}: no pairs; expected comma-separated Source-Target pairs, e.g. "
                         f"{_pair_name(PAIRS[0])}")
    seeds = parse_seeds(args.seeds)
    methods = [m for m in args.methods.split(",") if m]
    unknown = set(methods) - set(MAIN_METHODS) - set(ABLATIONS)
    if unknown:
        raise ValueError(f"unknown --methods {sorted(unknown)}; known: {[*MAIN_METHODS, *ABLATIONS]}")
    if not methods:
        raise ValueError(f"--methods {args.methods!r}: no methods; known: {[*MAIN_METHODS, *ABLATIONS]}")
    from benchmarks.harness.paths import check_output_path

    check_output_path(args.out, "--out", folder=True)
    if args.leaderboard:
        check_output_path(args.leaderboard, "--leaderboard", name="leaderboard.md")
    torch.set_num_threads(args.threads)
    all_methods = methods + [m for m in ABLATIONS if args.ablations and m not in methods]
    if args.ablations and "identity" not in all_methods:
        all_methods.append("identity")
    robots = sorted({r for p in pairs for r in p})
    out = Path(args.out)
    spaces, models, corpora, hashes = load_spaces(robots, args, settings)
    results = {}
    for pair in pairs:
        for seed in seeds:
            for method in all_methods:
                cell, computed = run_cell(out, pair, method, seed, spaces, settings, models, corpora, hashes)
                results[(pair, method, seed)] = cell
                m = cell["metrics"]
                state = f"{cell['train_seconds']:.0f} s" if computed else "done before"
                extra = ""
                if "restart_metrics" in cell:
                    extra = (" restarts acc [" + ", ".join(f"{r['label_accuracy']:.3f}" for r in cell["restart_metrics"])
                             + "] objective [" + ", ".join(f"{o:.2f}" for o in cell["training"]["objectives"])
                             + f"] chosen {cell['training']['best_restart']}")
                print(f"{_pair_name(pair)} {method:>20} seed {seed}: acc {m['label_accuracy']:.3f} "
                      f"acc50 {m['label_accuracy_50']:.3f} L_f {m['forward_nll']:.1f} L_b {m['backward_nll']:.1f} "
                      f"chamfer {m['chamfer_distance']:.2f} zerr {m['supervised_z_error']:.2f} ({state}){extra}",
                      flush=True)
    best = save_best_density(out, pairs, seeds, results, ship=args.ship, method=args.ship_method)
    command = shlex.join(["skill-bench", *argv])
    if args.ship:
        print(f"card {write_translator_card(best, command, machine_info())}")
    summary = {"command": command, "settings": asdict(settings), "pairs": [list(p) for p in pairs], "seeds": seeds,
               "methods": all_methods, "best_density": best,
               "skill_spaces": {r: {"skills": s.n_skills, "trajectories": len(s), "model": models[r],
                                    "sha256": hashes[r], "corpus": corpora[r]} for r, s in spaces.items()}}
    atomic_write_json(out / "summary.json", _jsonable(summary))
    if args.leaderboard:
        machine = machine_info()
        write_section(args.leaderboard, "table1", table1_body(results, pairs, methods, seeds, command, settings,
                                                              machine, summary["skill_spaces"]))
        if args.ablations:
            write_section(args.leaderboard, "table1_ablations", ablation_body(results, pairs, seeds, command))
    return 0


def save_best_density(out: Path, pairs, seeds, results: dict, ship: bool = False,
                      method: str = "density", dest_dir: Path | None = None,
                      dest_name: str = "{pair}.pt") -> dict[str, Any]:
    """Copies each pair's best ``method`` translator (highest objective over seeds) from the cells under
    ``out`` to ``dest_dir`` (default ``out/translators``) as ``dest_name`` (``{pair}``: ``Source-Target``)."""
    dest_dir = Path(out) / "translators" if dest_dir is None else Path(dest_dir)
    best = {}
    for pair in pairs:
        cells = [results[(pair, method, s)] for s in seeds if (pair, method, s) in results]
        if not cells:
            continue
        scored = [(_objective(c["training"]) if _objective(c["training"]) is not None else -math.inf, -c["seed"], c)
                  for c in cells]
        _, _, chosen = max(scored, key=lambda t: (t[0], t[1]))
        source = translator_path(out, pair, method, chosen["seed"])
        dest = dest_dir / dest_name.format(pair=_pair_name(pair))
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_name(f".{dest.name}.tmp")
        shutil.copyfile(source, partial)
        os.replace(partial, dest)
        best[_pair_name(pair)] = {"method": method, "seed": chosen["seed"], "objective": _objective(chosen["training"]),
                                  "label_accuracy": chosen["metrics"]["label_accuracy"], "file": str(dest)}
        if ship:
            shipped = shipped_translator_path(*pair)
            shipped.parent.mkdir(parents=True, exist_ok=True)
            temp = shipped.with_name(f".{shipped.name}.tmp")
            shutil.copyfile(source, temp)
            os.replace(temp, shipped)
            best[_pair_name(pair)]["shipped"] = str(shipped)
            print(f"shipped {shipped}")
    return best


TRANSLATOR_CARD_INTRO = """# Shipped skill translators

`<Source>-<Target>.pt`: the trained translator of a robot pair, written by `skill-bench evaluate --table 1
--ship [--ship-method M]` (of method M's cells, the seed with the best unsupervised objective; labels never
choose) and loaded by `skill_envs.translators.load_shipped_translator(source, target)` or
`make_translator("density", source_robot=..., target_robot=...)`. Each file's metadata
(`read_translator_metadata`) names the skill model files (path and SHA-256) it was trained between: a
translator is only meaningful with those skill models. Generated by `benchmarks.experiments.table1.write_translator_card`
when translators are shipped.
"""


def write_translator_card(best: dict[str, Any], command: str, machine: dict[str, Any]) -> Path:
    """``translators_data/README.md``: the intro and, per shipped pair, method, seed, objective, label accuracy."""
    rows = [[name.replace("-", "→"), f"`{b['method']}`", str(b["seed"]), f"{b['objective']:.2f}",
             f"{100 * b['label_accuracy']:.1f}%"] for name, b in best.items() if "shipped" in b]
    commit = (machine.get("git_commit") or "unknown")[:10] + (" (dirty)" if machine.get("git_dirty") else "")
    text = (TRANSLATOR_CARD_INTRO + f"\nShipped by `{command}` on {machine.get('date', '?')}; commit {commit}; "
            f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs. Label accuracy "
            "(Table 1 metric, all labels) is reported, not used to choose.\n\n"
            + markdown_table(["pair", "method", "seed", "objective", "label acc."], rows) + "\n")
    card = shipped_translator_path("BaxterRight", "Sawyer").parent / "README.md"
    atomic_write_text(card, text)
    return card



# -------------------------------------------------------------------------------------- suite stage
@dataclass(frozen=True)
class Table1Stage(Stage):
    """The paper's Table 1 (and ablations) per (pair, method, seed), through :mod:`benchmarks.experiments.table1`."""

    name: ClassVar[str] = "table1"
    needs: ClassVar[tuple[str, ...]] = ("collect", "train-skills")
    pairs: tuple[tuple[str, str], ...] = PAIRS
    seeds: tuple[int, ...] = (0, 1, 2)
    methods: tuple[str, ...] = ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan",
                                "state-imitation", "identity", "random")
    ablations: bool = True
    iterations: int = 8000
    restarts: int = 3
    ablation_restarts: int = 1
    learning_rate: float = 1e-4
    kernel_std: float = 0.5
    n_kernels: int = 500
    imitation_skills: int = 300
    n_labelled: int = 50
    split: str | None = None
    max_trajectories: int | None = None

    def settings(self):
        """The :class:`~benchmarks.experiments.Table1Settings` of this stage (its same-named fields)."""
        return Table1Settings(**{f.name: getattr(self, f.name) for f in fields(Table1Settings)})

    def all_methods(self) -> list[str]:
        """The methods plus, with ablations, the ablation variants and identity (as ``table1`` runs them)."""
        methods = list(self.methods) + [m for m in ABLATIONS if self.ablations and m not in self.methods]
        if self.ablations and "identity" not in methods:
            methods.append("identity")
        return methods

    def code_config(self) -> dict[str, Any]:
        """The overrides of the density variants and ablations this stage runs (they live in table1's code)."""
        return {m: (VARIANTS | ABLATIONS)[m] for m in self.all_methods() if m in VARIANTS or m in ABLATIONS}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        corpora = {r: str(ctx.path(c["path"])) for r, c in ctx.inputs["collect"]["corpora"].items()}
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        settings = self.settings()
        robots = sorted({r for p in self.pairs for r in p})
        cache = ctx.dir / "cache"
        spaces = {}
        for robot in robots:  # encoded here once; the cells read the cache
            spaces[robot] = load_skill_space(corpora[robot], robot, models[robot], split=settings.split,
                                             max_trajectories=settings.max_trajectories, cache_dir=cache)
        hashes = {r: file_sha256(models[r]) for r in robots}
        cells = [(tuple(p), m, s) for p in self.pairs for s in self.seeds for m in self.all_methods()]
        jobs = [{"out": str(ctx.dir), "pair": p, "method": m, "seed": s, "settings": asdict(settings),
                 "models": models, "corpora": corpora, "hashes": hashes, "cache": str(cache)} for p, m, s in cells]
        done = ctx.executor.map(_table1_cell, jobs, desc="table1", labels=[f"{p[0]}-{p[1]} {m} seed {s}"
                                                                         for p, m, s in cells])
        results = {cell: result for cell, result in zip(cells, done)}
        best = save_best_density(ctx.dir, [tuple(p) for p in self.pairs], list(self.seeds), results)
        info = {r: {"skills": s.n_skills, "trajectories": len(s), "model": models[r], "sha256": hashes[r],
                    "corpus": corpora[r]} for r, s in spaces.items()}
        summary = {"command": ctx.command, "settings": asdict(settings), "pairs": [list(p) for p in self.pairs],
                   "seeds": list(self.seeds), "methods": list(self.methods), "all_methods": self.all_methods(),
                   "ablations": self.ablations, "best_density": best, "skill_spaces": info}
        atomic_write_json(ctx.dir / "summary.json", _jsonable(summary))
        cell_refs = [ctx.ref(cell_path(ctx.dir, p, m, s)) for p, m, s in cells]
        translators = {f"{p[0]}->{p[1]}": ctx.ref(ctx.dir / "translators" / f"{p[0]}-{p[1]}.pt")
                       for p in self.pairs if f"{p[0]}-{p[1]}" in best}
        accuracy = {f"{p[0]}->{p[1]}": float(np.mean([results[(tuple(p), "density", s)]["metrics"]["label_accuracy"]
                                                      for s in self.seeds]))
                    for p in self.pairs if "density" in self.methods}
        return {"summary": ctx.ref(ctx.dir / "summary.json"), "cells": cell_refs, "translators": translators,
                "density_label_accuracy": accuracy,
                "files": [ctx.ref(ctx.dir / "summary.json"), *cell_refs, *translators.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        accuracy = outputs.get("density_label_accuracy", {})
        return "density label acc. " + ", ".join(f"{p} {100 * a:.1f}%" for p, a in accuracy.items()) if accuracy else ""

    section_names: ClassVar[tuple[str, ...]] = ("table1", "table1_ablations")

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        return _suite_sections(done)

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        _, pairs, results = _suite_inputs(done)
        rows = []
        for pair in pairs:
            for method in ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan"):
                values = [c["metrics"]["label_accuracy"] for (p, m, _), c in results.items()
                          if p == pair and m == method]
                if values:
                    paper = PAPER_TABLE1.get(pair, {}).get(method)
                    ours = method.startswith("density")
                    values = [100 * v for v in values if v is not None]
                    mean = f"{np.mean(values):.1f}%" + (f" ± {np.std(values):.1f}" if len(values) > 1 else "")
                    rows.append([f"Table 1 {pair[0]}→{pair[1]} {method} label acc.", mean,
                                 (">= 80%" if ours else "") + ("; " if ours and paper else "")
                                 + (f"paper {paper[4]}%" if paper else "")])
        return rows


def _table1_cell(job: dict[str, Any]) -> dict[str, Any]:
    settings = Table1Settings(**job["settings"])
    pair = tuple(job["pair"])
    spaces = {r: load_skill_space(job["corpora"][r], r, job["models"][r], split=settings.split,
                                  max_trajectories=settings.max_trajectories, cache_dir=job["cache"]) for r in pair}
    cell, _ = run_cell(Path(job["out"]), pair, job["method"], job["seed"], spaces, settings, job["models"],
                              job["corpora"], job["hashes"])
    return _jsonable(cell)


def _suite_inputs(done: FinishedStage):
    """The table1 stage's summary, pairs and ``{(pair, method, seed): cell}`` from its raw files."""
    out = done.dir
    summary = done.load(done.outputs["summary"])
    pairs = [tuple(p) for p in summary["pairs"]]
    results = {}
    for pair in pairs:
        for method in summary["all_methods"]:
            for seed in summary["seeds"]:
                path = cell_path(out, pair, method, seed)
                if path.is_file():
                    results[(pair, method, seed)] = json.loads(path.read_text(encoding="utf-8"))
    return summary, pairs, results


def _suite_sections(done: FinishedStage) -> dict[str, str]:
    """``table1`` (and ``table1_ablations``) of a suite run, through the writers ``skill-bench evaluate`` uses."""
    summary, pairs, results = _suite_inputs(done)
    settings = Table1Settings(**summary["settings"])
    body = table1_body(results, pairs, summary["methods"], summary["seeds"], summary["command"], settings,
                       done.machine, summary["skill_spaces"])
    plot = label_accuracy_plot(results, pairs, summary["methods"], summary["seeds"],
                               done.dir / "plots" / "label_accuracy.png")
    if plot is not None:
        body = body.rstrip("\n") + f"\n\n![Table 1 label accuracy]({done.image(plot)})\n"
    sections = {"table1": body}
    if summary.get("ablations"):
        sections["table1_ablations"] = ablation_body(results, pairs, summary["seeds"], summary["command"])
    return sections


def label_accuracy_plot(results: dict, pairs, methods, seeds, out: Path) -> Path | None:
    """Bar chart: label accuracy per pair and method, mean ± std over seeds, the paper's as markers."""
    if not results:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1.6 + 2.2 * len(pairs), 3.4), dpi=100)
    width = 0.8 / max(1, len(methods))
    for j, method in enumerate(methods):
        means, stds, paper = [], [], []
        for pair in pairs:
            values = [results[(pair, method, s)]["metrics"]["label_accuracy"] for s in seeds
                      if (pair, method, s) in results]
            values = [100 * v for v in values if v is not None and math.isfinite(v)]
            means.append(np.mean(values) if values else np.nan)
            stds.append(np.std(values) if values else 0.0)
            ref = PAPER_TABLE1.get(tuple(pair), {}).get(method)
            paper.append(ref[4] if ref else np.nan)
        x = np.arange(len(pairs)) + (j - (len(methods) - 1) / 2) * width
        ax.bar(x, means, width, yerr=stds, label=METHOD_NAMES.get(method, method), capsize=2)
        ax.plot(x, paper, "k_", ms=10, mew=2)
    ax.set_xticks(np.arange(len(pairs)), [f"{a}→{b}" for a, b in pairs], fontsize=8)
    ax.set_ylabel("label accuracy % (all skills)")
    ax.set_title("Table 1 label accuracy (bars: ours, mean ± std over seeds; black ticks: paper)", fontsize=8)
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
    return out


__all__ = [
    "Table1Stage",
    "ABLATIONS",
    "MAIN_METHODS",
    "PAIRS",
    "PAPER_TABLE1",
    "Table1Settings",
    "add_arguments",
    "run_cell",
    "run_from_args",
    "train_method",
]

