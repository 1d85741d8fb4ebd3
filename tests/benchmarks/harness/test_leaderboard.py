"""``skill-bench leaderboard``: sections regenerated from a fixture run folder's raw JSON only, compared with
the expected text (our sections) and with the stage modules' own writers (the sections they own)."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

import pytest

from benchmarks.experiments import table1, transfer
from benchmarks.commands import leaderboard as leaderboard_command
from benchmarks.harness import leaderboard
from benchmarks.harness.sections import figure_link
from benchmarks.suites import STAGES
from benchmarks.speed import env_speed
from benchmarks.harness.sections import read_section

MACHINE = {"cpu_model": "Test CPU", "cpus_usable": 2, "machine": "x86_64", "python": "3.11.7", "mujoco": "3.3.7",
           "robosuite": "1.5.2", "gymnasium_robotics": "1.4.2", "git_commit": "0123456789abcdef", "git_dirty": False,
           "date": "2026-01-02T03:04:05+00:00"}
PAIR = ("BaxterRight", "Sawyer")


def write(path: Path, obj) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))
    return path


def done(run: Path, stage: str, outputs: dict) -> None:
    write(run / stage / "k" / "done.json", {"stage": stage, "key": "k" * 64, "config": {}, "outputs": outputs,
                                            "fingerprint": "f", "seconds": 12.5})


def quality(robot: str, knn: float) -> dict:
    metrics = {"reconstruction": {"joint_error_rad": 0.05, "hold_error_rad": 0.2, "success_rate": 0.5,
                                  "demos": [{"demo": "demo_0"}, {"demo": "demo_10"}]},
               "segmentation": {"learned": {"f1": 0.61}, "fixed_length": {"f1": 0.42}, "mean_skill_length": 13.5},
               "purity": {"knn5_label_accuracy": knn, "majority_rate": 0.25}}
    return {"robot": robot, "segmenter": True, "model": f"/models/{robot}.pt", **metrics,
            "fixed_segments": {**metrics, "segmenter": False}}


def t1_cell(method: str, seed: int, accuracy: float) -> dict:
    metrics = {"forward_nll": 10.0 + seed, "backward_nll": 12.0, "chamfer_distance": 1.5, "cycle_error": None,
               "label_accuracy": accuracy, "label_accuracy_50": accuracy - 0.1, "supervised_z_error": 0.5}
    training = {"objectives": [-3.0, -2.0], "best_restart": 1} if method == "density" else {"method": method}
    cell = {"pair": list(PAIR), "method": method, "seed": seed, "metrics": metrics, "training": training}
    if method == "density":
        cell["restart_metrics"] = [{**metrics, "label_accuracy": accuracy - 0.2}, metrics]
    return cell


def t2_cell(seed: int, zero_shot: float) -> dict:
    method = lambda r: {"mean_return": r, "success_rate": 0.5, "successes": [1.0, 0.0]}  # noqa: E731
    return {"cell": {"pair": "BaxterRight->Sawyer", "source": PAIR[0], "target": PAIR[1], "task": "Reach",
                     "seed": seed, "translator": "BaxterRight-Sawyer"},
            "config": {"source_episodes": 10, "hrl_episodes": 20, "finetune_episodes": 10, "eval_episodes": 5},
            "machine": MACHINE, "episodes_to_reach_hrl_final": {"hrl": 20, "finetune": 10},
            "methods": {"source": method(5.0), "hrl": method(3.0), "zero_shot": method(zero_shot),
                        "zero_shot_open_loop": method(2.0), "finetune": method(zero_shot + 1)}}


@pytest.fixture
def fixture_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = Path("runs/fixture")
    info = {"command": "skill-bench run --suite smoke", "suite": "smoke", "executor": "local (2 workers)",
            "date": MACHINE["date"], "git_commit": MACHINE["git_commit"], "git_dirty": False, "host": "h",
            "machine": MACHINE}
    write(run / "run.json", {**info, "invocations": [info, {**info, "date": "2026-01-02T04:00:00+00:00"}]})
    order = ["collect", "skill-quality", "table1", "transfer", "speed"]
    write(run / "suite.json", {"suite": "smoke", "order": order, "stages": {
        s: {"key": "k" * 64, "dir": f"{s}/k", "status": "ran", "seconds": 12.5} for s in order}})
    done(run, "collect", {"corpora": {}})
    robots = {}
    for robot, knn in (("BaxterRight", 0.75), ("Sawyer", 0.5)):
        write(run / "skill-quality" / "k" / robot / f"{robot}.json", quality(robot, knn))
        robots[robot] = {"json": f"skill-quality/k/{robot}/{robot}.json",
                         "plot": f"skill-quality/k/{robot}/skill_space.png"}
    (run / "skill-quality" / "k" / "Sawyer" / "skill_space.png").write_bytes(b"png")
    done(run, "skill-quality", {"robots": robots})
    out = run / "table1" / "k"
    cells = []
    for seed, accs in ((0, {"density": 0.8, "cyclegan": 0.2}), (1, {"density": 0.6, "cyclegan": 0.1})):
        for method, acc in accs.items():
            cells.append(str(write(table1.cell_path(out, PAIR, method, seed), t1_cell(method, seed, acc))))
    summary = {"command": "skill-bench run --suite smoke", "settings": asdict(table1.Table1Settings(iterations=20)),
               "pairs": [list(PAIR)], "seeds": [0, 1], "methods": ["density", "cyclegan"],
               "all_methods": ["density", "cyclegan"], "ablations": False,
               "skill_spaces": {r: {"skills": 40, "trajectories": 6, "model": f"{r}.pt"} for r in PAIR}}
    write(out / "summary.json", summary)
    done(run, "table1", {"summary": "table1/k/summary.json", "cells": [c.split("fixture/")[1] for c in cells]})
    tcells = [str(write(run / "transfer" / "k" / "cells" / "BaxterRight-to-Sawyer" / "Reach" / "t" / f"seed{s}" /
                        "results.json", t2_cell(s, z))) for s, z in ((0, 4.0), (1, 2.0))]
    done(run, "transfer", {"out_dir": "transfer/k", "cells": [c.split("fixture/")[1] for c in tcells]})
    speed = {"benchmark": "env_speed", "command": "skill-bench run --suite smoke", "machine": {**MACHINE,
             "load_average_start": [1.0, 1, 1], "load_average_end": [2.0, 1, 1]},
             "config": {"out": "x.json", "repeats": 1, "steps": 100, "robosuite_steps": 10, "warmup": 5},
             "measurements": {"SkillEnvs/Reach-Sawyer-v0": {"kind": "ours", "median": 1000.0, "cpu_fraction": [0.9]},
                              "mj_step:Sawyer": {"kind": "bare", "median": 1200.0}},
             "ratios": {"SkillEnvs/Reach-Sawyer-v0": {"vs_bare": {"value": 0.83, "met": False}}},
             "summary": {"vs_bare": {"min": 0.83, "min_env": "SkillEnvs/Reach-Sawyer-v0", "max": 0.83,
                                     "target": 0.85, "met": False}}, "notes": ["a note"]}
    write(run / "speed" / "k" / "env_speed.json", speed)
    write(run / "speed" / "k" / "skill_env_speed.json", {
        "command": "skill-bench run --suite smoke", "machine": MACHINE, "target": 0.25, "rounds": 3, "skills": 20,
        "results": {"SkillEnvs/Push-Sawyer-Skill-v0": {"median_overhead": 0.12, "low_level_steps_per_s": 900.0,
                                                       "skill_length": 14}}})
    done(run, "speed", {"env_speed": "speed/k/env_speed.json", "skill_env_speed": "speed/k/skill_env_speed.json"})
    return run


EXPECTED_RUN = """## Suite `smoke` run

