"""The native vector envs (``gym.make_vec(id, N, vectorization_mode="vector_entry_point")``) and their SB3 adapter.

The main check: trajectories are bit-identical to ``gym.vector.SyncVectorEnv`` of ``gym.make`` envs given the
same seeds and actions, through autoresets, for a low-level id of every task and for skill ids (shipped LSTM
models and a reference-decoder model). Gymnasium 1.4 has no vector-env checker, so the checks its
``check_env`` makes of a single env (spaces, seeded determinism, returned data not reused, order of calls)
are made here of the vector envs, plus the autoreset and info conventions.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import skill_envs
from skill_envs.envs.sb3_vec import SB3VecEnv, make_sb3_vec_env
from skill_envs.envs.vector import ManipulationVectorEnv, SkillVectorEnv
from skill_envs.skills import load_skill_model
from skill_envs.skills.model import Normaliser, SkillModel

REACH, PUSH, SLIDE = "SkillEnvs/Reach-Sawyer-v0", "SkillEnvs/Push-BaxterLeft-v0", "SkillEnvs/Slide-BaxterRight-v0"
REACH_SKILL = "SkillEnvs/Reach-Sawyer-Skill-v0"


# ------------------------------------------------------------------------------------------ helpers
def native(env_id: str, n: int, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def sync(env_id: str, n: int, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
    return gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kwargs) for _ in range(n)],
                                    autoreset_mode=autoreset_mode)


def random_actions(space: gym.spaces.Box, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(space.low, space.high, (steps, *space.shape)).astype(space.dtype)


def assert_identical(a, b, path: str = "") -> None:
    """Bit-for-bit equality of nested vector outputs (dicts, tuples, arrays incl. object arrays, scalars)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            assert_identical(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, \
            f"{path}: {a.dtype}{a.shape} != {getattr(b, 'dtype', type(b))}{getattr(b, 'shape', '')}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a, b)):
                assert_identical(x, y, f"{path}[{i}]")
        else:
            assert a.tobytes() == b.tobytes(), f"{path}: {a} != {b}"
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), f"{path}: {a!r} != {b!r}"


def compare_with_sync(env_id: str, n: int, steps: int, seed: int = 7, autoreset_mode=AutoresetMode.NEXT_STEP,
                      native_kwargs: dict | None = None, **kwargs) -> int:
    """Step the native and the Sync vector env side by side, asserting bit-identical outputs; returns the
    number of sub-env episode ends seen. ``kwargs`` go to both, ``native_kwargs`` to the native env only."""
    vec = native(env_id, n, autoreset_mode=autoreset_mode, **kwargs, **(native_kwargs or {}))
    ref = sync(env_id, n, autoreset_mode=autoreset_mode, **kwargs)
    try:
        assert_identical(vec.reset(seed=seed), ref.reset(seed=seed), "reset")
        ends = 0
        for t, action in enumerate(random_actions(vec.action_space, steps, seed)):
            got, want = vec.step(action), ref.step(action)
            assert_identical(got, want, f"step {t}")
            ends += int(np.count_nonzero(want[2] | want[3]))
        return ends
    finally:
        vec.close()
        ref.close()


def reference_skill_model() -> SkillModel:
    """A reference-decoder skill model (``policy_type="reference"``) for the Sawyer, random weights."""
    base = load_skill_model("Sawyer")
    norm = base.normaliser
    torch.manual_seed(0)
    return SkillModel(dataclasses.replace(base.config, policy_type="reference"),
                      Normaliser(norm.state_min, norm.state_max, norm.action_scale, reference_scale=np.full(8, 0.05)),
                      base.mapping)


# ------------------------------------------------------------------------------------- registration
def test_every_id_has_a_vector_entry_point():
    for env_id in (*skill_envs.LOW_LEVEL_IDS, *skill_envs.SKILL_IDS):
        spec = gym.spec(env_id)
        assert spec.vector_entry_point == spec.entry_point.replace(":make_", ":make_vec_"), env_id
    vec = gym.make_vec(REACH, num_envs=2)  # make_vec's default mode picks the vector entry point
    assert isinstance(vec, ManipulationVectorEnv) and vec.spec.id == REACH
    assert vec.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    assert vec.max_episode_steps == gym.spec(REACH).max_episode_steps == 50
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert all(env.model is vec.model for env in vec.envs)  # one compiled MjModel ...
    assert len({id(env.data) for env in vec.envs}) == 2  # ... and one MjData per sub-env
    vec.close()
    assert vec.closed
    vec.close()  # idempotent
    with pytest.raises(ValueError, match="make_vec.*the id fixes robot='Sawyer'.*Reach-BaxterLeft-v0"):
        native(REACH, 2, robot="BaxterLeft")
    with pytest.raises(ValueError, match="num_envs=0"):
        native(REACH, 0)


