"""Table 1 metrics of a skill translator (paper section 4.1).

All metrics take a :class:`~skill_envs.translators.Translator` and two labelled
:class:`~agents.translators.tuples.SkillCorpus` objects. Labels are used here only, never for training.

* ``forward_nll`` = ``-L_f``: mean negative log-likelihood of translated source tuples under the target
  GMM; ``backward_nll`` = ``-L_b``: of target tuples under the translated-source GMM. Lower is better.
* ``chamfer_distance``: mean nearest-neighbour Euclidean distance from translated source skills to target
  skills plus the same from target to translated source (``torch.cdist``).
* ``cycle_error``: mean squared back-translation error ``|F(G(z_S)) - z_S|^2`` (summed over dims, averaged
  over skills) for two-way models, else None.
* ``label_accuracy``: a translated source skill takes the label of its nearest labelled target skill; the
  fraction equal to its own true label. ``label_accuracy_50``: the same with 50 labelled skills per robot
  (a seeded choice of 50 source skills scored against 50 target skills).
* :func:`label_breakdown` (a diagnostic, not a Table 1 column): ``label_accuracy`` per true source label,
  with what each label is most often taken for.
* ``supervised_z_error``: mean distance from a translated source skill to the nearest target skill with the
  same true label (skills whose label the target lacks are skipped).

Run as a script (``python -m benchmarks.experiments.translation_metrics``) it compares trainers and the identity / random
references on a synthetic pair with a known correspondence and writes raw JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.translators import TRAINERS, train_translator
from agents.translators.common import choose, skill_space, translate_items
from agents.translators.gmm import AUTHORS_KERNEL_STD, gmm_log_density
from agents.translators.synthetic import synthetic_pair
from agents.translators.tuples import SkillCorpus
from skill_envs.common import atomic_write_text
from skill_envs.translators import Translator, make_translator


@dataclass(frozen=True)
class MetricsConfig:
    """How the Table 1 metrics are computed."""

    kernel_std: float = AUTHORS_KERNEL_STD
    """Kernel std of the GMMs behind L_f / L_b (the authors' 0.5)."""
    n_kernels: int = 500
    """Kernels per GMM, a seeded sample of the tuples (the paper's 500)."""
    use_sequence: bool = True
    """GMMs over skill tuples (True) or single skills."""
    n_labelled: int = 50
    """Labelled skills per robot for ``label_accuracy_50``."""
    seed: int = 0
    """Seed of the kernel and labelled-skill samples."""


def _as_tensor(x: np.ndarray | torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x) if not isinstance(x, torch.Tensor) else x, dtype=torch.float32)


def forward_nll(
    translator: Translator, source: SkillCorpus, target: SkillCorpus, config: MetricsConfig = MetricsConfig()
) -> float:
    """``-L_f``: mean NLL of all translated source tuples under the target GMM (lower is better)."""
    src, tgt = skill_space(source, config.use_sequence), skill_space(target, config.use_sequence)
    kernels = tgt.flat[choose(len(tgt), config.n_kernels, torch.Generator().manual_seed(config.seed))]
    with torch.no_grad():
        translated = translate_items(translator.translate, src.items, src.keep)
        return -float(gmm_log_density(translated, kernels, config.kernel_std).mean())


def backward_nll(
    translator: Translator, source: SkillCorpus, target: SkillCorpus, config: MetricsConfig = MetricsConfig()
) -> float:
    """``-L_b``: mean NLL of all target tuples under the translated-source GMM (lower is better)."""
    src, tgt = skill_space(source, config.use_sequence), skill_space(target, config.use_sequence)
    index = choose(len(src), config.n_kernels, torch.Generator().manual_seed(config.seed))
    with torch.no_grad():
        kernels = translate_items(translator.translate, src.items[index], src.keep[index])
        return -float(gmm_log_density(tgt.flat, kernels, config.kernel_std).mean())


CHUNK = 2048
"""Query rows per ``torch.cdist`` block: real skill spaces have ~15k skills a side, and one full 15k x 15k
distance matrix (plus masks) would take gigabytes."""


