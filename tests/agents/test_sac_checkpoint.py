"""agents.sac_checkpoint: a SAC + HER run saved and restored without unpickling: weights, optimisers, the entropy
coefficient, the replay buffer with its episodes and infos (ragged arrays included), VecNormalize's statistics;
files of another model or corrupt files are refused with the fix."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import skill_envs  # noqa: F401  (registers the ids)
from agents.sac_checkpoint import CheckpointError, load_sac, pack_infos, read_checkpoint, save_sac, unpack_infos

REACH = "SkillEnvs/Reach-Sawyer-Skill-v0"


def sac(env, seed: int, **kw) -> SAC:
    return SAC("MultiInputPolicy", env, buffer_size=kw.pop("buffer_size", 1000), replay_buffer_class=HerReplayBuffer,
               replay_buffer_kwargs={"copy_info_dict": True}, learning_starts=8, seed=seed, device="cpu",
               policy_kwargs={"net_arch": kw.pop("net_arch", [32, 32])}, **kw)


def same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def test_infos_round_trip_with_ragged_arrays_nested_dicts_and_missing_keys():
    infos = [{"a": 1.5, "n": 3, "ok": True, "goals": np.zeros((14, 3)), "episode": {"r": -2.0, "l": 4}},
             {"a": 2.0, "n": 4, "ok": False, "goals": np.ones((9, 3))},  # a shorter last skill step
             {}]
    kinds, tensors = pack_infos(infos)
    back = unpack_infos(kinds, tensors, len(infos))
    assert all(same(x, y) for x, y in zip(infos, back))
    with pytest.raises(CheckpointError, match="'a' holds a"):
        pack_infos([{"a": 1.0}, {"a": np.zeros(2)}])
    with pytest.raises(CheckpointError, match="not a number"):
        pack_infos([{"a": "text"}])


def test_a_saved_run_is_restored_into_a_fresh_model_and_trains_on(tmp_path, reach_skill_env):
    model = sac(reach_skill_env, 0)
    model.learn(40)  # 10 episodes of 4 skill steps, updates from step 9 on
    path = save_sac(model, tmp_path / "ckpt.pt", {"episodes": 10, "curve": [0.5]})
    fresh = sac(gym.make(REACH, skill_action="raw"), 1)
    assert load_sac(fresh, path) == {"episodes": 10, "curve": [0.5]}
    for (name, a), b in zip(model.policy.state_dict().items(), fresh.policy.state_dict().values()):
        assert torch.equal(a, b), name
    assert fresh.actor.optimizer.state_dict()["state"].keys() == model.actor.optimizer.state_dict()["state"].keys()
    assert torch.equal(fresh.log_ent_coef, model.log_ent_coef)
    assert (fresh.num_timesteps, fresh._n_updates) == (model.num_timesteps, model._n_updates) == (40, 32)
    old, new = model.replay_buffer, fresh.replay_buffer
    n = old.pos
    assert (new.pos, new.full) == (n, False) and n == 40
    for key in old.observations:
        assert np.array_equal(old.observations[key][:n], new.observations[key][:n])
        assert np.array_equal(old.next_observations[key][:n], new.next_observations[key][:n])
    for name in ("actions", "rewards", "dones", "timeouts", "ep_start", "ep_length"):
        assert np.array_equal(getattr(old, name)[:n], getattr(new, name)[:n]), name
    assert all(same(old.infos[i, 0], new.infos[i, 0]) for i in range(n))
    # HER relabels from the restored episodes and infos as from the live ones
    batch = new.sample(64, env=None)
    assert batch.rewards.shape == (64, 1) and np.isfinite(batch.rewards.numpy()).all()
    fresh.learn(8, reset_num_timesteps=False)
    assert fresh.num_timesteps == 48 and fresh.replay_buffer.pos == 48


def test_vec_normalize_statistics_and_a_fixed_entropy_coefficient_are_kept(tmp_path, reach_skill_env):
    def build(seed):
        vec = VecNormalize(DummyVecEnv([lambda: gym.make(REACH, skill_action="raw")]), norm_reward=False)
        return sac(vec, seed, ent_coef=0.05), vec

    model, vec = build(0)
    model.learn(12)
    path = save_sac(model, tmp_path / "ckpt.pt")
    fresh, fresh_vec = build(1)
    load_sac(fresh, path)
    for key in vec.obs_rms:
        assert np.array_equal(vec.obs_rms[key].mean, fresh_vec.obs_rms[key].mean)
        assert vec.obs_rms[key].count == fresh_vec.obs_rms[key].count
    assert float(fresh.ent_coef_tensor) == pytest.approx(0.05)
    with pytest.raises(CheckpointError, match="saved with VecNormalize"):
        load_sac(sac(reach_skill_env, 0, ent_coef=0.05), path)
    with pytest.raises(CheckpointError, match="fixed entropy coefficient"):
        load_sac(sac(fresh_vec, 3), path)  # a tuned coefficient


def test_files_of_another_model_or_corrupt_files_are_refused_and_leave_the_model_alone(tmp_path, reach_skill_env):
    model = sac(reach_skill_env, 0)
    model.learn(12)
    path = save_sac(model, tmp_path / "ckpt.pt")
    wider = sac(gym.make(REACH, skill_action="raw"), 1, net_arch=[64, 64])
    before = {k: v.clone() for k, v in wider.policy.state_dict().items()}
    with pytest.raises(CheckpointError, match="other layers or sizes.*delete the checkpoint"):
        load_sac(wider, path)
    assert all(torch.equal(before[k], v) for k, v in wider.policy.state_dict().items())
    assert wider.replay_buffer.pos == 0
    broken = tmp_path / "broken.pt"
    broken.write_bytes(path.read_bytes()[:300])
    with pytest.raises(CheckpointError, match="not a readable SAC checkpoint.*delete it"):
        read_checkpoint(broken)
    foreign = tmp_path / "foreign.pt"
    torch.save({"meta": '{"format": "other"}'}, foreign)
    with pytest.raises(CheckpointError, match="not a SAC checkpoint of format"):
        load_sac(model, foreign)
    with pytest.raises(FileNotFoundError, match="no SAC checkpoint"):
        read_checkpoint(tmp_path / "missing.pt")
