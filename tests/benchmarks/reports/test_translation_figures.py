"""Translation figures on tiny corpora and untrained skill models: both PNGs, figures.json, clear errors."""

from __future__ import annotations

import argparse
import json

import pytest
import torch

import benchmarks.reports.translation_figures as figures
from benchmarks.harness.sections import read_section

PAIR = ("BaxterRight", "Sawyer")


@pytest.fixture
def tiny(tmp_path, monkeypatch, tiny_robot):
    monkeypatch.chdir(tmp_path)  # nothing lands in the repository
    before = torch.get_num_threads()
    common = ["--translator", "identity", "--cache-dir", str(tmp_path / "cache")]
    for seed, robot in enumerate(PAIR):
        data, model = tiny_robot(tmp_path, robot, seed, demos=6, steps=(30, 40))
        common += ["--data", data, "--model", model]
    yield tmp_path, common
    torch.set_num_threads(before)


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    figures.add_arguments(parser)
    return figures.run_from_args(parser.parse_args(argv), ["translation-figures", *argv])


def test_writes_both_figures_and_their_provenance(tiny, capsys):
    import matplotlib.image as mpimg

    tmp_path, common = tiny
    out = tmp_path / "fig"
    argv = ["--pairs", "BaxterRight-Sawyer", "--out", str(out), "--skills", "1", *common]
    assert run(argv) == 0
    printed = capsys.readouterr().out
    name = "BaxterRight-Sawyer"
    for kind in ("correspondence", "strip"):
        image = mpimg.imread(out / f"{name}_{kind}.png")
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 200 and image.shape[2] in (3, 4)
        assert image.std() > 0.01, kind  # not a blank canvas
        assert str(out / f"{name}_{kind}.png") in printed
    assert not list(out.glob(".*"))  # no temporary files left behind
    index = json.loads((out / "figures.json").read_text())
    entry = index["pairs"][name]
    assert 0.0 <= entry["label_accuracy"] <= 1.0 and entry["translator"] == "identity"
    assert set(entry["files"]) == {"correspondence", "strip"} and entry["translator_info"]["fingerprint"]
    assert entry["command"].startswith("skill-bench translation-figures --pairs BaxterRight-Sawyer")
    assert len(entry["strip_skills"]) == 1 and entry["strip_skills"][0]["target_start"] is not None
    # the per-label rows add up to the overall accuracy; the task split covers every source skill
    labels = entry["labels"]
    assert sum(r["count"] for r in labels) == entry["skills"]["BaxterRight"]
    assert sum(r["accuracy"] * r["count"] for r in labels) / entry["skills"]["BaxterRight"] == pytest.approx(
        entry["label_accuracy"])
    tasks = entry["tasks"]
    assert 0.0 <= tasks["shared_share"] <= 1.0 and set(tasks["per_task"]) <= set(tasks["shared_tasks"]) | set(
        tasks["source_only_tasks"])
    section = read_section((tmp_path / "leaderboard.md").read_text(), "translation_figures")
    assert f"label accuracy {100 * entry['label_accuracy']:.1f}%" in section
    assert "| source label | skills | % of skills | label acc. % | most often taken for |" in section
    assert f"| {labels[0]['label']} | {labels[0]['count']} |" in section
    assert "Skills of the tasks both corpora have: " in section
    assert f"]({entry['files']['correspondence']})" in section and entry["command"] in section

    again = tmp_path / "again"  # --no-strip: only the scatter; other pairs' entries would be kept
    assert run(["--pairs", "BaxterRight-Sawyer", "--out", str(again), "--no-strip", *common]) == 0
    assert (again / f"{name}_correspondence.png").is_file() and not (again / f"{name}_strip.png").exists()


def test_missing_corpus_and_unknown_robot_are_clear_errors(tiny):
    tmp_path, common = tiny
    missing = tmp_path / "nowhere" / "Sawyer.hdf5"
    with pytest.raises(FileNotFoundError, match=r"skill-bench collect --robot Sawyer --demos 2000") as err:
        run(["--pairs", "BaxterRight-Sawyer", "--out", str(tmp_path / "x"), *common, "--data", f"Sawyer={missing}"])
    assert str(missing) in str(err.value)
    with pytest.raises(ValueError, match="Source-Target"):
        run(["--pairs", "Robby-Sawyer", "--out", str(tmp_path / "x"), *common])
