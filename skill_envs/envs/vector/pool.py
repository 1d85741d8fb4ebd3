"""The thread pool of the native vector envs: the caller's thread plus ``num_threads - 1`` workers."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["Pool", "usable_cpus"]


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


class Pool:
    """Runs ``fn(i)`` for a list of sub-env indices on ``num_threads`` threads (the caller's included), one
    contiguous chunk of indices per thread (one task per thread per call, the caller taking the first);
    waits for all of them and re-raises the error of the lowest index (a chunk stops at its first error).

    The vector envs give it only work that spends its time in MuJoCo's C code (``mj_step`` releases the
    GIL) or that is rare (resets): the per-step Python runs batched in the calling thread, so the threads
    do not queue for the GIL.
    """

    def __init__(self, num_envs: int, num_threads: int | None):
        if num_threads is None:
            num_threads = usable_cpus()
        if not isinstance(num_threads, (int, np.integer)) or isinstance(num_threads, bool) or num_threads < 1:
            raise ValueError(f"num_threads={num_threads!r}; expected an int >= 1, or None for one per usable CPU")
        self.num_threads = int(min(num_threads, num_envs))
        self._executor = (ThreadPoolExecutor(self.num_threads - 1, thread_name_prefix="skill_envs-vector")
                          if self.num_threads > 1 else None)

    def run(self, fn: Callable[[int], None], indices: Sequence[int]) -> None:
        if self._executor is None or len(indices) < 2:
            for i in indices:
                fn(i)
            return
        count = len(indices)
        parts = min(self.num_threads, count)
        bounds = [count * p // parts for p in range(parts + 1)]
        errors: dict[int, BaseException] = {}

        def run_chunk(start: int, stop: int) -> None:
            for k in range(start, stop):
                try:
                    fn(indices[k])
                except BaseException as exc:  # noqa: BLE001 - re-raised below, after every thread is done
                    errors[indices[k]] = exc
                    return

        futures = [self._executor.submit(run_chunk, bounds[p], bounds[p + 1]) for p in range(1, parts)]
        run_chunk(bounds[0], bounds[1])
        for future in futures:
            future.result()
        if errors:
            raise errors[min(errors)]

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
