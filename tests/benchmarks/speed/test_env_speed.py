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
