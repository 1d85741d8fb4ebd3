"""TVI training: it learns, it is seeded, and a killed run resumes to the same model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from agents.tvi.data import SEGMENT_LENGTHS, fit_normaliser, prepare, segment_batch
from agents.tvi.train import TVIConfig, corrective_inputs, sample_boundaries, train
from skill_envs.data import Trajectory, write_corpus
from skill_envs.skills import SkillModel


def _synthetic_corpus(path, n=12, steps=60, seed=0):
    """Piecewise-linear joint motions: 4 skills of 15 steps, each a constant velocity from a small set."""
    rng = np.random.default_rng(seed)
    velocities = rng.normal(0, 0.02, (5, 8))
    trajs = []
    for i in range(n):
        choice = rng.integers(5, size=steps // 15)
        deltas = np.repeat(velocities[choice], 15, axis=0) + rng.normal(0, 1e-4, (steps, 8))
        states = np.vstack([np.zeros(8), np.cumsum(deltas, axis=0)])
        trajs.append(Trajectory(states, task="synthetic", robot="Sawyer", source="skill_envs",
                                labels=np.repeat(choice, 15).tolist() + [choice[-1]]))
    write_corpus(path, trajs, robot="Sawyer", env_args={})
    return trajs


def _config(tmp_path, **overrides):
    base = dict(corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / "m.pt"), run_dir=str(tmp_path / "run"),
                pretrain_iterations=30, joint_iterations=10, checkpoint_every=10, lr=3e-3, joint_lr=3e-3,
                batch_size=8, valid_every=20)
    base.update(overrides)
    return TVIConfig(**base)


def test_segment_batches_have_the_paper_lengths():
    trajs = [Trajectory(np.cumsum(np.ones((40, 8)), 0), task="t", robot="Sawyer", source="skill_envs")]
    data = prepare(trajs, fit_normaliser(trajs))
    states, actions, prev, mask = segment_batch(data, 64, np.random.default_rng(0))
    lengths = mask.sum(1).numpy()
    assert set(lengths.astype(int)) <= set(SEGMENT_LENGTHS)
    assert torch.equal(prev[:, 1:], actions[:, :-1]) and not prev[:, 0].any()


def test_sampled_boundaries_respect_forced_lengths():
    cfg = TVIConfig(corpus="", out="")
    probs = np.full((4, 100), 0.9)
    b, free = sample_boundaries(probs, np.array([100, 100, 50, 13]), cfg, 0.3, np.random.default_rng(0))
    for row, length in enumerate((100, 100, 50, 13)):
        starts = np.flatnonzero(b[row])
        assert starts[0] == 0 and not b[row, length:].any()
        gaps = np.diff(np.append(starts, length))
        assert gaps[:-1].min() >= cfg.min_skill_length and gaps.max() <= cfg.max_skill_length
    assert not free[:, : cfg.min_skill_length].any()


def test_training_lowers_the_nll_and_writes_a_loadable_model(tmp_path):
    _synthetic_corpus(tmp_path / "c.hdf5")
    path = train(_config(tmp_path, pretrain_iterations=150, joint_iterations=20), progress=False)
    model = SkillModel.load(path, robot="Sawyer")
    history = model.provenance["history"]
    first, last = history[0]["valid_segment_nll"], history[-1]["valid_segment_nll"]
    assert last < first - 1.0, history
    z, starts = model.encode(np.cumsum(np.full((40, 8), 0.01), 0))
    assert z.shape == (39, 16) and starts[0] == 0
    assert model.config.z_bound >= 1.0


def test_training_is_seeded_and_resumes_to_the_same_model(tmp_path):
    _synthetic_corpus(tmp_path / "c.hdf5")
    whole = train(_config(tmp_path, run_dir=str(tmp_path / "a"), out=str(tmp_path / "a.pt")), progress=False)
    # a "killed" run: stop after 20 of 40 iterations, then resume with the full config
    short = _config(tmp_path, run_dir=str(tmp_path / "b"), out=str(tmp_path / "b.pt"))
    train(dataclasses.replace(short, pretrain_iterations=20, joint_iterations=0), progress=False)
    checkpoint = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)
    checkpoint["config"] = dataclasses.asdict(short)  # the half-done run of the full config
    torch.save(checkpoint, tmp_path / "b" / "checkpoint.pt")
    resumed = train(short, progress=False)
    a, b = torch.load(whole, weights_only=False), torch.load(resumed, weights_only=False)
    for key in ("encoder", "policy", "segmenter"):
        for name, tensor in a[key].items():
            assert torch.equal(tensor, b[key][name]), (key, name)


def test_a_checkpoint_of_another_config_is_refused(tmp_path):
    _synthetic_corpus(tmp_path / "c.hdf5")
    train(_config(tmp_path, pretrain_iterations=10, joint_iterations=0), progress=False)
    with pytest.raises(ValueError, match="different config.*kl_weight"):
        train(_config(tmp_path, pretrain_iterations=10, joint_iterations=0, kl_weight=0.5), progress=False)


def test_corrective_inputs_steer_back_to_the_demo():
    gen = torch.Generator().manual_seed(0)
    scale = torch.rand(8, generator=gen) + 0.1
    actions = torch.randn(3, 17, 8, generator=gen)
    path = torch.cumsum(actions * scale, dim=1)  # a demo: s_{t+1} = s_t + a_t * scale
    states, actions = path[:, :-1], actions[:, 1:]
    prev = torch.cat([torch.zeros(3, 1, 8), actions[:, :-1]], dim=1)
    moved, target, moved_prev = corrective_inputs(states, actions, prev, 0.5, scale, gen)
    assert not torch.allclose(moved, states)  # off the demo ...
    torch.testing.assert_close(moved + target * scale, path[:, 1:])  # ... and the target reaches s_{t+1}
    torch.testing.assert_close(moved_prev[:, 1:] * scale, moved[:, 1:] - moved[:, :-1])  # what it last did
    torch.testing.assert_close(moved_prev[:, 0], prev[:, 0])
