"""skill-bench effect-transfer: a tiny real cell, its file and section, the rerun that skips it, bad options."""

from __future__ import annotations

import argparse
import json
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.effect_translator import load_effect_translator
from agents.expert_skills import load_expert_skills
from agents.skill_clone import load_mixture_clone
from benchmarks import cli
from benchmarks.experiments import effect_transfer
from benchmarks.experiments.effect_transfer import _options, add_arguments, each_cell, model_paths, write_effect_gif
from benchmarks.harness.sections import read_section
from skill_envs.wrappers_task import TaskDictObservationWrapper

TINY = ["effect-transfer", "--tasks", "Reach", "--pairs", "BaxterRight->BaxterLeft", "--eval-episodes", "2",
        "--fit-steps", "10", "--source-fit-steps", "10", "--expert-episodes", "2", "--window-episodes", "1", "--finetune-episodes", "2",
        "--baseline-iterations", "20", "--source-rounds", "2", "--source-round-episodes", "2",
        "--source-validation-episodes", "2"]


def _cells(out):
    return [p for p in (out / "cells").rglob("*.json") if ".finetune-" not in p.name]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One TINY run (out folder and leaderboard), run once for the tests that read it."""
    root = tmp_path_factory.mktemp("tiny_effect_transfer")
    assert cli.main([*TINY, "--out", str(root / "out"), "--leaderboard", str(root / "lb.md")]) == 0
    return root


def _copy_of(tiny_run, tmp_path):
    """A private copy of the TINY run (``out``, ``lb.md``) that a test may change."""
    shutil.copytree(tiny_run, tmp_path, dirs_exist_ok=True)
    return tmp_path / "out", tmp_path / "lb.md"


def test_tiny_cell_writes_its_results_and_section_and_a_rerun_skips_it(tiny_run, tmp_path, capsys):
    out, board = _copy_of(tiny_run, tmp_path)
    (path,) = _cells(out)
    cell = json.loads(path.read_text())
    assert cell["key"]["source"] == "BaxterRight" and cell["key"]["target"] == "BaxterLeft"
    assert cell["frame"] == "mirror"
    assert set(cell["results"]) == {"source", *effect_transfer.METHODS}
    for result in cell["results"].values():
        assert len(result["successes"]) == 2 and 0 <= result["success_rate"] <= 1
    assert cell["fits"]["source_strategy"]["steps"] == 10 and cell["fits"]["effect_translator"]["inverse"]["steps"] == 10
    assert cell["key"]["source_strategy"]["fit"] == {"steps": 10, "keep": "last"}
    assert cell["fits"]["source_strategy"]["kept_step"] == 10  # the last weights, whatever the held-out NLL
    for method in ("domain_adversarial_frame", "cyclegan_frame"):  # trained in the cell, seeded by it
        assert cell["fits"][method]["config"]["iterations"] == 20 and cell["fits"][method]["config"]["seed"] == 0
    assert cell["key"]["baseline_iterations"] == 20
    imitation = cell["fits"]["state_imitation_frame"]  # the source expert's skills, carried through the mirror frame
    assert imitation["method"] == "state-imitation" and imitation["config"]["frame"] == "mirror"
    assert imitation["config"]["seed"] == 0 and 1 <= imitation["terms"][0]["n_pairs"] <= 300
    assert imitation["terms"][0]["ik_error"] < 0.05  # metres: the mirrored paths lie in the left arm's reach
    section = read_section(board.read_text(), "table2")
    assert "| Reach | BaxterRight->BaxterLeft | mirror | same task | 1 |" in section and "Retention target met in" in section
    assert "| Reach | BaxterRight->BaxterLeft | same task |" in section and "CycleGAN (frame)" in section
    assert "state imitation (frame)" in section
    rounds = cell["fits"]["source_strategy"]["self_improve"]
    assert len(rounds["validation"]) == 1 + len(rounds["round_successes"]) and "up to 2 rounds of self-imitation" in section
    assert f"| {rounds['episodes']} |" in section  # the source's own episodes, reported
    (strategy,) = (out / "strategies" / "Reach-BaxterRight").glob("seed0-*.pt")  # shared by the cells of its seed
    shared, saved = (torch.load(f, weights_only=False)["state"] for f in (strategy, model_paths(path)["strategy"]))
    assert shared.keys() == saved.keys() and all(torch.equal(shared[k], saved[k]) for k in shared)
    assert "effect zero-shot ≥ HRL in 0 of 0 rows" in section and "**HRL**: not given" in section
    (tuned,) = path.parent.glob(f"{path.stem}.finetune-*.json")
    tuned = json.loads(tuned.read_text())
    assert tuned["cell"] == path.name and len(tuned["report"]["seeds"]) == 2
    assert len(tuned["finetune"]["successes"]) == 2 and "fine-tune (2 ep.)" in section
    assert "of 1 fine-tuned rows" in section
    capsys.readouterr()
    other_board = tmp_path / "lb2.md"  # the section from the cells there, seed 1 not run
    assert cli.main([*TINY, "--seeds", "0,1", "--report-only", "--out", str(out), "--leaderboard", str(other_board),
                     "--section", "table2_tiny", "--title", "Tiny Table 2"]) == 0
    report = read_section(other_board.read_text(), "table2_tiny")
    assert report.startswith("## Tiny Table 2\n") and "(10 steps, the cell's seed, the last step's weights)" in report
    assert len(_cells(out)) == 1 and "--report-only" in report
    assert report.split("; commits of the cells")[1] == section.split("; commits of the cells")[1]  # the same cells
    before = path.read_bytes()
    assert cli.main([*TINY, "--out", str(out), "--no-leaderboard"]) == 0
    assert "done before, skipped" in capsys.readouterr().out and path.read_bytes() == before
    # a cell of an older version (fewer methods) gets the missing ones from its saved strategy: the same numbers
    older = json.loads(before)
    dropped = {m: older["results"].pop(m) for m in ("random_frame", "density_open", "cyclegan_frame",
                                                    "state_imitation_frame", "effect_open")}
    del older["fits"]["cyclegan_frame"], older["fits"]["state_imitation_frame"]
    path.write_text(json.dumps(older))
    assert cli.main([*TINY, "--out", str(out), "--no-leaderboard"]) == 0
    completed = json.loads(path.read_text())
    assert completed["added_methods"]["methods"] == ["effect_open", "density_open", "random_frame", "cyclegan_frame",
                                                     "state_imitation_frame"]
    assert {m: completed["results"][m] for m in dropped} == dropped and completed["key"] == older["key"]
    older["results"]["source"]["successes"] = [1 - s for s in older["results"]["source"]["successes"]]
    path.write_text(json.dumps(older))
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main([*TINY, "--out", str(out), "--no-leaderboard"])
    assert "no longer gives the source successes the cell recorded" in capsys.readouterr().err


def test_cells_of_one_source_share_its_run_and_f_S_and_give_the_numbers_of_a_cell_run_alone(tmp_path):
    shared, alone = tmp_path / "shared", tmp_path / "alone"
    both = [*TINY, "--pairs", "BaxterRight->BaxterLeft", "BaxterRight->Sawyer", "--finetune-episodes", "0"]
    assert cli.main([*both, "--out", str(shared), "--no-leaderboard"]) == 0
    cells = {json.loads(p.read_text())["key"]["target"]: p for p in _cells(shared)}
    first, second = (json.loads(cells[t].read_text()) for t in ("BaxterLeft", "Sawyer"))
    assert first["read_back"] == [] and second["read_back"] == ["source_run", "forward"]  # g_T is Sawyer's own
    parts = sorted(p.relative_to(shared / "translator_parts").as_posix() for p in
                   (shared / "translator_parts").rglob("*.pt"))
    assert [p.split("-seed")[0] for p in parts] == ["Reach-BaxterLeft/g_T", "Reach-BaxterRight/f_S",
                                                   "Reach-Sawyer/g_T"]
    assert len(list((shared / "strategies" / "Reach-BaxterRight").glob("seed0-*.eval-*.json"))) == 1
    assert cli.main([*TINY, "--pairs", "BaxterRight->Sawyer", "--finetune-episodes", "0", "--out", str(alone),
                     "--no-leaderboard"]) == 0
    (path,) = _cells(alone)
    fresh = json.loads(path.read_text())
    assert fresh["read_back"] == [] and path.name == cells["Sawyer"].name  # the same key
    assert fresh["results"] == second["results"]
    assert fresh["fits"]["effect_translator"] == second["fits"]["effect_translator"]
    states = [torch.load(model_paths(p)["effect_translator"], weights_only=False)["state"] for p in (path, cells["Sawyer"])]
    assert states[0].keys() == states[1].keys() and all(torch.equal(states[0][k], states[1][k]) for k in states[0])
    # a half that cannot be read (a killed writer's leftover, another version) is fitted again, not trusted
    (forward,) = (shared / "translator_parts" / "Reach-BaxterRight").glob("f_S-*.pt")
    forward.write_bytes(b"not a torch file")
    cells["Sawyer"].unlink()
    assert cli.main([*both, "--out", str(shared), "--no-leaderboard"]) == 0
    again = json.loads(cells["Sawyer"].read_text())
    assert again["read_back"] == ["source_run", "inverse"] and again["results"] == second["results"]
    assert torch.load(forward, weights_only=True)["key"]["model"] == "f_S"  # written again


def test_held_out_task_inverse_fits_on_the_other_task_and_the_models_load_back(tmp_path):
    out = tmp_path / "out"
    argv = [*TINY, "--tasks", "Push", "--inverse-task", "other", "--out", str(out), "--no-leaderboard"]
    assert cli.main(argv) == 0
    (path,) = _cells(out)
    cell = json.loads(path.read_text())
    assert cell["inverse_task"] == "Slide" and cell["key"]["inverse_data"]["task"] == "Slide"
    assert cell["key"]["inverse_data"]["data"]["env"] == "SkillEnvs/Slide-BaxterLeft-Skill-v0"
    assert (out / "demos" / "Slide-BaxterLeft").is_dir() and not (out / "demos" / "Push-BaxterLeft").exists()
    files = model_paths(path)
    target = gym.make("SkillEnvs/Push-BaxterLeft-Skill-v0")
    translator = load_effect_translator(files["effect_translator"], target)
    assert (translator.source_robot, translator.target_robot) == ("BaxterRight", "BaxterLeft")
    own = TaskDictObservationWrapper(gym.make("SkillEnvs/Push-BaxterRight-Skill-v0"))
    strategy = load_mixture_clone(files["strategy"], own.observation_space, own.action_space)
    obs, _ = own.reset(seed=1_000_000)
    assert strategy.predict(obs)[0].shape == own.action_space.shape
    # the GIF replays the cell's first seed solved on both robots and refuses one that does not replay as recorded
    pairs = zip(cell["results"]["source"]["successes"], cell["results"]["effect"]["successes"])
    assert not any(a and b for a, b in pairs), "a 10-step fit solved Push on both robots: pick a weaker cell"
    with pytest.raises(ValueError, match="no evaluation seed is solved by both"):
        write_effect_gif(path, tmp_path / "none.gif")
    forged = tmp_path / "forged" / path.name
    forged.parent.mkdir()
    for name, file in model_paths(path).items():
        model_paths(forged)[name].write_bytes(file.read_bytes())
    cell["results"]["source"]["successes"][1] = cell["results"]["effect"]["successes"][1] = 1.0
    forged.write_text(json.dumps(cell))
    with pytest.raises(RuntimeError, match="seed 1000001: the cell recorded a success on both robots"):
        write_effect_gif(forged, tmp_path / "forged.gif")
    assert not (tmp_path / "forged.gif").exists()
    # the same-task cell of the same seed is another cell, beside it
    board = tmp_path / "lb.md"
    both = [*TINY, "--tasks", "Push", "--inverse-task", "same", "other", "--out", str(out), "--leaderboard", str(board)]
    assert cli.main(both) == 0
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    with_reach = parser.parse_args([*TINY[1:], "--tasks", "Reach", "Push", "--inverse-task", "same", "other"])
    planned = [(o["inverse_task"], task) for o, task, *_ in each_cell(_options(with_reach))]
    assert planned == [("same", "Reach"), ("same", "Push"), ("other", "Push")]  # Reach has no other task
    assert len(list(_cells(out))) == 2 and (out / "demos" / "Push-BaxterLeft").is_dir()
    section = read_section(board.read_text(), "table2")
    assert "| Push | BaxterRight->BaxterLeft | mirror | same task | 1 |" in section
    assert "| Push | BaxterRight->BaxterLeft | mirror | Slide (held out) | 1 |" in section


@pytest.mark.parametrize("argv, message", [
    (["--pairs", "Sawyer->Sawyer"], "--pairs 'Sawyer->Sawyer'"),
    (["--tasks", "Stack"], "--tasks ['Stack']"),
    (["--seeds", "a"], "--seeds 'a'"),
    (["--fit-steps", "0"], "--fit-steps 0"),
    (["--baseline-iterations", "0"], "--baseline-iterations 0"),
    (["--inverse-task", "other"], "--inverse-task other with --tasks ['Reach']"),
    (["--source-fit-steps", "0"], "--source-fit-steps 0"),
    (["--section", "table2 -->"], "--section 'table2 -->'"),
    (["--corpus-dir", "no_such_folder"], "no labelled corpus no_such_folder/BaxterLeft.hdf5"),
])
def test_bad_options_are_refused_before_anything_runs(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([*TINY, *argv, "--out", str(tmp_path / "out"), "--no-leaderboard"])
    assert exit_.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_gif_is_two_replays_side_by_side_640_px_wide(tiny_run, tmp_path, monkeypatch):
    out, _ = _copy_of(tiny_run, tmp_path)
    (path,) = _cells(out)
    cell = json.loads(path.read_text())
    cell["results"]["source"]["successes"][0] = cell["results"]["effect"]["successes"][0] = 1.0
    path.write_text(json.dumps(cell))
    replayed = []

    def succeeding(env, act, seed, every, infos):  # the real episode, its end reported as a success
        frames, total = record_frames(env, act, seed, every, infos)
        replayed.append((seed, type(env).__name__))
        infos[-1] = {**infos[-1], "is_success": 1.0}
        return frames, total

    record_frames = effect_transfer.record_frames
    monkeypatch.setattr(effect_transfer, "record_frames", succeeding)
    gif, seed = write_effect_gif(path, tmp_path / "cell.gif")
    assert seed == 1_000_000 and [name for _, name in replayed] == ["TaskDictObservationWrapper",
                                                                    "EffectTranslatedSkillWrapper"]
    from PIL import Image
    with Image.open(gif) as image:
        assert image.size == (640, 254) and image.n_frames > 10
    monkeypatch.undo()
    (model_paths(path)["strategy"]).unlink()
    with pytest.raises(ValueError, match="has no saved models"):
        write_effect_gif(path, tmp_path / "again.gif")


def test_hrl_baseline_column_reads_matching_ppo_cells_only(tmp_path):
    from benchmarks.experiments.effect_transfer import hrl_baseline, plot_curves, section
    from skill_envs.common import file_sha256
    from skill_envs.skills.model import shipped_model_path

    folder = tmp_path / "learn" / "cells" / "Push-Sawyer" / "ppo"
    folder.mkdir(parents=True)
    sha = file_sha256(shipped_model_path("Sawyer"))

    def write(name, seed, successes, **changes):
        key = {"seed": seed, "episodes": 500, "eval_seeds": [1_000_000, 4], "skill_action": "raw",
               "skill_model_sha256": sha, **changes}
        curve = [{"episodes": e, "success_rate": r} for e, r in ((0, 0.0), (250, 0.1), (500, np.mean(successes)))]
        (folder / name).write_text(json.dumps({"key": key, "eval": {"successes": successes},
                                               "mean_return": 10.0 * sum(successes), "curve": curve}))

    write("seed0-a.json", 0, [1, 0, 0, 0])
    write("seed1-b.json", 1, [1, 1, 0, 0])
    write("seed2-c.json", 2, [1, 1, 1, 1], episodes=100)  # another budget
    write("seed3-d.json", 3, [1, 1, 1, 1], skill_action="whitened")
    write("seed4-e.json", 4, [1, 1, 1, 1], skill_model_sha256="0" * 64)
    (folder / "seed5-f.json").write_text("{not json")
    found = hrl_baseline(tmp_path / "learn", "Push", "Sawyer", [1_000_000, 4])
    assert [c["key"]["seed"] for c in found] == [0, 1]
    assert hrl_baseline(tmp_path / "learn", "Push", "Sawyer", [1_000_000, 100]) == []

    results = {m: {"successes": s, "mean_return": 2.0 * sum(s)} for m, s in [("source", [1, 1, 1, 0]), ("effect", [1, 1, 0, 0]),
                                                 ("density_frame", [0, 0, 0, 0]), ("identity_frame", [0, 0, 0, 0]),
                                                 ("density_raw", [0, 0, 0, 0])]}
    key = {"task": "Push", "source": "BaxterLeft", "target": "Sawyer", "eval_seeds": [1_000_000, 4],
           "fit_steps": 10, "data": {"BaxterLeft": {"expert_episodes": 2, "window_episodes": 1}}}
    cell = {"key": key, "results": results, "frame": "shift", "machine": {}}
    text = section([cell], "skill-bench effect-transfer", "out", str(tmp_path / "learn"))
    # effect 50% against HRL's mean of 25% and 50%: 37.5%, so effect is ahead
    assert "| 38% [25%, 50%] (2 seeds) | ✓ |" in text and "effect zero-shot ≥ HRL in 1 of 1 rows" in text
    png = plot_curves([cell], str(tmp_path / "learn"), tmp_path / "curves.png")
    assert png.read_bytes()[:4] == b"\x89PNG" and plot_curves([], None, tmp_path / "none.png") is None
    assert "![Table 2 success curves](c.png)" in section([cell], "cmd", "out", str(tmp_path / "learn"), figure="c.png")
    # the returns table: source 6.0, HRL the mean of its cells' 10 and 20, effect 4.0, no fine-tune, the paper's row
    assert "| Push | BaxterLeft->Sawyer | same task | 6.0 | 15.0 | 4.0 | — | 33.4 / 11.3 / 34.5 / 37.1 |" in text


def test_sac_her_baseline_columns_read_skill_and_joint_cells(tmp_path):
    """SAC + HER cells beside the HRL ones: a skill-space column (raw skills of the shipped model) and a joint-space
    column (the low-level env), each read only from matching cells; fine-tune is counted against every baseline."""
    from benchmarks.experiments.effect_transfer import baseline_cells, section, summary_counts
    from skill_envs.common import file_sha256
    from skill_envs.skills.model import shipped_model_path

    learn, sha = tmp_path / "learn", file_sha256(shipped_model_path("Sawyer"))

    def write(agent, seed, successes, **key):
        folder = learn / "cells" / "Push-Sawyer" / agent
        folder.mkdir(parents=True, exist_ok=True)
        key = {"seed": seed, "episodes": 500, "eval_seeds": [1_000_000, 4], **key}
        (folder / f"seed{seed}-x.json").write_text(json.dumps({"key": key, "eval": {"successes": successes},
                                                                "mean_return": 1.0}))

    skill = {"skill_action": "raw", "skill_model_sha256": sha}
    write("ppo", 0, [0, 0, 0, 0], **skill)
    write("sac_her", 0, [1, 0, 0, 0], **skill)
    write("sac_her", 1, [1, 1, 1, 1], skill_action="raw", skill_model_sha256="0" * 64)  # another skill model
    write("sac_her_joint", 0, [1, 1, 0, 0], env="SkillEnvs/Push-Sawyer-v0")
    write("sac_her_joint", 1, [1, 1, 1, 1], env="SkillEnvs/Push-BaxterLeft-v0")  # another robot's env
    assert [c["key"]["seed"] for c in baseline_cells(learn, "sac_her", "Push", "Sawyer", [1_000_000, 4])] == [0]
    assert [c["key"]["seed"] for c in baseline_cells(learn, "sac_her_joint", "Push", "Sawyer", [1_000_000, 4])] == [0]

    def cell(tuned):
        results = {m: {"successes": [1, 1, 1, 0], "mean_return": 1.0} for m in ("source", *effect_transfer.METHODS)}
        key = {"task": "Push", "source": "BaxterLeft", "target": "Sawyer", "eval_seeds": [1_000_000, 4],
               "fit_steps": 10, "data": {"BaxterLeft": {"expert_episodes": 2, "window_episodes": 1}}}
        return {"key": key, "results": results, "frame": "shift", "machine": {},
                "finetune": {"config": {"episodes": 2}, "finetune": {"successes": tuned, "mean_return": 1.0}}}

    text = section([cell([1, 0, 0, 0])], "cmd", "out", str(learn))
    assert "SAC+HER on the target (skill, 500 ep.) | SAC+HER on the target (joint, same low-level steps) |" in text
    assert "| 25% [0%, 75%] (1 seed) | 50% [0%, 100%] (1 seed) |" in text  # one seed: intervals over episodes
    # fine-tune 25%: >= HRL (0%) but not >= the joint-space SAC + HER (50%)
    assert "≥ HRL in 1 of 1, ≥ every target-robot baseline (HRL, SAC+HER (skill), SAC+HER (joint)) in 0 of 1" in text
    counts = summary_counts([cell([1, 1, 0, 0])], str(learn))
    assert (counts["ft_all"], counts["ft_all_compared"]) == (1, 1)
    # without SAC + HER cells: no such columns, no such count
    plain = section([cell([1, 0, 0, 0])], "cmd", "out", None)
    assert "SAC+HER" not in plain and summary_counts([cell([1, 0, 0, 0])], None)["ft_all_compared"] == 0


def test_source_layouts_both_fits_the_strategy_on_its_own_and_the_targets_layouts(tmp_path):
    """``--source-layouts both``: the source expert's episodes on its own layouts and as many on the target's
    layouts placed on its table (their own data file, keyed by ``layouts_of``); the strategy's key says so, so
    it is not the own-layout cells' strategy; the cell scores the source on both layouts and the section shows
    that table. The target robot is not run for the source's data."""
    out, board = tmp_path / "out", tmp_path / "lb.md"
    argv = [*TINY, "--source-rounds", "0", "--finetune-episodes", "0", "--source-layouts", "both", "--out", str(out)]
    assert cli.main([*argv, "--leaderboard", str(board)]) == 0
    (path,) = _cells(out)
    cell = json.loads(path.read_text())
    layouts = cell["key"]["source_strategy"]["layouts"]
    assert layouts["mode"] == "both" and layouts["data"]["layouts_of"] == "BaxterLeft"
    assert layouts["data"]["env"] == "SkillEnvs/Reach-BaxterRight-Skill-v0"  # the source robot's episodes
    files = {json.loads(f.read_text())["key"].get("layouts_of", "own"): f.with_suffix(".npz")
             for f in (out / "demos" / "Reach-BaxterRight").glob("*.json")}
    assert sorted(files) == ["BaxterLeft", "own"]
    own_data, placed = (load_expert_skills(files[k]) for k in ("own", "BaxterLeft"))
    pairs = len(own_data) + int(np.isin(placed.episode, np.flatnonzero(placed.successes)).sum())  # placed: successes
    assert cell["fits"]["source_strategy"]["train_pairs"] + cell["fits"]["source_strategy"]["valid_pairs"] == pairs
    assert layouts["episodes"] == "successful"
    on_target = cell["diagnostics"]["source_on_target_layouts"]
    assert len(on_target["successes"]) == 2 and 0 <= on_target["success_rate"] <= 1
    section = read_section(board.read_text(), "table2")
    assert ("*source layouts*, a column of the table: `both`: those episodes on its own layouts and the successful "
            "ones of as many again") in section
    assert "| Reach | BaxterRight->BaxterLeft | mirror | same task | both | 1 |" in section  # the main table's column
    assert "| Reach | BaxterRight->BaxterLeft | both | 1 |" in section and "source (target's layouts)" in section
    own_key = effect_transfer.cell_key(_options(_parse([*TINY, "--out", str(out)])), str(out), "Reach", "BaxterRight",
                                       "BaxterLeft", 0)
    assert "layouts" not in own_key["source_strategy"] and own_key != cell["key"]


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(argv[1:])


