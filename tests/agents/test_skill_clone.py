"""The mixture-density clone: it keeps the modes a regression averages, is seeded, saves and refuses bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from agents.expert_skills import ExpertSkills
from agents.skill_clone import (
    EEF_XY,
    MixtureClone,
    MixtureCloneConfig,
    fit_mixture_clone,
    goal_frame_features,
    load_mixture_clone,
)

OBS = spaces.Dict({"observation": spaces.Box(-np.inf, np.inf, (4,)), "desired_goal": spaces.Box(-np.inf, np.inf, (3,))})
ACT = spaces.Box(-3.0, 3.0, (2,), dtype=np.float32)


def _bimodal(n_episodes=200, steps=5, seed=0) -> ExpertSkills:
    """An expert whose action is +g or -g (g from the goal) by a hidden per-episode bit: the observation
    leaves the choice open, the mean of the two (0) is neither."""
    rng = np.random.default_rng(seed)
    n = n_episodes * steps
    goal = rng.uniform(0.5, 1.0, (n, 3)).astype(np.float32)
    sign = np.repeat(rng.choice([-1.0, 1.0], n_episodes), steps)[:, None]
    actions = (sign * 2.0 * goal[:, :2]).astype(np.float32)
    obs = {"observation": rng.normal(0, 0.01, (n, 4)).astype(np.float32), "desired_goal": goal}
    return ExpertSkills("synthetic", "raw", obs, actions, np.repeat(np.arange(n_episodes), steps),
                        np.arange(n_episodes), np.ones(n_episodes, dtype=bool), "synthetic")


def _small(goal_frame: bool = False) -> MixtureCloneConfig:
    return MixtureCloneConfig(components=3, hidden=(64, 64), goal_frame=goal_frame)


def test_the_deterministic_action_is_a_mode_not_the_mean():
    data = _bimodal()
    clone = MixtureClone(OBS, ACT, _small())
    report = fit_mixture_clone(clone, data, steps=1500, seed=0, check_every=250)
    assert report.valid_pairs == 100 and report.train_pairs == 900 and 250 <= report.kept_step <= 1500
    assert np.isfinite(report.valid_nll) and report.valid_nll < report_nll_of_one_gaussian(data)
    obs = {k: v[:50] for k, v in data.observations.items()}
    action, _ = clone.predict(obs, deterministic=True)
    target = 2.0 * data.observations["desired_goal"][:50, :2]
    # Each prediction is near +target or -target, not near their mean 0.
    error = np.minimum(np.abs(action - target).max(1), np.abs(action + target).max(1))
    assert np.median(error) < 0.3 and np.median(np.abs(action).min(1)) > 0.7
    one, _ = clone.predict({k: v[0] for k, v in obs.items()})
    assert one.shape == (2,) and one.dtype == np.float32
    drawn = clone.act(clone.flatten(obs), deterministic=False, generator=torch.Generator().manual_seed(0))
    assert drawn.shape == (50, 2) and bool((drawn.abs() <= 3.0).all())


def test_noise_explores_around_the_deterministic_action():
    """``noise=s``: the most probable component's mean plus ``s`` of its standard deviation; 0 is the
    deterministic action, the spread grows with ``s``, the draws are seeded, a negative scale is refused."""
    data = _bimodal(n_episodes=60)
    clone = MixtureClone(OBS, ACT, _small())
    fit_mixture_clone(clone, data, steps=200, seed=0, check_every=100)
    x = clone.flatten({k: v[:1].repeat(4000, 0) for k, v in data.observations.items()})
    mode = clone.act(x[:1])[0]
    with torch.no_grad():
        dist = clone.distribution(x[:1])
    pick = int(dist.mixture_distribution.logits.argmax(-1))
    std = dist.component_distribution.base_dist.scale[0, pick]

    def draw(noise, seed=0):
        return clone.act(x, deterministic=False, generator=torch.Generator().manual_seed(seed), noise=noise)

    torch.testing.assert_close(draw(0.0), mode.expand(4000, 2))
    for noise in (0.1, 0.5):
        drawn = draw(noise)
        torch.testing.assert_close(drawn.mean(0), mode, atol=4 * noise * float(std.max()) / 4000 ** 0.5 + 1e-4,
                                   rtol=0)
        torch.testing.assert_close(drawn.std(0), noise * std, rtol=0.1, atol=1e-4)
    torch.testing.assert_close(draw(0.5, seed=1), draw(0.5, seed=1))
    assert not torch.equal(draw(0.5, seed=1), draw(0.5, seed=2))
    with pytest.raises(ValueError, match="noise=-0.5"):
        draw(-0.5)


def report_nll_of_one_gaussian(data: ExpertSkills) -> float:
    """The NLL per pair of the best single Gaussian that ignores the hidden bit (a broad one around 0)."""
    a = data.actions.astype(np.float64)
    std = a.std(0)
    return float(np.mean(np.sum(0.5 * ((a - a.mean(0)) / std) ** 2 + np.log(std * np.sqrt(2 * np.pi)), axis=1)))


def test_same_seed_same_clone_and_save_load(tmp_path):
    data = _bimodal(n_episodes=40)
    first, second = MixtureClone(OBS, ACT, _small()), MixtureClone(OBS, ACT, _small())
    fit_mixture_clone(first, data, steps=60, seed=3, check_every=20)
    fit_mixture_clone(second, data, steps=60, seed=3, check_every=20)
    obs = {k: v[:10] for k, v in data.observations.items()}
    np.testing.assert_array_equal(first.predict(obs)[0], second.predict(obs)[0])
    path = first.save(tmp_path / "clone.pt")
    back = load_mixture_clone(path, OBS, ACT)
    np.testing.assert_array_equal(back.predict(obs)[0], first.predict(obs)[0])
    other = spaces.Dict({"observation": spaces.Box(-np.inf, np.inf, (5,)), "desired_goal": OBS["desired_goal"]})
    with pytest.raises(ValueError, match="fitted on observations"):
        load_mixture_clone(path, other, ACT)
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable mixture clone"):
        load_mixture_clone(tmp_path / "junk.pt", OBS, ACT)
    with pytest.raises(FileNotFoundError, match="fit_mixture_clone"):
        load_mixture_clone(tmp_path / "none.pt", OBS, ACT)


def test_keep_last_keeps_the_final_weights_where_the_held_out_nll_would_stop_early():
    data = _bimodal(n_episodes=20)  # few episodes: the held-out NLL turns up while the fit goes on
    obs = {k: v[:10] for k, v in data.observations.items()}
    early, last, end_only = (MixtureClone(OBS, ACT, _small()) for _ in range(3))
    chosen = fit_mixture_clone(early, data, steps=400, seed=1, check_every=20)
    assert chosen.kept_step < 400, "the held-out NLL did not stop this fit early: pick data that overfit"
    report = fit_mixture_clone(last, data, steps=400, seed=1, check_every=20, keep="last")
    assert report.kept_step == 400 and np.isfinite(report.valid_nll) and report.valid_nll > chosen.valid_nll
    fit_mixture_clone(end_only, data, steps=400, seed=1, check_every=400)  # one check, at the end: the same weights
    np.testing.assert_array_equal(last.predict(obs)[0], end_only.predict(obs)[0])
    assert not np.array_equal(last.predict(obs)[0], early.predict(obs)[0])
    with pytest.raises(ValueError, match="keep='best'; pass 'valid'"):
        fit_mixture_clone(MixtureClone(OBS, ACT, _small()), data, steps=1, keep="best")


def test_mismatched_data_fails_with_the_fix():
    data = _bimodal(n_episodes=10)
    wide = MixtureClone(OBS, spaces.Box(-1.0, 1.0, (3,), dtype=np.float32), _small())
    with pytest.raises(ValueError, match=r"actions of shape \(2,\); the clone acts in \(3,\)"):
        fit_mixture_clone(wide, data, steps=1)
    reads_more = MixtureClone(spaces.Dict({**OBS.spaces, "achieved_goal": spaces.Box(-1, 1, (3,))}), ACT, _small())
    with pytest.raises(ValueError, match=r"lack the observation keys \['achieved_goal'\]"):
        fit_mixture_clone(reads_more, data, steps=1)
    with pytest.raises(ValueError, match="steps=0"):
        fit_mixture_clone(MixtureClone(OBS, ACT, _small()), data, steps=0)
    with pytest.raises(ValueError, match="components >= 1"):
        MixtureCloneConfig(components=0)
    with pytest.raises(KeyError, match="desired_goal"):
        MixtureClone(OBS, ACT, _small()).predict({"observation": np.zeros(4)})


GOAL_OBS = spaces.Dict({"observation": spaces.Box(-np.inf, np.inf, (6,)),
                        "achieved_goal": spaces.Box(-np.inf, np.inf, (3,)),
                        "desired_goal": spaces.Box(-np.inf, np.inf, (3,))})


def test_goal_frame_features_by_hand():
    # block at (1, 1), goal 0.3 further along +y; the end effector 0.05 behind the block and 0.02 to its +x side
    observation = torch.tensor([[1.02, 0.95, 0.4, 0.0, 0.0, 0.0]])
    achieved, desired = torch.tensor([[1.0, 1.0, 0.02]]), torch.tensor([[1.0, 1.3, 0.02]])
    features = goal_frame_features(observation, achieved, desired)[0]
    np.testing.assert_allclose(features.numpy(), [0.0, 0.3, 0.0, 0.3, 0.0, 1.0, -0.05, 0.02], atol=1e-6)
    # the same scene turned by 90 degrees gives the same frame coordinates
    turn = torch.tensor([[0.0, -1.0], [1.0, 0.0]])
    t_obs = observation.clone()
    t_obs[:, :2] = observation[:, :2] @ turn.T
    t_ach, t_des = achieved.clone(), desired.clone()
    t_ach[:, :2], t_des[:, :2] = achieved[:, :2] @ turn.T, desired[:, :2] @ turn.T
    turned = goal_frame_features(t_obs, t_ach, t_des)[0]
    np.testing.assert_allclose(turned[[3, 6, 7]].numpy(), features[[3, 6, 7]].numpy(), atol=1e-6)


def test_every_env_has_the_end_effector_where_the_goal_frame_reads_it():
    import gymnasium as gym

    import skill_envs  # noqa: F401

    for env_id in ("SkillEnvs/Reach-Sawyer-v0", "SkillEnvs/Push-BaxterLeft-v0", "SkillEnvs/Slide-BaxterRight-v0"):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        layout = env.unwrapped.observation_layout["eef_pos"]
        assert (layout.start, layout.start + 2) == (EEF_XY.start, EEF_XY.stop)
        np.testing.assert_allclose(obs["observation"][EEF_XY], env.unwrapped.eef_pos()[:2])
        env.close()


def test_the_goal_frame_clone_reads_the_features_and_saves_its_choice(tmp_path):
    clone = MixtureClone(GOAL_OBS, ACT, _small(goal_frame=True))
    rng = np.random.default_rng(0)
    obs = {k: rng.normal(size=(7, *GOAL_OBS[k].shape)).astype(np.float32) for k in GOAL_OBS.spaces}
    x = clone.flatten(obs)
    assert x.shape == (7, 3 + 3 + 6 + 8)
    np.testing.assert_allclose(x[:, -8:].numpy(), goal_frame_features(
        *(torch.as_tensor(obs[k]) for k in ("observation", "achieved_goal", "desired_goal"))).numpy(), atol=1e-6)
    back = load_mixture_clone(clone.save(tmp_path / "clone.pt"), GOAL_OBS, ACT)
    assert back.config.goal_frame and np.array_equal(back.predict(obs)[0], clone.predict(obs)[0])
    with pytest.raises(ValueError, match="goal_frame=False"):
        MixtureClone(OBS, ACT, _small(goal_frame=True))  # no achieved_goal


def test_std_floor_bounds_the_scale_of_a_feature_constant_in_the_data(tmp_path):
    data = _bimodal(n_episodes=20)
    data.observations["observation"][:, 0] = 1.0  # constant in the data (Reach's gripper opening)
    data.observations["observation"][:, 2] *= 0.01  # a spread of 1e-4, under the floor
    floor = MixtureCloneConfig(3, (64, 64), False, std_floor=1e-3)
    default, floored = MixtureClone(OBS, ACT, _small()), MixtureClone(OBS, ACT, floor)
    default.set_statistics(data.observations)
    floored.set_statistics(data.observations)
    first = default.keys.index("observation") * 3  # after the 3 desired_goal values (keys in sorted order)
    std = torch.as_tensor(data.observations["observation"]).std(0)  # torch.std: the unbiased one
    unfloored = 1 / (default.flatten(data.observations).std(0) + 1e-6)  # the scaling before floors existed
    np.testing.assert_allclose(default.scale.numpy(), unfloored.numpy(), rtol=1e-6)
    assert default.scale[first] == pytest.approx(1e6) and floored.scale[first] == pytest.approx(1e3, rel=1e-3)
    assert floored.scale[first + 1] == pytest.approx(float(1 / (std[1] + 1e-6)), rel=1e-5)  # above the floor: kept
    assert floored.scale[first + 2] == pytest.approx(1e3, rel=1e-3)
    fit_mixture_clone(floored, data, steps=20, seed=0, check_every=10)
    back = load_mixture_clone(floored.save(tmp_path / "c.pt"), OBS, ACT)
    assert back.config.std_floor == 1e-3 and torch.equal(back.scale, floored.scale)
    with pytest.raises(ValueError, match="std_floor >= 0"):
        MixtureCloneConfig(std_floor=-1.0)