def test_spaces_are_the_single_envs_batched():
    for env_id in (PUSH, REACH_SKILL):
        single = gym.make(env_id)
        vec = native(env_id, 3)
        assert vec.single_observation_space == single.observation_space
        assert vec.single_action_space == single.action_space
        assert vec.observation_space == batch_space(single.observation_space, 3)
        assert vec.action_space == batch_space(single.action_space, 3)
        obs, _ = vec.reset(seed=0)
        assert obs in vec.observation_space
        obs, rewards, terminations, truncations, _ = vec.step(vec.action_space.sample())
        assert obs in vec.observation_space
        assert rewards.dtype == np.float64 and rewards.shape == (3,)
        assert terminations.dtype == truncations.dtype == np.bool_ and terminations.shape == (3,)
        vec.close()


# ------------------------------------------------------------------------- bit-identical to Sync
@pytest.mark.parametrize("env_id, n, steps", [(REACH, 3, 130), (PUSH, 2, 250), (SLIDE, 2, 210)],
                         ids=["Reach-Sawyer", "Push-BaxterLeft", "Slide-BaxterRight"])
def test_low_level_matches_sync_vector_env_bit_for_bit(env_id, n, steps):
    ends = compare_with_sync(env_id, n, steps)
    assert ends >= n  # every sub-env went through at least one autoreset


def test_same_step_autoreset_and_one_thread_match_sync():
    assert compare_with_sync(REACH, 2, 110, seed=3, autoreset_mode=AutoresetMode.SAME_STEP) == 4
    assert compare_with_sync(REACH, 3, 60, seed=4, native_kwargs={"num_threads": 1}) == 3
    assert native(REACH, 3, num_threads=1).num_threads == 1


def test_skill_env_matches_sync_vector_env_bit_for_bit():
    # Reach-Skill episodes are 4 skill steps (3 x 14 + 8 low-level steps): 10 steps hold 2 autoresets
    assert compare_with_sync(REACH_SKILL, 3, 10) == 6
    assert compare_with_sync(REACH_SKILL, 2, 5, seed=2, autoreset_mode=AutoresetMode.SAME_STEP) == 2


def test_reference_skill_model_matches_sync_vector_env_bit_for_bit():
    model = reference_skill_model()
    assert model.config.policy_type == "reference"
    assert compare_with_sync(REACH_SKILL, 2, 5, seed=5, skill_model=model) == 2


def test_effect_action_skill_env_matches_sync_vector_env_bit_for_bit():
    # skill_action="effect": each sub-env's chart reads its own state where its skill starts
    assert compare_with_sync(REACH_SKILL, 2, 5, seed=6, skill_action="effect") == 2


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["SkillEnvs/Push-BaxterLeft-Skill-v0", "SkillEnvs/Slide-BaxterRight-Skill-v0"])
def test_push_and_slide_skill_envs_match_sync(env_id):
    assert compare_with_sync(env_id, 2, gym.spec(env_id).max_episode_steps + 2) == 2


def test_physics_error_matches_sync_vector_env():
    vec, ref = native(REACH, 2), sync(REACH, 2)
    assert_identical(vec.reset(seed=1), ref.reset(seed=1))
    for t, action in enumerate(random_actions(vec.action_space, 6, seed=1)):
        if t == 2:  # sub-env 1's physics blows up in this step
            vec.envs[1].data.qvel[:] = np.nan
            ref.envs[1].unwrapped.data.qvel[:] = np.nan
        got, want = vec.step(action), ref.step(action)
        assert_identical(got, want, f"step {t}")
        if t == 2:
            assert want[3].tolist() == [False, True] and want[4]["physics_error"][1]
            assert want[4]["_physics_error"].tolist() == [False, True]
        if t == 3:  # the autoreset step
            assert want[1][1] == 0.0 and vec.envs[1].data.time == 0.0
    vec.close()
    ref.close()


def test_skill_physics_error_matches_a_single_skill_env():
    vec = native(REACH_SKILL, 2)
    single = gym.make(REACH_SKILL)
    vec.reset(seed=3)
    single.reset(seed=4)  # = sub-env 1
    z = random_actions(vec.action_space, 2, seed=3)
    for env in (vec.envs[1].low_level, single.unwrapped.low_level):
        env.data.qvel[:] = np.nan
    _, rewards, _, truncations, infos = vec.step(z[0])
    _, reward, _, truncated, info = single.step(z[0][1])
    assert truncations.tolist() == [False, True] and truncated
    assert rewards[1] == reward and infos["physics_error"][1] == info["physics_error"]
    assert infos["achieved_goals"].dtype == object  # 14 low-level steps in sub-env 0, 1 in sub-env 1
    assert_identical(infos["achieved_goals"][1], info["achieved_goals"])
    assert infos["achieved_goals"][0].shape == (14, 3)
    vec.close()


