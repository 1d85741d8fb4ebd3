"""A *diagnostic* translator that reads ground-truth skill labels: how far could a better translator go?

:class:`LabelOracleTranslator` is **not** a translation method (it uses the labels that the methods must
never see). It answers one question about Table 2: would zero-shot transfer improve if the translator's
label-level correspondence were perfect? For a source skill ``z`` it

1. takes the label of ``z``'s nearest skill in the source corpus (``z`` from a policy is not a corpus skill);
2. translates ``z`` with a base translator (default: the shipped ``density`` one);
3. returns the target corpus skill nearest to that translation among the target skills of that same label.

So it keeps the base translator's geometry within a label and corrects its label errors: on the source
corpus its label accuracy is ~100% (the nearest source skill of a corpus skill is itself). Its output is
always a real target skill (on the target's skill manifold).

Registered as ``label-oracle`` (entry point ``skill_envs.translators``), so the transfer harness runs it by
name: ``skill-bench transfer --pair BaxterLeft->Sawyer --task Reach --seed 0 --translator label-oracle
--methods source hrl zero_shot zero_shot_open_loop``. It encodes ``<corpus_dir>/<robot>.hdf5`` with the
shipped skill models (the cache of :func:`benchmarks.experiments.skill_spaces.load_skill_space`), so the corpora must be
there (``skill-bench collect``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from agents.translators.tuples import SkillCorpus
from benchmarks.experiments.skill_spaces import load_skill_space
from skill_envs.translators import Translator, TranslatorError, load_translator, make_translator, register_translator

CHUNK = 2048
"""Query rows per ``torch.cdist`` block."""


class LabelOracleTranslator(Translator):
    """Base translation snapped to the nearest target skill of the source skill's true label (diagnostic).

    Args:
        source_robot, target_robot, z_dim: as every translator.
        base: the base translator, a registered name (default the shipped ``density``) or a translator file.
        corpus_dir: folder of the labelled corpora ``<robot>.hdf5``.
    """

    def __init__(self, source_robot: str, target_robot: str, z_dim: int, base: str = "density",
                 corpus_dir: str = "data"):
        super().__init__(source_robot, target_robot, z_dim)
        self.base_spec, self.corpus_dir = str(base), str(corpus_dir)
        if Path(self.base_spec).suffix == ".pt":
            self.base = load_translator(self.base_spec, source_robot=source_robot, target_robot=target_robot,
                                        z_dim=z_dim)
        else:
            self.base = make_translator(self.base_spec, source_robot=source_robot, target_robot=target_robot,
                                        z_dim=z_dim)
        source, target = (self._corpus(robot) for robot in (source_robot, target_robot))
        for corpus in (source, target):
            if corpus.z_dim != self.z_dim:
                raise TranslatorError(f"label-oracle: {corpus.robot} skills are {corpus.z_dim}-D, not {self.z_dim}")
        self.register_buffer("source_skills", torch.as_tensor(source.skills(), dtype=torch.float32))
        self.register_buffer("source_labels", torch.as_tensor(source.skill_labels()))
        self.register_buffer("target_skills", torch.as_tensor(target.skills(), dtype=torch.float32))
        self.register_buffer("target_labels", torch.as_tensor(target.skill_labels()))

    def _corpus(self, robot: str) -> SkillCorpus:
        path = Path(self.corpus_dir) / f"{robot}.hdf5"
        if not path.is_file():
            raise FileNotFoundError(f"label-oracle needs the labelled corpus {path}: run `skill-bench collect` or "
                                    "pass corpus_dir")
        corpus = load_skill_space(path, robot).skill_corpus(with_labels=True)
        if corpus.labels is None:
            raise TranslatorError(f"label-oracle: the corpus {path} has no skill labels")
        return corpus

    def config(self) -> dict[str, Any]:
        return super().config() | {"base": self.base_spec, "corpus_dir": self.corpus_dir}

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        z = z.to(torch.float32)
        with torch.no_grad():
            labels = torch.cat([torch.cdist(part, self.source_skills).argmin(1) for part in z.split(CHUNK)])
            labels = self.source_labels[labels]
            moved = self.base(z).to(torch.float32)
            picks = []
            for part, lab in zip(moved.split(CHUNK), labels.split(CHUNK)):
                distance = torch.cdist(part, self.target_skills)
                distance[lab[:, None] != self.target_labels[None, :]] = float("inf")
                picks.append(distance.argmin(1))
            out = self.target_skills[torch.cat(picks)].clone()
            # a label the target corpus lacks: keep the base translation
            missing = ~torch.isin(labels, self.target_labels)
            out[missing] = moved[missing]
        return out


register_translator("label-oracle", LabelOracleTranslator)  # also its entry point: either way, one class

__all__ = ["LabelOracleTranslator"]
