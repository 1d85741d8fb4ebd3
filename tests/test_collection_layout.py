"""The README's test line runs the `pytest` script, not `python -m pytest`. The script puts no working directory on
sys.path, so tests/skill_envs, tests/agents and tests/benchmarks (which mirror the packages) shadowed them as
namespace packages: CI failed to collect 14 files while `python -m pytest` passed. pyproject's `pythonpath = ["."]`
mends it; this collects one file of each mirror the way the script does (`python -P`: nothing prepended)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MIRRORS = sorted(p.name for p in (ROOT / "tests").iterdir() if p.is_dir() and (ROOT / p.name / "__init__.py").exists())


def test_tests_mirror_the_packages():
    assert MIRRORS == ["agents", "benchmarks", "skill_envs"]


def test_script_style_collection_imports_the_real_packages():
    files = [str(sorted((ROOT / "tests" / name).rglob("test_*.py"))[0]) for name in MIRRORS]
    collect = subprocess.run(
        [sys.executable, "-P", "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", *files],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert collect.returncode == 0, collect.stdout[-3000:] + collect.stderr[-3000:]
    assert " error" not in collect.stdout, collect.stdout[-3000:]
