"""The frozen SkillModel API: encode, act (numpy fast path == torch), save / load and its errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from skill_envs.skills import (
    ActionMapping,
    Normaliser,
    SkillModel,
    SkillModelConfig,
    SkillModelError,
    greedy_boundaries,
    load_skill_model,
)
from skill_envs.skills.networks import VariationalSegmenter


def make_model(robot="Sawyer", segmenter=True, seed=0) -> SkillModel:
    torch.manual_seed(seed)
    config = SkillModelConfig(robot=robot)
    normaliser = Normaliser(np.full(8, -2.0), np.full(8, 2.0), np.full(8, 0.01))
    seg = VariationalSegmenter(8) if segmenter else None
    return SkillModel(config, normaliser, ActionMapping(np.full(7, 0.3)), segmenter=seg)


def test_fast_act_matches_the_torch_policy():
    model = make_model()
    rng = np.random.default_rng(0)
    states, prev, z = rng.normal(size=(3, 5, 8)), rng.normal(size=(3, 5, 8)) * 0.01, rng.normal(size=(3, 16))
    hidden, fast = None, []
    for t in range(5):
        delta, hidden = model.act(states[:, t], prev[:, t], z, hidden)
        fast.append(delta)
    norm = model.normaliser
    inputs = [torch.as_tensor(a, dtype=torch.float32) for a in
              (norm.state(states), norm.action(prev), np.repeat(z[:, None], 5, 1))]
    with torch.no_grad():
        mean, _, _ = model.policy(*inputs)
    np.testing.assert_allclose(np.stack(fast, 1), norm.raw_action(mean.double().numpy()), rtol=1e-4, atol=1e-7)


def test_single_and_batched_act_agree():
    model = make_model()
    s, p, z = np.ones(8) * 0.1, np.zeros(8), np.linspace(-1, 1, 16)
    single, _ = model.act(s, p, z)
    batch, _ = model.act(np.stack([s, s]), np.stack([p, p]), np.stack([z, z]))
    assert single.shape == (8,) and batch.shape == (2, 8)
    np.testing.assert_allclose(batch[1], single)


@pytest.mark.parametrize("segmenter", [True, False], ids=["joint", "pretrain_only"])
def test_encode_gives_one_skill_per_segment(segmenter):
    model = make_model(segmenter=segmenter)
    states = np.cumsum(np.random.default_rng(1).normal(0, 0.01, (61, 8)), 0)
    z, starts = model.encode(states)
    assert z.shape == (60, 16) and starts[0] == 0
    lengths = np.diff(np.append(starts, 60))
    assert lengths.max() <= 16 and (lengths[:-1].min() >= (12 if segmenter else 14))
    for s, e in zip(starts, np.append(starts[1:], 60)):
        assert np.all(z[s:e] == z[s])


def test_greedy_boundaries_forced_lengths():
    b = greedy_boundaries(np.ones(40, bool), 12, 16)
    assert np.flatnonzero(b).tolist() == [0, 12, 24, 36]
    b = greedy_boundaries(np.zeros(40, bool), 12, 16)
    assert np.flatnonzero(b).tolist() == [0, 16, 32]


def test_save_load_round_trip(tmp_path):
    model = make_model()
    model.provenance = {"seed": 3}
    path = model.save(tmp_path / "m.pt")
    loaded = SkillModel.load(path, robot="Sawyer")
    s, z = np.full(8, 0.2), np.full(16, 0.5)
    np.testing.assert_array_equal(loaded.act(s, np.zeros(8), z)[0], model.act(s, np.zeros(8), z)[0])
    np.testing.assert_array_equal(loaded.encode(np.ones((20, 8)))[0], model.encode(np.ones((20, 8)))[0])
    assert all(t.dtype == torch.float16 for t in torch.load(path, weights_only=False)["policy"].values())
    assert loaded.provenance == {"seed": 3} and loaded.config == model.config
    np.testing.assert_array_equal(loaded.mapping.joint_gain, model.mapping.joint_gain)


def test_bad_files_fail_clearly(tmp_path):
    path = make_model().save(tmp_path / "m.pt")
    with pytest.raises(SkillModelError, match="for robot 'Sawyer', not 'BaxterLeft'"):
        SkillModel.load(path, robot="BaxterLeft")
    blob = torch.load(path, weights_only=False)
    blob["version"] = 0
    torch.save(blob, tmp_path / "old.pt")
    with pytest.raises(SkillModelError, match="version 0.*retrain"):
        SkillModel.load(tmp_path / "old.pt")
    (tmp_path / "cut.pt").write_bytes(path.read_bytes()[:200])
    with pytest.raises(SkillModelError, match="cut.pt is unreadable"):
        SkillModel.load(tmp_path / "cut.pt")
    with pytest.raises(SkillModelError, match="does not exist"):
        load_skill_model(tmp_path / "missing.pt")
    torch.save({"weights": 1}, tmp_path / "other.pt")
    with pytest.raises(SkillModelError, match="not a skill_envs skill model"):
        SkillModel.load(tmp_path / "other.pt")


def test_bad_inputs_fail_clearly():
    model = make_model()
    with pytest.raises(ValueError, match=r"z has shape \(8,\); expected \(\.\.\., 16\)"):
        model.act(np.zeros(8), np.zeros(8), np.zeros(8))
    with pytest.raises(ValueError, match="NaN"):
        model.act(np.zeros(8), np.zeros(8), np.full(16, np.nan))
    with pytest.raises(ValueError, match=r"expected \(T >= 2, 8\)"):
        model.encode(np.zeros((10, 7)))


def test_action_mapping_gripper_hysteresis():
    mapping = ActionMapping(np.full(7, 0.5), 0.1, 0.02)
    delta = np.zeros(8)
    action, grip = mapping.env_action(delta, -1.0)
    assert grip == -1.0 and np.all(action[:7] == 0)
    delta[7] = -0.05
    _, grip = mapping.env_action(delta, grip)
    assert grip == 1.0
    delta[7] = 0.005  # small jitter: hold
    _, grip = mapping.env_action(delta, grip)
    assert grip == 1.0
    delta[:7] = 0.01
    action, _ = mapping.env_action(delta, grip)
    np.testing.assert_allclose(action[:7], 0.01 / (0.5 * 0.1))


@pytest.mark.parametrize("segmenter", [True, False], ids=["joint", "pretrain_only"])
def test_batched_encoding_equals_one_by_one(segmenter):
    model = make_model(segmenter=segmenter)
    rng = np.random.default_rng(2)
    trajectories = [np.cumsum(rng.normal(0, 0.01, (n, 8)), 0) for n in (20, 61, 33, 2)]
    batched = model.encode_many(trajectories, batch_size=3)
    for states, (z, starts) in zip(trajectories, batched):
        z1, starts1 = model.encode(states)
        np.testing.assert_array_equal(starts, starts1)
        np.testing.assert_allclose(z, z1, atol=1e-5)
        segment = model.encode_segment(states[: (starts1[1] if len(starts1) > 1 else len(states) - 1) + 1])
        np.testing.assert_allclose(z1[0], segment, atol=1e-5)


def test_fixed_segmentation_ignores_the_learned_segmenter():
    model = make_model(segmenter=True)
    model.config.segmentation = "fixed"
    z, starts = model.encode(np.cumsum(np.random.default_rng(3).normal(0, 0.01, (61, 8)), 0))
    assert starts.tolist() == [0, 14, 28, 42, 56] and not model.uses_learned_segmentation
    with pytest.raises(SkillModelError, match="segmentation 'sometimes'"):
        SkillModel(SkillModelConfig("Sawyer", segmentation="sometimes"), model.normaliser)
