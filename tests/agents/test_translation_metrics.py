"""Table 1 metrics on hand-made cases with known answers."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from agents.translators.synthetic import synthetic_pair
from benchmarks.experiments import translation_metrics as tm
from skill_envs.translators import IdentityTranslator, MLPTranslator


def test_chamfer_distance():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [3.0, 0.0]])
    # a->b: 0 and 1 (mean 0.5); b->a: 0 and 2 (mean 1.0)
    assert tm.chamfer_distance(a, b) == pytest.approx(1.5)
    assert tm.chamfer_distance(a, a) == 0.0


def test_label_accuracy_and_supervised_error():
    target = np.array([[0.0], [10.0]])
    target_labels = np.array([0, 1])
    translated = np.array([[1.0], [9.0], [6.0]])
    source_labels = np.array([0, 1, 0])
    assert tm.label_accuracy(translated, source_labels, target, target_labels) == pytest.approx(2 / 3)
    # distances to the same-label target: 1, 1, 6
    assert tm.supervised_z_error(translated, source_labels, target, target_labels) == pytest.approx(8 / 3)
    assert np.isnan(tm.supervised_z_error(translated, np.array([5, 5, 5]), target, target_labels))
    few = tm.label_accuracy_few(translated, source_labels, target, target_labels, n_labelled=2, seed=0)
    assert few in (0.0, 0.5, 1.0)


def test_label_breakdown_per_source_label():
    target = np.array([[0.0], [10.0], [20.0]])
    target_labels = np.array([0, 1, 2])
    # label 0: two right, one taken for 1, one for 2 -> 50%, "most often instead" is the first of the tie
    # label 1: one right; label 2: both taken for 1
    translated = np.array([[1.0], [-1.0], [9.0], [19.0], [11.0], [12.0], [8.0]])
    source_labels = np.array([0, 0, 0, 0, 1, 2, 2])
    predicted = tm.nearest_labels(translated, target, target_labels)
    rows = tm.label_breakdown(predicted, source_labels, ["a", "b", "c"])
    assert [r["label"] for r in rows] == ["a", "b", "c"]
    assert [r["count"] for r in rows] == [4, 1, 2]
    assert [r["accuracy"] for r in rows] == pytest.approx([0.5, 1.0, 0.0])
    assert rows[0]["share"] == pytest.approx(4 / 7)
    assert rows[0]["most_often_instead"] == {"label": "b", "share": 0.25}
    assert rows[1]["most_often_instead"] is None
    assert rows[2]["most_often_instead"] == {"label": "b", "share": 1.0}
    # weighted by count, the rows give label_accuracy back; without names the ids are the labels
    overall = sum(r["accuracy"] * r["count"] for r in rows) / len(source_labels)
    assert overall == pytest.approx(tm.label_accuracy(translated, source_labels, target, target_labels))
    assert [r["label"] for r in tm.label_breakdown(predicted, source_labels)] == ["0", "1", "2"]


def test_cycle_error():
    z = np.random.default_rng(0).standard_normal((10, 4)).astype(np.float32)
    assert tm.cycle_error(IdentityTranslator("a", "b", 4), z) == pytest.approx(0.0)
    assert tm.cycle_error(MLPTranslator("a", "b", 4), z) is None
    assert tm.cycle_error(MLPTranslator("a", "b", 4, two_way=True), z) > 0


def test_evaluate_translator_on_synthetic_pair_ideal_vs_identity():
    pair = synthetic_pair(n_trajectories=40, seed=0)
    source, target = pair.source, pair.target
    identity = tm.evaluate_translator(IdentityTranslator(source.robot, target.robot, 16), source, target)
    same = tm.evaluate_translator(IdentityTranslator(target.robot, target.robot, 16), target, target)
    assert same["label_accuracy"] == 1.0 and same["supervised_z_error"] == pytest.approx(0.0, abs=1e-2)
    assert same["forward_nll"] < identity["forward_nll"] and same["chamfer_distance"] < identity["chamfer_distance"]
    assert set(identity) >= {"forward_nll", "backward_nll", "chamfer_distance", "cycle_error", "label_accuracy",
                             "label_accuracy_50", "supervised_z_error"}
    with pytest.raises(ValueError, match="labels"):
        tm.evaluate_translator(IdentityTranslator("a", "b", 16), pair.source.without_labels(), pair.target)


def test_synthetic_comparison_cli(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    tm.add_arguments(parser)
    out = tmp_path / "synthetic.json"
    argv = ["--methods", "density,identity,random,domain-adversarial", "--iterations", "20", "--trajectories", "30",
            "--n-restarts", "2", "--out", str(out)]
    assert tm.run_from_args(parser.parse_args(argv), argv) == 0
    report = json.loads(out.read_text())
    assert set(report["results"]) == {"density", "identity", "random", "domain-adversarial"}
    assert len(report["results"]["density"]["restart_metrics"]) == 2
    assert report["ideal_label_accuracy"] == 1.0
    assert "identity" in capsys.readouterr().out
