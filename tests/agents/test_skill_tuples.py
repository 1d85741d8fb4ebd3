"""Skill tuples (REFERENCE.md): consecutive pairs with zero padding at both ends; labels ride along."""

from __future__ import annotations

import numpy as np
import pytest

from agents.translators.tuples import PAD_LABEL, SkillCorpus, segment_skills, skill_tuples


def test_skill_tuples_pairs_and_padding():
    a = np.arange(6, dtype=float).reshape(3, 2) + 1  # skills (1,2), (3,4), (5,6)
    b = np.array([[9.0, 9.0]])
    out = skill_tuples([a, np.zeros((0, 2)), b], labels=[np.array([0, 1, 2]), np.array([], int), np.array([4])])
    expected = np.array([[0, 0, 1, 2], [1, 2, 3, 4], [3, 4, 5, 6], [5, 6, 0, 0], [0, 0, 9, 9], [9, 9, 0, 0]], float)
    np.testing.assert_array_equal(out.tuples, expected)
    np.testing.assert_array_equal(out.pad[:, 0], [1, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(out.pad[:, 1], [0, 0, 0, 1, 0, 1])
    np.testing.assert_array_equal(out.trajectory, [0, 0, 0, 0, 2, 2])
    pad = PAD_LABEL
    np.testing.assert_array_equal(out.labels, [[pad, 0], [0, 1], [1, 2], [2, pad], [pad, 4], [4, pad]])
    assert out.z_dim == 2 and len(out) == 6
    assert skill_tuples([a]).labels is None


def test_skill_tuples_errors():
    with pytest.raises(ValueError, match="different skill dimensions"):
        skill_tuples([np.zeros((2, 3)), np.zeros((2, 4))])
    with pytest.raises(ValueError, match="labels"):
        skill_tuples([np.zeros((2, 3))], labels=[np.zeros(3, int)])
    with pytest.raises(ValueError, match="finite"):
        skill_tuples([np.full((2, 3), np.nan)])


def test_segment_skills_collapses_repeats_with_majority_labels():
    z = np.array([[1.0, 0], [1, 0], [1, 0], [2, 0], [2, 0], [1, 0]])
    labels = np.array([3, 3, 5, 1, 1, 2])
    skills, skill_labels = segment_skills(z, labels)
    np.testing.assert_array_equal(skills, [[1, 0], [2, 0], [1, 0]])
    np.testing.assert_array_equal(skill_labels, [3, 1, 2])


def test_corpus_without_labels_hides_labels():
    corpus = SkillCorpus("Sawyer", (np.zeros((2, 4)),), (np.array([0, 1]),))
    assert corpus.without_labels().labels is None
    assert corpus.tuples().labels is None and corpus.tuples(with_labels=True).labels is not None
    assert corpus.z_dim == 4 and corpus.skills().shape == (2, 4)
