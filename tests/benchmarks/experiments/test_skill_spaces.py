"""Skill spaces of a corpus: batched encoding equals one-by-one encoding, labels, the npz cache."""

from __future__ import annotations

import numpy as np
import torch

from benchmarks.experiments.skill_spaces import encode_corpus, load_skill_space, start_states
from skill_envs.data import Trajectory, read_corpus, write_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.robots import get_robot_spec
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.skills.networks import VariationalSegmenter


def make_model(robot="Sawyer", seed=0) -> SkillModel:
    torch.manual_seed(seed)
    normaliser = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.full(8, 0.01))
    return SkillModel(SkillModelConfig(robot=robot), normaliser, ActionMapping(), segmenter=VariationalSegmenter(8))


def make_corpus(path, robot="Sawyer", n=6, seed=0):
    """A tiny labelled corpus of smooth random joint paths around the robot's home pose."""
    rng = np.random.default_rng(seed)
    home = np.append(get_robot_spec(robot).home, 1.0)
    demos = []
    for i in range(n):
        steps = int(rng.integers(30, 50))
        states = home + np.cumsum(rng.normal(0, 0.01, (steps, 8)), axis=0)
        states[:, 7] = np.clip(states[:, 7], 0, 1)
        labels = np.repeat(np.arange(0, 4), int(np.ceil(steps / 4)))[:steps]
        demos.append(Trajectory(states, task="Reach", robot=robot, source="skill_envs", labels=labels))
    names = [f"demo_{i}" for i in range(n)]
    return write_corpus(path, demos, robot=robot, env_args={"env_name": f"SkillEnvs/Reach-{robot}-v0"},
                        label_names=SKILL_LABELS, masks={"train": names[:-1], "valid": names[-1:]})


def test_batched_encoding_matches_one_by_one(tmp_path):
    model = make_model()
    trajectories = read_corpus(make_corpus(tmp_path / "c.hdf5")).trajectories
    space = encode_corpus(model, trajectories)
    assert len(space) == len(trajectories) and space.n_skills == sum(len(z) for z in space.z)
    for traj, z, starts, ends, labels in zip(trajectories, space.z, space.starts, space.ends, space.labels):
        per_step, expected = model.encode(traj.skill_states)
        np.testing.assert_array_equal(starts, expected)
        np.testing.assert_allclose(z, per_step[expected], atol=1e-5)
        assert ends[-1] == len(traj) - 1 and np.all(ends[:-1] == starts[1:])
        for label, a, b in zip(labels, starts, ends):
            assert label == np.bincount(traj.labels[a:b]).argmax()
    corpus = space.skill_corpus()
    assert corpus.robot == "Sawyer" and corpus.skills().shape == (space.n_skills, 16)
    assert corpus.label_names == tuple(SKILL_LABELS) and space.skill_corpus(with_labels=False).labels is None


def test_cache_is_keyed_by_model_and_corpus(tmp_path):
    corpus = make_corpus(tmp_path / "c.hdf5")
    model_a, model_b = make_model(seed=0).save(tmp_path / "a.pt"), make_model(seed=1).save(tmp_path / "b.pt")
    cache = tmp_path / "cache"
    first = load_skill_space(corpus, "Sawyer", model_a, cache_dir=cache)
    again = load_skill_space(corpus, "Sawyer", model_a, cache_dir=cache)
    assert not first.cached and again.cached and len(list(cache.glob("*.npz"))) == 1
    for z1, z2 in zip(first.z, again.z):
        np.testing.assert_array_equal(z1, z2)
    assert again.demos == first.demos and again.tasks == first.tasks
    other = load_skill_space(corpus, "Sawyer", model_b, cache_dir=cache)
    assert not other.cached and len(list(cache.glob("*.npz"))) == 2
    valid = load_skill_space(corpus, "Sawyer", model_a, split="valid", cache_dir=cache)
    assert len(valid) == 1 and not valid.cached
    make_corpus(tmp_path / "c.hdf5", n=4, seed=3)  # rewritten corpus: new size/mtime -> new key
    assert len(load_skill_space(corpus, "Sawyer", model_a, cache_dir=cache)) == 4


def test_start_states_are_the_corpus_states_where_skills_start(tmp_path):
    corpus = make_corpus(tmp_path / "c.hdf5")
    space = load_skill_space(corpus, "Sawyer", make_model().save(tmp_path / "m.pt"), cache_dir=None)
    picks = [(0, 0), (2, len(space.z[2]) - 1)]
    states = start_states(corpus, space, picks)
    trajectories = read_corpus(corpus).trajectories
    np.testing.assert_array_equal(states[0], trajectories[0].skill_states[0])
    np.testing.assert_array_equal(states[1], trajectories[2].skill_states[space.starts[2][-1]])