def _nearest(query: torch.Tensor, reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For each query row: the distance to, and index of, its nearest reference row (blockwise)."""
    values, indices = [], []
    for first in range(0, len(query), CHUNK):
        best = torch.cdist(query[first:first + CHUNK], reference).min(1)
        values.append(best.values)
        indices.append(best.indices)
    if not values:
        return torch.zeros(0), torch.zeros(0, dtype=torch.long)
    return torch.cat(values), torch.cat(indices)


def chamfer_distance(a: np.ndarray | torch.Tensor, b: np.ndarray | torch.Tensor) -> float:
    """Symmetric Chamfer distance between point sets ``a`` (N, D) and ``b`` (M, D), Euclidean."""
    a, b = _as_tensor(a), _as_tensor(b)
    return float(_nearest(a, b)[0].mean() + _nearest(b, a)[0].mean())


def cycle_error(translator: Translator, source_skills: np.ndarray) -> float | None:
    """Mean squared back-translation error of a two-way translator; None if it has no inverse."""
    inverse = translator.inverse()
    if inverse is None:
        return None
    z = np.asarray(source_skills, dtype=np.float32)
    back = inverse.translate(translator.translate(z))
    return float(np.square(back - z).sum(axis=1).mean())


def nearest_labels(query: np.ndarray, reference: np.ndarray, reference_labels: np.ndarray) -> np.ndarray:
    """The label of each query point's nearest reference point."""
    return np.asarray(reference_labels)[_nearest(_as_tensor(query), _as_tensor(reference))[1].numpy()]


def label_accuracy(translated: np.ndarray, source_labels: np.ndarray, target_skills: np.ndarray,
                   target_labels: np.ndarray) -> float:
    """Fraction of translated source skills whose nearest target skill has the same true label."""
    return float(np.mean(nearest_labels(translated, target_skills, target_labels) == np.asarray(source_labels)))


def label_accuracy_few(translated: np.ndarray, source_labels: np.ndarray, target_skills: np.ndarray,
                       target_labels: np.ndarray, n_labelled: int = 50, seed: int = 0) -> float:
    """:func:`label_accuracy` with ``n_labelled`` labelled skills per robot (seeded choice of each)."""
    rng = np.random.default_rng(seed)
    s = rng.choice(len(translated), size=min(n_labelled, len(translated)), replace=False)
    t = rng.choice(len(target_skills), size=min(n_labelled, len(target_skills)), replace=False)
    return label_accuracy(translated[s], np.asarray(source_labels)[s], target_skills[t], np.asarray(target_labels)[t])


def label_breakdown(predicted: np.ndarray, source_labels: np.ndarray,
                    names: list[str] | tuple[str, ...] | None = None) -> list[dict[str, Any]]:
    """:func:`label_accuracy` per true source label, from the labels the translated skills were given
    (``nearest_labels(translated, target_skills, target_labels)``): one row per label present in the source,
    with its count, its share of the source skills, its accuracy and the label its skills are most often given
    instead (``None`` if never wrong). ``names`` maps label ids to names (default: the ids as text)."""
    source_labels, predicted = np.asarray(source_labels), np.asarray(predicted)

    def name(label: int) -> str:
        return str(names[label]) if names is not None and 0 <= label < len(names) else str(label)

    rows = []
    for label in np.unique(source_labels):
        mine = source_labels == label
        wrong = predicted[mine][predicted[mine] != label]
        instead = None
        if len(wrong):
            values, counts = np.unique(wrong, return_counts=True)
            instead = {"label": name(int(values[counts.argmax()])), "share": float(counts.max() / mine.sum())}
        rows.append({"label": name(int(label)), "count": int(mine.sum()), "share": float(mine.mean()),
                     "accuracy": float(np.mean(predicted[mine] == label)), "most_often_instead": instead})
    return rows


def supervised_z_error(translated: np.ndarray, source_labels: np.ndarray, target_skills: np.ndarray,
                       target_labels: np.ndarray) -> float:
    """Mean distance from each translated skill to the nearest target skill of its own true label (NaN if none)."""
    source_labels, target_labels = np.asarray(source_labels), np.asarray(target_labels)
    translated, target_skills = _as_tensor(translated), _as_tensor(target_skills)
    distances = []
    for label in np.unique(source_labels):
        same = target_labels == label
        if not same.any():
            continue  # the target has no skill with this label
        distances.append(_nearest(translated[source_labels == label], target_skills[same])[0])
    return float(torch.cat(distances).mean()) if distances else math.nan


def evaluate_translator(translator: Translator, source: SkillCorpus, target: SkillCorpus,
                        config: MetricsConfig = MetricsConfig()) -> dict[str, Any]:
    """All Table 1 metrics of ``translator`` on the pair (labels must be attached to both corpora)."""
    if source.labels is None or target.labels is None:
        raise ValueError("evaluate_translator: both corpora need ground-truth labels (metrics only)")
    z_s, z_t = source.skills().astype(np.float32), target.skills().astype(np.float32)
    l_s, l_t = source.skill_labels(), target.skill_labels()
    translated = translator.translate(z_s)
    return {
        "forward_nll": forward_nll(translator, source, target, config),
        "backward_nll": backward_nll(translator, source, target, config),
        "chamfer_distance": chamfer_distance(translated, z_t),
        "cycle_error": cycle_error(translator, z_s),
        "label_accuracy": label_accuracy(translated, l_s, z_t, l_t),
        f"label_accuracy_{config.n_labelled}": label_accuracy_few(
            translated, l_s, z_t, l_t, config.n_labelled, config.seed
        ),
        "supervised_z_error": supervised_z_error(translated, l_s, z_t, l_t),
        "chance_accuracy": float(np.max(np.bincount(l_t)) / len(l_t)),
    }


# ------------------------------------------------------------------------------------ synthetic check
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the synthetic comparison (``python -m benchmarks.experiments.translation_metrics``)."""
    parser.add_argument("--methods", default="density,domain-adversarial,cyclegan,identity,random",
                        help="comma-separated trainers (see agents.translators.TRAINERS) and references")
    parser.add_argument("--iterations", type=int, default=8000, help="training iterations per trainer")
    parser.add_argument("--learning-rate", type=float, default=1e-4, help="Adam learning rate of every trainer")
    parser.add_argument("--n-restarts", type=int, default=1, help="density restarts (chosen by its objective)")
    parser.add_argument("--kernel-std", type=float, default=AUTHORS_KERNEL_STD, help="GMM kernel std")
    parser.add_argument("--trajectories", type=int, default=300, help="synthetic trajectories per robot")
    parser.add_argument("--map-kind", choices=("rotation", "affine"), default="rotation", help="source map")
    parser.add_argument("--center-layout", choices=("random", "simplex"), default="random",
                        help="synthetic cluster centres (simplex: labels only separable by skill order)")
    parser.add_argument("--no-sequence", action="store_true", help="density: single-skill GMMs (ablation)")
    parser.add_argument("--seed", type=int, default=0, help="data and training seed")
    parser.add_argument("--out", type=Path, default=None, help="raw JSON results file")


def run_synthetic(args: argparse.Namespace) -> dict[str, Any]:
    """Trains and evaluates every method of ``args.methods`` on one synthetic pair; returns raw results."""
    torch.set_num_threads(1)
    pair = synthetic_pair(n_trajectories=args.trajectories, map_kind=args.map_kind,
                          center_layout=getattr(args, "center_layout", "random"), seed=args.seed)
    metrics_config = MetricsConfig(kernel_std=args.kernel_std, seed=args.seed)
    robots = {"source_robot": pair.source.robot, "target_robot": pair.target.robot, "z_dim": pair.source.z_dim}
    results: dict[str, Any] = {}
    for method in [m for m in args.methods.split(",") if m]:
        start = time.perf_counter()
        if method in ("identity", "random"):
            translator = make_translator(method, **robots, **({"seed": args.seed} if method == "random" else {}))
            results[method] = {"metrics": evaluate_translator(translator, pair.source, pair.target, metrics_config)}
        elif method in TRAINERS:
            overrides: dict[str, Any] = {
                "iterations": args.iterations, "learning_rate": args.learning_rate, "seed": args.seed
            }
            if method == "density":
                overrides.update(n_restarts=args.n_restarts, kernel_std=args.kernel_std,
                                 use_sequence=not getattr(args, "no_sequence", False))
            result = train_translator(method, pair.source.without_labels(), pair.target.without_labels(), **overrides)
            entry = {"metrics": evaluate_translator(result.translator, pair.source, pair.target, metrics_config),
                     "training": result.summary()}
            if len(result.restarts) > 1:  # how much the unsupervised choice matters (labels: reporting only)
                entry["restart_metrics"] = [evaluate_translator(r.translator, pair.source, pair.target, metrics_config)
                                            for r in result.restarts]
            results[method] = entry
        else:
            raise ValueError(f"unknown method {method!r}")
        results[method]["seconds"] = time.perf_counter() - start
    ideal = _ideal_accuracy(pair)
    return {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if k != "func"},
            "ideal_label_accuracy": ideal, "results": results}


def _ideal_accuracy(pair) -> float:  # noqa: ANN001 - SyntheticPair
    translated = pair.source_to_target(pair.source.skills())
    return label_accuracy(translated, pair.source.skill_labels(), pair.target.skills(), pair.target.skill_labels())


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Runs the synthetic comparison, prints one line per method, writes ``--out`` if given."""
    report = run_synthetic(args)
    report["command"] = shlex.join(argv)
    print(f"ideal (true inverse map) label accuracy {report['ideal_label_accuracy']:.3f}")
    for method, entry in report["results"].items():
        m = entry["metrics"]
        extra = ""
        if "restart_metrics" in entry:
            accs = ", ".join(f"{r['label_accuracy']:.3f}" for r in entry["restart_metrics"])
            objs = ", ".join(f"{o:.2f}" for o in entry["training"]["objectives"])
            extra = f"  restarts acc [{accs}] objective [{objs}] chosen {entry['training']['best_restart']}"
        print(f"{method:>20}: acc {m['label_accuracy']:.3f} acc50 {m['label_accuracy_50']:.3f} "
              f"L_f nll {m['forward_nll']:.2f} L_b nll {m['backward_nll']:.2f} chamfer {m['chamfer_distance']:.2f} "
              f"zerr {m['supervised_z_error']:.2f} ({entry['seconds']:.1f} s){extra}")
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(report, indent=2, default=float))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.experiments.translation_metrics [options]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    argv = sys.argv[1:] if argv is None else argv
    return run_from_args(parser.parse_args(argv), ["python", "-m", "benchmarks.experiments.translation_metrics", *argv])


if __name__ == "__main__":
    raise SystemExit(main())
