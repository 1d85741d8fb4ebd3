"""Marked, machine-written sections of ``leaderboard.md`` and Markdown tables.

Each benchmark owns one section of the leaderboard, delimited by HTML comments that Markdown renders
invisibly::

    <!-- env_speed:start -->
    ... generated Markdown ...
    <!-- env_speed:end -->

:func:`write_section` replaces the text between (and including) a section's markers, or appends the
section when the file has none, and leaves every other byte of the file as it was. Writes go to a
temporary file in the same directory followed by :func:`os.replace` (:func:`skill_envs.common.atomic_write_text`),
so a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from skill_envs.common import atomic_copy, atomic_path, atomic_write_json, atomic_write_text  # noqa: F401

_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


def start_marker(name: str) -> str:
    """The opening marker of section ``name``."""
    return f"<!-- {name}:start -->"


def end_marker(name: str) -> str:
    """The closing marker of section ``name``."""
    return f"<!-- {name}:end -->"


def is_section_name(name: str) -> bool:
    """Whether ``name`` can name a section (its markers): letters, digits, ``_``, ``.`` and ``-``, at least one."""
    return bool(_NAME_RE.match(name))


def _check_name(name: str) -> None:
    if not is_section_name(name):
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



def commit_label(info: dict) -> str:
    """The commit of a result's provenance (``git_commit`` / ``git_dirty`` of
    :func:`skill_envs.common.machine_info`) as written in the leaderboard: 10 digits, ``(dirty)`` when the
    tree had changes, ``unknown`` outside a git checkout."""
    return (info.get("git_commit") or "unknown")[:10] + (" (dirty)" if info.get("git_dirty") else "")


# --------------------------------------------------------------------------------------- figures
FIGURES_DIR = Path("docs") / "figures"
"""Where, next to the leaderboard file, a run's images are copied (``<FIGURES_DIR>/<suite>/``)."""

_KEYED_FOLDER = re.compile(r"[0-9a-f]{12}")


def figure_link(path: Path, output: Path, run_dir: Path) -> str:
    """Copies an image of the run into ``docs/figures/<suite>/`` beside ``output`` and returns its link.

    Run folders are not committed (``runs/`` is ignored), so a leaderboard linking into one shows broken
    images wherever it is read. The copy's name is the image's path in the run without the stages' keyed
    folders (``transfer/<key>/cells/A-to-B/Push/m/seed0/curves.png`` ->
    ``transfer_cells_A-to-B_Push_m_seed0_curves.png``), so re-running a suite replaces its images in place.
    An identical file already under ``docs/figures`` (e.g. written by the single command) is linked instead
    of copied again.
    """
    path, run_dir = Path(path).resolve(), Path(run_dir).resolve()
    home = Path(output).resolve().parent
    data = path.read_bytes()
    info = json.loads((run_dir / "run.json").read_text(encoding="utf-8")) if (run_dir / "run.json").is_file() else {}
    try:
        parts = [p for p in path.relative_to(run_dir).parts if not _KEYED_FOLDER.fullmatch(p)]
    except ValueError:  # an image outside the run folder (e.g. a strip written elsewhere)
        parts = [path.name]
    dest = home / FIGURES_DIR / str(info.get("suite") or run_dir.name) / "_".join(parts)
    same = [f for f in sorted((home / FIGURES_DIR).rglob(f"*{path.suffix}")) if f != dest and f.is_file()
            and f.stat().st_size == len(data) and f.read_bytes() == data] if (home / FIGURES_DIR).is_dir() else []
    if same:
        dest = same[0]
    elif not (dest.is_file() and dest.read_bytes() == data):
        atomic_copy(path, dest)
    return Path(os.path.relpath(dest, home)).as_posix()


def success_panel(ax, title: str, xlabel: str, legend: str = "upper left") -> None:
    """The style of a success-curve panel (success 0..1 against ``xlabel``) of the benchmarks' figures."""
    ax.set_title(title, fontsize=9)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("success", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc=legend)


def save_png(fig, path: str | os.PathLike, **savefig) -> Path:
    """Write matplotlib figure ``fig`` to ``path`` as PNG atomically (:func:`skill_envs.common.atomic_path`, with
    a temporary name the leftover cleaner of :mod:`benchmarks.harness.locks` knows); ``savefig``: its keywords."""
    with atomic_path(path, suffix=".tmp.png") as tmp:
        fig.savefig(tmp, format="png", **savefig)
    return Path(path)


def shown_path(path: str | os.PathLike) -> str:
    """``path`` relative to the working directory when inside it, else absolute."""
    relative = os.path.relpath(Path(path).resolve())
    return Path(relative if not relative.startswith("..") else Path(path).resolve()).as_posix()


def package_path(path: str | os.PathLike) -> str:
    """A file shipped in the package as its path from the repository root (``skill_envs/skills/models/Sawyer.pt``,
    the same whichever checkout ran the cell); any other file as :func:`shown_path` shows it."""
    parts = Path(path).parts
    for i in range(len(parts) - 2, -1, -1):
        if parts[i:i + 2] == ("skill_envs", "skills"):
            return Path(*parts[i:]).as_posix()
    return shown_path(path)


__all__ = [
    "commit_label",
    "package_path",
    "figure_link",
    "save_png",
    "success_panel",
    "shown_path",
    "atomic_write_json",
    "atomic_write_text",
    "end_marker",
    "is_section_name",
    "markdown_table",
    "read_section",
    "replace_section",
    "start_marker",
    "write_section",
]