@pytest.mark.parametrize("layouts, expected", [
    (["mirror"], "'mirror' is not a layout mode"),
    (["BaxterLeft->Sawyer=mirror"], "'mirror' is not a layout mode"),
    (["both", "BaxterLeft->Sawyer=both"], "give one MODE for every pair, or only SOURCE->TARGET=MODE items"),
    (["BaxterRight->Sawyer=both"], "BaxterRight->Sawyer is not one of --pairs"),
    (["Sawyer->Sawyer=both"], "--pairs 'Sawyer->Sawyer'"),
])
def test_bad_source_layouts_is_a_usage_error(tmp_path, capsys, layouts, expected):
    argv = [*TINY, "--pairs", "BaxterRight->BaxterLeft", "BaxterLeft->Sawyer", "--source-layouts", *layouts]
    with pytest.raises(SystemExit) as exit_:
        cli.main([*argv, "--out", str(tmp_path / "out"), "--no-leaderboard"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--source-layouts" in err and expected in err
    assert not (tmp_path / "out").exists()


def test_source_layouts_per_pair_sets_the_named_pairs_cells_only(tmp_path):
    """``--source-layouts 'BaxterLeft->Sawyer=both'``: that pair's cells fit the source on both layouts (their
    key says so), the other pair's cells are the own-layout cells (the same key as a run without the option)."""
    out = str(tmp_path / "out")
    pairs = ["--pairs", "BaxterRight->BaxterLeft", "BaxterLeft->Sawyer"]
    per_pair = _options(_parse([*TINY, *pairs, "--source-layouts", "BaxterLeft->Sawyer=both", "--out", out]))
    assert per_pair["source_layouts"] == {"BaxterLeft->Sawyer": "both"}
    plain = _options(_parse([*TINY, *pairs, "--out", out]))
    every = _options(_parse([*TINY, *pairs, "--source-layouts", "both", "--out", out]))
    assert "source_layouts" not in plain and every["source_layouts"] == "both"
    # naming a pair `own` is the same as not naming it
    assert "source_layouts" not in _options(_parse([*TINY, *pairs, "--source-layouts", "BaxterLeft->Sawyer=own"]))

    def keys(options):
        return {(source, target): (cell.get("source_layouts", "own"),
                                   effect_transfer.cell_key(cell, out, task, source, target, seed))
                for cell, task, source, target, seed in each_cell(options)}

    mixed, own, both = keys(per_pair), keys(plain), keys(every)
    mirror, shift = ("BaxterRight", "BaxterLeft"), ("BaxterLeft", "Sawyer")
    assert mixed[mirror] == own[mirror] and mixed[mirror][0] == "own"
    assert mixed[shift] == both[shift] and mixed[shift][0] == "both" and mixed[shift] != own[shift]
    assert mixed[shift][1]["source_strategy"]["layouts"]["data"]["layouts_of"] == "Sawyer"
    assert effect_transfer.source_layouts(per_pair, *shift) == "both"
    assert effect_transfer.source_layouts(per_pair, *mirror) == "own"


def test_section_marks_each_rows_source_layouts():
    """A section of cells fitted on different layouts: a *source layouts* column, one row per mode, and the text
    says what each mode's data are; cells on their own layouts only: no such column."""
    def cell(pair, mode):
        source, target = pair
        key = {"task": "Push", "source": source, "target": target, "eval_seeds": [1_000_000, 2], "fit_steps": 10,
               "data": {source: {"expert_episodes": 2, "window_episodes": 1}},
               "source_strategy": {"layouts": {"mode": mode}} if mode != "own" else {}}
        results = {m: {"successes": [1, 0], "mean_return": 1.0} for m in ("source", *effect_transfer.METHODS)}
        return {"key": key, "results": results, "frame": "shift", "machine": {}}

    mixed = effect_transfer.section([cell(("BaxterLeft", "Sawyer"), "both"), cell(("BaxterRight", "Sawyer"), "own")],
                                    "cmd", "out")
    assert "| Push | BaxterLeft->Sawyer | shift | same task | both | 1 |" in mixed
    assert "| Push | BaxterRight->Sawyer | shift | same task | own | 1 |" in mixed
    assert "`both`: those episodes on its own layouts" in mixed and "`own`: those episodes, on its own layouts" in mixed
    plain = effect_transfer.section([cell(("BaxterRight", "Sawyer"), "own")], "cmd", "out")
    assert "source layouts" not in plain and "| Push | BaxterRight->Sawyer | shift | same task | 1 |" in plain


def test_the_effect_translators_open_loop_is_not_its_baseline():
    """The best baseline of a row is the best of the other translators, never ``effect (open loop)``."""
    key = {"task": "Push", "source": "BaxterLeft", "target": "Sawyer", "eval_seeds": [1_000_000, 4], "fit_steps": 10,
           "data": {"BaxterLeft": {"expert_episodes": 2, "window_episodes": 1}}, "source_strategy": {}}
    rates = {"source": [1, 1, 1, 1], "effect": [1, 1, 0, 0], "effect_open": [1, 1, 1, 0],
             "state_imitation_frame": [1, 0, 0, 0]}
    results = {m: {"successes": rates.get(m, [0, 0, 0, 0]), "mean_return": 1.0}
               for m in ("source", *effect_transfer.METHODS)}
    text = effect_transfer.section([{"key": key, "results": results, "frame": "shift", "machine": {}}], "cmd", "out")
    assert "| state imitation (frame): 25% (✓ ≥ 2×) |" in text and "effect (open loop): 75% (" not in text
    assert "effect (open loop)" in text  # its own column of the zero-shot table
