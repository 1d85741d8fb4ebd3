"""``skill-bench transfer``: one tiny Table 2 cell end to end (few PPO steps, 2 evaluation episodes), its raw
JSON, skip-on-rerun, the table2 section and the GIF writer. Skill models are small untrained ones saved to
``tmp_path``, so the test needs no shipped model."""

from __future__ import annotations

import argparse
import dataclasses
import json
import threading
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image
from stable_baselines3 import PPO

import agents.hrl
from agents.hrl import HRLConfig, evaluate, make_ppo, policy_actor
from agents.transfer import task_skill_env
from benchmarks.experiments import transfer
from benchmarks.harness.sections import read_section
from benchmarks.reports.transfer_gif import write_transfer_gif
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.translators import make_translator

torch.set_num_threads(1)


def tiny_skill_model(robot: str, z_bound: float) -> SkillModel:
    """An untrained skill model of the shipped architecture (as in tests/agents/test_hrl.py)."""
    torch.manual_seed(0)
    normaliser = Normaliser(np.full(8, -2.0), np.full(8, 2.0), np.full(8, 0.01))
    return SkillModel(SkillModelConfig(robot=robot, z_bound=z_bound), normaliser, ActionMapping(np.full(7, 0.3)))

TINY = ("--source-episodes 2 --hrl-episodes 4 --finetune-episodes 4 --episodes-per-update 2 --hrl-curve-every 2 "
        "--finetune-curve-every 2 --eval-episodes 2").split()


