"""The density translator: GMM maths, the objective's pieces, determinism, restarts, recovering a known map."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from agents.translators import DensityConfig, train_density, train_translator
from agents.translators.common import skill_space, translate_items
from agents.translators.density import RESTART_STRIDE, density_step, restart_seed, training_kernel_std
from agents.translators.gmm import gmm_distribution, gmm_log_density
from agents.translators.synthetic import synthetic_pair
from benchmarks.experiments.translation_metrics import evaluate_translator
from skill_envs.translators import MLPTranslator, load_translator, make_translator

FAST = DensityConfig(iterations=400, learning_rate=3e-3, n_kernels=300, log_every=100)


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(n_trajectories=100, seed=0)


@pytest.fixture(scope="module")
def trained(pair):
    return train_density(pair.source.without_labels(), pair.target.without_labels(), FAST)


def test_gmm_log_density_matches_mixture_same_family():
    g = torch.Generator().manual_seed(0)
    means, x = torch.randn(50, 8, generator=g), 3 * torch.randn(20, 8, generator=g)
    for std in (0.5, math.sqrt(0.5)):
        expected = gmm_distribution(means.double(), std).log_prob(x.double())
        np.testing.assert_allclose(gmm_log_density(x.double(), means.double(), std), expected, rtol=1e-9)
    far = gmm_log_density(x + 100.0, means, 0.5)  # no underflow to -inf far from every kernel
    assert torch.isfinite(far).all()


def test_backward_term_is_differentiable_through_translated_kernels(pair):
    src, tgt = skill_space(pair.source), skill_space(pair.target)
    t = MLPTranslator("a", "b", 16)
    cfg = dataclasses.replace(FAST, use_forward=False)
    _, lb = density_step(t, src, tgt, src, tgt.flat[:50], cfg, 0.1, torch.Generator().manual_seed(0))
    lb.backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in t.parameters())
    assert sum(float(p.grad.abs().sum()) for p in t.parameters()) > 0


def test_padding_stays_zero_after_translation(pair):
    src = skill_space(pair.source)
    from agents.translators.common import translate_items

    out = translate_items(MLPTranslator("a", "b", 16), src.items, src.keep).reshape(len(src), 2, 16)
    pad = src.keep[..., 0] == 0
    assert pad.any() and float(out[pad].detach().abs().max()) == 0.0


def test_density_recovers_a_known_map_well_above_chance_identity_and_random(pair, trained):
    metrics = evaluate_translator(trained.translator, pair.source, pair.target)
    robots = dict(source_robot=pair.source.robot, target_robot=pair.target.robot, z_dim=16)
    identity = evaluate_translator(make_translator("identity", **robots), pair.source, pair.target)
    random = evaluate_translator(make_translator("random", **robots, seed=0), pair.source, pair.target)
    chance = 1 / 6
    assert metrics["label_accuracy"] >= 0.9, metrics
    assert metrics["label_accuracy"] > max(identity["label_accuracy"], random["label_accuracy"]) + 0.4
    assert metrics["forward_nll"] < identity["forward_nll"] and metrics["backward_nll"] < identity["backward_nll"]
    assert identity["label_accuracy"] < chance + 0.25 and random["label_accuracy"] < chance + 0.25


def test_training_is_deterministic_and_ignores_labels(pair, trained):
    cfg = dataclasses.replace(FAST, iterations=60)
    a = train_density(pair.source, pair.target, cfg)  # labels attached: must not matter
    b = train_density(pair.source.without_labels(), pair.target.without_labels(), cfg)
    z = pair.source.skills()[:20]
    np.testing.assert_array_equal(a.translator.translate(z), b.translator.translate(z))
    assert trained.restarts[0].history and trained.restarts[0].history[0]["iteration"] == 0


def test_restarts_are_chosen_by_the_unsupervised_objective():
    bad_init_pair = synthetic_pair(n_trajectories=100, seed=2)  # restart seed 2 lands in a wrong optimum here
    result = train_density(bad_init_pair.source.without_labels(), bad_init_pair.target.without_labels(),
                           dataclasses.replace(FAST, n_restarts=3, log_every=0))
    objectives = [r.objective for r in result.restarts]
    assert result.best_restart == int(np.argmax(objectives)) and len(set(objectives)) == 3
    accuracies = [evaluate_translator(r.translator, bad_init_pair.source, bad_init_pair.target)["label_accuracy"]
                  for r in result.restarts]
    assert accuracies[result.best_restart] == max(accuracies)
    assert result.summary()["objectives"] == objectives


def test_restart_seeds_never_overlap_across_seeds(pair):
    seeds = [restart_seed(seed, i) for seed in range(3) for i in range(5)]
    assert len(set(seeds)) == len(seeds) and seeds[:3] == [0, 1, 2]  # seed 0 keeps its old restarts
    config = dataclasses.replace(FAST, iterations=5, n_restarts=2, seed=1, log_every=0)
    result = train_density(pair.source.without_labels(), pair.target.without_labels(), config)
    assert [r.seed for r in result.restarts] == [restart_seed(1, 0), restart_seed(1, 1)] == [1000, 1001]
    with pytest.raises(ValueError, match="n_restarts"):
        DensityConfig(n_restarts=RESTART_STRIDE + 1)


@pytest.mark.parametrize("ablation", [{"use_forward": False}, {"use_backward": False}, {"use_sequence": False},
                                      {"epsilon_on": "input"}, {"epsilon_on": "none"}])
def test_ablations_run(pair, ablation):
    result = train_translator("density", pair.source, pair.target, FAST, iterations=30, **ablation)
    assert math.isfinite(result.restarts[0].objective)
    assert result.config[next(iter(ablation))] == next(iter(ablation.values()))


def test_config_validation():
    with pytest.raises(ValueError, match="at least one"):
        DensityConfig(use_forward=False, use_backward=False)
    with pytest.raises(ValueError, match="epsilon_on"):
        DensityConfig(epsilon_on="everywhere")
    with pytest.raises(ValueError, match="iterations"):
        DensityConfig(iterations=0)


def test_trained_translator_saves_and_loads_without_agents(tmp_path, trained):
    path = trained.translator.save(tmp_path / "density.pt", metadata=trained.summary())
    loaded = load_translator(path, source_robot="SourceBot", target_robot="TargetBot")
    z = np.random.default_rng(0).standard_normal((5, 16)).astype(np.float32)
    np.testing.assert_array_equal(loaded.translate(z), trained.translator.translate(z))


def test_kernel_annealing_goes_from_start_to_the_final_std():
    fixed = DensityConfig()
    assert training_kernel_std(fixed, 0) == training_kernel_std(fixed, 10_000) == fixed.kernel_std
    config = DensityConfig(kernel_std=0.5, kernel_std_start=4.0, kernel_anneal_iterations=100)
    stds = [training_kernel_std(config, i) for i in (0, 50, 100, 5000)]
    assert stds[0] == pytest.approx(4.0) and stds[1] == pytest.approx(math.sqrt(4.0 * 0.5))
    assert stds[2] == pytest.approx(0.5) and stds[3] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="kernel_std_start"):
        DensityConfig(kernel_std_start=0.0)


def test_entropy_corrected_forward_term_recovers_the_known_map(pair):
    result = train_translator("density", pair.source.without_labels(), pair.target.without_labels(), FAST,
                              forward_entropy=True)
    assert evaluate_translator(result.translator, pair.source, pair.target)["label_accuracy"] >= 0.9


def test_entropy_term_is_the_translated_batch_under_its_own_gmm(pair):
    """``L_f`` with the entropy term = the paper's ``L_f`` minus the translated batch's mean log-density under
    the translated-source GMM (so a translation that shrinks onto the target's densest region gains less)."""
    src, tgt = skill_space(pair.source), skill_space(pair.target)
    translator = MLPTranslator("a", "b", 16, seed=1)
    kernels = type(src)(src.items[:200], src.keep[:200])
    args = (translator, src, tgt, kernels, tgt.flat[:200])
    plain = dataclasses.replace(FAST, epsilon_on="none", output_std=0.0)
    plain_lf, _ = density_step(*args, plain, 0.0, torch.Generator().manual_seed(0))
    entropy_lf, _ = density_step(*args, dataclasses.replace(plain, forward_entropy=True), 0.0,
                                 torch.Generator().manual_seed(0))
    index = torch.randint(len(src), (plain.batch_size,), generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        batch = translate_items(translator, src.items[index], src.keep[index]).reshape(plain.batch_size, -1)
        own = translate_items(translator, kernels.items, kernels.keep).reshape(len(kernels.items), -1)
        expected = float(plain_lf) - float(gmm_log_density(batch, own, plain.kernel_std).mean())
    assert float(entropy_lf) == pytest.approx(expected, rel=1e-5)
    with pytest.raises(ValueError, match="forward_entropy needs both"):
        density_step(*args, dataclasses.replace(plain, use_backward=False, forward_entropy=True), 0.0,
                     torch.Generator().manual_seed(0))
