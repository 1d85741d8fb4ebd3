"""Checks of the paths a command will write, made before it writes anything."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def check_output_path(path: str | os.PathLike, option: str, *, folder: bool = False, name: str = "out") -> Path:
    """``path`` checked as where a command will write a file (or, ``folder=True``, a folder); returns it.

    Raises ``ValueError`` naming ``option`` (e.g. ``--out``) before anything is written when the path is a
    folder where a file is wanted (or a file where a folder is), lies under a file, or its nearest existing
    folder is not writable. ``name`` is the file name the message suggests inside a folder given for a file.
    """
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} is a file; expected a folder (pass a new or existing folder path)")
    if not folder and path.is_dir():
        raise ValueError(f"{option} {path} is a folder; expected a file path, e.g. {path / name}")
    ancestor = path if folder and path.is_dir() else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{option} {path} lies under {ancestor}, which is a file, not a folder")
    try:  # a real write, as the run will do (the permission bits say yes to root, even on a read-only mount)
        with tempfile.TemporaryFile(dir=ancestor):  # no name in the folder on Linux (O_TMPFILE), removed at once
            pass
    except OSError as exc:
        raise ValueError(f"{option} {path}: the folder {ancestor} is not writable ({exc.strerror or exc}); pass a "
                         "path in a folder you can write") from None
    return path


def leaderboard_and_out(args) -> str | None:
    """The leaderboard file a command writes (``None`` with ``--no-leaderboard``; default ``leaderboard.md``),
    after checking it and ``args.out`` (a folder) with :func:`check_output_path`; creates ``args.out``."""
    if args.no_leaderboard and args.leaderboard is not None:
        raise ValueError("--leaderboard and --no-leaderboard contradict each other; pass one")
    leaderboard = None if args.no_leaderboard else (args.leaderboard or "leaderboard.md")
    check_output_path(args.out, "--out", folder=True)
    if leaderboard:
        check_output_path(leaderboard, "--leaderboard", name="leaderboard.md")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    return leaderboard


__all__ = ["check_output_path", "leaderboard_and_out"]
