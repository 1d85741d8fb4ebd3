"""Translator training: the paper's density-matching method and its adversarial baselines.

Every trainer takes two :class:`SkillCorpus` objects (source, target) and a typed config, reads only their
robots and skill sequences (never labels), and returns a :class:`TrainResult` whose ``translator`` is a
:class:`skill_envs.translators.MLPTranslator`. :func:`train_translator` picks a trainer by name.

State-based imitation (:mod:`agents.translators.state_imitation`: decode source skills to an end-effector path
in the source simulator, follow it with IK on the target robot, encode with the target encoder, regress) needs
the simulator and both skill models, so it has its own entry point, :func:`train_state_imitation`, and is not
in :data:`TRAINERS`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable

from agents.translators.adversarial import AdversarialConfig, train_cyclegan, train_domain_adversarial
from agents.translators.common import (
    RestartRecord,
    SkillSpace,
    Standardization,
    TrainResult,
    fold_standardization,
    skill_space,
)
from agents.translators.density import DensityConfig, density_objective, train_density
from agents.translators.gmm import AUTHORS_KERNEL_STD, PAPER_KERNEL_STD, gmm_log_density
from agents.translators.state_imitation import StateImitationConfig, train_state_imitation
from agents.translators.tuples import SkillCorpus, SkillTuples, segment_skills, skill_tuples

TRAINERS: dict[str, tuple[Callable[..., TrainResult], type]] = {
    "density": (train_density, DensityConfig),
    "domain-adversarial": (train_domain_adversarial, AdversarialConfig),
    "cyclegan": (train_cyclegan, AdversarialConfig),
}


def train_translator(
    method: str, source: SkillCorpus, target: SkillCorpus, config: Any = None, **overrides: Any
) -> TrainResult:
    """Trains ``method`` (a key of :data:`TRAINERS`) with ``config`` (or its default) updated by ``overrides``."""
    if method not in TRAINERS:
        raise ValueError(f"unknown translator trainer {method!r}; known: {sorted(TRAINERS)}")
    train, config_cls = TRAINERS[method]
    if config is None:
        config = config_cls(**overrides)
    elif overrides:
        config = replace(config, **overrides)
    if not isinstance(config, config_cls):
        raise TypeError(f"{method} takes a {config_cls.__name__}, got {type(config).__name__}")
    return train(source, target, config)


__all__ = [
    "AUTHORS_KERNEL_STD",
    "AdversarialConfig",
    "DensityConfig",
    "PAPER_KERNEL_STD",
    "RestartRecord",
    "SkillCorpus",
    "SkillSpace",
    "SkillTuples",
    "Standardization",
    "StateImitationConfig",
    "TRAINERS",
    "TrainResult",
    "density_objective",
    "fold_standardization",
    "gmm_log_density",
    "segment_skills",
    "skill_space",
    "skill_tuples",
    "train_cyclegan",
    "train_density",
    "train_domain_adversarial",
    "train_state_imitation",
    "train_translator",
]
