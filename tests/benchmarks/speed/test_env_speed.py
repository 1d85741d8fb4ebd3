"""The env speed benchmark, its leaderboard section writer and ``skill-bench speed`` at tiny sizes.

No timing assertions: rates only have to be positive and finite.
"""

from __future__ import annotations

import json
import math

import pytest

from benchmarks import cli
from benchmarks.harness.sections import end_marker, read_section, replace_section, start_marker, write_section
from benchmarks.speed import env_speed
from benchmarks.speed.env_speed import measurement, steppers

ENV = "SkillEnvs/Reach-Sawyer-v0"
OTHER_CONTENT_TOP = "# Leaderboard\n\nHand-written intro that must survive.\n"
OTHER_CONTENT_BOTTOM = "\n## Table 1\n\n<!-- table1:start -->\nkeep me\n<!-- table1:end -->\n"


def tiny_config(tmp_path, **overrides) -> env_speed.SpeedConfig:
    base = dict(
        env_ids=(ENV,),
        steps=20,
        robosuite_steps=5,
        warmup=2,
        repeats=1,
        robosuite=False,
        fetch=True,
        bare=True,
        async_env_id=ENV,
        out=tmp_path / "runs" / "env_speed.json",
        leaderboard=tmp_path / "leaderboard.md",
        progress=False,
    )
    base.update(overrides)
    return env_speed.SpeedConfig(**base)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One tiny benchmark run into a leaderboard that already has other content."""
    tmp_path = tmp_path_factory.mktemp("speed")
    config = tiny_config(tmp_path)
    config.leaderboard.write_text(OTHER_CONTENT_TOP + OTHER_CONTENT_BOTTOM)
    result = env_speed.run_benchmark(config, command="pytest tiny run")
    return config, result


# ------------------------------------------------------------------------------- section writer
def test_replace_section_appends_then_replaces_idempotently():
    text = OTHER_CONTENT_TOP + OTHER_CONTENT_BOTTOM
    once = replace_section(text, "env_speed", "| a | b |\n| --- | --- |\n| 1 | 2 |")
    assert once.startswith(text.rstrip("\n"))
    assert read_section(once, "env_speed") == "| a | b |\n| --- | --- |\n| 1 | 2 |"
    assert replace_section(once, "env_speed", "| a | b |\n| --- | --- |\n| 1 | 2 |") == once
    twice = replace_section(once, "env_speed", "new body")
    assert read_section(twice, "env_speed") == "new body"
    assert "| 1 | 2 |" not in twice
    assert twice.count(start_marker("env_speed")) == 1 and twice.count(end_marker("env_speed")) == 1
    assert OTHER_CONTENT_TOP.strip() in twice and "keep me" in twice  # other sections untouched
    assert read_section(twice, "table1") == "keep me"


def test_replace_section_in_the_middle_keeps_surroundings_byte_for_byte():
    text = f"top\n{start_marker('s')}\nold\n{end_marker('s')}\nbottom\n"
    assert replace_section(text, "s", "new") == f"top\n{start_marker('s')}\nnew\n{end_marker('s')}\nbottom\n"


@pytest.mark.parametrize(
    "text",
    [
        f"{start_marker('s')}\nno end\n",
        f"{end_marker('s')}\n{start_marker('s')}\n",
        f"{start_marker('s')}\n{end_marker('s')}\n{start_marker('s')}\n{end_marker('s')}\n",
    ],
)
def test_replace_section_rejects_broken_markers(text):
    with pytest.raises(ValueError, match="marker|before"):
        replace_section(text, "s", "body")


def test_write_section_creates_missing_file(tmp_path):
    path = tmp_path / "sub" / "leaderboard.md"
    write_section(path, "env_speed", "hello")
    text = path.read_text()
    assert text.startswith("# Leaderboard\n") and read_section(text, "env_speed") == "hello"
    assert not [p for p in path.parent.iterdir() if p.name != "leaderboard.md"]  # no temp files left


# ---------------------------------------------------------------------------------- benchmark
def test_json_has_expected_keys_and_positive_rates(tiny_run):
    config, result = tiny_run
    saved = json.loads(config.out.read_text())
    assert saved["benchmark"] == "env_speed" and saved["command"] == "pytest tiny run"
    for key in ("platform", "cpu_count", "python", "mujoco", "git_commit", "date"):
        assert key in saved["machine"], key
    assert saved["config"]["steps"] == 20 and saved["config"]["env_ids"] == [ENV]
    kinds = {name: m["kind"] for name, m in saved["measurements"].items()}
    assert kinds[ENV] == "ours" and kinds["mj_step:Sawyer[red]"] == "bare" and kinds["FetchPush-v4"] == "fetch"
    assert kinds[f"single:{ENV}"] == "single" and kinds[f"async2:{ENV}"] == "async"
    for name, m in saved["measurements"].items():
        assert len(m["rates"]) == config.repeats, name
        assert all(r > 0 and math.isfinite(r) for r in m["rates"]), name
        assert m["median"] > 0, name
        assert len(m["cpu_fraction"]) == config.repeats and all(f >= 0 for f in m["cpu_fraction"]), name
    assert saved["measurements"][f"async2:{ENV}"]["steps"] == [20]  # total env-steps over 2 sub-envs
    ratios = saved["ratios"][ENV]
    assert set(ratios) == {"vs_fetch", "vs_bare"}  # robosuite is off in this run
    assert ratios["vs_bare"]["reference"] == "mj_step:Sawyer[red]" and ratios["vs_bare"]["value"] > 0
    vec = saved["ratios"][f"async2:{ENV}"]
    assert vec["async_speedup"]["target"] == 1.7 and vec["async_speedup"]["reference"] == f"single:{ENV}"
    assert vec["cores_used"] >= 0 and "cpu_efficiency" in vec  # 10 vector steps may not register a CPU tick
    assert set(saved["summary"]) == {"vs_fetch", "vs_bare", "async_speedup"}


def test_leaderboard_section_has_real_content_and_keeps_the_rest(tiny_run):
    config, result = tiny_run
    text = config.leaderboard.read_text()
    assert text.startswith(OTHER_CONTENT_TOP) and text.count("keep me") == 1
    body = read_section(text, env_speed.SECTION)
    assert body is not None and "## Environment speed" in body
    rate = f"{result['measurements'][ENV]['median']:.0f}"
    assert f"| {ENV} | {rate} |" in body
    assert f"{result['ratios'][ENV]['vs_bare']['value']:.2f}x" in body
    assert "FetchPush-v4" in body and "async2:" in body and "pytest tiny run" in body


def test_leaderboard_regenerated_from_json_is_idempotent(tiny_run, tmp_path):
    config, _ = tiny_run
    path = tmp_path / "leaderboard.md"
    path.write_text(config.leaderboard.read_text())
    before = path.read_text()
    env_speed.write_leaderboard_from_json(config.out, path)
    assert path.read_text() == before  # the section is generated from the JSON alone
    env_speed.write_leaderboard_from_json(config.out, path)
    assert path.read_text() == before


def test_render_markdown_needs_only_the_json(tiny_run):
    config, result = tiny_run
    assert env_speed.render_markdown(json.loads(config.out.read_text())) == env_speed.render_markdown(result)


def test_config_validation_messages():
    with pytest.raises(env_speed.ConfigError, match="steps"):
        env_speed.SpeedConfig(env_ids=(ENV,), steps=0).validate()
    with pytest.raises(env_speed.ConfigError, match="unknown env ids"):
        env_speed.SpeedConfig(env_ids=("SkillEnvs/Nope-v0",)).validate()


def test_robot_of():
    assert env_speed.robot_of("SkillEnvs/Push-BaxterLeft-v0") == "BaxterLeft"
    assert env_speed.robosuite_model_of("BaxterRight") == "Baxter"
    assert env_speed.robosuite_model_of("Sawyer") == "Sawyer"


# ------------------------------------------------------------------------------------------ CLI
def test_cli_speed_runs_and_writes(tmp_path, capsys):
    out, board = tmp_path / "speed.json", tmp_path / "board.md"
    argv = ["speed", "--envs", ENV, "--steps", "20", "--warmup", "2", "--repeats", "1", "--no-robosuite",
            "--no-fetch", "--no-async", "--out", str(out), "--leaderboard", str(board), "--no-progress"]
    assert cli.main(argv) == 0
    saved = json.loads(out.read_text())
    assert saved["command"].startswith("skill-bench speed --envs")
    assert set(saved["measurements"]) == {ENV, "mj_step:Sawyer[red]"}
    assert ENV in capsys.readouterr().out  # the table is printed
    assert read_section(board.read_text(), "env_speed")


def test_cli_no_leaderboard_and_quick_sizes(tmp_path):
    board = tmp_path / "board.md"
    argv = ["speed", "--quick", "--steps", "40", "--no-leaderboard", "--leaderboard", str(board)]
    args = cli.build_parser().parse_args(argv)
    config = env_speed.config_from_args(args)
    assert config.leaderboard is None and config.steps == 40 and config.repeats == 1 and config.warmup == 20


def test_cli_bad_value_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["speed", "--steps", "0"])
    assert exc.value.code == 2
    assert "steps" in capsys.readouterr().err


def test_cli_requires_a_subcommand():
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2


# ------------------------------------------------------------------------------------ robosuite
def test_robosuite_reference_uses_joint_position_and_gives_a_ratio(tmp_path):
    config = tiny_config(tmp_path, robosuite=True, fetch=False, bare=False, async_env_id=None, leaderboard=None)
    result = env_speed.run_benchmark(config, command="pytest robosuite")
    ref = result["measurements"]["robosuite:Lift-Sawyer"]
    assert ref["kind"] == "robosuite" and ref["rates"][0] > 0
    assert result["ratios"][ENV]["vs_robosuite"]["reference"] == "robosuite:Lift-Sawyer"


def test_robosuite_controller_config_is_joint_position():
    env = env_speed.make_robosuite_env("Lift", "Sawyer", seed=0)
    try:
        types = {name: type(c).__name__ for name, c in env.robots[0].part_controllers.items()}
    finally:
        env.close()
    assert types["right"] == "JointPositionController", types


def test_cpu_accounting_helpers():
    assert steppers._proc_cpu_seconds(2**22 + 12345) == 0.0  # no such process
    assert steppers._proc_cpu_seconds(__import__("os").getpid()) >= 0.0
    raw = {
        "v": {"rates": [1500.0, 1000.0], "cpu_fraction": [2.0, 0.0]},  # second round registered no CPU tick
        "s": {"rates": [1000.0, 1000.0], "cpu_fraction": [1.0, 1.0]},
    }
    out = measurement._cpu_efficiency(raw, "v", "s")
    assert out == {"cpu_efficiency": 0.75, "cores_used": 1.0}


# ------------------------------------------------------------------ threaded bare mj_step ceilings
@pytest.mark.parametrize("lockstep", [False, True])
def test_threaded_bare_stepper_runs_each_thread_as_its_own_bare_stepper(lockstep):
    """Every thread's MjData ends where a one-thread BareStepper of the same seed ends, bit for bit (episode
    resets included): the threads share the compiled model and nothing else."""
    import gymnasium as gym
    import numpy as np

    env = gym.make(ENV)
    env.reset(seed=0)
    threaded = steppers.ThreadedBareStepper(env, threads=2, seed=5, lockstep=lockstep)
    alone = [steppers.BareStepper(env, seed=5 + i) for i in range(2)]
    steps = env.unwrapped.task.max_episode_steps + 7  # through one reset
    try:
        threaded.begin()
        threaded.prepare(2 * steps)
        done, resets = threaded.run(2 * steps)
        assert (done, resets) == (2 * steps, 2)
        for part, single in zip(threaded.parts, alone):
            single.begin()
            single.prepare(steps)
            assert single.run(steps) == (steps, 1)
            np.testing.assert_array_equal(part.data.qpos, single.data.qpos)
            np.testing.assert_array_equal(part.data.qvel, single.data.qvel)
        assert not np.array_equal(threaded.parts[0].data.qpos, threaded.parts[1].data.qpos)  # their own seeds
    finally:
        threaded.close()
        env.close()


def test_threaded_bare_stepper_rejects_no_threads():
    import gymnasium as gym

    with pytest.raises(ValueError, match="threads=0"):
        steppers.ThreadedBareStepper(gym.make(ENV), threads=0)


def test_native_rows_are_held_to_the_threaded_bare_ceilings(tmp_path, monkeypatch):
    """With bare mj_step on, the native rows come with the threaded bare ceilings of their model, their share
    of linear scaling (targeted at N = 8 only) and the skill row's ceiling."""
    monkeypatch.setattr(measurement, "usable_cpus", lambda: 2)  # the ceilings need two threads, whatever runs this
    config = tiny_config(tmp_path, steps=32, fetch=False, native_num_envs=(2, 8), leaderboard=None,
                         skill_native_env_id="SkillEnvs/Reach-Sawyer-Skill-v0", num_skill_native_envs=2)
    result = env_speed.run_benchmark(config, command="pytest ceilings")
    raw, ratios, model = result["measurements"], result["ratios"], "mj_step:Sawyer[red]"
    assert raw[f"threads2:{model}"]["kind"] == "bare_threads" and raw[f"lockstep2:{model}"]["kind"] == "bare_lockstep"
    assert raw[f"threads2:{model}"]["steps"] == [32]  # 16 steps on each of 2 threads
    for kind in ("threads", "lockstep"):
        scaling = ratios[f"{kind}2:{model}"]["thread_scaling"]
        assert scaling["reference"] == model and scaling["value"] > 0
    native2, native8 = ratios[f"native2:{ENV}"]["native_linear"], ratios[f"native8:{ENV}"]["native_linear"]
    assert "target" not in native2 and native8["target"] == 0.9 and native8["reference"] == model
    per_round = raw[f"native8:{ENV}"]["rates"][0] / (2 * raw[model]["rates"][0])
    assert native8["value"] == pytest.approx(per_round)
    assert result["summary"]["native_linear"]["min_env"] == f"native8:{ENV}"  # N = 2 is not held to it
    ceiling = ratios["skill_native2:SkillEnvs/Reach-Sawyer-Skill-v0"]["ceiling"]
    seq = raw["skill_seq2:SkillEnvs/Reach-Sawyer-Skill-v0"]["rates"][0]
    assert ceiling["value"] == pytest.approx(2 * raw[model]["rates"][0] / 14 / seq)
    text = env_speed.render_markdown(result)
    assert "of linear (2 threads x bare) ✗ (>=0.9)" in text or "of linear (2 threads x bare) ✓ (>=0.9)" in text
    assert "ceiling" in text and "free-running" in text
