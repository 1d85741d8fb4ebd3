"""Temporary files that killed runs' atomic writes left behind are removed at the start of the next collect /
suite run (holding that run's lock, so no live writer's file is touched)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from benchmarks import cli
from benchmarks.commands import run as run_command
from benchmarks.harness import locks
from benchmarks.commands.collect import CollectConfig, collect, remove_leftover_temp_files
from skill_envs.data import read_corpus


def _waited_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


@pytest.fixture
def sleeper():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield child.pid
    child.kill()
    child.wait()


# ------------------------------------------------------------------------------------------ collect
def test_collect_removes_its_corpus_temp_files_of_dead_processes_only(tmp_path, sleeper):
    out = tmp_path / "c.hdf5"
    dead = _waited_pid()
    leftovers = [tmp_path / f".c.hdf5.tmp-{dead}"]
    kept = [tmp_path / f".c.hdf5.tmp-{sleeper}",        # a live writer's
            tmp_path / f".other.hdf5.tmp-{dead}",        # another corpus's
            tmp_path / "c.hdf5.tmp-1",                   # not hidden: not ours
            tmp_path / ".c.hdf5.tmp-abc",                # no pid
            tmp_path / ".c.hdf5.lock.tmp"]
    for path in leftovers + kept:
        path.write_bytes(b"half a corpus")
    assert remove_leftover_temp_files(out) == leftovers
    assert all(p.exists() for p in kept) and not any(p.exists() for p in leftovers)
    assert remove_leftover_temp_files(tmp_path / "absent" / "c.hdf5") == []


def test_collect_run_starts_by_removing_leftovers(tmp_path, capfd):
    out = tmp_path / "c.hdf5"
    leftover = tmp_path / f".c.hdf5.tmp-{_waited_pid()}"
    leftover.write_bytes(b"\x89HDF\r\n half a commit")
    summary = collect(CollectConfig(robot="Sawyer", demos=1, out=str(out), workers=1, tasks=("Reach",), valid_every=2))
    assert summary["demos"] == 1 and len(read_corpus(out)) == 1
    assert not leftover.exists()
    assert f"removed 1 temporary file(s) of killed commits: {leftover.name}" in capfd.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.hdf5"]


# ------------------------------------------------------------------------------------------- suites
LEFTOVERS = [".suite.json.k2j3h4l_.tmp", "collect-1a2b/.Sawyer.hdf5.tmp-4242", "collect-1a2b/.corpora.json.tmp",
             "train-skills-3c4d/.Sawyer.pt.a1b2c3d4", "train-skills-3c4d/run/.checkpoint.pt.zz_9x8y7",
             "transfer-5e6f/cells/.policy.zip.tmp", "transfer-5e6f/.curve.q1w2e3r4.png", "figures/.strip.tmp.png",
             "transfer-5e6f/.policy.zip.abcdefgh",
             "transfer-5e6f/.policy.zip.k2j3h4l_.tmp.zip"]  # the last: skill_envs.common.atomic_path(suffix=".tmp.zip")
KEPT = ["suite.json", "run.log", ".gitignore", ".suite.lock", ".notes", "collect-1a2b/Sawyer.hdf5",
        "collect-1a2b/.Sawyer.hdf5", "train-skills-3c4d/.Sawyer.pt", "train-skills-3c4d/.Sawyer.pt.tooLONGrandom",
        "train-skills-3c4d/.Sawyer.txt.a1b2c3d4", "figures/strip.tmp.png", "transfer-5e6f/.tmp"]


def _tree(root: Path, names) -> None:
    for name in names:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("x")


def test_suite_leftover_patterns(tmp_path):
    _tree(tmp_path, LEFTOVERS + KEPT)
    (tmp_path / "link").mkdir()
    (tmp_path / "link" / ".target.json.tmp").symlink_to(tmp_path / "suite.json")  # a link is not removed
    removed = locks.remove_leftover_temp_files(tmp_path)
    assert sorted(str(p.relative_to(tmp_path)) for p in removed) == sorted(LEFTOVERS)
    assert all((tmp_path / name).exists() for name in KEPT)
    assert (tmp_path / "link" / ".target.json.tmp").is_symlink()


def test_run_removes_leftovers_holding_the_folder_lock(tmp_path, monkeypatch, capsys):
    out = tmp_path / "suite"
    _tree(out, LEFTOVERS + KEPT)
    seen = {}

    def fake_run(suite, out_dir, pool, command, only, leaderboard):
        seen["lock"] = (out_dir / locks.RUN_LOCK).read_text()
        seen["left"] = [name for name in LEFTOVERS if (out_dir / name).exists()]
        return 0

    monkeypatch.setattr(run_command, "_run_locked", fake_run)
    assert cli.main(["run", "--suite", "smoke", "--out", str(out)]) == 0
    assert seen["left"] == [] and seen["lock"].startswith(f"pid {os.getpid()} on ")
    assert f"removed {len(LEFTOVERS)} temporary file(s) of killed runs' writes in {out}" in capsys.readouterr().err
    assert all((out / name).exists() for name in KEPT if name != ".suite.lock")
    assert not (out / locks.RUN_LOCK).exists()  # released and removed


def test_a_second_run_on_a_locked_folder_fails_at_once_and_removes_nothing(tmp_path, capsys):
    out = tmp_path / "suite"
    _tree(out, LEFTOVERS)
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys
            from pathlib import Path
            from benchmarks.harness.locks import run_lock
            with run_lock(Path({str(out)!r})):
                print("locked", flush=True)
                sys.stdin.readline()
        """)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[3],
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(SystemExit) as info:
            cli.main(["run", "--suite", "smoke", "--out", str(out)])
        err = capsys.readouterr().err
        assert info.value.code == 2 and len(err.splitlines()) == 1
        assert f"{out} is in use by another suite run (pid {holder.pid} on " in err and "another --out" in err
        assert all((out / name).exists() for name in LEFTOVERS)  # the live run's files are left alone
    finally:
        holder.communicate("\n", timeout=60)
    assert holder.returncode == 0
