"""SkillModel.load reads files with weights_only=True and turns malformed files into SkillModelError."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig, SkillModelError
from skill_envs.skills.model import ROBOTS, shipped_model_path


class _WritesMarker:
    """Unpickling this object would call os.system / Path.touch: a code-execution payload."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _model_file(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    model = SkillModel(SkillModelConfig(robot="Sawyer"), Normaliser(np.full(8, -2.0), np.full(8, 2.0), np.full(8, 0.01)),
                       ActionMapping())
    return model.save(tmp_path / "good.pt")


def _rewrite(tmp_path: Path, name: str, edit) -> Path:
    blob = torch.load(_model_file(tmp_path), weights_only=True)
    edit(blob)
    torch.save(blob, tmp_path / name)
    return tmp_path / name


@pytest.mark.parametrize("robot", ROBOTS)
def test_shipped_models_load_weights_only(robot):
    model = SkillModel.load(shipped_model_path(robot), robot)
    assert model.robot == robot
    assert model.provenance["commit"] and isinstance(model.provenance["history"], list)


def test_a_pickle_that_runs_code_is_refused_and_never_executed(tmp_path):
    marker = tmp_path / "pwned"
    payload = {"format": "skill_envs.skill_model", "version": 1, "config": {"robot": "Sawyer"},
               "evil": _WritesMarker(marker)}
    # Both the torch zip format and a raw pickle stream.
    torch.save(payload, tmp_path / "evil.pt")
    (tmp_path / "evil_raw.pt").write_bytes(pickle.dumps(payload))
    with pytest.raises(SkillModelError, match=r"evil.pt holds Python objects a weights-only load refuses "
                                              r"\(.*GLOBAL posix.system.*\), so it was not unpickled"):
        SkillModel.load(tmp_path / "evil.pt")
    assert not marker.exists(), "loading evil.pt executed code"
    with pytest.raises(SkillModelError, match=r"evil_raw.pt holds Python objects a weights-only load refuses"):
        SkillModel.load(tmp_path / "evil_raw.pt")
    assert not marker.exists(), "loading evil_raw.pt executed code"
    # The payload is live: an unrestricted unpickle does run it (so the assertions above mean something).
    pickle.loads((tmp_path / "evil_raw.pt").read_bytes())
    assert marker.exists()


def test_a_wrong_tensor_shape_names_the_network(tmp_path):
    def edit(blob):
        key = next(iter(blob["policy"]))
        blob["policy"][key] = torch.zeros(3, 3, dtype=torch.float16)

    with pytest.raises(SkillModelError, match=r"bad.pt: the policy weights do not fit the architecture.*size mismatch"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", edit))


def test_a_missing_weight_key_names_it(tmp_path):
    def edit(blob):
        blob["encoder"].pop(next(iter(blob["encoder"])))

    with pytest.raises(SkillModelError, match=r"the encoder weights do not fit.*Missing key"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", edit))


def test_a_missing_entry_names_it(tmp_path):
    with pytest.raises(SkillModelError, match=r"lacks the entries \['policy'\]"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", lambda blob: blob.pop("policy")))


def test_an_unknown_config_field_names_it(tmp_path):
    def edit(blob):
        blob["config"]["wings"] = 2

    with pytest.raises(SkillModelError, match=r"'config' has unknown fields \['wings'\].*SkillModelConfig takes \['robot', "):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", edit))


def test_an_unknown_mapping_field_names_it(tmp_path):
    def edit(blob):
        blob["mapping"]["gain"] = 1.0

    with pytest.raises(SkillModelError, match=r"'mapping' has unknown fields \['gain'\].*ActionMapping takes \['joint_gain'"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", edit))


def test_a_normaliser_of_the_wrong_width_names_it(tmp_path):
    def edit(blob):
        blob["normaliser"]["state_min"] = [0.0] * 5

    with pytest.raises(SkillModelError, match=r"bad.pt: normaliser.state_min has shape \(5,\), expected \(8,\)"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", edit))


def test_a_config_without_its_robot_names_the_field(tmp_path):
    with pytest.raises(SkillModelError, match=r"'config' lacks the required fields \['robot'\]; SkillModelConfig takes"):
        SkillModel.load(_rewrite(tmp_path, "bad.pt", lambda blob: blob["config"].pop("robot")))
