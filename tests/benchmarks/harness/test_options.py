"""Options built from config dataclasses: one option per field, its default and help written only on the field."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import pytest

from benchmarks.harness.options import add_config_arguments, config_from_args, field_docs


@dataclass
class _Config:
    episodes: int = 500
    """Training episodes per cell.

    A second paragraph the help leaves out."""
    rate: float = 1e-3
    """Adam learning rate of ``the policy``."""
    name: str = "run"
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds."""
    model: Path | None = None
    """Model file (None: the shipped one)."""
    render: bool = True
    """Render a GIF."""
    corpus: str = "data/x.hdf5"
    """Demo corpus."""
    share: float = 0.5
    """Share kept (50% keeps half; 100%% is not a format either)."""


def _parser(**kwargs) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_config_arguments(parser, _Config, **kwargs)
    return parser


def test_field_docs_are_the_first_paragraph_without_literal_markup():
    docs = field_docs(_Config)
    assert docs["episodes"] == "Training episodes per cell."
    assert docs["rate"] == "Adam learning rate of the policy."
    assert "name" not in docs  # a field with no docstring has no help


def test_defaults_round_trip_to_the_dataclass_defaults():
    assert config_from_args(_Config, _parser().parse_args([])) == _Config()


def test_each_type_parses_from_the_command_line():
    args = _parser().parse_args(["--episodes", "7", "--rate", "0.5", "--name", "x", "--seeds", "3", "4",
                                 "--model", "m.pt", "--no-render"])
    config = config_from_args(_Config, args)
    assert config == _Config(episodes=7, rate=0.5, name="x", seeds=(3, 4), model=Path("m.pt"), render=False)
    with pytest.raises(SystemExit):
        _parser().parse_args(["--episodes", "many"])


def test_help_comes_from_the_docstring_with_the_default():
    text = _parser().format_help()
    assert "Training episodes per cell. (default: 500)" in " ".join(text.split())
    assert "--render, --no-render" in text and "second paragraph" not in text


def test_a_percent_sign_in_a_docstring_reads_as_itself_in_the_help():
    text = " ".join(_parser().format_help().split())  # argparse %-formats help: an unescaped % raised here
    assert "Share kept (50% keeps half; 100%% is not a format either). (default: 0.5)" in text


def test_every_skill_bench_command_prints_its_help(capsys):
    from benchmarks import cli

    commands = [sub.name for sub in cli.SUBCOMMANDS]
    assert "learnability" in commands and len(commands) > 10
    for name in commands:
        with pytest.raises(SystemExit) as info:
            cli.main([name, "--help"])
        assert info.value.code == 0, name
        assert f"usage: skill-bench {name}" in capsys.readouterr().out


def test_rename_exclude_and_overrides():
    parser = _parser(rename={"corpus": "data"}, exclude=("name",), overrides={"episodes": {"default": None}})
    args = parser.parse_args(["--data", "c.hdf5"])
    assert not hasattr(args, "name") and args.episodes is None
    config = config_from_args(_Config, args, rename={"corpus": "data"}, exclude=("name",), episodes=9)
    assert config.corpus == "c.hdf5" and config.episodes == 9 and config.name == "run"


def test_an_unsupported_field_type_names_the_field():
    @dataclass
    class Bad:
        table: dict = None

    with pytest.raises(TypeError, match="field 'table'"):
        add_config_arguments(argparse.ArgumentParser(), Bad)


def test_robot_items_over_a_default_and_their_errors():
    from benchmarks.harness.options import robot_items

    assert robot_items(None, "--data") == {}
    paths = robot_items(["Sawyer=a.hdf5", "Sawyer=b.hdf5"], "--data", "data/{robot}.hdf5")
    assert paths == {"Sawyer": "b.hdf5", "BaxterLeft": "data/BaxterLeft.hdf5", "BaxterRight": "data/BaxterRight.hdf5"}
    for bad in ("Sawyer", "Robby=x.pt", "Sawyer="):
        with pytest.raises(ValueError, match=rf"--model '{bad}': expected ROBOT=PATH with ROBOT one of"):
            robot_items([bad], "--model")
