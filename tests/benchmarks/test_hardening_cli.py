"""skill-bench errors: one line on stderr, exit status 2, never a traceback; bad options are refused before any
worker starts or any file or folder is written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks import cli
from skill_envs.data import Trajectory, write_corpus


def fails(argv, capsys, *expected, command=None):
    """``skill-bench argv`` exits with status 2 and one stderr line containing every ``expected`` string."""
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    err = captured.err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"skill-bench {command or argv[0]}: error: "), err
    assert "Traceback" not in err + captured.out
    for text in expected:
        assert text in lines[0], f"{text!r} not in {lines[0]!r}"
    return lines[0]


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def places(tmp_path):
    """A plain file, a folder, and a folder nobody may write into (as root: /sys, which refuses even root)."""
    (tmp_path / "a_file").write_text("not a folder\n")
    (tmp_path / "a_folder").mkdir()
    if os.geteuid() == 0:
        if not os.path.isdir("/sys"):
            pytest.skip("running as root without /sys: no folder refuses writes")
        locked = Path("/sys/skill_envs_hardening_test")
    else:
        locked_parent = tmp_path / "locked"
        locked_parent.mkdir()
        locked_parent.chmod(0o500)
        locked = locked_parent / "inside"
    yield {"file": tmp_path / "a_file", "folder": tmp_path / "a_folder", "locked": locked, "root": tmp_path}
    if os.geteuid() != 0:
        (tmp_path / "locked").chmod(0o700)


def sawyer_corpus(path: Path) -> Path:
    traj = Trajectory(np.zeros((4, 8)), task="Push", robot="Sawyer", source="skill_envs")
    return write_corpus(path, [traj], robot="Sawyer", env_args={}, label_names=["reach"])


# ------------------------------------------------------------------------------------------ collect
COLLECT_BAD = [
    (["--action-noise", "nan"], "--action-noise nan: expected a finite number >= 0"),
    (["--action-noise", "inf"], "--action-noise inf: expected a finite number >= 0"),
    (["--action-noise", "-0.1"], "--action-noise -0.1: expected a finite number >= 0"),
    (["--demos", "0"], "--demos 0: expected an integer >= 1"),
    (["--demos", "-5"], "--demos -5: expected an integer >= 1"),
    (["--chunk", "0"], "--chunk 0: expected an integer >= 1"),
    (["--workers", "-1"], "--workers -1: expected an integer >= 0 (0: one per core)"),
    (["--seed", "-1"], "--seed -1: expected an integer >= 0"),
    (["--robot", "sawyer"], "unknown robot 'sawyer'; expected one of ['BaxterLeft', 'BaxterRight', 'Sawyer']"),
    (["--robot", "Atlas"], "unknown robot 'Atlas'"),
]


@pytest.mark.parametrize("extra, expected", COLLECT_BAD, ids=[" ".join(c[0]) for c in COLLECT_BAD])
def test_collect_bad_values_are_refused_before_anything_starts(tmp_path, capsys, monkeypatch, extra, expected):
    import benchmarks.commands.collect as collect

    def no_workers(*args, **kwargs):
        raise AssertionError("a worker pool was started")

    monkeypatch.setattr(collect.multiprocessing, "get_context", no_workers)
    out = tmp_path / "corpus" / "c.hdf5"
    argv = ["collect", "--robot", "Sawyer", "--demos", "2", "--tasks", "Reach", "--out", str(out), *extra]
    fails(argv, capsys, expected)
    assert listing(tmp_path) == []  # no folder, corpus or lock file


def test_collect_out_paths_that_cannot_be_written(places, capsys):
    before = listing(places["root"])
    base = ["collect", "--robot", "Sawyer", "--demos", "2", "--tasks", "Reach", "--out"]
    fails(base + [str(places["folder"])], capsys, f"--out {places['folder']} is a folder; expected a file path, "
                                                  f"e.g. {places['folder'] / 'sawyer.hdf5'}")
    fails(base + [str(places["file"] / "c.hdf5")], capsys, f"lies under {places['file']}, which is a file")
    fails(base + [str(places["file"] / "deeper" / "c.hdf5")], capsys, f"lies under {places['file']}, which is a file")
    fails(base + [str(places["locked"] / "c.hdf5")], capsys, f"the folder {places['locked'].parent} is not writable")
    assert listing(places["root"]) == before
    assert places["file"].read_text() == "not a folder\n"


def test_collect_onto_a_file_that_is_not_a_corpus_leaves_it_intact(tmp_path, capsys):
    out = tmp_path / "notes.hdf5"
    out.write_text("my notes, not a corpus\n")
    fails(["collect", "--robot", "Sawyer", "--demos", "2", "--tasks", "Reach", "--workers", "1", "--out", str(out)],
          capsys, f"corpus file {out} is not a readable HDF5 file")
    assert out.read_text() == "my notes, not a corpus\n"
    assert listing(tmp_path) == ["notes.hdf5"]  # the lock file is gone too


# ------------------------------------------------------------------------------------- train-skills
TRAIN_BAD = [
    (["--batch-size", "0"], "--batch-size 0: expected an integer >= 1"),
    (["--batch-size", "-3"], "--batch-size -3: expected an integer >= 1"),
    (["--z-dim", "0"], "--z-dim 0: expected an integer >= 1"),
    (["--hidden", "-1"], "--hidden -1: expected an integer >= 1"),
    (["--skill-length", "0"], "--skill-length 0: expected an integer >= 1"),
    (["--threads", "0"], "--threads 0: expected an integer >= 1"),
    (["--checkpoint-every", "0"], "--checkpoint-every 0: expected an integer >= 1"),
    (["--seed", "-1"], "--seed -1: expected an integer >= 0"),
    (["--pretrain-iterations", "-1"], "--pretrain-iterations -1: expected an integer >= 0"),
    (["--lr", "0"], "--lr 0.0: expected a learning rate > 0"),
    (["--lr", "nan"], "--lr nan: expected a finite number"),
    (["--joint-lr=-1e-4"], "--joint-lr -0.0001: expected a learning rate > 0"),
    (["--kl-weight", "-1"], "--kl-weight -1.0: expected a number >= 0"),
    (["--kl-weight", "inf"], "--kl-weight inf: expected a finite number"),
    (["--epsilon-start", "1.5"], "--epsilon-start 1.5: expected a number in [0, 1]"),
    (["--baseline-beta", "-0.1"], "--baseline-beta -0.1: expected a number in [0, 1]"),
    (["--corrective-noise", "-0.5"], "--corrective-noise -0.5: expected a number >= 0"),
    (["--min-skill-length", "20"], "--min-skill-length 20 > --max-skill-length 16: expected min <= max"),
    (["--policy-type", "transformer"], "--policy-type 'transformer': expected one of ['lstm', 'reference']"),
]


@pytest.mark.parametrize("extra, expected", TRAIN_BAD, ids=[" ".join(c[0]) for c in TRAIN_BAD])
def test_train_skills_bad_values_are_refused_before_the_corpus_is_read(tmp_path, capsys, extra, expected):
    argv = ["train-skills", "--robot", "Sawyer", "--data", str(tmp_path / "absent.hdf5"),
            "--run-dir", str(tmp_path / "run"), *extra]
    fails(argv, capsys, expected)
    assert listing(tmp_path) == []


def test_train_skills_paths(places, capsys):
    corpus = sawyer_corpus(places["root"] / "sawyer.hdf5")
    run = str(places["root"] / "run")
    base = ["train-skills", "--robot", "Sawyer"]
    fails(base + ["--data", str(places["folder"]), "--run-dir", run], capsys,
          f"corpus file {places['folder']} is a folder; expected a robomimic-layout HDF5 file")
    fails(base + ["--data", str(places["file"]), "--run-dir", run], capsys,
          f"corpus file {places['file']} is not a readable HDF5 file")
    fails(base + ["--data", str(places["root"] / "absent.hdf5"), "--run-dir", run], capsys, "does not exist")
    fails(["train-skills", "--robot", "BaxterLeft", "--data", str(corpus), "--run-dir", run], capsys,
          "holds robot 'Sawyer', not --robot 'BaxterLeft'")
    fails(["train-skills", "--robot", "Atlas", "--data", str(corpus), "--run-dir", run], capsys,
          "--robot 'Atlas': expected one of ['Sawyer', 'BaxterLeft', 'BaxterRight']")
    fails(base + ["--data", str(corpus), "--run-dir", str(places["file"])], capsys,
          f"--run-dir {places['file']} is a file; expected a folder")
    fails(base + ["--data", str(corpus), "--run-dir", run, "--out", str(places["folder"])], capsys,
          f"--out {places['folder']} is a folder; expected a file path, e.g. {places['folder'] / 'Sawyer.pt'}")
    fails(base + ["--data", str(corpus), "--run-dir", str(places["file"] / "run")], capsys, "which is a file")
    fails(base + ["--data", str(corpus), "--run-dir", str(places["locked"])], capsys,
          f"the folder {places['locked'].parent} is not writable")
    assert not (places["root"] / "run").exists()


# ----------------------------------------------------------------------------------------- evaluate
EVALUATE_BAD = [
    (["--seeds", "a,b"], "--seeds 'a,b': 'a' is not an integer >= 0; expected comma-separated seeds, e.g. 0,1,2"),
    (["--seeds", "0,x"], "'x' is not an integer >= 0"),
    (["--seeds", "-1"], "'-1' is not an integer >= 0"),
    (["--seeds", "1.5"], "'1.5' is not an integer >= 0"),
    (["--seeds", ","], "--seeds ',': no seeds"),
    (["--seeds", ""], "--seeds '': no seeds"),
    (["--seeds", "0,1,0"], "seed 0 is given twice"),
    (["--iterations", "0"], "--iterations 0: expected an integer >= 1"),
    (["--restarts", "0"], "--restarts 0: expected an integer >= 1"),
    (["--ablation-restarts", "-1"], "--ablation-restarts -1: expected an integer >= 1"),
    (["--imitation-skills", "0"], "--imitation-skills 0: expected an integer >= 1"),
    (["--max-trajectories", "0"], "--max-trajectories 0: expected an integer >= 1"),
    (["--threads", "0"], "--threads 0: expected an integer >= 1"),
    (["--learning-rate", "nan"], "--learning-rate nan: expected a finite number > 0"),
    (["--learning-rate", "-1"], "--learning-rate -1.0: expected a finite number > 0"),
    (["--kernel-std", "0"], "--kernel-std 0.0: expected a finite number > 0"),
    (["--pairs", ","], "--pairs ',': no pairs"),
    (["--pairs", "Sawyer-Sawyer"], "--pairs item 'Sawyer-Sawyer': expected Source-Target with two different robots"),
    (["--pairs", "sawyer-BaxterLeft"], "--pairs item 'sawyer-BaxterLeft'"),
    (["--methods", ","], "--methods ',': no methods"),
    (["--methods", "density,magic"], "unknown --methods ['magic']"),
]


@pytest.mark.parametrize("extra, expected", EVALUATE_BAD, ids=[" ".join(c[0]) or "empty" for c in EVALUATE_BAD])
def test_evaluate_bad_values_are_refused_before_anything_runs(tmp_path, capsys, extra, expected):
    argv = ["evaluate", "--out", str(tmp_path / "t1"), "--leaderboard", str(tmp_path / "lb.md"),
            "--data", f"Sawyer={tmp_path / 'absent.hdf5'}", *extra]
    fails(argv, capsys, expected)
    assert listing(tmp_path) == []


@pytest.mark.parametrize("extra, expected", [(["--threads", "0"], "--threads 0: expected an integer >= 1"),
                                             (["--iterations", "0"], "--iterations 0: expected an integer >= 1")])
def test_train_translator_bad_values_are_refused_before_anything_runs(tmp_path, capsys, extra, expected):
    argv = ["train-translator", "--source", "BaxterRight", "--target", "BaxterLeft", "--out",
            str(tmp_path / "t.pt"), "--data", f"BaxterRight={tmp_path / 'absent.hdf5'}", *extra]
    line = fails(argv, capsys, expected)
    assert "internal error" not in line and listing(tmp_path) == []


def test_evaluate_paths(places, capsys):
    before = listing(places["root"])
    fails(["evaluate", "--out", str(places["file"])], capsys, f"--out {places['file']} is a file; expected a folder")
    fails(["evaluate", "--out", str(places["file"] / "t1")], capsys, "which is a file, not a folder")
    fails(["evaluate", "--out", str(places["locked"])], capsys, f"the folder {places['locked'].parent} is not writable")
    fails(["evaluate", "--out", str(places["root"] / "t1"), "--leaderboard", str(places["folder"])], capsys,
          f"--leaderboard {places['folder']} is a folder; expected a file path, e.g. "
          f"{places['folder'] / 'leaderboard.md'}")
    assert listing(places["root"]) == before


# ---------------------------------------------------------------------------------------------- run
RUN_BAD = [
    (["--only", "bogus"], "--only bogus: not a stage of suite 'smoke'; its stages, in order: ['collect',"),
    (["--only", "collect", "tabel1"], "--only tabel1: not a stage of suite 'smoke'"),
    (["--only", "Collect"], "--only Collect: not a stage"),
    (["--workers", "-1"], "--workers -1 must be >= 0"),
]


@pytest.mark.parametrize("extra, expected", RUN_BAD, ids=[" ".join(c[0]) for c in RUN_BAD])
def test_run_bad_values_leave_no_run_folder(tmp_path, capsys, extra, expected):
    fails(["run", "--suite", "smoke", "--out", str(tmp_path / "suite"), *extra], capsys, expected)
    assert listing(tmp_path) == []  # no stub run folder, suite.json or run.log


def test_run_paths(places, capsys):
    before = listing(places["root"])
    fails(["run", "--suite", "smoke", "--out", str(places["file"])], capsys,
          f"--out {places['file']} is a file; expected a folder")
    fails(["run", "--suite", "smoke", "--out", str(places["file"] / "x")], capsys, "which is a file, not a folder")
    fails(["run", "--suite", "smoke", "--out", str(places["root"] / "s"), "--leaderboard", str(places["folder"])],
          capsys, f"--leaderboard {places['folder']} is a folder")
    fails(["run", "--suite", "smoke", "--out", str(places["locked"])], capsys,
          f"--out {places['locked']}: the folder {places['locked'].parent} is not writable")
    assert listing(places["root"]) == before


def test_python_dash_m_cli_refuses_the_same_way(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["run", "--suite", "smoke", "--out", str(tmp_path / "s"), "--only", "bogus"])
    assert info.value.code == 2 and "--only bogus: not a stage" in capsys.readouterr().err
    assert listing(tmp_path) == []


# ------------------------------------------------------------------------------ how main reports errors
def _collect_raising(monkeypatch, error):
    import benchmarks.commands.collect as collect

    def raise_it(config):
        raise error

    monkeypatch.setattr(collect, "collect", raise_it)
    return ["collect", "--robot", "Sawyer", "--demos", "1", "--out", "unused.hdf5"]


@pytest.mark.parametrize("error, expected", [
    (RuntimeError("boom"), "internal error, RuntimeError: boom (set SKILL_BENCH_TRACEBACK=1 for the traceback)"),
    (KeyError("demo_3"), "internal error, KeyError: 'demo_3'"),
    (ZeroDivisionError("division by zero"), "internal error, ZeroDivisionError: division by zero"),
    (ValueError("first line\nsecond line\n\tthird"), "first line second line third"),
    (PermissionError(13, "Permission denied", "/x/y.hdf5"), "Permission denied: /x/y.hdf5"),
    (IsADirectoryError(21, "Is a directory", "/x"), "Is a directory: /x"),
    (OSError(28, "No space left on device"), "[Errno 28] No space left on device"),
    (FileNotFoundError("gone"), "gone"),
], ids=["runtime", "key", "zero_division", "multi_line", "permission", "is_a_directory", "no_space", "not_found"])
def test_main_reports_every_error_in_one_line_with_status_2(monkeypatch, capsys, error, expected):
    monkeypatch.delenv(cli.TRACEBACK_ENV, raising=False)
    fails(_collect_raising(monkeypatch, error), capsys, expected)


def test_main_traceback_on_request(monkeypatch):
    monkeypatch.setenv(cli.TRACEBACK_ENV, "1")
    with pytest.raises(RuntimeError, match="boom"):
        cli.main(_collect_raising(monkeypatch, RuntimeError("boom")))


def test_main_interrupted(monkeypatch, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(_collect_raising(monkeypatch, KeyboardInterrupt()))
    assert info.value.code == 130 and capsys.readouterr().err == "skill-bench collect: interrupted\n"


@pytest.mark.parametrize("argv, expected", [
    (["collect", "--demos", "many"], "skill-bench collect: error: argument --demos: invalid int value: 'many'"),
    (["nope"], "skill-bench: error: argument COMMAND: invalid choice: 'nope'"),
    (["evaluate", "--table", "2"], "skill-bench evaluate: error: argument --table: invalid choice: 2"),
    (["train-skills", "--robot", "Sawyer", "--data", "x.hdf5", "--lr"], "argument --lr: expected one argument"),
    (["train-skills", "--robot", "Sawyer"], "the following arguments are required: --data"),
])
def test_argparse_errors_are_one_line_too(argv, expected, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert expected in err and err.rstrip().endswith("--help)")


def test_the_console_script_prints_exactly_one_line(tmp_path):
    """End to end, in a fresh process: no third-party import notice or usage dump before the error line."""
    for argv, expected in (
        (["collect", "--action-noise", "nan", "--out", str(tmp_path / "c.hdf5")], "--action-noise nan"),
        (["train-skills", "--robot", "Sawyer"], "the following arguments are required: --data"),
        (["run", "--suite", "smoke", "--only", "bogus", "--out", str(tmp_path / "s")], "--only bogus"),
    ):
        done = subprocess.run([sys.executable, "-m", "benchmarks.cli", *argv], capture_output=True, text=True,
                              timeout=300, cwd=Path(__file__).resolve().parents[2])
        assert done.returncode == 2, done.stderr
        assert len(done.stderr.splitlines()) == 1 and expected in done.stderr, done.stderr
    assert listing(tmp_path) == []
