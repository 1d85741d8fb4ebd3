"""Table 1 end to end on tiny corpora and untrained skill models: cells, resume, leaderboard, shipping."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import benchmarks.experiments.table1 as table1
import benchmarks.experiments.table1.cells as table1_cells
import skill_envs.translators as tr
from benchmarks.commands import train_translator as train_cli
from benchmarks.harness.sections import read_section

PAIR = ("BaxterRight", "BaxterLeft")


@pytest.fixture
def tiny(tmp_path, monkeypatch, tiny_robot):
    monkeypatch.setattr(tr, "SHIPPED_DIR", tmp_path / "shipped")
    data, models = zip(*(tiny_robot(tmp_path, r, s) for s, r in enumerate(PAIR)))
    common = ["--iterations", "20", "--imitation-skills", "2", "--cache-dir", str(tmp_path / "cache")]
    for d, m in zip(data, models):
        common += ["--data", d, "--model", m]
    return tmp_path, common


def parse(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(argv)


def test_table1_writes_cells_leaderboard_and_resumes(tiny, monkeypatch):
    tmp_path, common = tiny
    out, board = tmp_path / "run", tmp_path / "lb.md"
    argv = ["--table", "1", "--pairs", "BaxterRight-BaxterLeft", "--seeds", "0", "--restarts", "2",
            "--out", str(out), "--leaderboard", str(board), "--ship", *common]
    assert table1.run_from_args(parse(table1, argv), ["evaluate", *argv]) == 0
    methods = [*table1.MAIN_METHODS, *table1.ABLATIONS]
    for method in methods:
        cell = json.loads(table1.cell_path(out, PAIR, method, 0).read_text())
        assert cell["method"] == method and cell["pair"] == list(PAIR)
        for key in ("forward_nll", "backward_nll", "chamfer_distance", "label_accuracy", "label_accuracy_50",
                    "supervised_z_error"):
            assert np.isfinite(cell["metrics"][key]), (method, key)
        assert table1.translator_path(out, PAIR, method, 0).is_file()
    density = json.loads(table1.cell_path(out, PAIR, "density", 0).read_text())
    assert len(density["restart_metrics"]) == 2 and len(density["training"]["objectives"]) == 2
    assert json.loads(table1.cell_path(out, PAIR, "cyclegan", 0).read_text())["metrics"]["cycle_error"] is not None
    text = board.read_text()
    main, ablations = read_section(text, "table1"), read_section(text, "table1_ablations")
    assert "Ours (density)" in main and "73.8" in main and "objective per restart" in main
    assert "without L_f" in ablations and "without sequence" in ablations
    best = out / "translators" / "BaxterRight-BaxterLeft.pt"
    shipped = tr.load_shipped_translator(*PAIR)
    assert best.is_file() and shipped.source_robot == "BaxterRight"
    assert tr.make_translator("density", source_robot="BaxterRight", target_robot="BaxterLeft").z_dim == 16
    card = (tmp_path / "shipped" / "README.md").read_text()
    # --ship without --ship-method ships the method of the package's own translators
    assert table1.SHIPPED_TRANSLATOR_METHOD == "density-backward"
    assert "| BaxterRight→BaxterLeft | `density-backward` | 0 |" in card and "--ship" in card
    assert tr.read_translator_metadata(tmp_path / "shipped" / "BaxterRight-BaxterLeft.pt")["method"] == "density-backward"

    def fail(*args, **kwargs):
        raise AssertionError("a finished cell was trained again")

    monkeypatch.setattr(table1_cells, "train_method", fail)  # resume: every cell is already done
    assert table1.run_from_args(parse(table1, argv), ["evaluate", *argv]) == 0
    assert read_section(board.read_text(), "table1") is not None

    # a changed variant (its overrides are not in the settings fingerprint) retrains that variant only
    trained = []
    monkeypatch.setattr(table1_cells, "train_method", lambda method, *a, **k: trained.append(method) or fail())
    monkeypatch.setitem(table1.VARIANTS, "density-backward", {**table1.VARIANTS["density-backward"], "n_kernels": 7})
    with pytest.raises(AssertionError, match="trained again"):
        table1.run_from_args(parse(table1, argv), ["evaluate", *argv])
    assert trained == ["density-backward"]


@pytest.mark.parametrize("method", ["density", "density-backward"])
def test_train_translator_writes_a_loadable_file(tiny, method):
    tmp_path, common = tiny
    out = tmp_path / f"{method}.pt"
    argv = ["--source", "BaxterRight", "--target", "BaxterLeft", "--method", method, "--restarts", "1",
            "--out", str(out), *common]
    assert train_cli.run_from_args(parse(train_cli, argv), ["train-translator", *argv]) == 0
    loaded = tr.load_translator(out, source_robot="BaxterRight", target_robot="BaxterLeft")
    meta = tr.read_translator_metadata(out)
    assert meta["method"] == method and "label_accuracy" in meta["metrics"] and loaded.z_dim == 16
    assert meta["training"]["config"]["use_forward"] == (method == "density")  # the variant's overrides applied


def test_no_shipped_translator_says_how_to_make_one(tiny):
    with pytest.raises(tr.TranslatorError, match="train-translator"):
        tr.make_translator("density", source_robot="Sawyer", target_robot="BaxterLeft")
