"""Wrappers of the transfer harness: :class:`TranslatedSkillWrapper` lets source-robot skills drive a target robot."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from skill_envs.skills.model import ROBOTS, SkillModelError, load_skill_model
from skill_envs.translators import Translator, TranslatorError, known_robots


class TranslatedSkillWrapper(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Makes a target robot's skill-latent env accept the *source* robot's skills.

    Each action is a source skill ``z_S``; the wrapper passes ``clip(translator.translate(z_S))`` to the
    target env, clipped to the target env's action bounds. The action space is the source robot's skill
    space: ``Box(-source_bound, source_bound, (translator.z_dim,))``.

    A target env whose actions are not raw skills (``skill_action="whitened"``, ``"prior"`` or ``"effect"``)
    gets the action that runs the translated skill, or the nearest one (its ``action_from_skill``; under
    ``"effect"`` the effect the robot's chart predicts for the skill, whose chart skill the env then runs).

    ``source_bound`` is the source skill space's bound (``SkillModel.config.z_bound`` of the source robot's
    model); by default the shipped source model's, or, for a robot without one, the target env's bounds.

    The target env must expose ``env.unwrapped.skill_model`` with ``.robot`` (str) and ``.z_dim`` (int) and
    have a 1-D ``Box`` action space of size ``z_dim``, or another 1-D ``Box`` and an ``action_from_skill``. A
    translator for another target robot or another z dim fails at construction; a non-finite action or
    translation fails at :meth:`step`.

    Args:
        env: the target robot's skill-latent env, e.g. ``gym.make("SkillEnvs/Push-Sawyer-Skill-v0")``.
        translator: a :class:`skill_envs.translators.Translator` with ``target_robot`` equal to the env's robot.

    Example::

        import gymnasium as gym
        import skill_envs
        from skill_envs.translators import load_translator
        from skill_envs.wrappers import TranslatedSkillWrapper

        target = gym.make("SkillEnvs/Push-Sawyer-Skill-v0")
        translator = load_translator("baxterleft_to_sawyer.pt", target_robot="Sawyer")
        env = TranslatedSkillWrapper(target, translator)
        obs, info = env.reset(seed=0)
        obs, reward, terminated, truncated, info = env.step(source_policy(obs))  # a BaxterLeft skill
    """

    def __init__(self, env: gym.Env, translator: Translator, source_bound: float | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, translator=translator, source_bound=source_bound)
        gym.ActionWrapper.__init__(self, env)
        if not isinstance(translator, Translator):
            raise TranslatorError(f"TranslatedSkillWrapper: translator must be a Translator, got {type(translator)!r}")
        skill_model = getattr(env.unwrapped, "skill_model", None)
        if skill_model is None:
            raise TranslatorError(
                f"TranslatedSkillWrapper: {env.unwrapped!r} has no skill_model; wrap a skill-latent env "
                "(SkillEnvs/<Task>-<Robot>-Skill-v0), not a low-level one"
            )
        robot, z_dim = getattr(skill_model, "robot", None), getattr(skill_model, "z_dim", None)
        if translator.target_robot != robot:
            raise TranslatorError(
                f"TranslatedSkillWrapper: translator targets robot {translator.target_robot!r} but the env's "
                f"skill model is for robot {robot!r}; use a {translator.source_robot}->{robot} translator"
            )
        if translator.z_dim != z_dim:
            raise TranslatorError(
                f"TranslatedSkillWrapper: translator z_dim {translator.z_dim} != the env skill model's "
                f"z_dim {z_dim!r}"
            )
        target_space = env.action_space
        converts = getattr(env.unwrapped, "action_from_skill", None) is not None
        if not isinstance(target_space, spaces.Box) or len(target_space.shape) != 1 or (
                target_space.shape != (z_dim,) and not converts):
            raise TranslatorError(
                f"TranslatedSkillWrapper: the env's action space must be Box(shape=({z_dim},)), or a 1-D Box of an "
                f"env with action_from_skill, got {target_space}"
            )
        self.translator = translator
        _warn_if_other_model(translator, skill_model)
        if source_bound is None:
            if translator.source_robot not in known_robots():  # no skill model to read the bound from
                raise TranslatorError(
                    f"TranslatedSkillWrapper: the translator's source robot {translator.source_robot!r} is not a "
                    f"robot of skill_envs (known robots: {known_robots()}), so its skill space's bound is unknown; "
                    "pass source_bound= (its SkillModel.config.z_bound), or a translator from a known robot"
                )
            source_bound = _shipped_bound(translator.source_robot)
        if source_bound is None:
            if target_space.shape != (z_dim,):
                raise TranslatorError(
                    f"TranslatedSkillWrapper: the env's actions are not skills ({target_space}), so they give no "
                    "bound for the source's skills; pass source_bound= (the source SkillModel.config.z_bound)")
            low, high = target_space.low.copy(), target_space.high.copy()
        else:
            if (isinstance(source_bound, (bool, np.bool_)) or not isinstance(source_bound, (int, float, np.number))
                    or not np.isfinite(source_bound) or source_bound <= 0):
                raise TranslatorError(f"TranslatedSkillWrapper: source_bound {source_bound!r} must be a positive "
                                      "finite number (the source skill space's z_bound)")
            low = np.full(z_dim, -source_bound, dtype=target_space.dtype)
            high = np.full(z_dim, source_bound, dtype=target_space.dtype)
        self.action_space = spaces.Box(low=low, high=high, shape=(translator.z_dim,), dtype=target_space.dtype)

    def action(self, action: np.ndarray) -> np.ndarray:
        """Translates one source skill into the target env's (clipped) skill."""
        source = np.asarray(action, dtype=np.float64)
        if source.shape != self.action_space.shape:
            raise TranslatorError(
                f"TranslatedSkillWrapper: expected a source skill of shape {self.action_space.shape}, "
                f"got shape {source.shape}"
            )
        if not np.all(np.isfinite(source)):
            raise TranslatorError(f"TranslatedSkillWrapper: source skill has non-finite values: {source}")
        target = np.asarray(self.translator.translate(source.astype(np.float32)), dtype=np.float64)
        if not np.all(np.isfinite(target)):
            raise TranslatorError(
                f"TranslatedSkillWrapper: {type(self.translator).__name__} "
                f"({self.translator.source_robot}->{self.translator.target_robot}) returned a non-finite "
                f"translation {target} for source skill {source}"
            )
        space = self.env.action_space
        to_action = getattr(self.env.unwrapped, "action_from_skill", None)
        if to_action is not None:  # e.g. a whitened skill env: the action that runs the translated skill
            return to_action(target)
        return np.clip(target, space.low, space.high).astype(space.dtype)


