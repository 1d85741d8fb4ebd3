"""What a cell reads: the skill model of each robot and the translator, with the fingerprints that key its
stored results (a changed model or translator re-runs what depends on it)."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from agents.transfer import task_skill_env
from benchmarks.experiments.transfer.config import BUILTIN_UNTRAINED, CellConfig
from skill_envs.common import file_sha256
from skill_envs.skills.model import shipped_model_path
from skill_envs.translators import Translator, available_translators, load_translator, make_translator

HASH_DIGITS = 16
"""Hex digits kept of the skill model and translator hashes stored in ``results.json``."""


def translator_fingerprint(translator: Translator) -> str:
    """Hash of a translator's class, config and weights."""
    digest = hashlib.sha256(type(translator).__qualname__.encode())
    digest.update(json.dumps(translator.config(), sort_keys=True, default=str).encode())
    for key, value in sorted(translator.state_dict().items()):
        digest.update(key.encode())
        digest.update(value.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:HASH_DIGITS]


def skill_model_path(robot: str, overrides: dict[str, str]) -> Path:
    """The skill model file of ``robot``: its override, else the shipped one (``FileNotFoundError`` if absent)."""
    path = Path(overrides[robot]) if robot in overrides else shipped_model_path(robot)
    if not path.is_file():
        raise FileNotFoundError(
            f"no skill model for {robot} at {path}: train one (skill-bench train-skills) or pass "
            f"--skill-model {robot}=PATH"
        )
    return path


def resolve_translator(spec: str, source: str, target: str, z_dim: int,
                       translator_dir: str | Path) -> tuple[Translator, str]:
    """``(translator, label)`` for a ``--translator`` value (see :attr:`CellSpec.translator`)."""
    robots = {"source_robot": source, "target_robot": target, "z_dim": z_dim}
    path = Path(spec)
    if path.suffix == ".pt" or path.is_file():
        return load_translator(path, **robots), _safe_label(path.stem)
    if spec in BUILTIN_UNTRAINED:
        return make_translator(spec, **robots), spec
    candidate = Path(translator_dir) / spec / f"{source}_to_{target}.pt"
    if candidate.is_file():
        return load_translator(candidate, **robots), _safe_label(spec)
    if spec == "density" or spec in available_translators():
        # the shipped density translator, or any registered (plugin) translator built by name
        return make_translator(spec, **robots), _safe_label(spec)
    raise FileNotFoundError(
        f"--translator {spec!r}: no file {candidate} for {source}->{target}. Pass a translator file path, "
        f"put the trained file there (or set --translator-dir), or use one of {list(BUILTIN_UNTRAINED)} "
        f"(registered translator classes: {available_translators()})"
    )


def _safe_label(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text) or "translator"


class CellInputs:
    """The skill models (paths, hashes) and the translator (label, hash) of one cell."""

    def __init__(self, config: CellConfig):
        c = config
        self.models = {r: skill_model_path(r, c.skill_models) for r in {c.source, c.target}}
        """Robot -> skill model file."""
        self.model_hashes = {r: file_sha256(p)[:HASH_DIGITS] for r, p in self.models.items()}
        """Robot -> the model file's hash."""
        probe = task_skill_env(c.target, c.task, str(self.models[c.target]))
        self.z_dim = int(probe.unwrapped.skill_model.z_dim)
        """Skill dimension of the target robot's model (the translator's output)."""
        self.target_has_prior = probe.unwrapped.skill_model.prior is not None
        """Whether the target's model has a skill prior (so its skill env can take whitened actions)."""
        probe.close()
        self.translator, self.translator_label = resolve_translator(
            c.translator, c.source, c.target, self.z_dim, c.translator_dir)
        self.translator_hash = translator_fingerprint(self.translator)
        """:func:`translator_fingerprint` of the translator."""

    def provenance(self) -> dict:
        """The ``skill_models`` and ``translator`` entries of ``results.json``."""
        return {
            "skill_models": {r: {"path": str(p), "sha256": self.model_hashes[r]} for r, p in self.models.items()},
            "translator": {"class": type(self.translator).__name__, "config": self.translator.config(),
                           "sha256": self.translator_hash},
        }
