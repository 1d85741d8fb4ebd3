"""skill-bench learnability: a tiny real run writes cells and a section; reruns skip finished cells; the
section's targets can fail; bad options are refused before anything runs."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from benchmarks import cli
from benchmarks.experiments import learnability as lb
from benchmarks.experiments.learnability import cells as lb_cells
from benchmarks.harness.sections import atomic_write_json, read_section

REACH = "SkillEnvs/Reach-Sawyer-Skill-v0"
TINY = ["--envs", REACH, "--episodes", "6", "--seeds", "0", "--eval-episodes", "2", "--curve-every", "3",
        "--curve-episodes", "2", "--ppo-episodes-per-update", "3", "--sac-learning-starts", "8"]


def tiny_config(out, **kw) -> lb.LearnabilityConfig:
    base = dict(envs=(REACH,), agents=("sac_her", "ppo"), episodes=6, seeds=(0,), eval_episodes=2, curve_every=3,
                curve_episodes=2, ppo_episodes_per_update=3, sac_learning_starts=8, out=str(out))
    return lb.LearnabilityConfig(**(base | kw))


def cell_files(out: Path) -> list[Path]:
    return sorted((out / "cells").rglob("*.json"))


def test_tiny_run_writes_cells_curves_and_section_and_a_rerun_skips_them(tmp_path, monkeypatch, capsys):
    out, board = tmp_path / "learn", tmp_path / "lb.md"
    argv = ["learnability", *TINY, "--agents", "sac_her,ppo", "--out", str(out), "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    files = cell_files(out)
    assert [f.parent.name for f in files] == ["ppo", "sac_her"]
    for f in files:
        cell = json.loads(f.read_text())
        key = cell["key"]
        assert key["env"] == REACH and key["seed"] == 0 and key["episodes"] == 6
        if key["agent"] != "sac_her_joint":
            assert len(key["skill_model_sha256"]) == 64 and cell["skill_model"]["sha256"] == key["skill_model_sha256"]
        assert cell["train_episodes"] == 6 and cell["low_level_steps"] == 6 * 50  # every episode runs 50 steps
        assert cell["eval"]["seeds"] == [1_000_000, 1_000_001] and 0 <= cell["success_rate"] <= 1
        assert [p["episodes"] for p in cell["curve"]] == [0, 3, 6]
        assert [p["low_level_steps"] for p in cell["curve"]] == [0, 150, 300]
        assert cell["wall_s_total"] > 0 and cell["machine"]["cpus_usable"] >= 1
        assert cell["command"].startswith("skill-bench learnability --envs")
        assert cell["observation"] == {"sac_her": "full", "ppo": "task"}[key["agent"]]
    assert (out / "curves.png").stat().st_size > 1000
    section = read_section(board.read_text(), "learnability")
    assert "`Reach-Sawyer` | `sac_her`" in section and "`Reach-Sawyer` | `ppo`" in section
    assert "| full |" in section and "| task |" in section and "![Learnability curves](learn/curves.png)" in section
    capsys.readouterr()

    # A rerun with the same settings trains nothing and leaves the cell files as they were.
    before = {f: f.read_bytes() for f in files}

    def refuse(*args, **kwargs):
        raise AssertionError("a finished cell was trained again")

    monkeypatch.setattr(lb_cells, "train_sac", refuse)  # run_cell looks the trainers up in its own module
    monkeypatch.setattr(lb_cells, "train_ppo", refuse)
    assert cli.main(argv) == 0
    assert "done before, skipped" in capsys.readouterr().out
    assert {f: f.read_bytes() for f in cell_files(out)} == before
    # --section / --title: the same report under another section, the suites' one left as it was.
    suites = read_section(board.read_text(), "learnability")
    assert cli.main([*argv, "--section", "learnability_sac", "--title", "SAC and PPO on Reach"]) == 0
    other = read_section(board.read_text(), "learnability_sac")
    assert other.startswith("## SAC and PPO on Reach\n") and "`Reach-Sawyer` | `sac_her`" in other
    assert read_section(board.read_text(), "learnability") == suites
    # --figure: the curves where a committed leaderboard can link them, the section linking that file.
    figure = tmp_path / "docs" / "figures" / "reach.png"
    assert cli.main([*argv, "--section", "learnability_fig", "--figure", str(figure)]) == 0
    assert figure.stat().st_size > 1000 and "![Learnability curves](docs/figures/reach.png)" in read_section(
        board.read_text(), "learnability_fig")
    capsys.readouterr()
    fails([*argv[1:], "--figure", str(tmp_path / "reach.svg")], capsys, "--figure", ".png")
    # Another budget is another cell: it would train.
    with pytest.raises(AssertionError, match="trained again"):
        lb.run(tiny_config(out, eval_episodes=3), progress=None)


def test_the_cell_key_holds_the_skill_model_file_hash(tmp_path):
    from skill_envs.skills.model import shipped_model_path

    copy = tmp_path / "Sawyer.pt"
    shutil.copy(shipped_model_path("Sawyer"), copy)
    config = tiny_config(tmp_path, skill_models={"Sawyer": str(copy)})
    first = lb.cell_key(config, "Reach", "Sawyer", "ppo", 0)
    with open(copy, "ab") as f:
        f.write(b"\0")
    changed = lb.cell_key(config, "Reach", "Sawyer", "ppo", 0)
    assert first["skill_model_sha256"] != changed["skill_model_sha256"]
    assert lb.cell_path(tmp_path, first) != lb.cell_path(tmp_path, changed)
    joint = lb.cell_key(config, "Reach", "Sawyer", "sac_her_joint", 0)  # uses no skill model
    assert "skill_model_sha256" not in joint and joint["low_level_steps_budget"] == 6 * 50
    with pytest.raises(ValueError, match="changed during the run"):
        lb.load_cell_model(tiny_config(tmp_path), "Sawyer", "0" * 64)  # the file is not what the key says


@pytest.mark.slow
def test_cells_are_reproducible_from_their_seeds(tmp_path):
    results = []
    for name in ("a", "b"):
        config = tiny_config(tmp_path / name, sac_learning_starts=4)
        results.append([c["eval"]["returns"] + [p["mean_return"] for p in c["curve"]]
                        for c in lb.run(config, progress=None)])
    assert results[0] == results[1]


class Interrupted(Exception):
    """Stands for a run killed mid-training."""


def test_an_interrupted_sac_cell_resumes_from_its_last_checkpoint(tmp_path, monkeypatch):
    config = tiny_config(tmp_path / "learn", agents=("sac_her",), episodes=8, checkpoint_every=3)
    key = lb.cell_key(config, "Reach", "Sawyer", "sac_her", 0)
    checkpoint = lb_cells.checkpoint_path(config, "Reach", "Sawyer", "sac_her", 0, key)
    real, saved = lb_cells.save_sac, []

    def save_then_die(model, path, state):
        real(model, path, state)
        saved.append((state["progress"]["episodes"], model.replay_buffer.pos))
        if len(saved) == 2:
            raise Interrupted

    monkeypatch.setattr(lb_cells, "save_sac", save_then_die)
    with pytest.raises(Interrupted):
        lb.run(config, progress=None)
    assert saved == [(3, 12), (6, 24)]  # at episodes' ends, every transition of them stored (Reach: 4 skill steps)
    assert checkpoint.is_file() and not cell_files(Path(config.out))
    monkeypatch.setattr(lb_cells, "save_sac", real)
    (cell,) = lb.run(config, progress=None)
    assert cell["resumed_from_episodes"] == [6] and cell["train_episodes"] == 8
    assert cell["agent_steps"] == 8 * 4 and cell["low_level_steps"] == 8 * 50  # counters carried over
    assert [p["episodes"] for p in cell["curve"]] == [0, 3, 6, 8] and len(cell["training_returns"]) == 8
    assert not checkpoint.parent.exists()  # the cell's file holds the work now
    unbroken = lb.run(tiny_config(tmp_path / "plain", agents=("sac_her",), episodes=8), progress=None)[0]
    assert "resumed_from_episodes" not in unbroken and unbroken["curve"][:3] == cell["curve"][:3]
    assert "Resumed from a checkpoint" not in lb.learnability_section(config, [unbroken], "cmd")
    section = lb.learnability_section(config, [cell], "cmd")
    assert "Resumed from a checkpoint" in section and "`Reach-Sawyer` `sac_her` seed 0 at 6 episodes" in section


def test_a_corrupt_checkpoint_is_refused_with_the_fix(tmp_path):
    config = tiny_config(tmp_path / "learn", agents=("sac_her",))
    key = lb.cell_key(config, "Reach", "Sawyer", "sac_her", 0)
    checkpoint = lb_cells.checkpoint_path(config, "Reach", "Sawyer", "sac_her", 0, key)
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=f"{checkpoint}.*delete it to start the run afresh"):
        lb.run(config, progress=None)


# ---------------------------------------------------------------------------------- the section
def synthetic_cell(config, task, robot, agent, seed, success, ret=1.0):
    key = lb.cell_key(config, task, robot, agent, seed)
    cell = {"key": key, "observation": lb.OBSERVATION[agent], "success_rate": success, "mean_return": ret,
            "train_episodes": config.episodes, "low_level_steps": config.episodes * lb.episode_length(task),
            "wall_s_total": 60.0, "machine": {"cpu_model": "test cpu", "cpus_usable": 2, "git_commit": "abc"},
            "curve": [{"episodes": 0, "low_level_steps": 0, "success_rate": 0.0, "mean_return": 0.0},
                      {"episodes": config.episodes, "low_level_steps": config.episodes * lb.episode_length(task),
                       "success_rate": success, "mean_return": ret}]}
    atomic_write_json(lb.cell_path(config.out, key), cell)
    return cell


def fill(config, rates: dict[tuple[str, str, str], list[float]]):
    for (task, robot, agent), values in rates.items():
        for seed, rate in enumerate(values):
            synthetic_cell(config, task, robot, agent, seed, rate)


ROBOTS = ("Sawyer", "BaxterLeft", "BaxterRight")


def test_section_marks_targets_met_and_missed(tmp_path):
    config = tiny_config(tmp_path / "out", episodes=500, seeds=(0, 1, 2), curve_every=100, ppo_episodes_per_update=10)
    rates = {}
    for robot in ROBOTS:
        rates[("Reach", robot, "sac_her")] = [1.0, 0.9, 0.95]  # mean 0.95 >= 0.9
        rates[("Push", robot, "sac_her")] = [0.8, 0.8, 0.8]
        rates[("Push", robot, "sac_her_joint")] = [0.1, 0.2, 0.0]
        rates[("Slide", robot, "ppo")] = [0.6, 0.6, 0.6]
        rates[("Slide", robot, "sac_her")] = [0.3, 0.3, 0.3]
        rates[("Slide", robot, "sac_her_joint")] = [0.2, 0.2, 0.2]
        for task in ("Push", "Slide"):  # the clones: skill space ahead on every Push / Slide env
            rates[(task, robot, "bc_mixture")] = [0.4, 0.5, 0.6]
            rates[(task, robot, "bc_mixture_joint")] = [0.3, 0.4, 0.5]
    rates[("Push", "BaxterLeft", "sac_her")] = [0.6, 0.7, 0.65]  # 0.65 < 0.7: misses, still ahead of joint
    rates[("Slide", "BaxterRight", "sac_her_joint")] = [0.5, 0.4, 0.45]  # joint ahead of sac_her's 0.3
    fill(config, rates)
    synthetic_cell(tiny_config(tmp_path / "out", episodes=50), "Reach", "Sawyer", "sac_her", 0, 0.0)  # stale
    cells = lb.matching_cells(config)
    assert len(cells) == sum(len(v) for v in rates.values())  # the other budget's cell is left out

    checks = lb.target_checks(lb.aggregate(cells))
    env = checks["per_env"]
    assert env[("Reach", "Sawyer")]["target"] is True
    assert env[("Push", "BaxterLeft")]["target"] is False
    assert env[("Push", "BaxterLeft")]["ahead"] == {"sac_her": True, "bc_mixture": True}
    assert env[("Slide", "Sawyer")]["best"] == "ppo" and env[("Slide", "Sawyer")]["target"] is True
    assert env[("Slide", "BaxterRight")]["ahead"] == {"sac_her": False, "bc_mixture": True}
    assert env[("Reach", "Sawyer")]["ahead"] == {}
    assert checks["per_task"] == {"Reach": True, "Push": False, "Slide": True, "ahead_sac_her": False,
                                  "ahead_bc_mixture": True, "ahead_bc_mixture_sil": None,
                                  "ahead": False}  # one pair behind: not ahead

    section = lb.learnability_section(config, cells, "skill-bench learnability")
    assert "Reach ≥ 90% on every robot ✓; Push ≥ 70% on every robot ✗; Slide ≥ 50% on every robot ✓; " \
           "skill ahead of joint on Push and Slide: `sac_her` vs `sac_her_joint` ✗, `bc_mixture` vs " \
           "`bc_mixture_joint` ✓" in section
    assert "| `Push-BaxterLeft` | ≥70% | 65% (`sac_her`) ✗ | 65% vs 10% ✓ | 50% vs 40% ✓ |" in section
    assert "| `Slide-BaxterRight` | ≥50% | 60% (`ppo`) ✓ | 30% vs 45% ✗ | 50% vs 40% ✓ |" in section
    assert "| `Reach-Sawyer` | ≥90% | 95% (`sac_her`) ✓ | n/a (Reach) | n/a (Reach) |" in section


def test_unmeasured_robots_leave_a_target_pending_not_met(tmp_path):
    config = tiny_config(tmp_path / "out", episodes=500, curve_every=100, ppo_episodes_per_update=10)
    fill(config, {("Reach", "Sawyer", "sac_her"): [1.0], ("Push", "Sawyer", "sac_her"): [0.9],
                  ("Push", "Sawyer", "sac_her_joint"): [0.9]})  # equal is not ahead
    checks = lb.target_checks(lb.aggregate(lb.matching_cells(config)))
    assert checks["per_task"] == {"Reach": None, "Push": None, "Slide": None, "ahead_sac_her": False,
                                  "ahead_bc_mixture": None, "ahead_bc_mixture_sil": None,
                                  "ahead": False}
    section = lb.learnability_section(config, lb.matching_cells(config), "cmd")
    assert "Reach ≥ 90% on every robot pending" in section and "| n=1 |" in section


def test_bootstrap_interval_is_seeded_and_brackets_the_mean():
    rates = [0.2, 0.5, 0.9]
    lo, hi = lb.bootstrap_interval(rates)
    assert (lo, hi) == lb.bootstrap_interval(rates)
    assert 0.2 <= lo < np.mean(rates) < hi <= 0.9
    assert lb.bootstrap_interval([0.4]) == (0.4, 0.4)
    assert lb.bootstrap_interval([0.7, 0.7]) == (0.7, 0.7)


# ------------------------------------------------------------------------------------ bad options
def fails(argv, capsys, *expected):
    with pytest.raises(SystemExit) as info:
        cli.main(["learnability", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for text in expected:
        assert text in err, f"{text!r} not in {err!r}"


def test_sil_noise_enters_the_key_only_when_set(tmp_path, capsys, monkeypatch):
    """Without ``--sil-noise`` the rounds draw from the mixture and the key is the one of the cells run before the
    option existed (no ``noise`` entry); a scale is a different cell; a negative one is refused."""
    config = tiny_config(tmp_path, agents=("bc_mixture_sil",), episodes=7, sil_rounds=2, sil_validation_episodes=1)
    drawn = lb.cell_key(config, "Push", "Sawyer", "bc_mixture_sil", 0)
    assert "noise" not in drawn["settings"]["training"] and lb_cells.sil_config(config, "bc_mixture_sil").noise is None
    noisy_config = tiny_config(tmp_path, agents=("bc_mixture_sil",), episodes=7, sil_rounds=2,
                               sil_validation_episodes=1, sil_noise=0.5)
    noisy = lb.cell_key(noisy_config, "Push", "Sawyer", "bc_mixture_sil", 0)
    assert noisy["settings"]["training"]["noise"] == 0.5
    assert lb_cells.sil_config(noisy_config, "bc_mixture_sil").noise == 0.5
    assert lb.cell_path(tmp_path, noisy) != lb.cell_path(tmp_path, drawn)
    monkeypatch.chdir(tmp_path)
    fails(["--out", str(tmp_path / "out"), "--agents", "bc_mixture_sil", "--sil-noise", "-0.5"], capsys,
          "--sil-noise -0.5", "pass a scale >= 0")


def test_sil_relabel_enters_the_skill_cells_key_only():
    """``--sil-relabel`` is a different skill-space cell (``relabel: True`` in its key, none without it: the cells
    run before the option keep their keys); the joint-space cell has no skills to relabel and keeps its key."""
    config = tiny_config(Path("."), agents=("bc_mixture_sil",), episodes=7, sil_rounds=2, sil_validation_episodes=1)
    relabel = dataclasses.replace(config, sil_relabel=True)
    plain, relabelled = (lb.cell_key(c, "Push", "Sawyer", "bc_mixture_sil", 0) for c in (config, relabel))
    assert "relabel" not in plain["settings"]["training"] and relabelled["settings"]["training"]["relabel"] is True
    assert lb_cells.sil_config(relabel, "bc_mixture_sil").relabel is True
    assert lb_cells.sil_config(relabel, "bc_mixture_joint_sil").relabel is False
    joint = [lb.cell_key(c, "Push", "Sawyer", "bc_mixture_joint_sil", 0) for c in (config, relabel)]
    assert joint[0] == joint[1] and "relabel" not in joint[0]["settings"]["training"]


@pytest.mark.parametrize("agent", ["bc_mixture_sil", "bc_mixture_joint_sil"])
def test_sil_accumulate_enters_either_space_s_key_only_when_set(agent):
    """``--sil-accumulate`` is a different cell in either space (``accumulate: True`` in its key); without it the
    key is the one the cells run before the option have."""
    config = tiny_config(Path("."), agents=(agent,), episodes=7, sil_rounds=2, sil_validation_episodes=1)
    grown = dataclasses.replace(config, sil_accumulate=True)
    plain, accumulated = (lb.cell_key(c, "Push", "Sawyer", agent, 0) for c in (config, grown))
    assert "accumulate" not in plain["settings"]["training"]
    assert accumulated["settings"]["training"]["accumulate"] is True
    assert lb_cells.sil_config(grown, agent).accumulate is True
    assert lb_cells.sil_config(config, agent).accumulate is False


@pytest.mark.parametrize("argv, expected", [
    (["--envs", "SkillEnvs/Reach-sawyer-Skill-v0"], ["--envs", "SkillEnvs/Reach-Sawyer-Skill-v0"]),
    (["--envs", REACH, "SkillEnvs/Reach-Sawyer-v0"], ["--envs names an env twice"]),
    (["--agents", "sac,ppo"], ["--agents", "unknown ['sac']", "sac_her_joint"]),
    (["--agents", "ppo,ppo"], ["names an agent twice"]),
    (["--episodes", "0"], ["--episodes 0"]),
    (["--seeds", "0,x"], ["--seeds 'x'"]),
    (["--seeds", "1,1"], ["--seeds [1, 1]", "distinct"]),
    (["--eval-episodes", "0"], ["--eval-episodes 0"]),
    (["--curve-episodes", "200"], ["--curve-episodes 200", "1..--eval-episodes (100)"]),
    (["--curve-every", "-1"], ["--curve-every -1"]),
    (["--threads", "0"], ["--threads 0"]),
    (["--sac-gradient-steps", "0"], ["--sac-gradient-steps 0"]),
    (["--sac-ent-coef", "much"], ["--sac-ent-coef 'much'", "auto_X"]),
    (["--sac-ent-coef", "0.05", "--sac-target-entropy", "-12"], ["--sac-target-entropy -12.0 with a fixed",
                                                                 "--sac-ent-coef auto or auto_X"]),
    (["--sac-target-entropy", "nan"], ["--sac-target-entropy nan", "finite"]),
    (["--sac-gamma", "1.5"], ["--sac-gamma 1.5", "(0, 1]"]),
    (["--sac-her-goals", "0"], ["--sac-her-goals 0"]),
    (["--sac-normalize-obs", "--agents", "sac_her,bc_demo"], ["--sac-normalize-obs with bc_demo", "raw observations"]),
    (["--episodes", "15"], ["--episodes 15 is not a multiple of --ppo-episodes-per-update 10"]),
    (["--curve-every", "25"], ["--curve-every 25 is not a multiple of --ppo-episodes-per-update 10"]),
    (["--skill-model", "Sawyer"], ["--skill-model 'Sawyer'", "ROBOT=PATH"]),
    (["--skill-model", "Robby=x.pt"], ["--skill-model 'Robby=x.pt'", "ROBOT one of ['Sawyer', 'BaxterLeft', 'BaxterRight']"]),
    (["--skill-model", "Sawyer=/nonexistent/Sawyer.pt"], ["no skill model for Sawyer", "/nonexistent/Sawyer.pt"]),
    (["--skill-action", "white"], ["--skill-action", "invalid choice"]),
    (["--action-bound", "3"], ["--action-bound 3 with --skill-action raw", "whitened or prior"]),
    (["--skill-action", "effect", "--action-bound", "3"], ["--action-bound 3 with --skill-action effect"]),
    (["--skill-action", "whitened", "--action-bound", "0"], ["--action-bound 0.0", "positive", "3.5"]),
    (["--skill-action", "prior", "--action-bound", "inf"], ["--action-bound inf", "positive"]),
    (["--leaderboard", "x.md", "--no-leaderboard"], ["--leaderboard and --no-leaderboard"]),
    (["--section", "learnability -->"], ["--section 'learnability -->'", "letters, digits"]),
])
def test_bad_options_are_refused_in_one_line(argv, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails(["--out", str(tmp_path / "out"), *argv], capsys, *expected)
    assert not (tmp_path / "out").exists()


def test_whitened_actions_need_a_model_with_a_skill_prior(tmp_path, capsys):
    from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig

    normaliser = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.full(8, 0.01))
    model = SkillModel(SkillModelConfig(robot="Sawyer"), normaliser, ActionMapping())
    assert model.prior is None
    path = model.save(tmp_path / "Sawyer.pt")
    fails(["--skill-action", "whitened", "--envs", REACH, "--skill-model", f"Sawyer={path}", "--out",
           str(tmp_path / "out"), "--no-leaderboard"], capsys, "--skill-action whitened", "skill prior", str(path))
    assert not (tmp_path / "out").exists()


def test_an_out_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    fails(["--out", str(target), "--no-leaderboard"], capsys, "--out", "is a file")


def test_prior_actions_key_the_prior_file_and_need_one_that_fits(tmp_path, capsys):
    from skill_envs.skills.state_prior import shipped_prior_path

    copy = tmp_path / "Sawyer-prior.pt"
    shutil.copy(shipped_prior_path("Sawyer"), copy)
    config = tiny_config(tmp_path, skill_action="prior", state_priors={"Sawyer": str(copy)})
    first = lb.cell_key(config, "Reach", "Sawyer", "sac_her", 0)
    assert first["skill_action"] == "prior" and len(first["state_prior_sha256"]) == 64
    env = lb_cells.make_env(config, "Reach", "Sawyer", "sac_her")
    assert env.unwrapped.skill_action == "prior" and env.unwrapped.state_prior.file_sha256 == first["state_prior_sha256"]
    copy.write_bytes(copy.read_bytes()[:200])  # a damaged prior: refused before anything runs, naming the fix
    fails(["--skill-action", "prior", "--envs", REACH, "--state-prior", f"Sawyer={copy}", "--out",
           str(tmp_path / "out"), "--no-leaderboard"], capsys, "unreadable", "skill-bench train-prior")
    assert not (tmp_path / "out").exists()


def test_an_action_bound_widens_the_box_and_keys_only_the_cells_that_set_it(tmp_path):
    plain = tiny_config(tmp_path, skill_action="whitened")
    wide = tiny_config(tmp_path, skill_action="whitened", action_bound=3.5)
    plain_key, wide_key = (lb.cell_key(c, "Reach", "Sawyer", "sac_her", 0) for c in (plain, wide))
    assert "action_bound" not in plain_key and wide_key["action_bound"] == 3.5
    assert {k: v for k, v in wide_key.items() if k != "action_bound"} == plain_key
    assert lb_cells.cell_path(plain.out, plain_key) != lb_cells.cell_path(wide.out, wide_key)
    for config, bound in ((plain, 2.0), (wide, 3.5)):
        for agent in ("sac_her", "sac_her_task", "ppo"):
            env = lb_cells.make_env(config, "Reach", "Sawyer", agent)
            assert np.all(env.action_space.high == np.float32(bound)) and np.all(env.action_space.low == -bound)
            env.close()
    joint = lb_cells.make_env(wide, "Reach", "Sawyer", "sac_her_joint")  # no skill box: the bound is not its
    assert joint.action_space.shape != (16,)
    prior = tiny_config(tmp_path, skill_action="prior", action_bound=3.0)
    assert lb_cells.clone_data_key(prior, "Push", "Sawyer")["action_bound"] == 3.0  # the demo data act in it too
    assert "action_bound" not in lb_cells.clone_data_key(plain, "Push", "Sawyer")


def test_demo_agent_clones_the_expert_once_per_env_and_reports_the_clone(tmp_path):
    """``sac_her_demo``: the expert's episodes are collected once into ``<out>/demos`` (cells of other seeds
    read them back), the cell records the clone's own success beside the trained agent's, and the section
    has the clone table."""
    out, board = tmp_path / "learn", tmp_path / "lb.md"
    demo = ["--agents", "sac_her_demo", "--demo-expert-episodes", "3", "--demo-clone-steps", "20",
            "--sac-gradient-steps", "2"]
    argv = ["learnability", *TINY, *demo, "--out", str(out), "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    records = sorted((out / "demos" / "Reach-Sawyer").glob("*.json"))
    assert len(records) == 1 and records[0].with_suffix(".npz").is_file()
    record = json.loads(records[0].read_text())
    assert record["rounds"][0]["episodes"] == 3 and record["pairs"] == 3 * 4  # Reach: 4 skill steps
    assert record["rounds"][0]["success_rate"] == 1.0  # the expert's closed-loop skills solve Reach
    (cell_file,) = cell_files(out)
    cell = json.loads(cell_file.read_text())
    key = cell["key"]
    assert key["agent"] == "sac_her_demo" and key["settings"]["target_kl"] == 1.0
    assert key["settings"]["clone_data"]["expert_episodes"] == 3
    clone = cell["clone"]
    assert clone["expert_episodes"] == 3 and clone["dagger_episodes"] == 0 and clone["fit"]["steps"] == 20
    assert len(clone["successes"]) == 2 and 0 <= clone["success_rate"] <= 1
    assert cell["train_episodes"] == 6  # the expert's episodes are not training episodes
    section = read_section(board.read_text(), "learnability")
    assert "Agents that start from the expert's skills" in section and "| 3 + 0 + 0 |" in section

    mtime = records[0].with_suffix(".npz").stat().st_mtime_ns
    assert cli.main([*argv[:-4], "--seeds", "1", "--out", str(out), "--no-leaderboard"]) == 0
    assert records[0].with_suffix(".npz").stat().st_mtime_ns == mtime  # read back, not collected again
    assert len(cell_files(out)) == 2


def test_bc_demo_is_the_clone_without_training_episodes(tmp_path):
    out = tmp_path / "learn"
    argv = ["learnability", *TINY, "--agents", "bc_demo", "--demo-expert-episodes", "2", "--demo-clone-steps", "10",
            "--out", str(out), "--no-leaderboard"]
    assert cli.main(argv) == 0
    (cell_file,) = cell_files(out)
    cell = json.loads(cell_file.read_text())
    assert cell["key"]["agent"] == "bc_demo" and cell["key"]["settings"]["training"].startswith("none")
    assert cell["train_episodes"] == 0 and cell["low_level_steps"] == 0 and cell["agent_steps"] == 0
    assert [p["episodes"] for p in cell["curve"]] == [0]
    assert cell["clone"]["success_rate"] == cell["success_rate"]
    assert cell["clone"]["successes"] == cell["eval"]["successes"]


def test_bc_mixture_shares_the_demo_data_and_reports_its_clone(tmp_path):
    out = tmp_path / "learn"
    common = [*TINY, "--demo-expert-episodes", "2", "--demo-window-episodes", "1", "--demo-clone-steps", "10",
              "--out", str(out), "--no-leaderboard"]
    assert cli.main(["learnability", *common, "--agents", "bc_mixture"]) == 0
    (record,) = (out / "demos").glob("*/*.json")
    stored = json.loads(record.read_text())
    assert stored["key"]["window_episodes"] == 1 and stored["rounds"][0]["window_episodes"] == 1
    # 2 closed-loop episodes (one pair per skill step) + 1 window episode (one pair per low-level step)
    assert stored["pairs"] == 2 * 4 + 50
    mtime = record.with_suffix(".npz").stat().st_mtime_ns
    assert cli.main(["learnability", *common, "--agents", "bc_demo"]) == 0  # the same data, read back
    assert record.with_suffix(".npz").stat().st_mtime_ns == mtime
    cells = {json.loads(f.read_text())["key"]["agent"]: json.loads(f.read_text()) for f in cell_files(out)}
    mixture = cells["bc_mixture"]
    assert mixture["key"]["settings"]["components"] == 5 and mixture["train_episodes"] == 0
    assert mixture["clone"]["successes"] == mixture["eval"]["successes"] and mixture["clone"]["window_episodes"] == 1
    assert mixture["clone"]["fit"]["steps"] == 10 and len(mixture["eval"]["seeds"]) == 2


def test_bc_mixture_joint_clones_the_expert_joint_actions_on_the_same_seeds(tmp_path):
    out, board = tmp_path / "learn", tmp_path / "lb.md"
    argv = ["learnability", *TINY, "--demo-expert-episodes", "2", "--demo-window-episodes", "1",
            "--demo-clone-steps", "10", "--agents", "bc_mixture,bc_mixture_joint", "--out", str(out),
            "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    records = {json.loads(r.read_text())["key"]["env"]: json.loads(r.read_text()) for r in (out / "demos").glob("*/*.json")}
    joint = records["SkillEnvs/Reach-Sawyer-v0"]
    assert joint["key"]["expert_seed_base"] == records[REACH]["key"]["expert_seed_base"]
    assert joint["key"]["window_seed_base"] == records[REACH]["key"]["window_seed_base"]
    assert "skill_model_sha256" not in joint["key"]
    assert joint["pairs"] == 3 * 50 and joint["rounds"][0]["episodes"] == 3  # every low-level step of 3 episodes
    cells = {json.loads(f.read_text())["key"]["agent"]: json.loads(f.read_text()) for f in cell_files(out)}
    cell = cells["bc_mixture_joint"]
    assert cell["key"]["env"] == "SkillEnvs/Reach-Sawyer-v0" and cell["skill_model"] is None
    assert cell["train_episodes"] == 0 and cell["clone"]["fit"]["steps"] == 10
    assert cell["clone"]["fit"]["train_pairs"] + cell["clone"]["fit"]["valid_pairs"] == 150
    assert cell["eval"]["seeds"] == cells["bc_mixture"]["eval"]["seeds"]
    section = read_section(board.read_text(), "learnability")
    assert "| `Reach-Sawyer` | `bc_mixture_joint` | 100% | 2 + 1 + 0 |" in section  # the expert's 3 joint episodes


def test_sil_agents_train_the_clones_by_self_imitation_for_the_cells_episodes(tmp_path):
    """``bc_mixture_sil`` starts from the very clone ``bc_mixture`` fits (same data, same seed), then spends the
    cell's episodes on validations and self-imitation rounds; its joint twin does the same in joint space."""
    out, board = tmp_path / "learn", tmp_path / "lb.md"
    argv = ["learnability", *TINY, "--episodes", "7", "--demo-expert-episodes", "2", "--demo-window-episodes", "1",
            "--demo-clone-steps", "10", "--agents", "bc_mixture,bc_mixture_sil,bc_mixture_joint_sil",
            "--sil-rounds", "2", "--sil-validation-episodes", "1", "--sil-steps", "5", "--out", str(out),
            "--leaderboard", str(board)]
    assert cli.main(argv) == 0
    cells = {json.loads(f.read_text())["key"]["agent"]: json.loads(f.read_text()) for f in cell_files(out)}
    mixture, sil, joint = cells["bc_mixture"], cells["bc_mixture_sil"], cells["bc_mixture_joint_sil"]
    assert sil["clone"]["successes"] == mixture["eval"]["successes"]  # the clone before training is bc_mixture's
    assert sil["key"]["settings"]["clone_data"] == mixture["key"]["settings"]["clone_data"]
    training = sil["key"]["settings"]["training"]
    assert (training["rounds"], training["episodes"]) == (2, 2)
    assert (training["validation_episodes"], training["steps"]) == (1, 5)
    for cell, length in ((sil, 4), (joint, 50)):  # agent steps per episode: 4 skill steps / 50 joint steps
        # 3 validations of 1 episode (before the first round and after each) + 2 rounds of 2 episodes
        assert cell["train_episodes"] == 7 and cell["low_level_steps"] == 7 * 50 and cell["agent_steps"] == 7 * length
        report = cell["self_imitation"]
        assert len(report["validation"]) == 3 and [len(r) for r in report["round_successes"]] == [2, 2]
        assert 0 <= report["kept_round"] <= 2 and report["episodes"] == 7
        assert cell["training_successes"] == [x for r in report["round_successes"] for x in r]
        assert [p["episodes"] for p in cell["curve"]] == [0, 7]
        assert [p["low_level_steps"] for p in cell["curve"]] == [0, 350]
    assert joint["key"]["env"] == "SkillEnvs/Reach-Sawyer-v0" and joint["skill_model"] is None
    assert joint["key"]["settings"]["clone_data"]["env"] == "SkillEnvs/Reach-Sawyer-v0"
    section = read_section(board.read_text(), "learnability")
    assert "`bc_mixture_sil` vs `bc_mixture_joint_sil`" in section and "2 rounds of 2 episodes" in section


