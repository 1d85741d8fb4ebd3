"""The ``speed`` stage of the suites: env step rates (:mod:`benchmarks.speed.env_speed`), the skill-latent
envs' policy overhead (:mod:`benchmarks.speed.skill_env_speed`) and translator training speed
(:mod:`benchmarks.speed.translator_speed`), with their leaderboard sections."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.speed import skill_env_speed, translator_speed
from benchmarks.speed.env_speed import SpeedConfig, render_markdown, run_benchmark
from benchmarks.speed.skill_env_speed import SkillSpeedConfig
from benchmarks.speed.translator_speed import TranslatorSpeedConfig
from skill_envs.common import atomic_write_json


@dataclass(frozen=True)
class SpeedStage(Stage):
    """Env step rates (:mod:`benchmarks.speed.env_speed`), skill-env overhead and translator training speed."""

    name: ClassVar[str] = "speed"
    env: SpeedConfig = field(default_factory=SpeedConfig)
    """The env step-rate benchmark. Its JSON goes in the stage folder, with no leaderboard and no progress
    output, whatever its ``out``, ``leaderboard`` and ``progress`` say."""
    skill: SkillSpeedConfig | None = None
    """The skill-latent envs' policy overhead on their shipped models (None: skipped)."""
    translator: TranslatorSpeedConfig | None = None
    """Density-translator training speed (None: skipped)."""

    def run(self, ctx: StageContext) -> dict[str, Any]:
        config = dataclasses.replace(self.env, out=ctx.dir / "env_speed.json", leaderboard=None, progress=False)
        run_benchmark(config, command=ctx.command)
        files = [ctx.ref(ctx.dir / "env_speed.json")]
        out: dict[str, Any] = {"env_speed": files[0]}
        if self.skill is not None:
            atomic_write_json(ctx.dir / "skill_env_speed.json", skill_env_speed.benchmark(self.skill, ctx.command))
            out["skill_env_speed"] = ctx.ref(ctx.dir / "skill_env_speed.json")
            files.append(out["skill_env_speed"])
        if self.translator is not None:
            report = translator_speed.measure(self.translator)
            atomic_write_json(ctx.dir / "translator_speed.json", {"command": ctx.command, **report})
            out["translator_speed"] = ctx.ref(ctx.dir / "translator_speed.json")
            files.append(out["translator_speed"])
        return {**out, "files": files}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "see the env_speed section"

    section_names: ClassVar[tuple[str, ...]] = ("env_speed", "skill_env_speed", "translator_speed")

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        out = {"env_speed": render_markdown(done.load(done.outputs["env_speed"]))}
        if "skill_env_speed" in done.outputs:
            out["skill_env_speed"] = skill_env_speed.section_body(done.load(done.outputs["skill_env_speed"]))
        if "translator_speed" in done.outputs:
            out["translator_speed"] = translator_speed.section_body(done.load(done.outputs["translator_speed"]))
        return out

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        speed = done.load(done.outputs["env_speed"])
        return [[f"env speed {key} (worst env)", f"{s['min']:.2f}x", f">= {s['target']}x"]
                for key, s in speed["summary"].items()]


__all__ = ["SpeedStage"]