def test_skill_policy_runs_once_per_low_level_step_for_all_sub_envs(monkeypatch):
    vec = native(REACH_SKILL, 3)
    model = vec.unwrapped.skill_model
    assert all(env.skill_model is model for env in vec.envs)  # loaded once
    calls = []
    act = model.act

    def counting_act(state, prev, z, hidden=None):
        calls.append((np.shape(state), np.shape(z)))
        return act(state, prev, z, hidden)

    monkeypatch.setattr(model, "act", counting_act)
    vec.reset(seed=0)
    vec.step(random_actions(vec.action_space, 1)[0])
    assert calls == [((3, 8), (3, 16))] * model.skill_length
    vec.close()


# ----------------------------------------------------------------- checks of Gymnasium's check_env
def test_seeded_reset_and_steps_are_deterministic():
    actions = random_actions(native(PUSH, 2).action_space, 5, seed=1)
    runs = []
    for _ in range(2):
        vec = native(PUSH, 2)
        runs.append([vec.reset(seed=11)] + [vec.step(a) for a in actions])
        vec.close()
    assert_identical(runs[0], runs[1])
    vec = native(PUSH, 2)
    first, _ = vec.reset(seed=11)
    assert vec.np_random_seed == (11, 12)  # s + i, as SyncVectorEnv seeds
    assert not np.array_equal(first["desired_goal"][0], first["desired_goal"][1])
    again, _ = vec.reset()  # unseeded: the generators go on
    assert not np.array_equal(first["desired_goal"], again["desired_goal"])
    listed, _ = vec.reset(seed=[11, None])
    assert np.array_equal(listed["desired_goal"][0], first["desired_goal"][0])
    with pytest.raises(ValueError, match="length must match num_envs=2"):
        vec.reset(seed=[1, 2, 3])
    vec.close()


def test_returned_data_is_not_reused():
    vec = native(REACH, 2)
    obs0, _ = vec.reset(seed=0)
    snapshot = {k: v.copy() for k, v in obs0.items()}
    obs1 = vec.step(np.zeros((2, 8), np.float32))[0]
    assert all(obs0[k] is not obs1[k] for k in obs0)
    assert_identical(obs0, snapshot)  # stepping did not overwrite what reset returned
    for value in obs1.values():
        value[:] = np.nan  # the caller may scribble on what it got
    obs2 = vec.step(np.zeros((2, 8), np.float32))[0]
    assert all(np.isfinite(v).all() for v in obs2.values())
    vec.close()


def test_order_of_calls_and_bad_actions_fail_clearly():
    vec = native(REACH, 2)
    with pytest.raises(ResetNeeded):
        vec.step(np.zeros((2, 8)))
    obs, _ = vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions have shape \(8,\); expected \(2, 8\)"):
        vec.step(np.zeros(8))
    bad = np.zeros((2, 8))
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="sub-env 1: action contains NaN"):
        vec.step(bad)
    assert all(env.data.time == 0.0 for env in vec.envs)  # refused before any sub-env stepped
    skill = native(REACH_SKILL, 2)
    skill.reset(seed=0)
    z = np.zeros((2, 16), np.float32)
    z[0, 0] = np.inf
    with pytest.raises(ValueError, match="sub-env 0: skill action contains NaN or inf"):
        skill.step(z)
    vec.close()
    skill.close()


def test_autoreset_next_step_and_time_limit():
    vec = native(REACH, 2, max_episode_steps=3)
    obs, reset_infos = vec.reset(seed=0)
    zeros = np.zeros((2, 8), np.float32)
    for t in range(1, 4):
        _, rewards, terminations, truncations, infos = vec.step(zeros)
        assert not terminations.any() and truncations.tolist() == [t == 3] * 2
    obs, rewards, terminations, truncations, infos = vec.step(zeros)  # the autoreset step
    assert rewards.tolist() == [0.0, 0.0] and not (terminations | truncations).any()
    assert infos["_is_success"].all() and set(infos) == set(reset_infos)
    assert all(env.data.time == 0.0 for env in vec.envs)
    vec.close()


