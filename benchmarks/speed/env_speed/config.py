"""What the env speed benchmark measures (:class:`SpeedConfig`), its targets and its fixed names."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import skill_envs
from skill_envs.registration import SHIPPED_SKILL_LENGTH
from skill_envs.scene import N_SUBSTEPS

SECTION = "env_speed"
"""Name of the leaderboard section and of the result's ``benchmark`` field."""
SCHEMA_VERSION = 1
DEFAULT_ASYNC_ENV = "SkillEnvs/Push-Sawyer-v0"
DEFAULT_NATIVE_NUM_ENVS = (2, 8, 32)
"""``skill-bench speed``'s default sub-env counts of the native / Sync vector env rows."""
DEFAULT_SKILL_NATIVE_ENV = "SkillEnvs/Push-Sawyer-Skill-v0"
"""``skill-bench speed``'s default skill env of the native vector skill env row."""
SKILL_STEP_LOW_LEVEL_STEPS = SHIPPED_SKILL_LENGTH  # a skill step is H = 14 low-level steps: skill rows time steps // H
FETCH_ID = "FetchPush-v4"
ROBOSUITE_REFS = {"Sawyer": ("Lift", "Sawyer"), "Baxter": ("TwoArmLift", "Baxter")}
"""robosuite robot model -> the robosuite ``(env, robots)`` our envs of that model are compared with."""

TARGETS = {"vs_robosuite": 4.0, "vs_fetch": 2.0, "vs_bare": 0.85, "async_speedup": 1.7,
           "native_speedup": 1.8, "native_linear": 0.9, "skill_native_speedup": 3.0}  # the last three: issue 20
"""The ratios the envs must reach (the vector envs' on an idle 2-core machine)."""
NATIVE_LINEAR_ENVS = 8
"""Sub-envs of the native vector env whose rate is held to linear scaling of bare ``mj_step`` over its threads
(``native_linear``: total env-steps/s / (threads x the one-thread bare rate of its model))."""
TARGET_TEXT = {
    "vs_robosuite": "ours / robosuite, same robot (JOINT_POSITION, 20 Hz)",
    "vs_fetch": "ours / FetchPush-v4",
    "vs_bare": f"ours / bare mj_step(nstep={N_SUBSTEPS}) on our own model",
    "async_speedup": "2-env AsyncVectorEnv / one env, total env-steps/s",
    "native_speedup": "2-env native vector env / one env, total env-steps/s",
    "native_linear": f"{NATIVE_LINEAR_ENVS}-env native vector env / (its threads x bare mj_step), total env-steps/s",
    "skill_native_speedup": "8-env native vector skill env / 8 sequential skill envs, skill-steps/s",
}
SIZE_FIELDS = ("steps", "robosuite_steps", "warmup", "repeats")
"""The :class:`SpeedConfig` fields that :meth:`SpeedConfig.quick` shrinks."""
QUICK_SIZES = {"steps": 300, "robosuite_steps": 100, "warmup": 20, "repeats": 1}
"""The sizes of :meth:`SpeedConfig.quick` (``skill-bench speed --quick``)."""


class ConfigError(ValueError):
    """A :class:`SpeedConfig` field has a bad value (the CLI prints it as a usage error)."""


def _all_env_ids() -> tuple[str, ...]:
    return tuple(skill_envs.LOW_LEVEL_IDS)


