"""Shared infrastructure of all three packages: provenance (machine, git, file hashes) and atomic IO.

The lowest module of the project (it imports nothing from ``skill_envs``, ``agents`` or ``benchmarks``), so
that every artifact, from a shipped skill model to a leaderboard cell, is stamped and written the same way.

Provenance:

- :func:`machine_info`: platform, CPUs, load, library versions, git commit and date, stamped on every
  benchmark result (like Stable-Baselines3's ``get_system_info`` in ``common/utils.py``).
- :func:`git_info` / :func:`git_commit`: the commit of this checkout and whether its tree is dirty
  (``leaderboard.md``, our own output, does not count).
- :func:`file_sha256`: the hex SHA-256 of a file, read in 1 MiB blocks.

Atomic IO: a reader never sees half a file, and a killed writer never damages the file it was replacing.
Every writer goes through :func:`atomic_path`: write a hidden temporary file beside the target
(``.<name>.<random>.tmp``, or with the ``suffix`` given), then :func:`os.replace` it onto the target; on any
error the temporary file is removed. A killed process can still leave one behind; a suite run removes
such leftovers before it starts (``benchmarks.harness.run_command.remove_leftover_temp_files``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import platform
import subprocess
import tempfile
from collections.abc import Iterator
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
"""The checkout this package runs from (its git commit is the provenance of every result)."""

GIT_TIMEOUT_S = 10


# ------------------------------------------------------------------------------------------ provenance
def git(*args: str) -> str | None:
    """Output of ``git -C <checkout> <args>`` (stripped), or None when git or the checkout is missing."""
    try:
        out = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, timeout=GIT_TIMEOUT_S,
                             check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def git_commit(short: bool = False) -> str | None:
    """The checkout's HEAD commit (``short``: abbreviated), or None outside a git checkout."""
    return git("rev-parse", *(["--short"] if short else []), "HEAD") or None


def git_info() -> dict[str, Any]:
    """``{"git_commit": ..., "git_dirty": ...}``: HEAD and whether the tree differs from it (``leaderboard.md``,
    which the benchmarks write, does not count); both None outside a git checkout."""
    status = git("status", "--porcelain", "--", ".", ":(exclude)leaderboard.md")
    return {"git_commit": git_commit(), "git_dirty": None if status is None else bool(status)}


def _cpu_model() -> str | None:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or None


def package_version(name: str) -> str | None:
    """The installed version of distribution ``name``, or None when it is not installed."""
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """Platform, CPUs, load, library versions, the git commit this run measured and the date (UTC)."""
    import mujoco  # here, not at the top: the rest of this module is used where MuJoCo is not needed

    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "load_average_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "gymnasium": package_version("gymnasium"),
        "gymnasium_robotics": package_version("gymnasium-robotics"),
        "robosuite": package_version("robosuite"),
        **git_info(),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the file at ``path`` (64 digits)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ------------------------------------------------------------------------------------------- atomic IO
def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; on leaving the block it replaces ``path``.

    The temporary file is ``.<name>.<random><suffix>`` in the same folder (created, so writers that
    open it by name can); it gets the mode a new file would get (``mkstemp`` makes it private), or the
    mode of the file it replaces. If the block raises, it is removed and ``path`` is untouched. Use it
    for writers that take a file name (``torch.save``, ``fig.savefig``, SB3's ``model.save`` with
    ``suffix=".tmp.zip"``, since SB3 appends ``.zip`` to other names)::

        with atomic_path("runs/model.pt") as tmp:
            torch.save(state, tmp)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else _default_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`), synced to disk before the rename."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_path`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int = 2) -> Path:
    """Write ``obj`` as indented JSON (and a final newline) to ``path`` atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=indent) + "\n")


def atomic_copy(source: str | os.PathLike, dest: str | os.PathLike) -> Path:
    """Copy file ``source`` to ``dest`` atomically (``dest`` is never seen half copied)."""
    with atomic_path(dest) as tmp:
        with open(source, "rb") as src, open(tmp, "wb") as out:
            for block in iter(lambda: src.read(1 << 20), b""):
                out.write(block)
    return Path(dest)


__all__ = ["REPO", "atomic_copy", "atomic_path", "atomic_write_bytes", "atomic_write_json", "atomic_write_text",
           "file_sha256", "git", "git_commit", "git_info", "machine_info", "package_version"]