def test_same_step_autoreset_gives_final_obs_and_info():
    vec = native(REACH, 2, max_episode_steps=2, autoreset_mode="same_step")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    vec.reset(seed=0)
    vec.step(np.zeros((2, 8), np.float32))
    obs, _, _, truncations, infos = vec.step(np.zeros((2, 8), np.float32))
    assert truncations.all() and infos["_final_obs"].all() and infos["_final_info"].all()
    final = infos["final_obs"][0]
    assert not np.array_equal(final["observation"], obs["observation"][0])  # obs is the reset one
    assert infos["final_info"]["eef_pos"].shape == (2, 3)
    vec.close()


def test_reset_mask_and_ragged_skill_infos():
    vec = native(REACH_SKILL, 2)
    vec.reset(seed=0)
    z = np.zeros((2, 16), np.float32)
    vec.step(z)
    _, infos = vec.reset(options={"reset_mask": np.array([False, True])})
    assert infos["_total_low_level_steps"].tolist() == [False, True]
    assert [env._low_level_steps for env in vec.envs] == [14, 0]
    for _ in range(2):
        vec.step(z)
    _, _, _, truncations, infos = vec.step(z)  # sub-env 0 runs its last 8 low-level steps, sub-env 1 14
    assert truncations.tolist() == [True, False]
    assert infos["low_level_steps"].tolist() == [8, 14]
    assert infos["achieved_goals"].dtype == object  # SyncVectorEnv raises on these differing shapes
    assert [a.shape for a in infos["achieved_goals"]] == [(8, 3), (14, 3)]
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([False, False])})
    vec.close()


def test_disabled_autoreset_needs_a_masked_reset():
    vec = native(REACH, 2, max_episode_steps=1, autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=0)
    assert vec.step(np.zeros((2, 8), np.float32))[3].all()
    with pytest.raises(RuntimeError, match="DISABLED"):
        vec.step(np.zeros((2, 8), np.float32))
    vec.reset(options={"reset_mask": np.array([True, True])})
    vec.step(np.zeros((2, 8), np.float32))
    vec.close()


def test_gymnasium_vector_wrappers_and_attribute_access():
    vec = gym.wrappers.vector.RecordEpisodeStatistics(native(REACH, 2, max_episode_steps=3))
    vec.reset(seed=0)
    for _ in range(3):
        infos = vec.step(np.zeros((2, 8), np.float32))[4]
    assert infos["_episode"].all() and infos["episode"]["l"].tolist() == [3, 3]
    assert vec.unwrapped.get_attr("action_scale") == (0.1, 0.1)
    vec.unwrapped.set_attr("action_scale", [0.05, 0.1])
    assert vec.unwrapped.call("eef_pos")[0].shape == (3,)
    assert vec.unwrapped.get_attr("action_scale") == (0.05, 0.1)
    vec.close()


def test_compute_reward_of_the_vector_env():
    vec = native(PUSH, 2)
    vec.reset(seed=0)
    obs, rewards, _, _, infos = vec.step(np.zeros((2, 8), np.float32))
    per_env = [{"eef_pos": infos["eef_pos"][i]} for i in range(2)]
    assert np.array_equal(vec.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], per_env), rewards)
    vec.close()


def test_direct_construction_defaults_to_the_registered_limits():
    assert ManipulationVectorEnv(2, robot="Sawyer", task="Slide").max_episode_steps == 200
    skill = SkillVectorEnv(2, robot="Sawyer", task="Push")
    assert skill.max_episode_steps == gym.spec("SkillEnvs/Push-Sawyer-Skill-v0").max_episode_steps == 9
    with pytest.raises(ValueError, match="max_episode_steps=0"):
        ManipulationVectorEnv(2, max_episode_steps=0)
    with pytest.raises(ValueError, match="num_threads=0"):
        ManipulationVectorEnv(2, num_threads=0)


# ------------------------------------------------------------------------------------------- SB3
def test_sb3_adapter_matches_dummy_vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = make_sb3_vec_env(REACH, 2, seed=3)
    ref = DummyVecEnv([lambda: gym.make(REACH) for _ in range(2)])
    ref.seed(3)
    assert venv.observation_space == ref.observation_space and venv.action_space == ref.action_space
    assert_identical(venv.reset(), ref.reset())
    assert_identical(venv.reset_infos, ref.reset_infos)
    for t, action in enumerate(random_actions(ref.action_space, 55, seed=3)):
        action = np.stack([action, -action])
        got, want = venv.step(action), ref.step(action)
        assert_identical(got, want, f"step {t}")
        if want[2].any():
            assert "terminal_observation" in got[3][0]
            assert_identical(venv.reset_infos, ref.reset_infos)
    assert venv.env_method("compute_reward", got[0]["achieved_goal"], got[0]["desired_goal"], got[3],
                           indices=[0])[0].shape == (2,)
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnv(native(REACH, 2))
    venv.close()
    ref.close()


