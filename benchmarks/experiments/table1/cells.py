"""One Table 1 cell: a (pair, method, seed) trained on the unlabelled skill spaces, then scored with the labels.

A cell's raw result is ``<out>/cells/<Source>-<Target>/<method>/seed<seed>.json`` (written atomically) and its
translator the ``.pt`` beside it. A cell whose JSON has the same fingerprint (method, shared settings, skill
model hashes) and, for a density method, the same config and restart seeds is read back instead of trained.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.translators import AdversarialConfig, DensityConfig, train_translator
from agents.translators.density import restart_seed
from agents.translators.state_imitation import StateImitationConfig, train_state_imitation
from benchmarks.experiments.skill_spaces import EncodedCorpus
from benchmarks.experiments.skill_spaces import start_states as corpus_start_states
from benchmarks.experiments.table1.methods import ABLATIONS, VARIANTS, Table1Settings, is_density, known_methods
from benchmarks.experiments.translation_metrics import MetricsConfig, evaluate_translator
from skill_envs.common import atomic_write_json
from skill_envs.skills.model import load_skill_model
from skill_envs.translators import Translator, make_translator


# ------------------------------------------------------------------------------------------ training
def density_config(method: str, settings: Table1Settings, seed: int) -> DensityConfig:
    """The :class:`DensityConfig` of a density ``method``: the shared settings, then its own overrides."""
    main = method == "density" or method in VARIANTS
    options = {"iterations": settings.iterations, "learning_rate": settings.learning_rate,
               "kernel_std": settings.kernel_std, "n_kernels": settings.n_kernels, "seed": seed,
               "n_restarts": settings.restarts if main else settings.ablation_restarts}
    return DensityConfig(**(options | ABLATIONS.get(method, {}) | VARIANTS.get(method, {})))


def _state_imitation(source: EncodedCorpus, target: EncodedCorpus, settings: Table1Settings, seed: int,
                     models: dict[str, str], corpora: dict[str, str]):
    """State-based imitation on a seeded sample of ``settings.imitation_skills`` source skills."""
    rng = np.random.default_rng(seed)
    skills = [(i, k) for i, z in enumerate(source.z) for k in range(len(z))]
    picks = [skills[j] for j in np.sort(rng.choice(len(skills), min(settings.imitation_skills, len(skills)),
                                                   replace=False))]
    z = np.stack([source.z[i][k] for i, k in picks])
    states = corpus_start_states(corpora[source.robot], source, picks, settings.split)
    config = StateImitationConfig(n_skills=len(picks), seed=seed)
    return train_state_imitation(load_skill_model(models[source.robot], source.robot),
                                 load_skill_model(models[target.robot], target.robot), z, states, config)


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
        result = train_translator("density", src, tgt, density_config(method, settings, seed))
    elif method in ("domain-adversarial", "cyclegan"):
        config = AdversarialConfig(iterations=settings.iterations, learning_rate=settings.learning_rate, seed=seed)
        result = train_translator(method, src, tgt, config)
    elif method == "state-imitation":
        result = _state_imitation(source, target, settings, seed, models, corpora)
    else:
        raise ValueError(f"unknown Table 1 method {method!r}; known: {known_methods()}")
    return result.translator, result.summary() | {"terms": [r.terms for r in result.restarts]}, \
        [r.translator for r in result.restarts]


# ------------------------------------------------------------------------------------------- files
def pair_name(pair: tuple[str, str]) -> str:
    """``Source-Target``: a pair's folder and file name."""
    return f"{pair[0]}-{pair[1]}"


def cell_path(out: Path, pair: tuple[str, str], method: str, seed: int) -> Path:
    """The raw JSON of a cell under the run folder ``out``."""
    return Path(out) / "cells" / pair_name(pair) / method / f"seed{seed}.json"


def translator_path(out: Path, pair: tuple[str, str], method: str, seed: int) -> Path:
    """The trained translator of a cell, beside its JSON."""
    return Path(out) / "cells" / pair_name(pair) / method / f"seed{seed}.pt"