Generated by `skill-bench leaderboard` from the raw results in `runs/fixture/`. Run by `skill-bench run --suite smoke` on 2026-01-02T03:04:05+00:00; commit 0123456789; Test CPU, 2 usable CPUs, Python 3.11.7, MuJoCo 3.3.7; executor local (2 workers).
Resumed 1 time(s); last by `skill-bench run --suite smoke` on 2026-01-02T04:00:00+00:00, commit 0123456789.

| stage | status | seconds (when computed) | folder |
| --- | --- | ---: | --- |
| collect | done | 12.5 | `collect/k` |
| skill-quality | done | 12.5 | `skill-quality/k` |
| table1 | done | 12.5 | `table1/k` |
| transfer | done | 12.5 | `transfer/k` |
| speed | done | 12.5 | `speed/k` |
| total |  | 62.5 (0.02 h) |  |

Seconds are those of the invocation that finished each stage; work a killed invocation did (and the next one reused) is not counted."""

EXPECTED_QUALITY = """## Skill quality (TVI)

From the suite run's skill-quality JSONs. Models: BaxterRight: `BaxterRight.pt`, Sawyer: `Sawyer.pt`. Held-out (valid-split) demos: 2 per robot reconstructed in simulation; all of them for segmentation (boundaries within +-2 steps) and label purity.

