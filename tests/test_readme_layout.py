"""The README's layout section names what is in the tree, and nothing that is not."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROOMS = ("harness", "commands", "experiments", "speed", "reports")


def _layout_block() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    return section.split("```", 2)[1]


def _entries(folder: Path) -> list[str]:
    """Modules (without .py) and packages of ``folder``, private and dunder names left out."""
    names = [p.stem for p in folder.glob("*.py") if not p.name.startswith("_")]
    names += [p.name for p in folder.iterdir() if p.is_dir() and (p / "__init__.py").is_file()]
    return sorted(names)


def _room_line(block: str, room: str) -> str:
    """The text of ``room/`` in the block: its line and the indented lines that continue it."""
    match = re.search(rf"^  {room}/ +(.*(?:\n {{5,}}.*)*)", block, re.MULTILINE)
    assert match, f"the README layout has no line for benchmarks/{room}/"
    return match.group(1)


def test_every_top_level_package_and_benchmarks_module_is_named():
    block = _layout_block()
    for package in ("skill_envs/", "agents/", "benchmarks/", "tests/"):
        assert package in block
    top = [p.name for p in (REPO / "benchmarks").glob("*.py") if not p.name.startswith("_")]
    for name in top:
        assert name in block, f"benchmarks/{name} is not in the README layout"
    rooms = sorted(p.name for p in (REPO / "benchmarks").iterdir() if (p / "__init__.py").is_file())
    assert rooms == sorted(ROOMS), f"benchmarks/ has rooms {rooms}; the README names {ROOMS}"


def test_each_room_lists_its_modules_and_only_those():
    block = _layout_block()
    for room in ROOMS:
        line = _room_line(block, room)
        named = set(re.findall(r"([a-z_][a-z0-9_]*)/?(?=[,\s:(]|$)", line))
        on_disk = _entries(REPO / "benchmarks" / room)
        for name in on_disk:
            assert re.search(rf"\b{name}\b", line), f"benchmarks/{room}/{name} is not in the README layout"
        packages = {p.name for p in (REPO / "benchmarks" / room).iterdir() if (p / "__init__.py").is_file()}
        for package in re.findall(r"\b([a-z_][a-z0-9_]*)/", line):
            assert package in packages, f"the README names benchmarks/{room}/{package}/, which is not a package"
        assert named, room


def test_common_module_is_where_the_readme_says():
    assert "common.py" in _layout_block() and (REPO / "skill_envs" / "common.py").is_file()
