"""The label-oracle diagnostic translator on tiny labelled corpora (encoded with the shipped skill models)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from benchmarks.experiments.label_oracle import LabelOracleTranslator
from benchmarks.experiments.translation_metrics import label_accuracy
from skill_envs.translators import load_translator, make_translator

PAIR = ("BaxterRight", "Sawyer")


@pytest.fixture
def corpora(tmp_path, monkeypatch, tiny_robot):
    monkeypatch.chdir(tmp_path)  # the skill-space cache lands under tmp_path/runs
    for seed, robot in enumerate(PAIR):
        tiny_robot(tmp_path, robot, seed, demos=5, steps=(30, 40))
    return tmp_path


def test_corrects_labels_and_returns_target_skills(corpora):
    oracle = make_translator("label-oracle", source_robot=PAIR[0], target_robot=PAIR[1], z_dim=16,
                             base="identity", corpus_dir=str(corpora))
    assert isinstance(oracle, LabelOracleTranslator)
    z_s, l_s = oracle.source_skills.numpy(), oracle.source_labels.numpy()
    z_t, l_t = oracle.target_skills.numpy(), oracle.target_labels.numpy()
    out = oracle.translate(z_s)
    # every output is a real target skill ...
    assert torch.cdist(torch.as_tensor(out), torch.as_tensor(z_t)).min(1).values.max() == 0.0
    # ... of the source skill's own label, wherever the target has that label: label accuracy 1
    known = np.isin(l_s, l_t)
    assert known.any()
    assert label_accuracy(out[known], l_s[known], z_t, l_t) == 1.0
    # and it is the target skill of that label nearest to the base (identity) translation
    i = int(np.flatnonzero(known)[0])
    same = l_t == l_s[i]
    nearest = z_t[same][np.argmin(np.linalg.norm(z_t[same] - z_s[i], axis=1))]
    np.testing.assert_array_equal(out[i], nearest)
    # a policy's z is not a corpus skill: it takes its nearest source skill's label
    shifted = z_s[i] + 1e-4
    assert l_t[np.argmin(np.linalg.norm(z_t - oracle.translate(shifted[None])[0], axis=1))] == l_s[i]


def test_saves_loads_and_says_what_is_missing(corpora, tmp_path):
    oracle = LabelOracleTranslator(*PAIR, 16, base="identity", corpus_dir=str(corpora))
    path = oracle.save(tmp_path / "oracle.pt")
    again = load_translator(path, source_robot=PAIR[0], target_robot=PAIR[1])
    z = np.random.default_rng(0).normal(size=(7, 16)).astype(np.float32)
    np.testing.assert_array_equal(again.translate(z), oracle.translate(z))
    with pytest.raises(FileNotFoundError, match=r"empty/Sawyer\.hdf5.*skill-bench collect"):
        LabelOracleTranslator("Sawyer", "BaxterRight", 16, base="identity", corpus_dir=str(tmp_path / "empty"))
