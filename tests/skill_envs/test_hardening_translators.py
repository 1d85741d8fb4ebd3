"""Translator robot names: a misspelt robot of skill_envs is refused listing the known robots; where a skill model
or a shipped file is looked up (density, the wrapper's source bound) only the known robots work."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from skill_envs.translators import (
    IdentityTranslator,
    MLPTranslator,
    RandomTranslator,
    TranslatorError,
    check_robot_name,
    known_robots,
    load_shipped_translator,
    load_translator,
    make_translator,
)
from skill_envs.wrappers import TranslatedSkillWrapper

KNOWN = r"known robots: \['BaxterLeft', 'BaxterRight', 'Sawyer'\]"


def raises_exactly(error_type, call, match):
    with pytest.raises(error_type, match=match) as info:
        call()
    assert type(info.value) is error_type, f"{type(info.value).__name__}: {info.value}"
    assert isinstance(info.value, ValueError)  # TranslatorError is a ValueError
    return str(info.value)


MISSPELT = [
    ("sawyer", "'Sawyer'"), ("SAWYER", "'Sawyer'"), (" Sawyer", "'Sawyer'"), ("Sawyr", "'Sawyer'"),
    ("Sawyer2", "'Sawyer'"), ("baxter_left", "'BaxterLeft'"), ("Baxter-Right", "'BaxterRight'"),
    ("BaxterLft", "'BaxterLeft'"), ("BaxterLeftArm", "'BaxterLeft'"), ("baxterright ", "'BaxterRight'"),
    ("Baxter", "'BaxterLeft' or 'BaxterRight'"),
]


@pytest.mark.parametrize("name, meant", MISSPELT, ids=[m[0].strip() or "space" for m in MISSPELT])
@pytest.mark.parametrize("role", ["source_robot", "target_robot"])
def test_misspelt_robot_is_refused_everywhere_a_translator_is_made(name, meant, role):
    robots = {"source_robot": "BaxterLeft", "target_robot": "Sawyer", role: name}
    for make in (lambda: IdentityTranslator(robots["source_robot"], robots["target_robot"], 16),
                 lambda: RandomTranslator(robots["source_robot"], robots["target_robot"], 16, seed=0),
                 lambda: MLPTranslator(robots["source_robot"], robots["target_robot"], 16),
                 lambda: make_translator("identity", **robots, z_dim=16),
                 lambda: make_translator("mlp", **robots, z_dim=16),
                 lambda: make_translator("density", **robots)):
        message = raises_exactly(TranslatorError, make, KNOWN)
        assert f"{role}={name!r} is not a robot of skill_envs (did you mean {meant}?)" in message


@pytest.mark.parametrize("name", ["", None, 3, ["Sawyer"], b"Sawyer"])
def test_robot_names_that_are_not_strings(name):
    message = raises_exactly(TranslatorError, lambda: IdentityTranslator(name, "Sawyer", 16), KNOWN)
    assert f"source_robot must be a non-empty robot name, got {name!r}" in message


@pytest.mark.parametrize("name", ["Atlas", "Panda", "UR5", "../../etc/passwd", "Sawyer/../BaxterLeft"])
def test_density_needs_known_robots_and_never_leaves_the_shipped_folder(name):
    for call in (lambda: make_translator("density", source_robot=name, target_robot="Sawyer"),
                 lambda: load_shipped_translator("BaxterLeft", name)):
        raises_exactly(TranslatorError, call, rf"is not a robot of skill_envs.*{KNOWN}")


def test_custom_robot_names_stay_available_for_synthetic_skill_spaces():
    # the translator trainers' synthetic pairs (SourceBot / TargetBot) and third-party robots
    for source, target in (("SourceBot", "TargetBot"), ("a", "b"), ("Atlas", "Sawyer")):
        assert make_translator("identity", source_robot=source, target_robot=target, z_dim=4).source_robot == source
    assert check_robot_name("Sawyer", "target_robot", known_only=True) == "Sawyer"
    assert known_robots() == ["BaxterLeft", "BaxterRight", "Sawyer"]


def test_load_translator_with_a_misspelt_expected_robot(tmp_path):
    path = IdentityTranslator("BaxterLeft", "Sawyer", 16).save(tmp_path / "t.pt")
    raises_exactly(TranslatorError, lambda: load_translator(path, target_robot="sawyer"),
                   rf"target_robot='sawyer' is not a robot of skill_envs \(did you mean 'Sawyer'\?\)")
    assert load_translator(path, target_robot="Sawyer").target_robot == "Sawyer"


def test_a_file_with_a_misspelt_robot_names_the_file(tmp_path):
    import torch

    path = IdentityTranslator("BaxterLeft", "Sawyer", 16).save(tmp_path / "t.pt")
    payload = torch.load(path, weights_only=True)
    payload["config"]["source_robot"] = "baxterleft"
    torch.save(payload, path)
    message = raises_exactly(TranslatorError, lambda: load_translator(path), r"cannot rebuild IdentityTranslator")
    assert str(path) in message and "did you mean 'BaxterLeft'" in message


# ------------------------------------------------------------------------------------ the wrapper
class FakeSkillEnv(gym.Env):
    def __init__(self, robot: str = "Sawyer", z_dim: int = 16):
        self.skill_model = SimpleNamespace(robot=robot, z_dim=z_dim)
        self.action_space = spaces.Box(-2.0, 2.0, (z_dim,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(3, np.float32), {}

    def step(self, action):
        return np.zeros(3, np.float32), 0.0, False, False, {}


@pytest.mark.parametrize("source", ["Atlas", "SourceBot", "Panda"])
def test_wrapper_refuses_a_custom_source_robot_without_a_bound(source):
    translator = IdentityTranslator(source, "Sawyer", 16)
    raises_exactly(TranslatorError, lambda: TranslatedSkillWrapper(FakeSkillEnv(), translator),
                   rf"source robot {source!r} is not a robot of skill_envs \({KNOWN}\), so its skill space's bound "
                   r"is unknown; pass source_bound=")
    wrapped = TranslatedSkillWrapper(FakeSkillEnv(), translator, source_bound=1.5)  # an explicit bound works
    assert wrapped.action_space.high[0] == np.float32(1.5)


@pytest.mark.parametrize("bound", ["2", True, np.nan, np.inf, 0, -1.0, [2.0]])
def test_wrapper_source_bound_must_be_a_positive_number(bound):
    translator = IdentityTranslator("BaxterLeft", "Sawyer", 16)
    raises_exactly(TranslatorError, lambda: TranslatedSkillWrapper(FakeSkillEnv(), translator, source_bound=bound),
                   r"source_bound .* must be a positive finite number")


def test_wrapper_with_a_misspelt_env_robot_names_both():
    translator = IdentityTranslator("BaxterLeft", "Sawyer", 16)
    raises_exactly(TranslatorError, lambda: TranslatedSkillWrapper(FakeSkillEnv(robot="sawyer"), translator),
                   r"translator targets robot 'Sawyer' but the env's skill model is for robot 'sawyer'")
