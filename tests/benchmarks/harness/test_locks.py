"""`computed_once`: a result that parallel jobs share is computed by the first and read back by the rest."""

from __future__ import annotations

import json
import threading
import time

from benchmarks.harness.locks import computed_once


def _job(folder, calls: list[str], results: list):
    file = folder / "result.json"

    def read():
        try:
            return json.loads(file.read_text())["value"]
        except (OSError, ValueError, KeyError):
            return None

    def compute():
        calls.append(threading.current_thread().name)
        time.sleep(0.2)  # the other jobs arrive while it computes, and wait
        file.write_text(json.dumps({"value": 42}))
        return 42

    results.append(computed_once(folder / "nested", "result.lock", read, compute))


def test_parallel_jobs_compute_once_and_the_rest_read_it_back(tmp_path):
    calls, results = [], []
    threads = [threading.Thread(target=_job, args=(tmp_path, calls, results), name=f"job{i}") for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1
    assert sorted(results, key=lambda r: r[1]) == [(42, False), (42, True), (42, True)]
    assert (tmp_path / "nested" / "result.lock").is_file()  # the folder was created for the lock


def test_an_unreadable_result_is_computed_again(tmp_path):
    (tmp_path / "result.json").write_text("{not json")
    calls, results = [], []
    _job(tmp_path, calls, results)
    assert calls and results == [(42, False)]
    assert json.loads((tmp_path / "result.json").read_text()) == {"value": 42}
