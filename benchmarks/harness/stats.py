"""Statistics of benchmark results: the mean success over training seeds with a percentile bootstrap interval.

What users of robot-learning benchmarks trust is the success rate at the final step on fixed evaluation
seeds, with an interval over training seeds. :func:`bootstrap_interval` resamples the per-seed values with
replacement (seeded, so a table is the same every time it is regenerated); :func:`success_summary` gives a
method's mean over training seeds and that interval, and falls back to the interval over the evaluation
episodes when a table has one training seed (a single seed cannot say how much training varies).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of every percentile bootstrap interval."""
BOOTSTRAP_SEED = 0
"""Seed of the resampling (``numpy.random.default_rng(BOOTSTRAP_SEED)``)."""
LEVEL = 0.95
"""Coverage of the intervals."""


def bootstrap_interval(values, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                       level: float = LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (resampled with replacement, seeded)."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"bootstrap_interval needs a non-empty list of numbers, got shape {values.shape}")
    if len(values) == 1:
        return float(values[0]), float(values[0])
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(resamples, len(values)))].mean(axis=1)
    return _percentiles(means, level)


def _percentiles(samples: np.ndarray, level: float) -> tuple[float, float]:
    """The central ``level`` interval of bootstrap ``samples``."""
    alpha = (1 - level) / 2
    return float(np.quantile(samples, alpha)), float(np.quantile(samples, 1 - alpha))


def ratio_interval(numerators, denominators, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                   level: float = LEVEL) -> tuple[float, float]:
    """Paired percentile bootstrap interval of ``mean(numerators) / mean(denominators)`` (e.g. a replay's success
    over the expert's on the same demos): the pairs are resampled together, seeded; resamples whose denominator
    mean is 0 are dropped."""
    top, bottom = np.asarray(numerators, dtype=float), np.asarray(denominators, dtype=float)
    if top.ndim != 1 or top.shape != bottom.shape or len(top) == 0:
        raise ValueError(f"ratio_interval needs two non-empty lists of numbers of one length, got shapes {top.shape} "
                         f"and {bottom.shape}")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(top), size=(resamples, len(top)))
    means, scale = top[picks].mean(axis=1), bottom[picks].mean(axis=1)
    ratios = means[scale > 0] / scale[scale > 0]
    return _percentiles(ratios, level) if len(ratios) else (float("nan"), float("nan"))


def success_summary(per_seed_successes: Sequence[Sequence[float]]) -> dict[str, float | int | str]:
    """Mean success over training seeds with its 95% interval, from each seed's final-step successes.

    ``per_seed_successes[i]`` holds the 0/1 ``is_success`` of training seed ``i``'s evaluation episodes.
    Returns ``mean`` (of the per-seed rates), ``low`` / ``high`` and ``over`` (``"seeds"``: resampled over
    training seeds; ``"episodes"``: one seed, resampled over its episodes), ``seeds`` and ``episodes``."""
    seeds = [np.asarray(s, dtype=float) for s in per_seed_successes if len(s)]
    if not seeds:
        raise ValueError("success_summary needs at least one seed with evaluation episodes")
    rates = [float(s.mean()) for s in seeds]
    over = "seeds" if len(seeds) > 1 else "episodes"
    low, high = bootstrap_interval(rates if over == "seeds" else seeds[0])
    return {"mean": float(np.mean(rates)), "low": low, "high": high, "over": over, "seeds": len(seeds),
            "episodes": int(sum(len(s) for s in seeds))}


__all__ = ["BOOTSTRAP_RESAMPLES", "BOOTSTRAP_SEED", "LEVEL", "bootstrap_interval", "success_summary"]
