"""Translation figures on tiny corpora and untrained skill models: both PNGs, figures.json, clear errors."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import torch

import benchmarks.translation_figures as figures
from skill_envs.data import CorpusDemo, Trajectory, write_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.robots import get_robot_spec
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.skills.networks import VariationalSegmenter

PAIR = ("BaxterRight", "Sawyer")


def make_robot(tmp_path, robot: str, seed: int) -> tuple[str, str]:
    """A tiny labelled corpus (demos with env id and seed, as collect writes them) and an untrained model."""
    torch.manual_seed(seed)
    normaliser = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.full(8, 0.01))
    model = SkillModel(SkillModelConfig(robot=robot), normaliser, ActionMapping(), segmenter=VariationalSegmenter(8))
    model_path = model.save(tmp_path / f"{robot}.pt")
    rng = np.random.default_rng(seed)
    home = np.append(get_robot_spec(robot).home, 1.0)
    demos = []
    for i in range(6):
        steps = int(rng.integers(30, 40))
        states = home + np.cumsum(rng.normal(0, 0.01, (steps, 8)), axis=0)
        states[:, 7] = np.clip(states[:, 7], 0, 1)
        labels = np.repeat(np.arange(4), int(np.ceil(steps / 4)))[:steps]
        traj = Trajectory(states, task="Reach", robot=robot, source="skill_envs", labels=labels)
        demos.append(CorpusDemo(traj, attrs={"env_id": f"SkillEnvs/Reach-{robot}-v0", "seed": i}))
    corpus = write_corpus(tmp_path / f"{robot}.hdf5", demos, robot=robot, env_args={}, label_names=SKILL_LABELS)
    return f"{robot}={corpus}", f"{robot}={model_path}"


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing lands in the repository
    before = torch.get_num_threads()
    common = ["--translator", "identity", "--cache-dir", str(tmp_path / "cache")]
    for seed, robot in enumerate(PAIR):
        data, model = make_robot(tmp_path, robot, seed)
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
