"""Success with intervals: the statistic every benchmark table reports first."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.harness.stats import bootstrap_interval, ratio_interval, success_summary


def test_bootstrap_interval_is_seeded_brackets_the_mean_and_narrows_with_data():
    rng = np.random.default_rng(1)
    small, large = rng.random(5), rng.random(500)
    lo, hi = bootstrap_interval(small)
    assert (lo, hi) == bootstrap_interval(small) and lo <= small.mean() <= hi
    lo_l, hi_l = bootstrap_interval(large)
    assert hi_l - lo_l < hi - lo
    assert bootstrap_interval([0.3]) == (0.3, 0.3)
    with pytest.raises(ValueError, match="non-empty"):
        bootstrap_interval([])


def test_success_summary_over_seeds_and_over_episodes_of_one_seed():
    three = success_summary([[1, 1, 0, 0], [1, 1, 1, 1], [0, 0, 0, 0]])  # rates 0.5, 1.0, 0.0
    assert three["mean"] == pytest.approx(0.5) and three["over"] == "seeds"
    assert three["seeds"] == 3 and three["episodes"] == 12
    assert 0.0 <= three["low"] < 0.5 < three["high"] <= 1.0
    one = success_summary([[1] * 30 + [0] * 70])
    assert one["over"] == "episodes" and one["mean"] == pytest.approx(0.3)
    assert 0.15 < one["low"] < 0.3 < one["high"] < 0.45  # about +-9 points at n=100
    assert success_summary([[0] * 10])["high"] == 0.0
    with pytest.raises(ValueError, match="at least one seed"):
        success_summary([[]])


def test_ratio_interval_resamples_pairs_and_brackets_the_ratio():
    replay = np.array([1, 1, 0, 1, 1, 1, 0, 1] * 25, dtype=float)
    expert = np.array([1, 1, 1, 1, 1, 1, 0, 1] * 25, dtype=float)
    lo, hi = ratio_interval(replay, expert)
    assert lo < replay.mean() / expert.mean() < hi and (lo, hi) == ratio_interval(replay, expert)
    assert ratio_interval(expert, expert) == (1.0, 1.0)  # paired: a replay that fails where the expert does, exactly
    lo_small, hi_small = ratio_interval(replay[:16], expert[:16])
    assert hi_small - lo_small > hi - lo
    assert np.isnan(ratio_interval([0.0, 0.0], [0.0, 0.0])[0])
    with pytest.raises(ValueError, match="one length"):
        ratio_interval([1.0, 0.0], [1.0])
