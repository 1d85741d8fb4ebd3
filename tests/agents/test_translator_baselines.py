"""Domain-adversarial and CycleGAN baselines: same interface and data as the density translator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.translators import AdversarialConfig, train_translator
from agents.translators.synthetic import synthetic_pair
from benchmarks.experiments.translation_metrics import evaluate_translator
from skill_envs.translators import MLPTranslator, load_translator


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(n_trajectories=60, seed=0)


@pytest.mark.parametrize("method", ["domain-adversarial", "cyclegan"])
@pytest.mark.parametrize("gan_loss", ["gan", "lsgan"])
def test_baseline_trains_and_evaluates(pair, method, gan_loss, tmp_path):
    cfg = AdversarialConfig(iterations=40, learning_rate=1e-3, gan_loss=gan_loss, phase_iterations=2, log_every=10)
    result = train_translator(method, pair.source.without_labels(), pair.target.without_labels(), cfg)
    t = result.translator
    assert isinstance(t, MLPTranslator) and (t.source_robot, t.target_robot) == ("SourceBot", "TargetBot")
    assert len(result.restarts) == 1
    assert {h["phase"] for h in result.restarts[0].history} == {"discriminator", "generator"}
    metrics = evaluate_translator(t, pair.source, pair.target)
    assert all(math.isfinite(v) for k, v in metrics.items() if k != "cycle_error")
    if method == "cyclegan":
        assert t.inverse() is not None and metrics["cycle_error"] >= 0
        loaded = load_translator(t.save(tmp_path / "cg.pt"))
        z = pair.target.skills()[:5].astype(np.float32)
        np.testing.assert_array_equal(loaded.inverse().translate(z), t.inverse().translate(z))
    else:
        assert metrics["cycle_error"] is None


def test_baselines_are_deterministic(pair):
    cfg = AdversarialConfig(iterations=20, use_sequence=False)
    a = train_translator("cyclegan", pair.source, pair.target, cfg).translator
    b = train_translator("cyclegan", pair.source.without_labels(), pair.target.without_labels(), cfg).translator
    z = pair.source.skills()[:5]
    np.testing.assert_array_equal(a.translate(z), b.translate(z))


def test_unknown_trainer_and_bad_config(pair):
    with pytest.raises(ValueError, match="unknown translator trainer"):
        train_translator("nope", pair.source, pair.target)
    with pytest.raises(ValueError, match="gan_loss"):
        AdversarialConfig(gan_loss="wgan")
