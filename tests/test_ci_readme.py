"""The README's Quickstart and `.ci/run` must agree: CI runs exactly the README's test line."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quickstart_lines() -> list[str]:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Quickstart", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block, "README's Quickstart has no ```bash block"
    return [line.strip() for line in block.group(1).splitlines() if line.strip()]


def test_quickstart_has_exactly_two_commands():
    lines = quickstart_lines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("pip install") and "skill-bench" in lines[0]
    assert lines[1].startswith("pip install") and "pytest" in lines[1]


def test_ci_runs_the_readme_test_line():
    test_line = quickstart_lines()[1]
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_line in ci_lines, f"{test_line!r} not found as a line of .ci/run"


def test_ci_needs_no_system_package_and_forces_no_backend():
    """CI runs as a fresh machine does: the rendering backend is chosen at the first render, no apt-get."""
    code = [line.split("#", 1)[0] for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert not [line for line in code if "apt-get" in line or "libosmesa6" in line], code
    assert not [line for line in code if "MUJOCO_GL" in line], code
