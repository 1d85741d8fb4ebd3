"""Env inputs that were silently wrong or unclear: complex / text / object actions, boxes placed off the table or
on top of each other, compute_reward with goals and infos that do not line up."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import skill_envs  # noqa: F401  (registers the envs)

BOX = r"Box\(-1\.0, 1\.0, \(8,\), float32\)"


def raises_exactly(error_type, call, match):
    with pytest.raises(error_type, match=match) as info:
        call()
    assert type(info.value) is error_type, f"{type(info.value).__name__}: {info.value}"
    return str(info.value)


@pytest.fixture(scope="module")
def push():
    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    yield env
    env.close()


# ------------------------------------------------------------------------------------- actions
@pytest.mark.parametrize("action, error_type, match", [
    (np.full(8, 0.1 + 0.5j), TypeError, r"dtype complex128 .*imaginary part would be dropped"),
    (np.full(8, 0.1 + 0j), TypeError, r"dtype complex128"),  # even with a zero imaginary part
    ([0.1] * 7 + [1j], TypeError, r"dtype complex128"),
    (np.full(8, 0.1, dtype=np.complex64), TypeError, r"dtype complex64"),
    ("0.1 " * 8, TypeError, r"action is '0\.1 0\.1 .*' \(str\)"),
    (b"\x00" * 8, TypeError, r"\(bytes\)"),
    (["0.1"] * 8, TypeError, r"dtype <U3"),
    ({"joints": [0.0] * 7, "gripper": 0.0}, TypeError, r"\(dict\)"),
    ({0.1, 0.2}, TypeError, r"\(set\)"),
    (None, TypeError, r"action is None \(NoneType\)"),
    (np.array([0.1] * 8, dtype=object), TypeError, r"dtype object"),
    ([0.1] * 7 + [None], TypeError, r"dtype object"),
    ([0.1] * 7 + [object()], TypeError, r"dtype object"),
    (np.ones(8, dtype=bool), TypeError, r"dtype bool"),
    ([[0.1] * 7, 0.5], ValueError, r"not an array of numbers"),
    (np.zeros(7), ValueError, r"shape \(7,\)"),
    (np.zeros((1, 8)), ValueError, r"shape \(1, 8\)"),
    (0.5, ValueError, r"shape \(\)"),
    (np.full(8, np.nan), ValueError, r"NaN or inf"),
], ids=lambda v: type(v).__name__ if not isinstance(v, (type, str)) else None)
def test_bad_actions_raise_naming_the_box(push, action, error_type, match):
    push.reset(seed=0)
    message = raises_exactly(error_type, lambda: push.step(action), match)
    if "NaN" not in message:
        assert "Box(-1.0, 1.0, (8,), float32)" in message and "7 joint-position deltas + 1 gripper command" in message
    # the refused action changed nothing: the episode goes on
    obs, *_ = push.step(np.zeros(8))
    assert np.isfinite(obs["observation"]).all()


@pytest.mark.parametrize("action", [np.zeros(8, dtype=np.int64), [0] * 8, np.zeros(8, dtype=np.float16),
                                    np.zeros(8, dtype=np.float32), tuple([0.0] * 8)],
                         ids=["int64", "int_list", "float16", "float32", "tuple"])
def test_real_actions_of_any_numeric_type_still_step(push, action):
    push.reset(seed=0)
    reference = gym.make("SkillEnvs/Push-Sawyer-v0")
    reference.reset(seed=0)
    assert np.array_equal(push.step(action)[0]["observation"], reference.step(np.zeros(8))[0]["observation"])


# ------------------------------------------------------------------------------ object positions
@pytest.mark.parametrize("env_id, xy, error_type, match", [
    ("SkillEnvs/Reach-Sawyer-v0", [[5.0, 0.0]], ValueError,
     r"red box at \(5\.000, 0\.000\) m is off the table; .*\[-0\.40, 0\.40\].*\|x\| <= 0\.380, \|y\| <= 0\.380"),
    ("SkillEnvs/Reach-Sawyer-v0", [[0.0, -0.39]], ValueError, r"red box at \(0\.000, -0\.390\) m is off the table"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [0.0, 1e6]], ValueError, r"green box .* is off the table"),
    ("SkillEnvs/Slide-BaxterLeft-v0", [[-0.5, 0.2], [0.0, 0.2]], ValueError, r"red box .* off the table"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [0.0, 0.0]], ValueError,
     r"red and green boxes are 0\.000 m apart \(centre to centre\); they must be at least 0\.057 m apart"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [0.04, 0.0]], ValueError, r"0\.040 m apart"),
    ("SkillEnvs/Slide-Sawyer-v0", [[0.05, 0.05], [0.06, 0.07]], ValueError, r"red and green boxes are 0\.022 m"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [0.1, 0.0j]], TypeError, r"dtype complex128"),
    ("SkillEnvs/Push-Sawyer-v0", [["0.0", "0.0"], ["0.1", "0.0"]], TypeError, r"dtype <U3"),
    ("SkillEnvs/Push-Sawyer-v0", "0 0 0.1 0", TypeError, r"options\['object_xy'\] is '0 0 0\.1 0' \(str\)"),
    ("SkillEnvs/Push-Sawyer-v0", {"red": (0, 0)}, TypeError, r"\(dict\).*\(red, green\)"),
    ("SkillEnvs/Push-Sawyer-v0", None, TypeError, r"is None"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [np.nan, 0.0]], ValueError, r"non-finite values"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0]], ValueError, r"shape \(1, 2\).*\(2, 2\)"),
    ("SkillEnvs/Push-Sawyer-v0", [[0.0, 0.0], [0.1]], ValueError, r"not an array of numbers"),
], ids=["reach_far", "reach_edge", "push_far", "slide_behind", "push_same_spot", "push_touching", "slide_overlap",
        "complex", "strings", "str", "dict", "none", "nan", "one_box", "ragged"])
def test_bad_object_xy_is_refused_before_the_reset(env_id, xy, error_type, match):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    state = env.unwrapped.data.qpos.copy()
    env.step(np.zeros(8))
    state = env.unwrapped.data.qpos.copy()
    raises_exactly(error_type, lambda: env.reset(seed=0, options={"object_xy": xy}), match)
    np.testing.assert_array_equal(env.unwrapped.data.qpos, state)  # nothing was reset
    env.step(np.zeros(8))  # and the episode goes on


@pytest.mark.parametrize("xy", [[[0.0, 0.0], [0.06, 0.0]], [[0.37, -0.37], [-0.37, 0.37]]],
                         ids=["just_apart", "opposite_corners"])
def test_object_xy_within_the_limits_is_placed(xy):
    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    env.reset(seed=0, options={"object_xy": np.array(xy)})
    np.testing.assert_allclose(env.unwrapped.object_positions()[:, :2], xy, atol=1e-12)


def test_object_xy_sampling_is_unchanged_by_the_checks():
    a, b = gym.make("SkillEnvs/Push-Sawyer-v0"), gym.make("SkillEnvs/Push-Sawyer-v0")
    a.reset(seed=4)
    xy = a.unwrapped.object_positions()[:, :2].copy()
    b.reset(seed=4, options={"object_xy": xy})
    # the same rng stream is drawn either way: the next episodes agree too
    assert np.array_equal(a.reset()[0]["observation"], b.reset()[0]["observation"])


# --------------------------------------------------------------------------------- compute_reward
@pytest.fixture(scope="module")
def steps():
    env = gym.make("SkillEnvs/Push-Sawyer-v0")
    env.reset(seed=1)
    out = [env.step(env.action_space.sample()) for _ in range(5)]
    return env.unwrapped, out


def _batch(steps, n=5):
    achieved = np.stack([s[0]["achieved_goal"] for s in steps[:n]])
    desired = np.stack([s[0]["desired_goal"] for s in steps[:n]])
    return achieved, desired, [s[4] for s in steps[:n]]


@pytest.mark.parametrize("case, error_type, match", [
    ("fewer_desired", ValueError, r"achieved_goal has shape \(5, 3\) but desired_goal \(4, 3\); expected the same"),
    ("fewer_infos", ValueError, r"3 infos for goals of shape \(5, 3\); expected one info dict per row"),
    ("more_infos", ValueError, r"7 infos for goals of shape \(5, 3\)"),
    ("infos_for_one_step", ValueError, r"2 infos for goals of shape \(3,\)"),
    ("broadcast_desired", ValueError, r"achieved_goal has shape \(5, 3\) but desired_goal \(3,\)"),
    ("two_d_goals", ValueError, r"achieved_goal has shape \(5, 2\); expected \(3,\) or \(batch, 3\)"),
    ("scalar_goal", ValueError, r"achieved_goal has shape \(\)"),
    ("complex_goals", TypeError, r"desired_goal has dtype complex128"),
    ("text_goals", TypeError, r"achieved_goal has dtype <U"),
    ("info_string", TypeError, r"info is a str; expected the step's info dict"),
    ("info_none", TypeError, r"info is a NoneType"),
    ("ragged_goals", ValueError, r"achieved_goal is not an array of numbers"),
])
def test_compute_reward_with_inputs_that_do_not_line_up(steps, case, error_type, match):
    env, out = steps
    achieved, desired, infos = _batch(out)
    args = {
        "fewer_desired": (achieved, desired[:4], infos),
        "fewer_infos": (achieved, desired, infos[:3]),
        "more_infos": (achieved, desired, infos + infos[:2]),
        "infos_for_one_step": (achieved[0], desired[0], infos[:2]),
        "broadcast_desired": (achieved, desired[0], infos),
        "two_d_goals": (achieved[:, :2], desired[:, :2], infos),
        "scalar_goal": (1.0, 1.0, infos[0]),
        "complex_goals": (achieved, desired + 1j, infos),
        "text_goals": (achieved.astype(str), desired, infos),
        "info_string": (achieved, desired, "eef_pos"),
        "info_none": (achieved[0], desired[0], None),
        "ragged_goals": ([[0.0, 0.0, 0.0], [0.0]], desired[:2], infos[:2]),
    }[case]
    raises_exactly(error_type, lambda: env.compute_reward(*args), match)


def test_compute_reward_batches_that_line_up_still_work(steps):
    env, out = steps
    achieved, desired, infos = _batch(out)
    rewards = np.array([s[1] for s in out])
    np.testing.assert_allclose(env.compute_reward(achieved, desired, infos), rewards, atol=1e-12)
    np.testing.assert_allclose(env.compute_reward(achieved, desired, np.array(infos)), rewards, atol=1e-12)
    assert env.compute_reward(achieved[2], desired[2], infos[2]) == out[2][1]
    # one dict for a whole batch: its end-effector position for every row
    one = env.compute_reward(achieved, desired, infos[0])
    assert one.shape == (5,) and one[0] == out[0][1]
