"""Command-line options built from a config dataclass: each default and help text is written once, on the field.

A command's config is a dataclass with a docstring under each field (the habit of CleanRL's ``Args``);
:func:`add_config_arguments` declares one ``--option`` per field from its type, default and docstring, and
:func:`config_from_args` builds the config back from the parsed namespace::

    @dataclass
    class CollectConfig:
        demos: int = 2000
        \"\"\"Number of demonstrations.\"\"\"

    add_config_arguments(parser, CollectConfig)        # --demos DEMOS (default 2000), help "Number of ..."
    config = config_from_args(CollectConfig, parser.parse_args(argv))

A field without a default gets ``None`` (make it ``required`` with ``overrides`` where the command needs it).
Types: ``bool`` becomes ``--x / --no-x``; ``int``, ``float``, ``str`` and ``Path`` take one value;
``tuple[T, ...]`` takes one or more (``nargs="+"``); ``T | None`` takes a ``T`` and defaults to ``None``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from benchmarks.harness.sections import is_section_name
from skill_envs.robots import ROBOT_NAMES

_SCALARS = {int: int, float: float, str: str, Path: Path}


def field_docs(config_cls: type) -> dict[str, str]:
    """``{field: first paragraph of its docstring}`` read from the class source (empty when there is none)."""
    docs: dict[str, str] = {}
    for cls in reversed(config_cls.__mro__):
        if not dataclasses.is_dataclass(cls):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
        except (OSError, TypeError):  # no source (e.g. built in a REPL): options without help
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                text = " ".join(after.value.value.strip().split("\n\n")[0].split())
                docs[node.target.id] = text.replace("``", "")  # reStructuredText literals read plainly in --help
    return docs


def field_help(config_cls: type) -> dict[str, str]:
    """:func:`field_docs` as argparse help: ``%`` doubled, since argparse formats help with ``%`` (a docstring's
    "77% of seeds" would make ``--help`` raise)."""
    return {name: doc.replace("%", "%%") for name, doc in field_docs(config_cls).items()}


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """``(T, optional)`` of a hint ``T`` or ``T | None``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


def _option(field: dataclasses.Field, hint: Any, help_text: str) -> dict[str, Any]:
    default = None if field.default is dataclasses.MISSING else field.default
    if field.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        default = field.default_factory()  # type: ignore[misc]
    hint, _ = _unwrap(hint)
    kwargs: dict[str, Any] = {"default": default, "help": help_text or None}
    if hint is bool:
        return {**kwargs, "action": argparse.BooleanOptionalAction}
    if typing.get_origin(hint) is tuple:
        item = typing.get_args(hint)[0] if typing.get_args(hint) else str
        item, _ = _unwrap(item)
        if item not in _SCALARS:
            raise TypeError(f"option from field {field.name!r}: tuples of {item!r} are not supported")
        return {**kwargs, "type": _SCALARS[item], "nargs": "+"}
    if hint in _SCALARS:
        return {**kwargs, "type": _SCALARS[hint]}
    raise TypeError(f"option from field {field.name!r}: type {hint!r} is not supported; exclude the field and "
                    "declare its option by hand")


def robot_items(items: Iterable[str] | None, option: str, default: str | None = None) -> dict[str, str]:
    """``{robot: value}`` of repeatable ``--option ROBOT=VALUE`` items (``--skill-model Sawyer=m.pt``), over
    ``default`` (a pattern with ``{robot}``, filled in for every robot; None: none).

    A robot given twice takes its last value (as repeated options do). Raises ``ValueError`` naming the item
    for one that is not ``ROBOT=VALUE``, names no robot of :data:`skill_envs.robots.ROBOT_NAMES`, or has an
    empty value."""
    values = {} if default is None else {robot: default.format(robot=robot) for robot in ROBOT_NAMES}
    for item in items or []:
        robot, sep, value = item.partition("=")
        if not sep or robot not in ROBOT_NAMES or not value:
            raise ValueError(f"{option} {item!r}: expected ROBOT=PATH with ROBOT one of {list(ROBOT_NAMES)}, e.g. "
                             f"{option} Sawyer=runs/tvi/Sawyer/Sawyer.pt")
        values[robot] = value
    return values


def split_list(values) -> list[str]:
    """``["a,b", "c"]`` -> ``["a", "b", "c"]``: list options take commas and spaces alike."""
    return [part for value in values for part in str(value).split(",") if part]


def flag(name: str) -> str:
    """The option string of field ``name`` (``max_steps`` -> ``--max-steps``)."""
    return "--" + name.replace("_", "-")


def add_config_arguments(parser: argparse.ArgumentParser, config_cls: type, *, exclude: Iterable[str] = (),
                         rename: Mapping[str, str] | None = None,
                         overrides: Mapping[str, Mapping[str, Any]] | None = None) -> None:
    """Declare ``--<field>`` for every field of dataclass ``config_cls`` but ``exclude``.

    ``rename`` maps a field to another option name (``{"corpus": "data"}`` -> ``--data``, stored as ``data``);
    ``overrides`` replaces argparse keywords of a field's option (``{"out": {"default": None, "help": ...}}``).
    """
    rename, overrides, exclude = dict(rename or {}), dict(overrides or {}), set(exclude)
    hints = typing.get_type_hints(config_cls)
    docs = field_help(config_cls)
    for field in dataclasses.fields(config_cls):
        if field.name in exclude or not field.init:
            continue
        name = rename.get(field.name, field.name)
        kwargs = {**_option(field, hints[field.name], docs.get(field.name, "")), **overrides.get(field.name, {})}
        if kwargs.get("help") and kwargs.get("default") is not None and "%(default)" not in kwargs["help"] \
                and kwargs.get("action") is not argparse.BooleanOptionalAction:
            kwargs["help"] = f"{kwargs['help']} (default: %(default)s)"
        parser.add_argument(flag(name), dest=name, **kwargs)


def config_from_args(config_cls: type, args: argparse.Namespace, *, exclude: Iterable[str] = (),
                     rename: Mapping[str, str] | None = None, **values: Any):
    """``config_cls`` from the options :func:`add_config_arguments` declared (lists become tuples); ``values``
    set fields directly (those the command computes, or declared by hand)."""
    rename, exclude = dict(rename or {}), set(exclude)
    for field in dataclasses.fields(config_cls):
        if field.name in exclude or field.name in values or not field.init:
            continue
        value = getattr(args, rename.get(field.name, field.name))
        values[field.name] = tuple(value) if isinstance(value, list) else value
    return config_cls(**values)


def add_section_arguments(parser: argparse.ArgumentParser, section: str, title: str) -> None:
    """``--section`` (default ``section``, the suites' name) and ``--title`` (default ``title``): which leaderboard
    section a command writes and its heading, so that a run with other options keeps the suites' section."""
    parser.add_argument("--section", default=section,
                        help="leaderboard section written (default %(default)s, the paper suite's; another name keeps "
                             "it, e.g. for a run with other options)")
    parser.add_argument("--title", default=title, help="heading of the written section")


def check_section(name: str) -> str:
    """``--section``'s value, or a ``ValueError`` naming it and the characters a section name may use."""
    if not is_section_name(name):
        raise ValueError(f"--section {name!r}: a leaderboard section name is letters, digits and _ . - only, "
                         "e.g. table2_seed0")
    return name


__all__ = ["add_config_arguments", "add_section_arguments", "check_section", "config_from_args", "field_docs",
           "field_help", "flag", "robot_items", "split_list"]