def fingerprint(method: str, settings: Table1Settings, model_hashes: dict[str, str], pair) -> dict[str, Any]:
    """What a cached cell must have been made with to be reused: method, shared settings, skill models."""
    return {"method": method, "settings": asdict(settings), "models": {r: model_hashes[r] for r in pair}}


def density_cell_current(cell: dict, method: str, settings: Table1Settings, seed: int) -> bool:
    """Whether a cached density cell was trained with today's config and restart seeds (the fingerprint holds
    the shared settings only: a changed variant or ablation, or the old overlapping restart seeds of seeds 1
    and 2, is caught here and the cell recomputed)."""
    if not is_density(method):
        return True
    config = density_config(method, settings, seed)
    training = cell.get("training", {})
    return (training.get("config") == json.loads(json.dumps(asdict(config)))
            and training.get("seeds") == [restart_seed(seed, i) for i in range(config.n_restarts)])


def chosen_objective(training: dict[str, Any]) -> float | None:
    """The unsupervised objective of the restart a training summary chose (None: none, or not finite)."""
    objectives = training.get("objectives")
    if not objectives:
        return None
    value = objectives[training.get("best_restart", 0)]
    return None if value is None or not math.isfinite(value) else float(value)


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars, tuples and paths made JSON values; non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ------------------------------------------------------------------------------------------- a cell
def _cached_cell(out: Path, pair, method: str, seed: int, settings: Table1Settings,
                 expected: dict[str, Any]) -> dict | None:
    """The cell's JSON when it exists and is current (else None, saying why it is recomputed)."""
    path = cell_path(out, pair, method, seed)
    if not path.is_file():
        return None
    try:
        done = json.loads(path.read_text())
        if (done.get("fingerprint") == expected and translator_path(out, pair, method, seed).is_file()
                and density_cell_current(done, method, settings, seed)):
            return done
        print(f"  {path}: settings or models changed; recomputing")
    except (json.JSONDecodeError, OSError):
        print(f"  {path}: unreadable; recomputing")
    return None


def run_cell(out: Path, pair, method: str, seed: int, spaces: dict[str, EncodedCorpus], settings: Table1Settings,
             models: dict[str, str], corpora: dict[str, str], model_hashes: dict[str, str]) -> tuple[dict, bool]:
    """Trains and evaluates one (pair, method, seed) cell, or reads it back when already done.

    Returns (the cell's raw result, whether it was computed now).
    """
    expected = fingerprint(method, settings, model_hashes, pair)
    done = _cached_cell(out, pair, method, seed, settings, expected)
    if done is not None:
        return done, False
    torch.manual_seed(seed)  # nothing should use the global RNG; this makes sure of it if something does
    source, target = spaces[pair[0]], spaces[pair[1]]
    started = time.perf_counter()
    translator, training, restarts = train_method(method, source, target, settings, seed, models, corpora)
    seconds = time.perf_counter() - started
    src_l, tgt_l = source.skill_corpus(), target.skill_corpus()
    metrics_config = MetricsConfig(kernel_std=settings.kernel_std, n_kernels=settings.n_kernels,
                                   n_labelled=settings.n_labelled, seed=seed)
    cell = {
        "pair": list(pair), "method": method, "seed": seed, "fingerprint": expected,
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
                              "objective": chosen_objective(training)})
    atomic_write_json(cell_path(out, pair, method, seed), jsonable(cell))
    return cell, True


def read_cells(out: Path, pairs, methods, seeds) -> dict[tuple, dict]:
    """``{(pair, method, seed): cell}`` of the cell files under ``out`` that exist."""
    results = {}
    for pair in pairs:
        for method in methods:
            for seed in seeds:
                path = cell_path(out, pair, method, seed)
                if path.is_file():
                    results[(pair, method, seed)] = json.loads(path.read_text(encoding="utf-8"))
    return results