@pytest.fixture(scope="module")
def skill_models(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("skill_models")
    paths = {}
    for robot, bound in (("BaxterRight", 3.0), ("Sawyer", 2.5)):
        paths[robot] = str(tiny_skill_model(robot, z_bound=bound).save(root / f"{robot}.pt"))
    return paths


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    transfer.add_arguments(parser)
    return parser.parse_args(argv)


def run_cli(argv: list[str]) -> int:
    return transfer.run_from_args(_parse(argv), argv)


def test_tiny_cell_end_to_end_and_skip_on_rerun(tmp_path, skill_models, capsys):
    out, board = tmp_path / "out", tmp_path / "leaderboard.md"
    argv = ["--pair", "BaxterRight->Sawyer", "--task", "Reach", "--seed", "0", "--translator", "random",
            "--out-dir", str(out), "--leaderboard", str(board), "--finetune-value-warmup", "1", *TINY]
    for robot, path in skill_models.items():
        argv += ["--skill-model", f"{robot}={path}"]
    assert run_cli(argv) == 0
    path = out / "cells" / "BaxterRight-to-Sawyer" / "Reach" / "random" / "seed0" / "results.json"
    results = json.loads(path.read_text())
    assert results["cell"] == {"pair": "BaxterRight->Sawyer", "source": "BaxterRight", "target": "Sawyer",
                               "task": "Reach", "seed": 0, "translator": "random", "translator_spec": "random"}
    assert results["eval_seeds"] == [10_000, 10_001]
    methods = results["methods"]
    assert set(methods) == set(transfer.METHODS)
    for name, m in methods.items():
        assert m["seeds"] == [10_000, 10_001] and len(m["returns"]) == len(m["successes"]) == 2, name
        assert m["mean_return"] == pytest.approx(np.mean(m["returns"])) and 0 <= m["success_rate"] <= 1
        assert len(m["skills"]) == 2 and all(len(s) == n for s, n in zip(m["skills"], m["lengths"]))
    assert methods["source"]["train_episodes"] == 2 and methods["hrl"]["train_episodes"] == 4
    assert methods["finetune"]["train_episodes"] == 4 and len(methods["finetune"]["episode_returns"]) == 4
    assert [p["episodes"] for p in methods["hrl"]["curve"]] == [0, 2, 4]
    assert [p["episodes"] for p in methods["finetune"]["curve"]] == [0, 2, 4]
    # the first rollout (--finetune-value-warmup 1) trains the critic only: the policy is still the source's
    assert methods["finetune"]["curve"][1]["returns"] == methods["zero_shot"]["returns"]
    # fine-tuning starts from the source policy: its curve's first point is the zero-shot evaluation
    assert methods["finetune"]["curve"][0]["returns"] == methods["zero_shot"]["returns"]
    # open loop replays the source's skills, translated: same skills sent to the (translated) env
    assert methods["zero_shot_open_loop"]["skills"] == methods["source"]["skills"]
    reach = results["episodes_to_reach_hrl_final"]
    assert reach["threshold_hrl_final_return"] == methods["hrl"]["mean_return"]
    assert reach["hrl"] is not None and reach["hrl"] <= 4
    assert Path(results["curves_png"]).is_file()
    assert results["skill_models"]["Sawyer"]["sha256"] and results["translator"]["sha256"]

    # the evaluation function is deterministic: the stored source result is reproduced exactly
    model = PPO.load(methods["source"]["policy"], device="cpu")
    again = evaluate(task_skill_env("BaxterRight", "Reach", skill_models["BaxterRight"]), policy_actor(model),
                     results["eval_seeds"])
    assert again["returns"] == methods["source"]["returns"] and again["skills"] == methods["source"]["skills"]

    section = read_section(board.read_text(), "table2_returns")
    assert "| BaxterRight->Sawyer | Reach | random | 1 |" in section and "16.4 / 15.2 / 20.8 / 29.7" in section
    # the success table comes first: one row per cell group, each method's rate with its interval
    assert section.index("### Success") < section.index("### Returns")
    zs = methods["zero_shot"]["success_rate"]
    assert f"| BaxterRight->Sawyer | Reach | random | 1 × 2 | " in section and f"{zs:.0%} [" in section
    figures = tmp_path / "figures"
    assert run_cli(["--table-only", "--out-dir", str(out), "--leaderboard", str(board), "--figures", str(figures)]) == 0
    copied = figures / "BaxterRight-to-Sawyer_Reach_random_curves.png"
    assert copied.read_bytes() == Path(results["curves_png"]).read_bytes()
    assert f"[learning curves]({copied.as_posix()})" in read_section(board.read_text(), "table2_returns")
    # a second table (e.g. another source budget) goes into its own section and leaves table2_returns as it was
    main_table = read_section(board.read_text(), "table2_returns")
    assert run_cli(["--table-only", "--out-dir", str(out), "--leaderboard", str(board), "--section", "table2_other",
                    "--title", "Table 2, other budget"]) == 0
    other = read_section(board.read_text(), "table2_other")
    assert other.startswith("## Table 2, other budget") and "| BaxterRight->Sawyer | Reach | random | 1 |" in other
    assert "With no target episodes, zero-shot ≥ HRL at the fine-tune budget in 1 of 1" in other or \
        "With no target episodes, zero-shot ≥ HRL at the fine-tune budget in 0 of 1" in other
    # a cell run without fine-tuning (--methods ...) counts for neither fine-tune comparison
    partial = tmp_path / "partial" / path.relative_to(out)
    partial.parent.mkdir(parents=True)
    no_ft = json.loads(path.read_text())
    del no_ft["methods"]["finetune"]
    partial.write_text(json.dumps(no_ft))
    body = transfer.table2_section(tmp_path / "partial")
    assert "fine-tune ≥ zero-shot" not in body and "fine-tune ≥ HRL in" not in body
    assert "zero-shot ≥ HRL at the fine-tune budget in " in body
    # cells of several translators: one summary line each
    for label in ("random", "other"):
        copy = json.loads(path.read_text())
        copy["cell"]["translator"] = label
        where = tmp_path / "multi" / "cells" / "BaxterRight-to-Sawyer" / "Reach" / label / "seed0" / "results.json"
        where.parent.mkdir(parents=True)
        where.write_text(json.dumps(copy))
    body = transfer.table2_section(tmp_path / "multi")
    zero_shot = f"{methods['zero_shot']['mean_return']:.2f}"
    for label in ("random", "other"):
        assert f"- `{label}`: Zero-shot ≥ HRL in " in body
    assert body.count(f"Mean zero-shot return over its rows: {zero_shot}.") == 2
    assert read_section(board.read_text(), "table2_returns") == main_table
    with pytest.raises(ValueError, match="section name 'bad name'"):
        run_cli(["--table-only", "--out-dir", str(out), "--leaderboard", str(board), "--section", "bad name"])

    # a rerun skips every finished method and leaves the raw results as they were
    capsys.readouterr()
    assert run_cli(argv) == 0
    rerun = json.loads(path.read_text())
    assert sorted(rerun["timings"]["last_run_skipped"]) == sorted(transfer.METHODS)
    assert rerun["methods"] == methods
    # a changed budget re-runs what depends on it (fine-tuning) but not the rest
    assert run_cli([*argv, "--finetune-episodes", "6"]) == 0
    changed = json.loads(path.read_text())
    assert "finetune" not in changed["timings"]["last_run_skipped"]
    assert {"source", "hrl", "zero_shot"} <= set(changed["timings"]["last_run_skipped"])
    assert changed["methods"]["finetune"]["train_episodes"] == 6


def test_pair_and_translator_errors_say_what_to_do(tmp_path):
    with pytest.raises(ValueError, match="SOURCE->TARGET"):
        transfer.parse_pair("Sawyer")
    with pytest.raises(ValueError, match="unknown"):
        transfer.CellConfig(source="Panda", target="Sawyer", task="Push")
    with pytest.raises(ValueError, match="multiple of"):
        transfer.CellConfig(source="BaxterLeft", target="Sawyer", task="Push", finetune_episodes=5)
    with pytest.raises(ValueError, match="--finetune-value-warmup 5 rollouts .50 episodes. must be >= 0 and leave"):
        transfer.CellConfig(source="BaxterLeft", target="Sawyer", task="Push", finetune_value_warmup=5)
    with pytest.raises(FileNotFoundError, match="mine/BaxterLeft_to_Sawyer.pt"):
        transfer.resolve_translator("mine", "BaxterLeft", "Sawyer", 16, tmp_path)
    saved = make_translator("random", source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16, seed=3)
    saved.save(tmp_path / "density" / "BaxterLeft_to_Sawyer.pt")
    by_name, label = transfer.resolve_translator("density", "BaxterLeft", "Sawyer", 16, tmp_path)
    by_path, path_label = transfer.resolve_translator(str(tmp_path / "density" / "BaxterLeft_to_Sawyer.pt"),
                                                      "BaxterLeft", "Sawyer", 16, tmp_path)
    assert label == "density" and path_label == "BaxterLeft_to_Sawyer"
    assert transfer.translator_fingerprint(by_name) == transfer.translator_fingerprint(by_path)
    assert transfer.translator_fingerprint(by_name) != transfer.translator_fingerprint(
        make_translator("random", source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16, seed=4))


def test_options_are_the_config_fields_with_their_defaults():
    parser = argparse.ArgumentParser()
    transfer.add_arguments(parser)
    args = parser.parse_args(["--pair", "BaxterRight->Sawyer", "--task", "Push"])
    assert transfer.config_from_args(args) == transfer.CellConfig(source="BaxterRight", target="Sawyer", task="Push")
    args = parser.parse_args(["--pair", "BaxterRight->Sawyer", "--task", "Push", "--methods", "source", "hrl",
                              "--source-episodes", "20", "--gif"])
    config = transfer.config_from_args(args)
    assert config.methods == ("source", "hrl") and config.source_episodes == 20 and config.gif
    # the suite stage's budgets are the same fields with the same defaults
    stage = transfer.TransferStage()
    assert stage.budgets() == {f.name: f.default for f in dataclasses.fields(transfer.TransferBudgets)}


def test_table2_has_every_paper_cell():
    assert len(transfer.PAPER_TABLE2) == 9
    assert {pair for pair, _ in transfer.PAPER_TABLE2} == set(transfer.PAIRS)


def test_gif_shows_source_beside_target(tmp_path, skill_models):
    source = task_skill_env("BaxterRight", "Reach", skill_models["BaxterRight"])
    model = make_ppo(source, HRLConfig(episodes=2, episodes_per_update=2, hidden_sizes=(8,)))
    model.save(tmp_path / "policy.zip")
    translator = make_translator("identity", source_robot="BaxterRight", target_robot="Sawyer", z_dim=16)
    path = write_transfer_gif(tmp_path / "policy.zip", "BaxterRight", "Sawyer", "Reach", translator,
                              tmp_path / "t.gif", skill_models=skill_models, every=25, width=64, height=48)
    image = Image.open(path)
    assert image.size == (128, 48 + 14) and image.n_frames == 3  # reset + 50 low-level steps / 25


def test_parallel_cells_train_each_shared_policy_once(tmp_path, skill_models, monkeypatch):
    calls: list[str] = []
    real = agents.hrl.train_hrl

    def counting(env, config, run_dir, **kwargs):
        calls.append(str(run_dir))
        return real(env, config, run_dir=run_dir, **kwargs)

    monkeypatch.setattr(agents.hrl, "train_hrl", counting)
    argv = ["--pair", "BaxterRight->Sawyer", "--task", "Reach", "--seed", "0", "--out-dir", str(tmp_path / "out"),
            "--leaderboard", "", *TINY]
    for robot, path in skill_models.items():
        argv += ["--skill-model", f"{robot}={path}"]
    status: list[int] = []
    threads = [threading.Thread(target=lambda t=t: status.append(run_cli([*argv, "--translator", t])))
               for t in ("random", "identity")]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert status == [0, 0]
    shared = [c for c in calls if "/policies/" in c]  # the rest are the two cells' own fine-tuning runs
    assert len(shared) == len(set(shared)) == 2 and len(calls) == 4  # the source and the HRL policy, once each
    cells = tmp_path / "out" / "cells" / "BaxterRight-to-Sawyer" / "Reach"
    a, b = (json.loads((cells / t / "seed0" / "results.json").read_text())["methods"] for t in ("random", "identity"))
    assert a["source"]["returns"] == b["source"]["returns"] and a["hrl"]["returns"] == b["hrl"]["returns"]


def test_sac_her_baselines_run_on_the_cell_seeds_are_shared_and_shown(tmp_path, skill_models, monkeypatch):
    """The opt-in baselines: the learnability benchmark's SAC + HER on the target (skill space, HRL's episodes;
    joint space, HRL's low-level steps), on the cell's evaluation seeds, stored once per target and read back by
    another translator's cell and by a rerun; the table shows their columns and the fine-tune ≥ both count."""
    from benchmarks.experiments.learnability import cells as learnability_cells
    from benchmarks.experiments.transfer.stage import _transfer_cell

    out, board = tmp_path / "out", tmp_path / "leaderboard.md"
    argv = ["--pair", "BaxterRight->Sawyer", "--task", "Reach", "--seed", "0", "--out-dir", str(out),
            "--leaderboard", str(board), *TINY, "--methods", "hrl", "sac_her", "sac_her_joint", "finetune"]
    for robot, path in skill_models.items():
        argv += ["--skill-model", f"{robot}={path}"]
    # the suite stage's first phase trains a shared baseline on its own (here the joint-space one)
    config = transfer.config_from_args(_parse([*argv, "--translator", "identity"]))
    assert _transfer_cell({"config": dataclasses.asdict(config), "command": "", "baseline": "sac_her_joint"}) == ""
    assert run_cli([*argv, "--translator", "random"]) == 0
    cell = out / "cells" / "BaxterRight-to-Sawyer" / "Reach"
    methods = json.loads((cell / "random" / "seed0" / "results.json").read_text())["methods"]
    assert {"source", "hrl", "sac_her", "sac_her_joint", "finetune"} == set(methods)  # finetune needs the source
    assert methods["sac_her"]["trained_now"] and not methods["sac_her_joint"]["trained_now"]
    for name, env in (("sac_her", "SkillEnvs/Reach-Sawyer-Skill-v0"), ("sac_her_joint", "SkillEnvs/Reach-Sawyer-v0")):
        m = methods[name]
        assert m["env"] == env and m["fingerprint"]["env"] == env, name
        assert m["seeds"] == [10_000, 10_001] and len(m["successes"]) == 2 and 0 <= m["success_rate"] <= 1, name
        assert m["mean_return"] == pytest.approx(np.mean(m["returns"])), name
        assert m["train_episodes"] == 4 and m["low_level_steps"] == 4 * 50, name  # HRL's episodes and steps
        assert Path(m["baseline_file"]) == out / "baselines" / "Sawyer" / "Reach" / name / "ep4-seed0" / "result.json"
    assert methods["sac_her_joint"]["agent_steps"] == 4 * 50 and methods["sac_her"]["agent_steps"] < 4 * 50
    section = read_section(board.read_text(), "table2_returns")
    assert "| HRL | SAC+HER | SAC+HER (joint space) | Zero-shot |" in section and "| FT ≥ HRL & SAC+HER |" in section
    assert "fine-tune ≥ both 4-episode baselines (SAC+HER and HRL) in " in section

    # another translator's cell and a rerun read the stored baselines: nothing is trained again
    def refuse(*args, **kwargs):
        raise AssertionError("a stored baseline was trained again")

    monkeypatch.setattr(learnability_cells, "train_sac", refuse)
    assert run_cli([*argv, "--translator", "identity"]) == 0
    other = json.loads((cell / "identity" / "seed0" / "results.json").read_text())["methods"]
    for name in ("sac_her", "sac_her_joint"):
        assert not other[name]["trained_now"] and other[name]["returns"] == methods[name]["returns"]
    assert run_cli([*argv, "--translator", "random"]) == 0
    rerun = json.loads((cell / "random" / "seed0" / "results.json").read_text())
    assert {"sac_her", "sac_her_joint"} <= set(rerun["timings"]["last_run_skipped"])
    # another HRL budget is another baseline
    with pytest.raises(AssertionError, match="trained again"):
        run_cli([*argv, "--translator", "random", "--hrl-episodes", "6"])


def test_baselines_are_opt_in_and_keep_the_suites_keys():
    from benchmarks.suites import SUITES

    assert not set(transfer.METHODS) & set(transfer.BASELINES)
    assert transfer.TransferStage().code_config() == {}  # the default stage's cache key is unchanged
    for build in SUITES.values():
        for stage in build().stages:
            if isinstance(stage, transfer.TransferStage):
                assert not set(stage.methods) & set(transfer.BASELINES) and stage.code_config() == {}
    with_baselines = transfer.TransferStage(methods=(*transfer.METHODS, "sac_her"))
    settings = with_baselines.code_config()["sac_baselines"]
    assert settings["sac_her"] == {"skill_action": "whitened", "sac_learning_starts": None, "sac_gradient_steps": 14}
    assert settings["sac_her_joint"]["sac_gradient_steps"] == 1
    with pytest.raises(ValueError, match="--hrl-episodes >= 1"):
        transfer.CellConfig(source="BaxterLeft", target="Sawyer", task="Push", hrl_episodes=0, methods=("sac_her",))
