"""Policy files load without running code from them: every pickled entry is rebuilt, none is unpickled."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile

import numpy as np
import pytest

from agents import hrl
from agents.transfer import task_skill_env


class _Boom:
    def __reduce__(self):  # unpickling this runs code: the loader must never do it
        return (exec, ("import pathlib; pathlib.Path('PWNED').write_text('ran')",))


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    root = tmp_path_factory.mktemp("policy")
    env = task_skill_env("Sawyer", "Reach")
    config = hrl.HRLConfig(seed=0, episodes_per_update=1, episodes=1)
    model = hrl.make_ppo(env, config)
    path = hrl.save_policy(model, root / "policy.zip")
    return path, config, env, model


def _rewrite(src, dest, change):
    with zipfile.ZipFile(src) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    change(data)
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(dest, "w") as archive:
        for name, blob in members.items():
            archive.writestr(name, blob)
    return dest


def test_a_saved_policy_loads_to_the_same_actions(saved):
    path, config, env, model = saved
    assert "policy_class" in hrl.pickled_entries(path) and "action_space" in hrl.pickled_entries(path)
    loaded = hrl.load_policy(path, env.observation_space, env.action_space, device="cpu")
    obs = np.random.default_rng(0).normal(size=(4, *env.observation_space.shape)).astype(np.float32)
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    kwargs, learning_rate, clip_range = hrl.file_settings(path)  # read as text, equal to the config's
    assert kwargs == hrl.policy_kwargs(config) and (learning_rate, clip_range) == (config.learning_rate,
                                                                                  config.clip_range)


def test_settings_outside_the_known_ones_are_refused(saved, tmp_path):
    path, _, env, _ = saved
    odd = _rewrite(path, tmp_path / "odd.zip", lambda d: d["policy_kwargs"].__setitem__(
        "activation_fn", "<class 'os.system'>"))
    with pytest.raises(hrl.PolicyFileError, match="not those agents.hrl.make_ppo writes"):
        hrl.load_policy(odd, env.observation_space, env.action_space)


def test_a_pickled_payload_in_a_known_entry_is_never_unpickled(saved, tmp_path, monkeypatch):
    path, config, env, _ = saved
    monkeypatch.chdir(tmp_path)
    payload = {":type:": "<class 'x'>", ":serialized:": base64.b64encode(pickle.dumps(_Boom())).decode()}
    bad = _rewrite(path, tmp_path / "known.zip", lambda d: d.__setitem__("policy_class", payload))
    hrl.load_policy(bad, env.observation_space, env.action_space, config, device="cpu")
    assert not (tmp_path / "PWNED").exists()


def test_an_unknown_pickled_entry_is_refused_by_name(saved, tmp_path, monkeypatch):
    path, config, env, _ = saved
    monkeypatch.chdir(tmp_path)
    payload = {":type:": "<class 'x'>", ":serialized:": base64.b64encode(pickle.dumps(_Boom())).decode()}
    bad = _rewrite(path, tmp_path / "unknown.zip", lambda d: d.__setitem__("surprise", payload))
    with pytest.raises(hrl.PolicyFileError, match=r"pickled entries \['surprise'\].*delete it to train it again"):
        hrl.load_policy(bad, env.observation_space, env.action_space, config, device="cpu")
    assert not (tmp_path / "PWNED").exists()


def test_a_file_that_is_not_a_policy_is_a_clear_error(tmp_path, saved):
    _, config, env, _ = saved
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(hrl.PolicyFileError, match="is not an SB3 policy file"):
        hrl.load_policy(junk, env.observation_space, env.action_space)
