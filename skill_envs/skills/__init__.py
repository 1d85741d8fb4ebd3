"""Learned skill spaces: the TVI skill model's networks and the frozen :class:`SkillModel` API."""

from skill_envs.skills.model import (
    ActionMapping,
    Normaliser,
    SkillModel,
    SkillModelConfig,
    SkillModelError,
    SkillPrior,
    fit_skill_prior,
    greedy_boundaries,
    load_skill_model,
    shipped_model_path,
)

__all__ = [
    "ActionMapping", "Normaliser", "SkillModel", "SkillModelConfig", "SkillModelError", "SkillPrior", "fit_skill_prior", "greedy_boundaries",
    "load_skill_model", "shipped_model_path",
]
