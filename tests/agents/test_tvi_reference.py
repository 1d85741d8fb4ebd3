"""The reference recipe: a decoder of servo targets, trained on demos that store the env's actions."""

from __future__ import annotations

import json
import numpy as np
import pytest
import torch

from agents.tvi import reference as ref
from agents.tvi.train import TVIConfig, recipe_config, train
from skill_envs.data import Trajectory, write_corpus
from skill_envs.skills.model import SkillModel


def _corpus_with_actions(path, n=10, steps=45, seed=0):
    """Piecewise-constant joint commands; the states follow at half the commanded change (a servo gain of
    0.5), the gripper closes half-way through each demo."""
    rng = np.random.default_rng(seed)
    commands = rng.uniform(-0.6, 0.6, (4, 7))
    trajs = []
    for _ in range(n):
        choice = rng.integers(4, size=steps // 15)
        joints = np.repeat(commands[choice], 15, axis=0) + rng.normal(0, 0.01, (steps, 7))
        gripper = np.where(np.arange(steps) < steps // 2, -1.0, 1.0)[:, None]
        actions = np.hstack([joints, gripper])
        states = np.zeros((steps + 1, 8))
        states[0, :7] = rng.normal(0, 0.1, 7)
        states[0, 7] = 0.04
        for t in range(steps):
            states[t + 1, :7] = states[t, :7] + 0.5 * 0.1 * actions[t, :7]
            states[t + 1, 7] = max(0.0, states[t, 7] - 0.01) if gripper[t, 0] > 0 else 0.04
        trajs.append(Trajectory(states, actions=actions, task="synthetic", robot="Sawyer", source="skill_envs",
                                labels=[int(c) for c in np.repeat(choice, 15)] + [int(choice[-1])]))
    write_corpus(path, trajs, robot="Sawyer", env_args={})
    return trajs


def _config(tmp_path, **overrides) -> TVIConfig:
    config, _ = recipe_config("shipped", corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / "m.pt"),
                              run_dir=str(tmp_path / "run"), pretrain_iterations=60, checkpoint_every=10,
                              valid_every=20, batch_size=16, decoder_hidden=64, decoder_layers=2)
    for key, value in overrides.items():
        setattr(config, key, value)
    return config


def test_references_are_the_commanded_positions_relative_to_the_segment_start(tmp_path):
    trajs = _corpus_with_actions(tmp_path / "c.hdf5", n=3)
    from agents.tvi.data import fit_normaliser

    norm = fit_normaliser(trajs)
    data = ref.prepare_references(trajs, norm, env_action_scale=0.1)
    states, actions, start, reference, mask = ref.reference_batch(data, 8, np.random.default_rng(0))
    # undo the normalisation: start + reference is the commanded joint position of each step
    span = norm.span[:7]
    commanded = (start.numpy()[:, None, :7] + reference.numpy()[..., :7]) * span + norm.state_min[:7]
    raw = [t.skill_states[:-1, :7] + 0.1 * t.actions[:, :7] for t in trajs]
    for row in range(8):
        n = int(mask[row].sum())
        hit = [np.where(np.all(np.isclose(r, commanded[row, 0], atol=1e-6), axis=1))[0] for r in raw]
        k = next(i for i, h in enumerate(hit) if len(h))
        first = int(hit[k][0])
        np.testing.assert_allclose(commanded[row, :n], raw[k][first:first + n], atol=1e-5)
        np.testing.assert_array_equal(reference.numpy()[row, :n, 7], trajs[k].actions[first:first + n, 7])


def test_start_noise_keeps_the_demo_targets(tmp_path):
    trajs = _corpus_with_actions(tmp_path / "c.hdf5", n=3)
    from agents.tvi.data import fit_normaliser

    data = ref.prepare_references(trajs, fit_normaliser(trajs), env_action_scale=0.1)
    clean = ref.reference_batch(data, 8, np.random.default_rng(1))
    noisy = ref.reference_batch(data, 8, np.random.default_rng(1), start_noise=np.full(7, 0.05))
    mask = clean[4].numpy()[..., None]
    moved = noisy[2].numpy()[:, :7] - clean[2].numpy()[:, :7]
    assert np.abs(moved).max() > 0.01  # the decoder's start moved ...
    # ... and start + reference (the absolute target) did not
    np.testing.assert_allclose(((noisy[2].numpy()[:, None, :7] + noisy[3].numpy()[..., :7]) * mask[..., :1]),
                               ((clean[2].numpy()[:, None, :7] + clean[3].numpy()[..., :7]) * mask[..., :1]), atol=1e-6)


def test_training_lowers_the_error_and_writes_a_reference_model(tmp_path):
    _corpus_with_actions(tmp_path / "c.hdf5")
    path = train(_config(tmp_path, pretrain_iterations=200, lr=3e-3), progress=False)
    model = SkillModel.load(path, robot="Sawyer")
    assert model.config.policy_type == "reference" and model.decoder is not None and model.policy is None
    assert model.config.segmentation == "fixed"
    history = json.loads((tmp_path / "run" / "provenance.json").read_text())["history"]
    assert history[0]["iteration"] == 20 and history[-1]["iteration"] == 200
    assert history[-1]["valid_reference_squared_error"] < 0.7 * history[0]["valid_reference_squared_error"], history
    states = np.cumsum(np.full((40, 8), 0.01), 0)
    z, starts = model.encode(states)
    assert z.shape == (39, 16) and list(starts) == [0, 14, 28]
    joints, gripper = model.plan(states[:2], z[:2])
    assert joints.shape == (2, 16, 7) and gripper.shape == (2, 16)


def test_training_resumes_to_the_same_model(tmp_path, monkeypatch):
    _corpus_with_actions(tmp_path / "c.hdf5")
    whole = train(_config(tmp_path, run_dir=str(tmp_path / "a"), out=str(tmp_path / "a.pt")), progress=False)
    real, calls = ref.reference_loss, [0]

    def dies_at_25(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 25:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(ref, "reference_loss", dies_at_25)
    killed = _config(tmp_path, run_dir=str(tmp_path / "b"), out=str(tmp_path / "b.pt"))
    with pytest.raises(KeyboardInterrupt):
        train(killed, progress=False)
    monkeypatch.setattr(ref, "reference_loss", real)
    resumed = train(killed, progress=False)  # from the iteration-20 checkpoint
    a, b = torch.load(whole, weights_only=True), torch.load(resumed, weights_only=True)
    for key in ("encoder", "decoder"):
        for name, tensor in a[key].items():
            assert torch.equal(tensor, b[key][name]), (key, name)


def test_state_only_data_is_refused_with_the_fix(tmp_path):
    rng = np.random.default_rng(0)
    trajs = [Trajectory(np.cumsum(rng.normal(0, 0.01, (30, 8)), 0), task="t", robot="Sawyer", source="skill_envs")
             for _ in range(3)]
    write_corpus(tmp_path / "c.hdf5", trajs, robot="Sawyer", env_args={})
    with pytest.raises(ValueError, match="policy-type lstm"):
        train(_config(tmp_path), progress=False)
