"""Exclusive locks of files and run folders, and the removal of what killed atomic writes left behind.

A corpus being collected (``benchmarks.commands.collect``) and a suite's run folder
(``benchmarks.commands.run``) are each written by one process at a time: :func:`exclusive_lock` holds a
``flock`` on a lock file beside them, and a second writer fails at once with a message naming the holder.
Holding the lock, the writer removes the temporary files of killed writers (:func:`remove_leftover_temp_files`:
no other writer is active then, so each one is a leftover).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


@contextlib.contextmanager
def exclusive_lock(path: str | os.PathLike, busy: Callable[[str, str], Exception]) -> Iterator[str]:
    """Hold the exclusive, non-blocking ``flock`` of the file ``path`` (created, and removed on exit).

    When another process holds it, raises ``busy(holder, path)`` at once; ``holder`` is what that process wrote
    into the file (pid, host, start time). The kernel drops the lock of a killed process, so a stale file left
    behind does not block the next run.
    """
    path = os.fspath(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 4096).decode(errors="replace").strip() or "a run that is just starting"
            os.close(fd)
            raise busy(holder, path) from None
        try:  # the holder before us may have removed the file after we opened it: lock the file at `path`
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
                 .encode())
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # while still locked: a run waiting on this inode re-checks the path and retries
        os.close(fd)


@contextlib.contextmanager
def waiting_lock(folder: str | os.PathLike, name: str = ".lock") -> Iterator[None]:
    """Hold the exclusive ``flock`` of ``<folder>/<name>``, waiting for another holder to finish (the file stays):
    parallel jobs that share one result (a Table 2 policy or baseline) let the first compute it and the rest
    read it back. One folder may hold the locks of several results, one ``name`` each."""
    with open(Path(folder) / name, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def computed_once(folder: str | os.PathLike, name: str, read: Callable[[], T | None],
                  compute: Callable[[], T]) -> tuple[T, bool]:
    """A result that parallel jobs share, computed by the first of them: holding :func:`waiting_lock` of
    ``<folder>/<name>`` (the folder is created), ``read()`` returns the stored result, or ``None`` when there is none
    of the wanted key or it cannot be read; then ``compute()`` computes it and stores it. Returns the result and
    whether it was read back. The jobs that wait read what the first one stored."""
    Path(folder).mkdir(parents=True, exist_ok=True)
    with waiting_lock(folder, name):
        found = read()
        if found is not None:
            return found, True
        return compute(), False


RUN_LOCK = ".suite.lock"
"""The file in a run folder whose ``flock`` a suite run holds (a second run on the folder fails at once)."""


@contextlib.contextmanager
def run_lock(out_dir: Path) -> Iterator[str]:
    """Hold the exclusive lock of run folder ``out_dir`` (``<out_dir>/.suite.lock``) for a suite run."""
    def busy(holder: str, path: str) -> ValueError:
        return ValueError(f"{out_dir} is in use by another suite run ({holder}), which holds the lock {path}: wait "
                          "for it to finish (re-running then resumes after it), or pass another --out")

    with exclusive_lock(out_dir / RUN_LOCK, busy) as path:
        yield path


_TEMP_NAMES = re.compile(
    r"^\.(.+\.tmp"                       # mkstemp(prefix=".<name>.", suffix=".tmp") and ".<name>.tmp" partials
    r"|.+\.tmp-\d+"                      # a corpus commit: ".<name>.tmp-<pid>"
    r"|.+\.tmp\.[a-z0-9]+"               # ".<name>.tmp.png", and atomic_path(..., suffix=".tmp.zip")
    r"|.+\.(pt|zip|json|hdf5|npz|png|md)\.[a-z0-9_]{8}"  # mkstemp(prefix=".<name>.") of a model / checkpoint
    r"|.+\.[a-z0-9_]{8}\.png)$"           # mkstemp(prefix=".<stem>.", suffix=".png")
)
"""Names of the temporary files the atomic writers (``tempfile.mkstemp`` beside the target, then
``os.replace``) leave when their process is killed between the two."""


def remove_leftover_temp_files(out_dir: Path) -> list[Path]:
    """Remove what killed runs' atomic writes left in run folder ``out_dir`` (any depth): the hidden
    temporary files of :data:`_TEMP_NAMES`; returns them. Call it holding :func:`run_lock`: no other suite
    run writes there then, so every such file is a leftover."""
    removed = []
    for candidate in sorted(out_dir.rglob(".*")):
        if candidate.is_file() and not candidate.is_symlink() and _TEMP_NAMES.match(candidate.name):
            with contextlib.suppress(FileNotFoundError):
                candidate.unlink()
                removed.append(candidate)
    return removed



__all__ = ["RUN_LOCK", "computed_once", "exclusive_lock", "remove_leftover_temp_files", "run_lock", "waiting_lock"]
