"""Executors for the independent cells of a suite stage (pairs x seeds x methods, robots, ...).

A cell is a top-level function and one picklable argument; it writes its own files (atomically) and
returns a small JSON-able result. :meth:`Executor.map` runs the cells and returns their results in the
order given, with a progress bar over finished cells.

* ``local`` — a :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` context (no forked
  MuJoCo / torch state), one worker per usable core by default. A stage with a single cell, or an executor
  with one worker, runs the cell in this process (no worker start-up cost; the results are the same).
* ``ray`` — one Ray task per cell (``ray.init()`` joins ``RAY_ADDRESS`` when set, else starts a local
  instance). Ray is an optional extra: ``pip install -e ".[ray]"``.

Every cell is seeded by its own config, so the executor and the number of workers never change a result.
"""

from __future__ import annotations

import concurrent.futures as futures
import logging
import multiprocessing
import os
from typing import Any, Callable, Sequence

import torch
from tqdm import tqdm

from skill_envs.envs.vector.pool import usable_cpus

log = logging.getLogger("skill_bench")

EXECUTORS = ("local", "ray")
RAY_INSTALL_HINT = 'pip install -e ".[ray]"   (or: pip install "ray>=2.9")'


class ExecutorError(RuntimeError):
    """The executor asked for cannot run here (the message says how to fix it)."""


def _init_worker() -> None:
    """Worker set-up: one torch thread (cells run side by side). The rendering backend is chosen at a
    worker's first render, or inherited (MUJOCO_GL) from a parent that chose it: skill_envs.rendering."""
    torch.set_num_threads(1)


def _call(fn: Callable[[Any], Any], item: Any) -> Any:
    _init_worker()
    return fn(item)


class Executor:
    """Runs cells; subclasses implement :meth:`_run`."""

    name = "base"

    def __init__(self, workers: int = 0):
        self.workers = workers or usable_cpus()

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], desc: str = "cells",
            labels: Sequence[str] | None = None) -> list[Any]:
        """``[fn(item) for item in items]``, possibly in parallel; re-raises the first cell failure."""
        items = list(items)
        labels = list(labels) if labels is not None else [str(i) for i in range(len(items))]
        if not items:
            return []
        with tqdm(total=len(items), desc=desc, unit="cell", leave=False) as bar:
            return self._run(fn, items, labels, bar)

    def _inline(self, fn, items, labels, bar) -> list[Any]:
        out = []
        for item, label in zip(items, labels):
            out.append(fn(item))
            log.info("  cell done: %s", label)
            bar.update(1)
        return out

    def _run(self, fn, items, labels, bar) -> list[Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        """Release workers (the local pool is made per map call; Ray stays up for the process)."""

    def describe(self) -> str:
        return f"{self.name} ({self.workers} workers)"


class LocalExecutor(Executor):
    """A spawn-context process pool, made for each :meth:`map` call with at most one worker per cell."""

    name = "local"

    def _run(self, fn, items, labels, bar) -> list[Any]:
        workers = min(self.workers, len(items))
        if workers <= 1:
            return self._inline(fn, items, labels, bar)
        results: list[Any] = [None] * len(items)
        context = multiprocessing.get_context("spawn")
        with futures.ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker) as pool:
            pending = {pool.submit(fn, item): i for i, item in enumerate(items)}
            try:
                for future in futures.as_completed(pending):
                    i = pending[future]
                    results[i] = future.result()
                    log.info("  cell done: %s", labels[i])
                    bar.update(1)
            except BaseException:
                for future in pending:
                    future.cancel()
                raise
        return results


class RayExecutor(Executor):
    """One Ray task per cell (``num_cpus=1`` each)."""

    name = "ray"

    def __init__(self, workers: int = 0):
        try:
            import ray  # an optional dependency (pip install -e ".[ray]"): imported only when asked for
        except ImportError as err:
            raise ExecutorError(f"--executor ray needs the optional 'ray' package, which is not installed: "
                                f"{RAY_INSTALL_HINT}; or use --executor local") from err
        super().__init__(workers)
        self.ray = ray
        if not ray.is_initialized():
            address = os.environ.get("RAY_ADDRESS")
            kwargs: dict[str, Any] = {"ignore_reinit_error": True, "include_dashboard": False,
                                      "log_to_driver": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=self.workers, **kwargs)
            self._started = True
        else:
            self._started = False

    def _run(self, fn, items, labels, bar) -> list[Any]:
        remote = self.ray.remote(num_cpus=1)(_call)
        refs = [remote.remote(fn, item) for item in items]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(items)
        waiting = list(refs)
        try:
            while waiting:
                done, waiting = self.ray.wait(waiting, num_returns=1)
                i = index[done[0]]
                results[i] = self.ray.get(done[0])
                log.info("  cell done: %s", labels[i])
                bar.update(1)
        except BaseException:
            for ref in waiting:
                self.ray.cancel(ref, force=True)
            raise
        return results

    def close(self) -> None:
        if self._started and self.ray.is_initialized():
            self.ray.shutdown()


def make_executor(name: str, workers: int = 0) -> Executor:
    """The executor called ``name`` (``local`` or ``ray``) with ``workers`` workers (0: one per usable core)."""
    if workers < 0:
        raise ValueError(f"--workers {workers} must be >= 0 (0: one per usable core)")
    if name == "local":
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers)
    raise ValueError(f"unknown executor {name!r}; expected one of {list(EXECUTORS)}")


__all__ = ["EXECUTORS", "Executor", "ExecutorError", "LocalExecutor", "RAY_INSTALL_HINT", "RayExecutor",
           "make_executor", "usable_cpus"]