@dataclass(frozen=True)
class SpeedConfig:
    """What :func:`~benchmarks.speed.env_speed.measurement.run_benchmark` measures and where it writes."""

    env_ids: tuple[str, ...] = field(default_factory=_all_env_ids)
    """Our env ids to measure (default: all 9 low-level ids)."""
    steps: int = 2000
    """Timed steps per measurement for our envs, bare mj_step, FetchPush and single / vector envs (for a vector
    env: total env-steps, i.e. ``steps // num_envs`` vector steps)."""
    robosuite_steps: int = 500
    """Timed steps per robosuite measurement (robosuite is slow: TwoArmLift-Baxter ~140 steps/s here)."""
    warmup: int = 100
    """Untimed steps before every measurement."""
    repeats: int = 3
    """Interleaved rounds; each round measures every case once and rates are medians over rounds."""
    seed: int = 0
    """Seeds every env, action space and random generator."""
    robosuite: bool = True
    """Measure robosuite's Lift-Sawyer / TwoArmLift-Baxter (only the robots among the env ids)."""
    fetch: bool = True
    """Measure FetchPush-v4."""
    bare: bool = True
    """Measure bare mj_step on our models."""
    async_env_id: str | None = DEFAULT_ASYNC_ENV
    """Env of the single vs async vector env comparison and of the native / sync rows (None, --no-async: none of
    them)."""
    num_async_envs: int = 2
    """Sub-environments of the async vector env."""
    native_num_envs: tuple[int, ...] = ()
    """Sub-env counts of the native vector env and SyncVectorEnv rows, on the async env (empty, --no-native: no
    such rows; the command line has them by default)."""
    skill_native_env_id: str | None = None
    """Skill env of the native vector skill env vs sequential skill envs row, run with the async env (None,
    --no-skill-native: no such row; the command line has it by default)."""
    num_skill_native_envs: int = 8
    """Sub-environments of the native vector skill env row."""
    out: Path = Path("runs/speed/env_speed.json")
    """Result JSON."""
    leaderboard: Path | None = Path("leaderboard.md")
    """Markdown file whose env_speed section is rewritten (None, --no-leaderboard: left alone)."""
    progress: bool = True
    """Show a progress bar and log lines on stderr."""

    @classmethod
    def quick(cls, **overrides: Any) -> SpeedConfig:
        """A smoke configuration (well under a minute): :data:`QUICK_SIZES`, fewer steps, one round."""
        return cls(**{**QUICK_SIZES, **overrides})

    def validate(self) -> SpeedConfig:
        """Check the values; raise :class:`ConfigError` naming the bad field."""
        for name in ("steps", "robosuite_steps", "repeats"):
            if getattr(self, name) < 1:
                raise ConfigError(f"SpeedConfig.{name}={getattr(self, name)} must be >= 1")
        if self.warmup < 0:
            raise ConfigError(f"SpeedConfig.warmup={self.warmup} must be >= 0")
        if self.num_async_envs < 2:
            raise ConfigError(f"SpeedConfig.num_async_envs={self.num_async_envs} must be >= 2")
        if self.async_env_id is not None and self.steps < self.num_async_envs:
            raise ConfigError(f"SpeedConfig.steps={self.steps} must be >= num_async_envs={self.num_async_envs}")
        known = set(_all_env_ids())
        unknown = [e for e in (*self.env_ids, *([self.async_env_id] if self.async_env_id else [])) if e not in known]
        if unknown:
            raise ConfigError(f"unknown env ids {unknown}; expected some of {sorted(known)}")
        if not self.env_ids:
            raise ConfigError("SpeedConfig.env_ids is empty; name at least one SkillEnvs id")
        if any(not isinstance(n, int) or n < 1 for n in self.native_num_envs):
            raise ConfigError(f"SpeedConfig.native_num_envs={self.native_num_envs} must be ints >= 1")
        if self.num_skill_native_envs < 1:
            raise ConfigError(f"SpeedConfig.num_skill_native_envs={self.num_skill_native_envs} must be >= 1")
        if self.skill_native_env_id is not None and self.skill_native_env_id not in skill_envs.SKILL_IDS:
            raise ConfigError(f"unknown skill env id {self.skill_native_env_id!r}; expected one of "
                              f"{sorted(skill_envs.SKILL_IDS)}")
        return self

    def to_json(self) -> dict[str, Any]:
        """The config as JSON-ready values."""
        out = dataclasses.asdict(self)
        out["env_ids"] = list(self.env_ids)
        out["native_num_envs"] = list(self.native_num_envs)
        out["out"] = str(self.out)
        out["leaderboard"] = None if self.leaderboard is None else str(self.leaderboard)
        return out


__all__ = [
    "DEFAULT_ASYNC_ENV", "DEFAULT_NATIVE_NUM_ENVS", "DEFAULT_SKILL_NATIVE_ENV", "FETCH_ID", "NATIVE_LINEAR_ENVS",
    "QUICK_SIZES",
    "ROBOSUITE_REFS", "SCHEMA_VERSION", "SECTION", "SIZE_FIELDS", "SKILL_STEP_LOW_LEVEL_STEPS", "TARGETS",
    "TARGET_TEXT", "ConfigError", "SpeedConfig"
]