__all__ = ["TranslatedSkillWrapper"]


def _shipped_bound(robot: str) -> float | None:
    """``z_bound`` of the skill model shipped for ``robot``, or ``None`` when there is none."""
    if robot not in ROBOTS:
        return None
    try:
        return float(load_skill_model(robot).config.z_bound)
    except SkillModelError:
        return None


def _warn_if_other_model(translator: Translator, skill_model) -> None:
    """Warns when ``translator`` was trained on another file of the target robot's skill model.

    A translator maps into one particular skill space; a retrained model of the same robot has another
    one, so its translations land on arbitrary skills. The trainers store each skill model's ``sha256`` in
    the translator's metadata; a translator without it (or a model built in memory) is not checked.
    """
    robot = translator.target_robot
    trained = (getattr(translator, "metadata", None) or {}).get("skill_models", {}).get(robot) or {}
    expected, actual = trained.get("sha256"), getattr(skill_model, "file_sha256", None)
    if expected and actual and expected != actual:
        warnings.warn(
            f"TranslatedSkillWrapper: the {translator.source_robot}->{robot} translator was trained on the {robot} "
            f"skill model with sha256 {expected[:12]}..., but the env runs the one with sha256 {actual[:12]}...; "
            "its translations point into another skill space. Retrain the translator on this model "
            "(skill-bench train-translator / skill-bench evaluate --ship) or make the env with skill_model= the "
            "model file it was trained on",
            UserWarning, stacklevel=3,
        )
