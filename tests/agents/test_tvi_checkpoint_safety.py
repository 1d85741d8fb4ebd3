"""A TVI run folder's checkpoint is read weights-only: a crafted one cannot run code on resume."""

from __future__ import annotations

import os

import pytest
import torch

from agents.tvi.train import TVIConfig, train


class _WritesMarker:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_is_refused_without_running_it(tmp_path):
    from test_tvi import _synthetic_corpus

    _synthetic_corpus(tmp_path / "c.hdf5")
    cfg = TVIConfig(corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / "m.pt"), run_dir=str(tmp_path / "run"),
                    pretrain_iterations=10, joint_iterations=0, batch_size=8)
    (tmp_path / "run").mkdir()
    marker = tmp_path / "pwned"
    torch.save({"config": {}, "state": _WritesMarker(marker)}, tmp_path / "run" / "checkpoint.pt")
    with pytest.raises(ValueError, match=r"checkpoint.pt is not a readable TVI checkpoint \(UnpicklingError: "
                                         r"Weights only load failed.*delete the checkpoint"):
        train(cfg, progress=False)
    assert not marker.exists()
    assert not (tmp_path / "m.pt").exists()
