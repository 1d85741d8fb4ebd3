"""Collection runs on one corpus exclude each other, and never shrink a corpus (splits stay consistent)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import h5py
import pytest

from benchmarks.commands.collect import CollectConfig, collect, corpus_lock, lock_path
from skill_envs.data import DatasetError, read_corpus


def _config(tmp_path, demos):
    return CollectConfig(robot="Sawyer", demos=demos, out=str(tmp_path / "c.hdf5"), workers=1, tasks=("Reach",),
                         valid_every=2)


def _splits(path):
    with h5py.File(path, "r") as handle:
        return {split: sorted(n.decode() for n in handle[f"mask/{split}"][()]) for split in handle["mask"]}


def test_a_second_run_on_the_same_out_fails_at_once_naming_the_other_runs_lock(tmp_path):
    out = tmp_path / "c.hdf5"
    # Another process holds the lock, as a running `skill-bench collect --out c.hdf5` does.
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from benchmarks.commands.collect import corpus_lock
            with corpus_lock({str(out)!r}):
                print("locked", flush=True)
                sys.stdin.readline()
        """)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=os.getcwd(),
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(DatasetError, match=rf"being written by another collect run \(pid {holder.pid} on .*\), "
                                               rf"which holds the lock .*c\.hdf5\.lock: wait for it.*another --out"):
            collect(_config(tmp_path, 2))
        assert not out.exists()  # nothing was recorded or written
    finally:
        holder.communicate("\n", timeout=60)
    assert holder.returncode == 0 and not os.path.exists(lock_path(out))  # the holder removed its lock
    assert collect(_config(tmp_path, 2))["demos"] == 2  # and a run after it proceeds


def test_two_lock_attempts_in_one_process_exclude_each_other(tmp_path):
    out = tmp_path / "c.hdf5"
    with corpus_lock(out) as path:
        assert path == f"{out}.lock" and f"pid {os.getpid()}" in open(path).read()
        with pytest.raises(DatasetError, match=rf"pid {os.getpid()}"):
            with corpus_lock(out):
                pass
    assert not os.path.exists(lock_path(out))
    with corpus_lock(out):  # released: it can be taken again
        pass


def test_the_lock_is_released_when_a_run_fails(tmp_path):
    config = _config(tmp_path, 1)
    collect(config)
    config.seed = 5
    with pytest.raises(DatasetError, match="seed 0"):
        collect(config)
    assert not os.path.exists(lock_path(config.out))


def test_fewer_demos_than_the_corpus_holds_is_refused_and_leaves_it_unchanged(tmp_path):
    config = _config(tmp_path, 3)
    assert collect(config)["demos"] == 3
    before = _splits(config.out)
    assert before == {"train": ["demo_1"], "valid": ["demo_0", "demo_2"]}
    config.demos = 2
    with pytest.raises(DatasetError, match=r"c.hdf5 already holds 3 demos, more than --demos 2.*demos 2-2 out\): "
                                           r"pass --demos 3 \(or more, to extend it\), or a new --out"):
        collect(config)
    assert _splits(config.out) == before
    assert len(read_corpus(config.out).trajectories) == 3
    config.demos = 3  # the same size is a no-op resume
    assert collect(config)["demos"] == 3 and _splits(config.out) == before


def test_cli_refuses_fewer_demos(tmp_path, capsys):
    from benchmarks.cli import main

    out = str(tmp_path / "c.hdf5")
    args = ["collect", "--robot", "Sawyer", "--out", out, "--workers", "1", "--tasks", "Reach"]
    assert main([*args, "--demos", "2"]) == 0
    assert "2 demos" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--demos", "1"])
    assert exit_info.value.code == 2
    assert "already holds 2 demos, more than --demos 1" in capsys.readouterr().err
