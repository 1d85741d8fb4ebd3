"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(section: str) -> list[str]:
    text = README.read_text(encoding="utf-8")
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", body, flags=re.DOTALL)


def test_translator_plugin_example_runs():
    (block,) = python_blocks("Translators")
    namespace: dict = {}
    try:
        exec(compile(block, "README.md#translators", "exec"), namespace)
        env, translator = namespace["env"], namespace["translator"]
        assert env.action_space.shape == (16,) and translator.source_robot == "BaxterLeft"
        assert namespace["info"]["low_level_steps"] > 0
    finally:
        from skill_envs.translators import unregister_translator

        unregister_translator("negate")
