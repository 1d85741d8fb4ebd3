"""Marked, machine-written sections of ``leaderboard.md`` and atomic file writes.

Each benchmark owns one section of the leaderboard, delimited by HTML comments that Markdown renders
invisibly::

    <!-- env_speed:start -->
    ... generated Markdown ...
    <!-- env_speed:end -->

:func:`write_section` replaces the text between (and including) a section's markers, or appends the
section when the file has none, and leaves every other byte of the file as it was. Writes go to a
temporary file in the same directory followed by :func:`os.replace`, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


def start_marker(name: str) -> str:
    """The opening marker of section ``name``."""
    return f"<!-- {name}:start -->"


def end_marker(name: str) -> str:
    """The closing marker of section ``name``."""
    return f"<!-- {name}:end -->"


def _check_name(name: str) -> None:
    if not _NAME_RE.match(name):
        raise ValueError(f"section name {name!r} must be non-empty and use only letters, digits, '_', '.', '-'")


def replace_section(text: str, name: str, body: str) -> str:
    """``text`` with section ``name`` set to ``body`` (appended at the end when the section is absent).

    Raises:
        ValueError: the markers of ``name`` are unbalanced, repeated or out of order in ``text``.
    """
    _check_name(name)
    start, end = start_marker(name), end_marker(name)
    n_start, n_end = text.count(start), text.count(end)
    block = f"{start}\n{body.strip()}\n{end}"
    if n_start == 0 and n_end == 0:
        if not text.strip():
            return block + "\n"
        return text.rstrip("\n") + "\n\n" + block + "\n"
    if n_start != 1 or n_end != 1:
        raise ValueError(
            f"leaderboard has {n_start} {start!r} and {n_end} {end!r} markers; expected exactly one of each "
            "(fix the file by hand, or delete both markers to let the section be appended again)"
        )
    i, j = text.index(start), text.index(end)
    if j < i:
        raise ValueError(f"{end!r} comes before {start!r} in the leaderboard; fix the markers by hand")
    return text[:i] + block + text[j + len(end) :]


def read_section(text: str, name: str) -> str | None:
    """The body of section ``name`` in ``text`` (without markers), or ``None`` when it has none."""
    _check_name(name)
    start, end = start_marker(name), end_marker(name)
    if start not in text or end not in text:
        return None
    i = text.index(start) + len(start)
    return text[i : text.index(end, i)].strip("\n")


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory and :func:`os.replace`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else 0o644)  # mkstemp makes it 0o600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically (see :func:`atomic_write_text`)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_section(path: str | os.PathLike, name: str, body: str, title: str = "# Leaderboard") -> Path:
    """Set section ``name`` of the Markdown file ``path`` to ``body``; create the file if it is missing.

    A new file starts with ``title``. Content outside the section's markers is kept unchanged.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else f"{title}\n"
    return atomic_write_text(path, replace_section(text, name, body))


def markdown_table(header: list[str], rows: list[list[str]], align: str | None = None) -> str:
    """A GitHub-flavoured Markdown table; ``align`` has one letter per column, ``l`` or ``r`` (default all ``l``)."""
    align = align or "l" * len(header)
    if len(align) != len(header) or set(align) - {"l", "r"}:
        raise ValueError(f"align={align!r} must have one 'l' or 'r' per column ({len(header)} columns)")
    bad = [i for i, row in enumerate(rows) if len(row) != len(header)]
    if bad:
        raise ValueError(f"rows {bad} do not have {len(header)} cells like the header {header}")
    rule = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


__all__ = [
    "atomic_write_json",
    "atomic_write_text",
    "end_marker",
    "markdown_table",
    "read_section",
    "replace_section",
    "start_marker",
    "write_section",
]