@pytest.mark.parametrize("relabel, accumulate", [(False, False), (True, False), (False, True)],
                         ids=["chosen", "relabelled", "accumulated"])
def test_sil_without_validation_spends_the_budget_on_rounds_and_keeps_the_last(tmp_path, relabel, accumulate):
    out, board = tmp_path / "learn", tmp_path / "lb.md"
    argv = ["learnability", *TINY, "--episodes", "4", "--demo-expert-episodes", "2", "--demo-window-episodes", "1",
            "--demo-clone-steps", "10", "--agents", "bc_mixture_sil", "--sil-rounds", "2",
            "--sil-validation-episodes", "0", "--sil-steps", "5", "--sil-noise", "0.5", "--out", str(out),
            "--leaderboard", str(board)] + (["--sil-relabel"] if relabel else []) \
        + (["--sil-accumulate"] if accumulate else [])
    assert cli.main(argv) == 0
    (cell,) = [json.loads(f.read_text()) for f in cell_files(out)]
    report = cell["self_imitation"]
    assert report["validation"] == [] and report["kept_round"] == 2 and report["episodes"] == 4
    assert [len(r) for r in report["round_successes"]] == [2, 2] and cell["train_episodes"] == 4
    training = cell["key"]["settings"]["training"]
    assert (training["validation_episodes"], training["episodes"], training["noise"]) == (0, 2, 0.5)
    section = read_section(board.read_text(), "learnability")
    assert "2 rounds of 2 episodes" in section and "the last round's weights are kept" in section
    assert "plus 0.5 times the most probable component's standard deviation" in section
    assert training.get("relabel", False) is relabel and ("hindsight relabelling" in section) is relabel
    assert training.get("accumulate", False) is accumulate
    assert ("pairs of every round so far" in section) is accumulate
    assert ("on its successful episodes' pairs" in section) is not accumulate
    exploring = cell["exploring"]  # the trained clone as it explored, on the same evaluation seeds
    assert exploring["seeds"] == cell["eval"]["seeds"] and 0 <= exploring["success_rate"] <= 1
    assert "after training, exploring (per seed)" in section and "**exploring**: the trained" in section


