"""Shared pieces of the translator trainers: skill spaces as tensors, seeded sampling and results."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import torch

from agents.translators.tuples import SkillCorpus
from skill_envs.translators import MLPTranslator, Translator


@dataclass(frozen=True)
class SkillSpace:
    """A corpus as the trainers see it: ``items`` (N, k, D) with k = 2 (tuples) or 1 (single skills)."""

    items: torch.Tensor
    """(N, k, D) float32: skill tuples (k=2, zero-padded) or single skills (k=1)."""
    keep: torch.Tensor
    """(N, k, 1) float32: 0 at padding halves, 1 elsewhere (translation keeps padding at 0)."""

    @property
    def flat(self) -> torch.Tensor:
        """``(N, k * D)``: the points of the GMM."""
        return self.items.reshape(len(self.items), -1)

    def __len__(self) -> int:
        return len(self.items)


def skill_space(corpus: SkillCorpus, use_sequence: bool = True) -> SkillSpace:
    """Skill tuples (``use_sequence``) or single skills of a corpus; never reads labels."""
    if use_sequence:
        tuples = corpus.tuples(with_labels=False)
        items = torch.as_tensor(tuples.tuples, dtype=torch.float32).reshape(len(tuples), 2, -1)
        keep = torch.as_tensor(~tuples.pad, dtype=torch.float32)[..., None]
    else:
        items = torch.as_tensor(corpus.skills(), dtype=torch.float32)[:, None, :]
        keep = torch.ones(len(items), 1, 1)
    return SkillSpace(items, keep)


def translate_items(
    fn: Callable[[torch.Tensor], torch.Tensor], items: torch.Tensor, keep: torch.Tensor
) -> torch.Tensor:
    """Applies a per-skill map to every skill of ``items`` (N, k, D), keeping padding at zero; ``(N, k*D)``."""
    n, k, d = items.shape
    return (fn(items.reshape(n * k, d)).reshape(n, k, d) * keep).reshape(n, k * d)


def choose(n: int, count: int, generator: torch.Generator) -> torch.Tensor:
    """``min(n, count)`` distinct indices of ``range(n)``, drawn with ``generator``."""
    return torch.randperm(n, generator=generator)[: min(n, count)]


def linear_schedule(start: float, end: float, steps: int, step: int) -> float:
    """``start`` -> ``end`` linearly over ``steps`` steps, then ``end``."""
    if steps <= 0:
        return end
    return start + (end - start) * min(1.0, step / steps)


@dataclass
class RestartRecord:
    """One training run (restart) of a trainer."""

    seed: int
    """Seed of this restart (network init, batches, noise)."""
    objective: float
    """The trainer's unsupervised selection objective on the full data (higher is better; NaN if none)."""
    translator: Translator
    """The trained translator."""
    terms: dict[str, float] = field(default_factory=dict)
    """Named parts of the final objective (e.g. ``log_likelihood_forward``)."""
    history: list[dict[str, float]] = field(default_factory=list)
    """Per-``log_every`` iteration batch losses."""
    seconds: float = 0.0
    """Wall time of this restart."""


@dataclass
class TrainResult:
    """What a trainer returns: the chosen translator, every restart, and the config used."""

    method: str
    """Trainer name (``density``, ``domain-adversarial``, ``cyclegan``)."""
    translator: Translator
    """The chosen translator (best restart by the unsupervised objective)."""
    best_restart: int
    """Index of the chosen restart in ``restarts``."""
    restarts: list[RestartRecord]
    """All restarts, in order."""
    config: dict[str, Any]
    """The trainer's config as a dict."""

    @property
    def seconds(self) -> float:
        """Total training wall time."""
        return sum(r.seconds for r in self.restarts)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (no weights): objectives of every restart, the choice, the config."""
        return {
            "method": self.method,
            "best_restart": self.best_restart,
            "objectives": [r.objective for r in self.restarts],
            "terms": [r.terms for r in self.restarts],
            "seeds": [r.seed for r in self.restarts],
            "seconds": self.seconds,
            "config": self.config,
        }


def best_index(objectives: list[float]) -> int:
    """Index of the highest finite objective (the first restart if none is finite)."""
    finite = [(value, -i) for i, value in enumerate(objectives) if math.isfinite(value)]
    return -max(finite)[1] if finite else 0


def check_pair(source: SkillCorpus, target: SkillCorpus) -> None:
    """Both corpora must have the same z dimension."""
    if source.z_dim != target.z_dim:
        raise ValueError(
            f"source {source.robot} skills are {source.z_dim}-D but target {target.robot} skills are {target.z_dim}-D"
        )


# ------------------------------------------------------------------------------- standardisation
@dataclass(frozen=True)
class Standardization:
    """Per-dimension mean and std of a corpus's skills (unlabelled statistics)."""

    mean: torch.Tensor
    std: torch.Tensor

    @classmethod
    def of(cls, corpus: SkillCorpus) -> "Standardization":
        skills = torch.as_tensor(corpus.skills(), dtype=torch.float32)
        return cls(skills.mean(0), skills.std(0).clamp_min(1e-6))

    def apply(self, corpus: SkillCorpus) -> SkillCorpus:
        """The corpus with every skill standardised (labels kept; padding added later stays at 0)."""
        mean, std = self.mean.double().numpy(), self.std.double().numpy()
        return SkillCorpus(corpus.robot, tuple((z - mean) / std for z in corpus.sequences), corpus.labels,
                           corpus.label_names)


def fold_standardization(translator: MLPTranslator, source: Standardization, target: Standardization) -> None:
    """Rewrites a translator trained between standardised spaces into one between the raw spaces, in place.

    ``raw_out = t.std * net((raw_in - s.mean) / s.std) + t.mean``: the input map folds into the first linear
    layer and the output map into the last, so the result is an ordinary :class:`MLPTranslator`.
    """
    linears = [m for m in translator.net if isinstance(m, torch.nn.Linear)]
    first, last = linears[0], linears[-1]
    with torch.no_grad():
        weight = first.weight / source.std[None, :]
        first.bias -= weight @ source.mean
        first.weight.copy_(weight)
        last.weight.mul_(target.std[:, None])
        last.bias.mul_(target.std).add_(target.mean)