def test_sb3_ppo_trains_on_the_native_vector_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(make_sb3_vec_env(REACH, 2, seed=0))
    model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    venv.close()


def test_sb3_sac_her_trains_on_the_native_vector_env():
    from stable_baselines3 import SAC, HerReplayBuffer

    venv = make_sb3_vec_env(PUSH, 2, seed=0)
    model = SAC("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(copy_info_dict=True, n_sampled_goal=2), learning_starts=260,
                batch_size=32, buffer_size=2000, train_freq=8, gradient_steps=1, seed=0, device="cpu")
    # Push episodes are 120 steps (240 env-steps over 2 sub-envs): HER samples from ended episodes, and the
    # Push reward's reach term needs the infos' eef_pos (copy_info_dict)
    model.learn(total_timesteps=400)
    assert model.num_timesteps >= 400 and model.replay_buffer.size() > 0
    venv.close()


@pytest.mark.slow
def test_sb3_sac_her_trains_on_the_native_vector_skill_env():
    from stable_baselines3 import SAC, HerReplayBuffer

    venv = make_sb3_vec_env(REACH_SKILL, 2, seed=0)
    model = SAC("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(copy_info_dict=True, n_sampled_goal=2), learning_starts=16,
                batch_size=16, buffer_size=500, train_freq=4, gradient_steps=1, seed=0, device="cpu")
    model.learn(total_timesteps=48)
    assert model.num_timesteps >= 48
    venv.close()


# --------------------------------------------------------------------------------- skill-bench speed
def test_speed_benchmark_has_native_sync_and_skill_rows(tmp_path):
    from benchmarks import cli
    from benchmarks.speed import env_speed

    out, board = tmp_path / "speed.json", tmp_path / "board.md"
    argv = ["speed", "--envs", REACH, "--steps", "28", "--warmup", "2", "--repeats", "1", "--no-robosuite",
            "--no-fetch", "--no-bare", "--async-env", REACH, "--native-envs", "2", "4", "--skill-native-env",
            REACH_SKILL, "--num-skill-native-envs", "2", "--out", str(out), "--leaderboard", str(board),
            "--no-progress"]
    assert cli.main(argv) == 0
    result = __import__("json").loads(out.read_text())
    kinds = {name: m["kind"] for name, m in result["measurements"].items()}
    assert kinds == {REACH: "ours", f"single:{REACH}": "single", f"async2:{REACH}": "async",
                     f"native2:{REACH}": "native", f"sync2:{REACH}": "sync", f"native4:{REACH}": "native",
                     f"sync4:{REACH}": "sync", f"skill_seq2:{REACH_SKILL}": "skill_seq",
                     f"skill_native2:{REACH_SKILL}": "skill_native"}
    assert result["measurements"][f"native4:{REACH}"]["steps"] == [28]  # 7 vector steps of 4 sub-envs
    assert result["measurements"][f"skill_native2:{REACH_SKILL}"]["steps"] == [2]  # 28 // 14 skill-steps
    ratios = result["ratios"]
    assert ratios[f"native2:{REACH}"]["native_speedup"]["target"] == 1.8
    assert "native_speedup" not in ratios[f"native4:{REACH}"] and ratios[f"native4:{REACH}"]["speedup"]["value"] > 0
    assert ratios[f"skill_native2:{REACH_SKILL}"]["skill_native_speedup"]["reference"] == f"skill_seq2:{REACH_SKILL}"
    assert {"native_speedup", "skill_native_speedup", "async_speedup"} <= set(result["summary"])
    text = board.read_text()
    assert "native vector env, total env-steps/s" in text and "SyncVectorEnv of skill envs" in text
    assert env_speed.render_markdown(result) in text


@pytest.mark.slow  # the first render probes for a GL backend (seconds)
def test_render_returns_one_frame_per_sub_env():
    vec = native(PUSH, 2, render_mode="rgb_array", width=64, height=48)
    single = gym.make(PUSH, render_mode="rgb_array", width=64, height=48)
    assert vec.render_mode == "rgb_array"
    vec.reset(seed=0)
    single.reset(seed=1)
    frames = vec.render()
    assert isinstance(frames, tuple) and len(frames) == 2 and frames[0].shape == (48, 64, 3)
    assert np.array_equal(frames[1], single.render())  # sub-env 1 is seeded 0 + 1
    vec.close()
    single.close()