def test_sil_budget_that_does_not_split_into_rounds_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails(["--out", str(tmp_path / "out"), "--agents", "bc_mixture_sil", "--episodes", "500", "--sil-rounds", "3",
           "--sil-validation-episodes", "21"], capsys, "--sil-rounds 3", "split evenly into the rounds")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, expected", [
    (["--demo-expert-episodes", "0"], ["--demo-expert-episodes 0; pass at least 1"]),
    (["--demo-clone-steps", "0"], ["--demo-clone-steps 0"]),
    (["--demo-target-kl", "0"], ["--demo-target-kl 0.0; pass a positive number"]),
    (["--demo-dagger-rounds", "-1"], ["--demo-dagger-rounds -1; pass 0"]),
])
def test_bad_demo_options_are_refused_in_one_line(argv, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails(["--out", str(tmp_path / "out"), "--agents", "sac_her_demo", *argv], capsys, *expected)
    assert not (tmp_path / "out").exists()


def test_every_agent_has_a_label_an_observation_and_a_curve_colour():
    from benchmarks.experiments.learnability import report

    assert set(lb.AGENTS) == set(lb.AGENT_LABEL) == set(lb.OBSERVATION) == set(report.AGENT_COLOURS)


def test_curves_skip_cells_without_a_curve(tmp_path):
    from benchmarks.experiments.learnability import report

    one_point = {"key": {"task": "Reach", "robot": "Sawyer", "agent": "bc_demo", "seed": 0}, "success_rate": 1.0,
                 "mean_return": 1.0, "low_level_steps": 0, "train_episodes": 0, "wall_s_total": 1.0,
                 "observation": "full", "curve": [{"episodes": 0, "low_level_steps": 0, "success_rate": 1.0}]}
    assert report.plot_curves([one_point], tmp_path / "curves.png") is None
    assert not (tmp_path / "curves.png").exists()


def test_a_rate_just_under_a_target_does_not_print_as_the_target():
    from benchmarks.experiments.learnability.report import _pct

    assert (_pct(0.695), _pct(0.7), _pct(2 / 3), _pct(1.0)) == ("69.5%", "70%", "66.7%", "100%")


def test_section_names_every_commit_its_cells_ran_at(tmp_path):
    config = tiny_config(tmp_path / "out", episodes=500, curve_every=100, ppo_episodes_per_update=10)
    skill = synthetic_cell(config, "Push", "Sawyer", "sac_her", 0, 0.5)
    joint = synthetic_cell(config, "Push", "Sawyer", "sac_her_joint", 0, 0.4) | {"machine": {"git_commit": "def"}}
    section = lb.learnability_section(config, [skill, joint], "cmd")
    assert "commits abc (`sac_her`), def (`sac_her_joint`);" in section
    assert "; commit abc;" in lb.learnability_section(config, [skill], "cmd")


def test_sac_settings_reach_sb3_and_only_non_defaults_enter_the_key():
    """``--sac-ent-coef`` / ``--sac-target-entropy`` / ``--sac-gradient-steps`` are what the SAC instance gets;
    a cell with SB3's defaults keys none of them (the keys of cells run before the options existed stay put)."""
    default = lb.LearnabilityConfig(envs=(REACH,), agents=("sac_her_task",))
    assert not {"ent_coef", "target_entropy", "gamma", "gradient_steps"} & set(
        lb_cells.agent_settings(default, "sac_her_task", "Reach", "Sawyer"))
    tuned = lb.LearnabilityConfig(envs=(REACH,), agents=("sac_her_task",), skill_action="effect",
                                  sac_ent_coef="auto_0.1", sac_target_entropy=-12.0, sac_gamma=0.95,
                                  sac_gradient_steps=4, sac_her_goals=8)
    settings = lb_cells.agent_settings(tuned, "sac_her_task", "Reach", "Sawyer")
    assert (settings["ent_coef"], settings["target_entropy"], settings["gamma"], settings["gradient_steps"]) == (
        "auto_0.1", -12.0, 0.95, 4)
    env = lb_cells.make_env(tuned, "Reach", "Sawyer", "sac_her_task")
    model = lb_cells._sac(env, settings, 0, demo=False)
    assert model.target_entropy == -12.0 and model.gamma == 0.95 and model.gradient_steps == 4
    assert settings["n_sampled_goal"] == 8 and model.replay_buffer.n_sampled_goal == 8
    assert float(model.log_ent_coef.exp().detach()) == pytest.approx(0.1)
    assert env.observation_space["observation"].shape == (env.task_obs_dim,)
    assert lb_cells._sac(env, lb_cells.agent_settings(default, "sac_her_task", "Reach", "Sawyer"), 0,
                         demo=False).target_entropy == -4.0  # SB3's -action_dim of the effect box
    demo = lb.LearnabilityConfig(envs=(REACH,), agents=("sac_her_demo",), sac_gamma=0.9, sac_target_entropy=-12.0)
    demo_settings = lb_cells.agent_settings(demo, "sac_her_demo", "Reach", "Sawyer")
    assert demo_settings["gamma"] == 0.9 and "target_entropy" not in demo_settings  # it holds --demo-target-kl


def test_normalized_observations_scale_the_policy_input_and_keep_raw_goals_for_her():
    """``--sac-normalize-obs``: SAC trains under ``VecNormalize`` (keyed only when set); the replay buffer holds the
    raw observations HER relabels, the policy sees them scaled by the running statistics, and so does evaluation."""
    plain = lb.LearnabilityConfig(envs=(REACH,), agents=("sac_her_task",), skill_action="effect")
    assert "normalize_obs" not in lb_cells.agent_settings(plain, "sac_her_task", "Reach", "Sawyer")
    config = dataclasses.replace(plain, sac_normalize_obs=True)
    settings = lb_cells.agent_settings(config, "sac_her_task", "Reach", "Sawyer") | {"learning_starts": 8}
    assert settings["normalize_obs"] == {"wrapper": "stable_baselines3 VecNormalize", "norm_obs": True,
                                         "norm_reward": False, "clip_obs": 5.0}
    assert lb_cells.cell_key(config, "Reach", "Sawyer", "sac_her_task", 0) != lb_cells.cell_key(
        plain, "Reach", "Sawyer", "sac_her_task", 0)
    env = lb_cells.make_env(config, "Reach", "Sawyer", "sac_her_task")
    emitted = []  # the raw goals the env hands out

    class Record(gym.Wrapper):
        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            emitted.append(obs["desired_goal"])
            return obs, info

        def step(self, action):
            obs, *rest = self.env.step(action)
            emitted.append(obs["desired_goal"])
            return obs, *rest

        def compute_reward(self, *args, **kwargs):
            return self.env.unwrapped.compute_reward(*args, **kwargs)

    train_env, scaled = lb_cells._normalized(Record(env), settings)
    assert isinstance(train_env, VecNormalize) and not train_env.norm_reward and train_env.clip_obs == 5.0
    model = lb_cells._sac(train_env, settings, 0, demo=False)
    model.learn(total_timesteps=12)
    buffer = model.replay_buffer
    stored = buffer.observations["desired_goal"][: buffer.pos, 0]
    assert len(emitted) >= 3 and all(np.any(np.all(row == np.array(emitted), axis=1)) for row in stored)
    obs, _ = env.reset(seed=3)
    rms = train_env.obs_rms["observation"]
    assert rms.count > 12 and np.allclose(scaled(obs)["observation"], np.clip(
        (obs["observation"] - rms.mean) / np.sqrt(rms.var + train_env.epsilon), -5.0, 5.0))
    assert not np.allclose(scaled(obs)["observation"], obs["observation"])
    assert lb_cells._normalized(env, lb_cells.agent_settings(plain, "sac_her_task", "Reach", "Sawyer"))[0] is env


def test_a_tiny_normalized_run_trains_and_keys_its_scaling(tmp_path):
    config = tiny_config(tmp_path / "out", agents=("sac_her_task",), skill_action="effect", sac_normalize_obs=True)
    (cell,) = lb.run(config, progress=None)
    assert cell["key"]["settings"]["normalize_obs"]["norm_obs"] is True
    assert cell["train_episodes"] == 6 and len(cell["eval"]["successes"]) == 2 and len(cell["curve"]) == 3


def test_shipped_files_are_named_from_the_repository_root_whichever_checkout_ran_the_cell(tmp_path):
    from benchmarks.harness.sections import package_path, shown_path

    assert package_path("/work/wt/skill_envs/skills/models/Sawyer.pt") == "skill_envs/skills/models/Sawyer.pt"
    nested = "/x/skill_envs/a/skill_envs/skills/charts/BaxterLeft.pt"
    assert package_path(nested) == "skill_envs/skills/charts/BaxterLeft.pt"
    elsewhere = tmp_path / "skill_envs" / "models" / "Sawyer.pt"  # not under skill_envs/skills: shown as it is
    assert package_path(elsewhere) == shown_path(elsewhere) != "skill_envs/models/Sawyer.pt"
