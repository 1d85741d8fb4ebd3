"""``skill-bench train-prior``: bad options fail in one line (exit 2) before anything is written."""

from __future__ import annotations

import pytest

from benchmarks import cli


@pytest.mark.parametrize("argv, expected", [
    (["--iterations", "0"], "iterations=0"),
    (["--lr", "nan"], "lr=nan"),
    (["--robot", "Sawyr"], "invalid choice: 'Sawyr'"),
    (["--corpus", "{tmp}/none.hdf5"], "skill-bench collect --robot Sawyer"),
    (["--model", "{tmp}/none.pt", "--corpus", "{tmp}/none.hdf5"], "does not exist"),
])
def test_bad_options_fail_in_one_line_and_write_nothing(argv, expected, tmp_path, capsys):
    out = tmp_path / "prior.pt"
    with pytest.raises(SystemExit) as info:
        cli.main(["train-prior", *[a.format(tmp=tmp_path) for a in argv], "--out", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err and expected in err, err
    assert not out.exists()
