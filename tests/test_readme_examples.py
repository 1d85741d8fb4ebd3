"""The README's Python examples run as written: every ```python block in a subprocess of its own (cwd a
temporary folder), so the examples cannot drift from the code, and the translator plug-in example with
checks of what it built. The ```bash blocks are not run (they install, collect, train)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(section: str) -> list[str]:
    text = README.read_text(encoding="utf-8")
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", body, flags=re.DOTALL)


def test_translator_plugin_example_runs():
    block = python_blocks("Translators")[0]  # the plug-in example; the effect translator's runs below
    namespace: dict = {}
    try:
        exec(compile(block, "README.md#translators", "exec"), namespace)
        env, translator = namespace["env"], namespace["translator"]
        assert env.action_space.shape == (16,) and translator.source_robot == "BaxterLeft"
        assert namespace["info"]["low_level_steps"] > 0
    finally:
        from skill_envs.translators import unregister_translator

        unregister_translator("negate")


NOT_RUN = {
    "Training with SB3: SAC + HER on a skill env":
        "20 000 SAC steps as written take minutes; tests/test_readme_her_example.py runs it with 105 timesteps",
    "Reach in 500 episodes: SAC + HER in the effect space":
        "2 000 SAC steps at 4 gradient steps each take minutes; tests/test_readme_her_example.py runs it with 12 "
        "steps and 2 evaluation seeds",
    "Starting from the expert's skills: SAC with a KL to a cloned prior":
        "400 expert episodes and 2 000 SAC steps take minutes; tests/test_readme_her_example.py runs it with 3 "
        "episodes and 12 steps",
}
"""Heading of a block that is not run as written -> why."""


def all_python_blocks() -> list[tuple[str, str]]:
    """(nearest heading above it, code) of every ```python block of the README, in order."""
    blocks, heading = [], ""
    for part in re.split(r"(```python\n.*?```)", README.read_text(encoding="utf-8"), flags=re.DOTALL):
        if part.startswith("```python\n"):
            blocks.append((heading, part[len("```python\n"):-3]))
        else:
            heading = (re.findall(r"^#{2,3} (.+)$", part, flags=re.MULTILINE) or [heading])[-1]
    return blocks


BLOCKS = all_python_blocks()


def test_the_readme_has_its_examples():
    headings = [heading for heading, _ in BLOCKS]
    for wanted in ("Environments", "Skill spaces and skill-latent environments", "Translators"):
        assert wanted in headings, headings
    assert set(NOT_RUN) <= set(headings), "a NOT_RUN entry names no README block: drop it"
    reduced = (Path(__file__).parent / "test_readme_her_example.py").read_text(encoding="utf-8")
    for heading in NOT_RUN:  # a block not run as written is run reduced there
        assert f"### {heading}" in reduced, f"no reduced run of the README block under {heading!r}"


RUN_BLOCKS = [(heading, code) for heading, code in BLOCKS if heading not in NOT_RUN]


@pytest.mark.parametrize("heading, code", RUN_BLOCKS,
                         ids=[f"{i}-{h.split(':')[0]}" for i, (h, _) in enumerate(RUN_BLOCKS)])
def test_readme_python_block_runs(heading, code, tmp_path):
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, stdin=subprocess.DEVNULL, check=False)
    assert proc.returncode == 0, (
        f"README block under {heading!r} failed:\n{code}\n--- stderr ---\n{proc.stderr[-3000:]}")