| robot | joint err (rad) | hold err (rad) | recon. success | boundary F1 (fixed-H) | mean skill len | kNN-5 label acc. (majority) |
| --- | --- | --- | --- | --- | --- | --- |
| BaxterRight (learned segments, the model's setting) | 0.050 | 0.200 | 0.50 | 0.61 (0.42) | 13.5 | 0.75 (0.25) |
| BaxterRight (fixed H-step segments) | 0.050 | 0.200 | 0.50 | 0.61 (0.42) | 13.5 | 0.75 (0.25) |
| Sawyer (learned segments, the model's setting) | 0.050 | 0.200 | 0.50 | 0.61 (0.42) | 13.5 | 0.50 (0.25) |
| Sawyer (fixed H-step segments) | 0.050 | 0.200 | 0.50 | 0.61 (0.42) | 13.5 | 0.50 (0.25) |

![Sawyer skill space](docs/figures/smoke/skill-quality_k_Sawyer_skill_space.png)"""

EXPECTED_SKILL_SPEED = """## Skill-latent env overhead

Generated by `skill-bench run --suite smoke` on 2026-01-02T03:04:05+00:00; commit 0123456789; Test CPU, 2 usable CPUs. Overhead = time of skill steps / time of the same low-level actions replayed on the low-level env - 1, median of 3 rounds of 20 skills.

| env | H | policy overhead (<= 25%) | low-level steps/s |
| --- | ---: | ---: | ---: |
| SkillEnvs/Push-Sawyer-Skill-v0 | 14 | +12.0% ✓ | 900 |"""


def test_leaderboard_regenerated_from_fixture_results(fixture_run):
    parser = argparse.ArgumentParser()
    leaderboard_command.add_arguments(parser)
    argv = [str(fixture_run), "--output", "leaderboard.md", "--namespace", ""]
    Path("leaderboard.md").write_text("# Leaderboard\n\nhand-written intro stays\n")
    assert leaderboard_command.run_from_args(parser.parse_args(argv), ["leaderboard", *argv]) == 0
    text = Path("leaderboard.md").read_text()
    assert "hand-written intro stays" in text
    assert read_section(text, "run") == EXPECTED_RUN
    assert read_section(text, "skill_quality") == EXPECTED_QUALITY
    assert read_section(text, "skill_env_speed") == EXPECTED_SKILL_SPEED
    # the stage modules' own writers, on the same raw results
    results = {(PAIR, json.loads(p.read_text())["method"], json.loads(p.read_text())["seed"]): json.loads(p.read_text())
               for p in Path(fixture_run, "table1", "k", "cells").rglob("*.json")}
    own = table1.table1_body(results, [PAIR], ["density", "cyclegan"], [0, 1], "skill-bench run --suite smoke",
                             table1.Table1Settings(iterations=20), MACHINE,
                             {r: {"skills": 40, "trajectories": 6, "model": f"{r}.pt"} for r in PAIR})
    main = read_section(text, "table1")
    assert main.startswith(own.strip())
    assert "| BaxterRight→Sawyer | Ours (density) | 10.5 ± 0.5 |" in main and "70.0 ± 10.0" in main
    assert "15.4 / 36.5 / 7.2 / 10.1 / 64.6 / 12.1" in main  # the paper's numbers beside ours
    # images are copied beside the leaderboard (run folders are not committed) under stable names
    assert "![Table 1 label accuracy](docs/figures/smoke/table1_k_plots_label_accuracy.png)" in main
    assert Path("docs/figures/smoke/table1_k_plots_label_accuracy.png").read_bytes() == Path(
        fixture_run, "table1", "k", "plots", "label_accuracy.png").read_bytes()
    assert Path("docs/figures/smoke/skill-quality_k_Sawyer_skill_space.png").read_bytes() == b"png"
    assert read_section(text, "table1_ablations") is None  # the fixture run had no ablations
    table2 = read_section(text, "table2_returns")
    assert table2 == transfer.table2_section("runs/fixture/transfer/k").strip()
    assert "| 5.0 ± 0.0 | 3.0 ± 0.0 | – | 3.0 ± 1.0 | 2.0 ± 0.0 | 4.0 ± 1.0 |" in table2  # mean ± std over seeds
    assert "16.4 / 15.2 / 20.8 / 29.7" in table2
    speed = json.loads(Path(fixture_run, "speed", "k", "env_speed.json").read_text())
    assert read_section(text, "env_speed") == env_speed.render_markdown(speed).strip()
    # regenerating gives the same file
    assert leaderboard_command.run_from_args(parser.parse_args(argv), ["leaderboard", *argv]) == 0
    assert Path("leaderboard.md").read_text() == text


def test_reduced_suite_sections_go_beside_the_full_ones(fixture_run, tmp_path):
    plain, board = tmp_path / "plain.md", tmp_path / "board.md"
    leaderboard.write_leaderboard(fixture_run, STAGES, plain, namespace="")
    board.write_text("# Leaderboard\n\n<!-- table1:start -->\nfull-budget table stays\n<!-- table1:end -->\n")
    parser = argparse.ArgumentParser()
    leaderboard_command.add_arguments(parser)
    argv = [str(fixture_run), "--output", str(board)]  # the fixture is a smoke run: smoke.<name> sections
    assert leaderboard_command.run_from_args(parser.parse_args(argv), ["leaderboard", *argv]) == 0
    text, full = board.read_text(), plain.read_text()
    assert read_section(text, "table1") == "full-budget table stays"
    assert read_section(text, "smoke.run") == read_section(full, "run")
    for name in ("table1", "table2_returns", "skill_quality", "env_speed"):
        body = read_section(text, f"smoke.{name}")
        assert body == read_section(full, name).replace("\n## ", "\n### ").replace("## ", "### ", 1), name
        assert body.startswith("### ")


def test_headline_rows_and_missing_run_folder(fixture_run, tmp_path):
    rows = leaderboard.headline_rows(fixture_run, STAGES)
    assert ["Table 1 BaxterRight→Sawyer density label acc.", "70.0% ± 10.0", ">= 80%; paper 64.6%"] in rows
    assert ["Table 2 cells with zero-shot return >= HRL", "1 of 2", ">= 7 of 9 (full table)"] in rows
    assert ["Table 2 cells with zero-shot success >= HRL (cells where either succeeds)", "2 of 2",
            ">= 7 of 9 (full table)"] in rows
    with pytest.raises(FileNotFoundError, match="no suite.json"):
        leaderboard.sections(tmp_path / "nothing", STAGES)


def test_run_images_are_copied_beside_the_leaderboard_without_keyed_folders(tmp_path):
    run = tmp_path / "runs" / "mine"
    write(run / "run.json", {"suite": "paper"})
    image = run / "transfer" / "0123456789ab" / "cells" / "A-to-B" / "seed0" / "curves.png"
    image.parent.mkdir(parents=True)
    image.write_bytes(b"first")
    output = tmp_path / "site" / "leaderboard.md"
    link = figure_link(image, output, run)
    assert link == "docs/figures/paper/transfer_cells_A-to-B_seed0_curves.png"
    assert (output.parent / link).read_bytes() == b"first"
    image.write_bytes(b"second")  # a re-run replaces the copy in place
    assert figure_link(image, output, run) == link and (output.parent / link).read_bytes() == b"second"
    # an identical image already under docs/figures is linked, not copied again
    other = run / "skill-quality" / "0123456789ab" / "Sawyer" / "strip.png"
    other.parent.mkdir(parents=True)
    other.write_bytes(b"shipped strip")
    (output.parent / "docs" / "figures" / "Sawyer_skills.png").write_bytes(b"shipped strip")
    assert figure_link(other, output, run) == "docs/figures/Sawyer_skills.png"
    assert not (output.parent / "docs" / "figures" / "paper" / "skill-quality_Sawyer_strip.png").exists()
