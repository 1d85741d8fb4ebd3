"""Environment step-rate benchmark: our low-level envs against robosuite, FetchPush and bare ``mj_step``.

Everything is measured in **one process run**, interleaved round by round, so that the ratios compare
numbers taken under the same machine load:

* ``ours``       each selected ``SkillEnvs/<Task>-<Robot>-v0`` via ``gym.make``;
* ``bare``       ``mujoco.mj_step(model, data, nstep=skill_envs.scene.N_SUBSTEPS)`` on the compiled model
                 of those envs (one per distinct model), the arm driven by random servo targets as the env
                 drives it: the ceiling;
* ``robosuite``  robosuite's own ``Lift`` with ``Sawyer`` and ``TwoArmLift`` with ``Baxter`` (robosuite's
                 Baxter is a two-arm robot and only runs in its bimanual envs), JOINT_POSITION arm
                 controllers, 20 Hz control, no renderers, no camera observations;
* ``fetch``      Gymnasium-Robotics' ``FetchPush-v4``;
* ``single`` / ``async``  one env against ``gym.make_vec(..., num_envs=2, vectorization_mode="async")``,
                 counted in total env-steps per second;
* ``native`` / ``sync``  the native vector env (``vectorization_mode="vector_entry_point"``,
                 :mod:`skill_envs.envs.vector`) and ``SyncVectorEnv`` at N = 2, 8, 32 (``--native-envs``), same
                 env, against the same one env;
* ``skill_native`` / ``skill_seq``  skill-steps/s of the native vector skill env at N = 8 against a
                 ``SyncVectorEnv`` of 8 skill envs (stepped one after another), ``steps // 14`` skill-steps.

Actions are uniform random from a seeded action space (or a seeded ``numpy`` generator for robosuite),
drawn before the timer starts.
Envs are reset whenever they terminate or truncate; that reset time is inside the timed window, amortised
over the episode (50-150 steps for ours, 50 for FetchPush, 1000 for robosuite's default horizon).
Every measurement runs ``warmup`` untimed steps first. Each round measures every case once; a case's rate
is the median over rounds and a ratio is the median over rounds of the ratio of the two rates measured in
that round.

Run ``python -m benchmarks.speed.env_speed --help`` or ``skill-bench speed --help``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import shlex
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from benchmarks.harness.sections import atomic_write_json, markdown_table, write_section
from skill_envs.common import machine_info
from skill_envs.registration import SHIPPED_SKILL_LENGTH
from skill_envs.scene import N_SUBSTEPS

SECTION = "env_speed"
SCHEMA_VERSION = 1
DEFAULT_OUT = Path("runs/speed/env_speed.json")
DEFAULT_LEADERBOARD = Path("leaderboard.md")
DEFAULT_ASYNC_ENV = "SkillEnvs/Push-Sawyer-v0"
DEFAULT_SKILL_NATIVE_ENV = "SkillEnvs/Push-Sawyer-Skill-v0"
DEFAULT_NATIVE_NUM_ENVS = (2, 8, 32)
SKILL_STEP_LOW_LEVEL_STEPS = SHIPPED_SKILL_LENGTH  # a skill step is H = 14 low-level steps: skill rows time steps // H
FETCH_ID = "FetchPush-v4"
ROBOSUITE_REFS = {"Sawyer": ("Lift", "Sawyer"), "Baxter": ("TwoArmLift", "Baxter")}

# Targets from DESIGN.md "Numbers the product must reach".
TARGETS = {"vs_robosuite": 4.0, "vs_fetch": 2.0, "vs_bare": 0.85, "async_speedup": 1.7,
           "native_speedup": 1.8, "skill_native_speedup": 3.0}  # the last two: issue 20, idle 2-core machine
TARGET_TEXT = {
    "vs_robosuite": "ours / robosuite, same robot (JOINT_POSITION, 20 Hz)",
    "vs_fetch": "ours / FetchPush-v4",
    "vs_bare": f"ours / bare mj_step(nstep={N_SUBSTEPS}) on our own model",
    "async_speedup": "2-env AsyncVectorEnv / one env, total env-steps/s",
    "native_speedup": "2-env native vector env / one env, total env-steps/s",
    "skill_native_speedup": "8-env native vector skill env / 8 sequential skill envs, skill-steps/s",
}


# ------------------------------------------------------------------------------------------ config
class ConfigError(ValueError):
    """A :class:`SpeedConfig` field has a bad value (the CLI prints it as a usage error)."""


def _all_env_ids() -> tuple[str, ...]:
    import skill_envs

    return tuple(skill_envs.LOW_LEVEL_IDS)


@dataclass
class SpeedConfig:
    """What :func:`run_benchmark` measures and where it writes.

    Attributes:
        env_ids: Our env ids to measure (default: all 9 low-level ids).
        steps: Timed steps per measurement for our envs, bare ``mj_step``, FetchPush and single/async
            (for async: total env-steps, i.e. ``steps // num_envs`` vector steps).
        robosuite_steps: Timed steps per robosuite measurement (robosuite is slow: TwoArmLift-Baxter ~140 steps/s here).
        warmup: Untimed steps before every measurement.
        repeats: Rounds; each round measures every case once, interleaved.
        seed: Seeds every env, action space and random generator.
        robosuite: Measure robosuite's Lift-Sawyer / TwoArmLift-Baxter (only the robots among ``env_ids``).
        fetch: Measure FetchPush-v4.
        bare: Measure bare ``mj_step`` on our models.
        async_env_id: Env for the single vs async comparison; ``None`` skips it.
        num_async_envs: Sub-environments of the async vector env.
        native_num_envs: Sub-env counts of the native and Sync vector env rows (same env as async; they run
            only with ``async_env_id``); ``()`` skips them (the CLI's default is 2, 8, 32).
        skill_native_env_id: Skill env of the native vector skill env vs sequential skill envs row;
            ``None`` skips it (the CLI's default is ``SkillEnvs/Push-Sawyer-Skill-v0``).
        num_skill_native_envs: Sub-environments of that row (8).
        out: JSON result path.
        leaderboard: Markdown file whose ``env_speed`` section is rewritten; ``None`` skips it.
        progress: Show a tqdm progress bar on stderr.
    """

    env_ids: tuple[str, ...] = field(default_factory=_all_env_ids)
    steps: int = 2000
    robosuite_steps: int = 500
    warmup: int = 100
    repeats: int = 3
    seed: int = 0
    robosuite: bool = True
    fetch: bool = True
    bare: bool = True
    async_env_id: str | None = DEFAULT_ASYNC_ENV
    num_async_envs: int = 2
    native_num_envs: tuple[int, ...] = ()
    skill_native_env_id: str | None = None
    num_skill_native_envs: int = 8
    out: Path = DEFAULT_OUT
    leaderboard: Path | None = DEFAULT_LEADERBOARD
    progress: bool = True

    @classmethod
    def quick(cls, **overrides: Any) -> "SpeedConfig":
        """A smoke configuration (well under a minute): fewer steps, one round."""
        base = dict(steps=300, robosuite_steps=100, warmup=20, repeats=1)
        base.update(overrides)
        return cls(**base)

    def validate(self) -> "SpeedConfig":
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
        if self.skill_native_env_id is not None:
            import skill_envs

            if self.skill_native_env_id not in skill_envs.SKILL_IDS:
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


# ----------------------------------------------------------------------------------------- steppers
class Stepper:
    """Advances a simulation by env-steps. :func:`measure` calls ``begin()`` once per measurement, then
    ``prepare(n)`` (untimed: e.g. draws the ``n`` random actions) before each ``run(n)`` (timed)."""

    def begin(self) -> None:
        """Called once at the start of every measurement (before the warm-up)."""

    def prepare(self, n: int) -> None:
        """Untimed work for the next ``run(n)``."""

    def run(self, n: int) -> tuple[int, int]:
        """Advance ``n`` env-steps; return ``(env_steps_done, resets)``."""
        raise NotImplementedError

    def cpu_seconds(self) -> float:
        """CPU time used so far by the processes doing the work (here: this one)."""
        return time.process_time()

    def close(self) -> None:
        """Release the simulation."""


class GymStepper(Stepper):
    """A Gymnasium env driven by random actions from its seeded action space, reset when an episode ends."""

    def __init__(self, env, seed: int):
        self.env = env
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.actions: list = []

    def prepare(self, n: int) -> None:
        sample = self.env.action_space.sample
        self.actions = [sample() for _ in range(n)]

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions[:n]:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
                resets += 1
        return n, resets

    def close(self) -> None:
        self.env.close()


class VectorStepper(GymStepper):
    """A Gymnasium vector env (it autoresets itself); ``run(n)`` does ``n // num_envs`` vector steps."""

    def __init__(self, vec_env, seed: int):
        super().__init__(vec_env, seed)
        self.num_envs = vec_env.num_envs

    def prepare(self, n: int) -> None:
        super().prepare(max(1, n // self.num_envs))

    def cpu_seconds(self) -> float:
        """This process's CPU time plus its worker processes' (read from ``/proc``; Linux only)."""
        return time.process_time() + sum(_proc_cpu_seconds(p.pid) for p in getattr(self.env, "processes", []))

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions:
            _, _, terminated, truncated, _ = env.step(action)
            resets += int(np.count_nonzero(terminated | truncated))
        return len(self.actions) * self.num_envs, resets


def _proc_cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` from ``/proc/<pid>/stat`` (0.0 where unavailable)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


class BareStepper(Stepper):
    """``mj_step(model, data, nstep=N_SUBSTEPS)`` on an env's own model, driving the arm like the env does.

    Each step writes the servo targets ``qpos + action_scale * action`` (seeded uniform actions, clipped to
    the joint limits) and calls ``mj_step`` once: the same physics as the env under random actions, with
    none of its observation, reward or checking work. The state is restored to the reset snapshot every
    ``episode_steps`` steps, as the env resets. This is the ceiling the env is compared with.
    """

    def __init__(self, env, seed: int = 0):
        import mujoco

        unwrapped = env.unwrapped
        self._mujoco = mujoco
        self.model = unwrapped.model
        self.data = mujoco.MjData(self.model)
        data = unwrapped.data
        self.snapshot = (data.qpos.copy(), data.qvel.copy(), data.ctrl.copy())
        robot = unwrapped.robot
        self.qpos_idx, self.act_idx = robot.qpos_idx, robot.arm_act_idx
        self.lower, self.upper = robot.joint_limits[:, 0].copy(), robot.joint_limits[:, 1].copy()
        self.scale = unwrapped.action_scale
        self.episode_steps = unwrapped.task.max_episode_steps
        self.rng = np.random.default_rng(seed)
        self.deltas = np.empty((0, len(self.qpos_idx)))

    def prepare(self, n: int) -> None:
        self.deltas = self.scale * self.rng.uniform(-1.0, 1.0, size=(n, len(self.qpos_idx)))

    def begin(self) -> None:
        mj, data = self._mujoco, self.data
        mj.mj_resetData(self.model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = self.snapshot
        mj.mj_forward(self.model, data)

    def run(self, n: int) -> tuple[int, int]:
        step, model, data = self._mujoco.mj_step, self.model, self.data
        qpos_idx, act_idx, lower, upper = self.qpos_idx, self.act_idx, self.lower, self.upper
        resets = 0
        for k, delta in enumerate(self.deltas[:n]):
            if k and k % self.episode_steps == 0:
                self.begin()
                resets += 1
            data.ctrl[act_idx] = np.minimum(np.maximum(data.qpos[qpos_idx] + delta, lower), upper)
            step(model, data, nstep=N_SUBSTEPS)
        return n, resets


class RobosuiteStepper(Stepper):
    """A robosuite env driven by uniform random actions from a seeded generator, reset when done."""

    def __init__(self, env, seed: int):
        self.env = env
        self.low, self.high = env.action_spec
        self.rng = np.random.default_rng(seed)
        self.actions = np.empty((0, len(self.low)))
        self.env.reset()

    def prepare(self, n: int) -> None:
        self.actions = self.rng.uniform(self.low, self.high, size=(n, len(self.low)))

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions[:n]:
            _, _, done, _ = env.step(action)
            if done:
                env.reset()
                resets += 1
        return n, resets

    def close(self) -> None:
        self.env.close()


# -------------------------------------------------------------------------------------------- cases
@dataclass
class Case:
    """One measured thing: a name, its kind, how many steps a measurement times, and its stepper."""

    name: str
    kind: str  # ours | bare | robosuite | fetch | single | async | native | sync | skill_native | skill_seq
    steps: int
    stepper: Stepper
    meta: dict[str, Any] = field(default_factory=dict)
    warmup: int | None = None  # None: the config's


def robot_of(env_id: str) -> str:
    """``"SkillEnvs/Push-BaxterLeft-v0"`` -> ``"BaxterLeft"``."""
    try:
        return env_id.split("/", 1)[1].rsplit("-v", 1)[0].split("-", 1)[1]
    except IndexError:
        raise ValueError(f"{env_id!r} is not a SkillEnvs/<Task>-<Robot>-v0 id") from None


def robosuite_model_of(robot: str) -> str:
    """The robosuite robot model behind one of our robots: ``BaxterLeft`` -> ``Baxter``."""
    return "Baxter" if robot.startswith("Baxter") else robot


def _model_label(env) -> str:
    """A name for an env's compiled model: robot model name plus its boxes, e.g. ``Sawyer[red,green]``."""
    unwrapped = env.unwrapped
    boxes = ",".join(b.name for b in unwrapped.task.boxes)
    return f"mj_step:{unwrapped.robot_spec.name}[{boxes}]"


def _quiet_robosuite() -> None:
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)


def joint_position_controller_config() -> dict[str, Any]:
    """robosuite's BASIC composite controller with every arm part switched to JOINT_POSITION (grippers kept)."""
    _quiet_robosuite()
    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    config = load_composite_controller_config(controller="BASIC")
    for part in ("right", "left"):
        arm = load_part_controller_config(default_controller="JOINT_POSITION")
        arm["gripper"] = config["body_parts"].get(part, {}).get("gripper", {"type": "GRIP"})
        config["body_parts"][part] = arm
    return config


def make_robosuite_env(env_name: str, robots: str, seed: int):
    """robosuite's own ``env_name`` with JOINT_POSITION arms at 20 Hz, no rendering, no cameras."""
    _quiet_robosuite()
    import robosuite

    env = robosuite.make(
        env_name,
        robots=robots,
        controller_configs=joint_position_controller_config(),
        control_freq=20,
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        seed=seed,
    )
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    return env


def build_cases(config: SpeedConfig, progress: Callable[[str], None] = lambda _: None) -> list[Case]:
    """Create every env of the run (the slow part of start-up), in measurement order."""
    import gymnasium as gym

    import skill_envs  # noqa: F401  (registers the SkillEnvs ids)

    cases: list[Case] = []
    seed = config.seed
    bare_seen: set[str] = set()
    for i, env_id in enumerate(config.env_ids):
        progress(f"make {env_id}")
        env = gym.make(env_id)
        robot = robot_of(env_id)
        label = _model_label(env)
        cases.append(Case(env_id, "ours", config.steps, GymStepper(env, seed + i), {"robot": robot, "model": label}))
        if config.bare and label not in bare_seen:
            bare_seen.add(label)
            cases.append(Case(label, "bare", config.steps, BareStepper(env), {"robot": robot}))
    if config.robosuite:
        wanted = sorted({robosuite_model_of(robot_of(e)) for e in config.env_ids})
        for model in wanted:
            env_name, robots = ROBOSUITE_REFS[model]
            progress(f"make robosuite {env_name}-{robots}")
            env = make_robosuite_env(env_name, robots, seed)
            name = f"robosuite:{env_name}-{robots}"
            cases.append(Case(name, "robosuite", config.robosuite_steps, RobosuiteStepper(env, seed), {"robot": model}))
    if config.fetch:
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        progress(f"make {FETCH_ID}")
        cases.append(Case(FETCH_ID, "fetch", config.steps, GymStepper(gym.make(FETCH_ID), seed)))
    if config.async_env_id is not None:
        env_id, n = config.async_env_id, config.num_async_envs
        progress(f"make_vec {env_id} x{n}")
        vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="async")
        cases.append(Case(f"single:{env_id}", "single", config.steps, GymStepper(gym.make(env_id), seed)))
        cases.append(Case(f"async{n}:{env_id}", "async", config.steps, VectorStepper(vec, seed), {"num_envs": n}))
        for n in config.native_num_envs:
            for mode, kind in (("vector_entry_point", "native"), ("sync", "sync")):
                progress(f"make_vec {env_id} x{n} ({mode})")
                vec = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
                cases.append(Case(f"{kind}{n}:{env_id}", kind, config.steps, VectorStepper(vec, seed), {"num_envs": n}))
    if config.skill_native_env_id is not None and config.async_env_id is not None:
        env_id, n = config.skill_native_env_id, config.num_skill_native_envs
        skill_steps = max(n, config.steps // SKILL_STEP_LOW_LEVEL_STEPS)
        warmup = min(config.warmup, n)  # one vector step: a skill step is 14 env steps
        for mode, kind in (("sync", "skill_seq"), ("vector_entry_point", "skill_native")):
            progress(f"make_vec {env_id} x{n} ({mode})")
            vec = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
            cases.append(Case(f"{kind}{n}:{env_id}", kind, skill_steps, VectorStepper(vec, seed), {"num_envs": n},
                              warmup=warmup))
    return cases


# -------------------------------------------------------------------------------------- measuring
def measure(stepper: Stepper, steps: int, warmup: int) -> dict[str, float]:
    """Run ``warmup`` untimed then ``steps`` timed env-steps; return seconds, steps, rate, resets and
    ``cpu_fraction``: CPU time of the working processes / wall time. Below 1 for a single process means
    another process took its core; for the async case it counts the workers too (2.0 = two busy cores).

    Random actions are drawn before the timer starts, so the rate is the simulator's, not the sampler's.
    """
    stepper.begin()
    if warmup:
        stepper.prepare(warmup)
        stepper.run(warmup)
    stepper.prepare(steps)
    cpu_start, start = stepper.cpu_seconds(), time.perf_counter()
    done, resets = stepper.run(steps)
    seconds = time.perf_counter() - start
    cpu = stepper.cpu_seconds() - cpu_start
    return {"seconds": seconds, "steps": done, "rate": done / seconds, "resets": resets, "cpu_fraction": cpu / seconds}


def _plural(key: str) -> str:
    """Field name of the per-round list of ``key``: ``rate`` -> ``rates``; the others keep their name."""
    return "rates" if key == "rate" else key


def run_rounds(cases: list[Case], config: SpeedConfig) -> dict[str, dict[str, Any]]:
    """Measure every case once per round for ``config.repeats`` rounds; return per-case raw numbers."""
    from tqdm.auto import tqdm

    keys = ("rate", "seconds", "steps", "resets", "cpu_fraction")
    raw = {c.name: {"kind": c.kind, **c.meta, **{_plural(k): [] for k in keys}} for c in cases}
    bar = tqdm(total=config.repeats * len(cases), desc="env speed", unit="case", disable=not config.progress)
    try:
        for r in range(config.repeats):
            for case in cases:
                bar.set_postfix_str(f"round {r + 1}: {case.name}", refresh=False)
                m = measure(case.stepper, case.steps, config.warmup if case.warmup is None else case.warmup)
                for key in keys:
                    raw[case.name][_plural(key)].append(m[key])
                bar.update()
    finally:
        bar.close()
    for entry in raw.values():
        entry["median"] = statistics.median(entry["rates"])
    return raw


def _ratio(raw: dict[str, dict], num: str, den: str, target_key: str) -> dict[str, Any]:
    per_round = [a / b for a, b in zip(raw[num]["rates"], raw[den]["rates"])]
    value = statistics.median(per_round)
    target = TARGETS[target_key]
    return {"reference": den, "value": value, "per_round": per_round, "target": target, "met": value >= target}


def compute_ratios(raw: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Ratios of our envs to their references, and async / single, each the median of per-round ratios."""
    ratios: dict[str, dict[str, Any]] = {}
    robosuite = {v["robot"]: k for k, v in raw.items() if v["kind"] == "robosuite"}
    fetch = next((k for k, v in raw.items() if v["kind"] == "fetch"), None)
    for name, entry in raw.items():
        if entry["kind"] != "ours":
            continue
        r: dict[str, Any] = {}
        ref = robosuite.get(robosuite_model_of(entry["robot"]))
        if ref:
            r["vs_robosuite"] = _ratio(raw, name, ref, "vs_robosuite")
        if fetch:
            r["vs_fetch"] = _ratio(raw, name, fetch, "vs_fetch")
        if entry["model"] in raw:
            r["vs_bare"] = _ratio(raw, name, entry["model"], "vs_bare")
        ratios[name] = r
    single = next((k for k, v in raw.items() if v["kind"] == "single"), None)
    vec = next((k for k, v in raw.items() if v["kind"] == "async"), None)
    if single and vec:
        ratios[vec] = {"async_speedup": _ratio(raw, vec, single, "async_speedup"), **_cpu_efficiency(raw, vec, single)}
    for name, entry in raw.items():  # native / Sync vector envs at each N against the one env
        if single and entry["kind"] in ("native", "sync"):
            r = {"speedup": _plain_ratio(raw, name, single), **_cpu_efficiency(raw, name, single)}
            if entry["kind"] == "native" and entry.get("num_envs") == 2:
                r["native_speedup"] = _ratio(raw, name, single, "native_speedup")
            ratios[name] = r
    skill_native = next((k for k, v in raw.items() if v["kind"] == "skill_native"), None)
    skill_seq = next((k for k, v in raw.items() if v["kind"] == "skill_seq"), None)
    if skill_native and skill_seq:
        ratios[skill_native] = {"skill_native_speedup": _ratio(raw, skill_native, skill_seq, "skill_native_speedup"),
                                **_cpu_efficiency(raw, skill_native, skill_seq)}
    return ratios


def _plain_ratio(raw: dict[str, dict], num: str, den: str) -> dict[str, Any]:
    """``num`` / ``den`` like :func:`_ratio`, for a comparison without a target."""
    per_round = [a / b for a, b in zip(raw[num]["rates"], raw[den]["rates"])]
    return {"reference": den, "value": statistics.median(per_round), "per_round": per_round}


def _cpu_efficiency(raw: dict[str, dict], vec: str, single: str) -> dict[str, Any]:
    """Env-steps per CPU-second of the async env relative to one env, and the cores the async env used.

    On a busy machine the async speed-up is capped by the free cores; an efficiency ``e`` means the
    speed-up would be about ``num_envs * e`` with ``num_envs`` free cores.
    """
    pairs = zip(raw[vec]["rates"], raw[vec]["cpu_fraction"], raw[single]["rates"], raw[single]["cpu_fraction"])
    # CPU time is counted in clock ticks (10 ms); a round too short to register is left out.
    eff = [(rv / fv) / (rs / fs) for rv, fv, rs, fs in pairs if fv > 0 and fs > 0]
    return {
        "cpu_efficiency": statistics.median(eff) if eff else None,
        "cores_used": statistics.median(raw[vec]["cpu_fraction"]),
    }


def summarize(ratios: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per ratio kind: the worst value over envs, which env, the target and whether every env meets it."""
    summary: dict[str, dict[str, Any]] = {}
    for key, target in TARGETS.items():
        values = {env: r[key]["value"] for env, r in ratios.items() if key in r}
        if not values:
            continue
        worst = min(values, key=values.get)
        summary[key] = {
            "min": values[worst],
            "min_env": worst,
            "max": max(values.values()),
            "target": target,
            "met": all(v >= target for v in values.values()),
        }
    return summary


NOTES = [
    "Random actions from a seeded action space (drawn before the timer starts); envs reset on "
    "termination/truncation, reset time included in the timed window (amortised over 50-150 steps for "
    "ours, 50 for FetchPush, 1000 for robosuite).",
    "robosuite's Baxter is a two-arm robot and runs only in its bimanual envs, so Baxter envs are compared "
    "with TwoArmLift-Baxter (16-D action, both arms controlled); our Baxter envs simulate the same two-arm "
    "model and hold the other arm with servos.",
    f"Bare mj_step: mujoco.mj_step(model, data, nstep={N_SUBSTEPS}) per control step on the env's own compiled model, "
    "with the arm's servo targets set to qpos + action_scale * (seeded uniform action) before each call, as the env "
    "does, and the reset state restored every episode: the same physics without the env's Python work.",
    "A rate is the median over rounds; a ratio is the median over rounds of the ratio of the two rates "
    "measured in the same round (cases interleaved within each round).",
    "async: total env-steps/s of gym.make_vec(num_envs=2, vectorization_mode='async') vs one gym.make env; "
    "autoreset steps are counted as env-steps.",
]


NATIVE_NOTES = [
    "native / sync: total env-steps/s of gym.make_vec(num_envs=N, vectorization_mode='vector_entry_point') "
    "(skill_envs.envs.vector: one process, the sub-envs' mj_step on a thread pool of one thread per usable CPU) "
    "and of vectorization_mode='sync', same env, vs the same one gym.make env; the 2-env native target (>= 1.8x) "
    "is set for an idle 2-core machine.",
    "skill_native / skill_seq: total skill-steps/s (each 14 low-level steps) of the native vector skill env "
    "(one batched policy call per low-level step for all sub-envs) vs a SyncVectorEnv of as many gym.make skill "
    "envs, stepped one after another; target >= 3x at N = 8 on an idle 2-core machine.",
]


# -------------------------------------------------------------------------------------------- run
def _logger(enabled: bool) -> Callable[[str], None]:
    """Progress lines on stderr, or nothing."""
    if not enabled:
        return lambda _: None
    return lambda msg: print(f"[env_speed] {msg}", file=sys.stderr, flush=True)


def run_benchmark(config: SpeedConfig, command: str | None = None) -> dict[str, Any]:
    """Measure, write the JSON (and the leaderboard section), print the table; return the result dict."""
    config.validate()
    started = time.perf_counter()
    info = machine_info()
    log = _logger(config.progress)
    cases = build_cases(config, log)
    try:
        raw = run_rounds(cases, config)
    finally:
        for case in cases:
            case.stepper.close()
    ratios = compute_ratios(raw)
    info["load_average_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    result = {
        "benchmark": SECTION,
        "schema_version": SCHEMA_VERSION,
        "command": command if command is not None else shlex.join([sys.executable, *sys.argv]),
        "config": config.to_json(),
        "machine": info,
        "targets": dict(TARGETS),
        "measurements": raw,
        "ratios": ratios,
        "summary": summarize(ratios),
        "notes": NOTES + (NATIVE_NOTES if any(c.kind in ("native", "skill_native") for c in cases) else []),
        "wall_seconds": time.perf_counter() - started,
    }
    atomic_write_json(config.out, result)
    log(f"wrote {config.out}")
    if config.leaderboard is not None:
        write_section(config.leaderboard, SECTION, render_markdown(result))
        log(f"updated section {SECTION!r} of {config.leaderboard}")
    print(render_table(result))
    return result


# ------------------------------------------------------------------------------------- rendering
def _fmt_ratio(r: dict[str, Any] | None) -> str:
    if r is None:
        return "-"
    return f"{r['value']:.2f}x {'✓' if r['met'] else '✗'}"


def _rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]], str]:
    raw, ratios = result["measurements"], result["ratios"]
    header = ["env", "steps/s", "vs robosuite (>=4x)", "vs FetchPush (>=2x)", "vs bare mj_step (>=0.85x)"]
    rows = []
    for name, entry in raw.items():
        if entry["kind"] != "ours":
            continue
        r = ratios.get(name, {})
        rows.append(
            [name, f"{entry['median']:.0f}", _fmt_ratio(r.get("vs_robosuite")), _fmt_ratio(r.get("vs_fetch")),
             _fmt_ratio(r.get("vs_bare"))]
        )
    return header, rows, "lrrrr"


def _reference_rows(result: dict[str, Any]) -> list[list[str]]:
    labels = {"bare": "ceiling", "robosuite": "robosuite, JOINT_POSITION", "fetch": "gymnasium-robotics",
              "single": "one env", "async": "total env-steps/s", "native": "native vector env, total env-steps/s",
              "sync": "SyncVectorEnv, total env-steps/s",
              "skill_native": "native vector skill env, total skill-steps/s",
              "skill_seq": "SyncVectorEnv of skill envs (sequential), total skill-steps/s"}
    targeted = {"async_speedup": "vs one env (>=1.7x)", "native_speedup": "vs one env (>=1.8x)",
                "skill_native_speedup": "vs the sequential skill envs (>=3x)"}
    rows = []
    for name, entry in result["measurements"].items():
        if entry["kind"] == "ours":
            continue
        ratios = result["ratios"].get(name, {})
        key = next((k for k in targeted if k in ratios), None)
        note = labels[entry["kind"]]
        if key:
            note += f", {_fmt_ratio(ratios[key])} {targeted[key]}"
        elif "speedup" in ratios:
            note += f", {ratios['speedup']['value']:.2f}x vs one env"
        if ratios.get("cpu_efficiency") is not None:
            other = "the sequential skill envs" if entry["kind"] == "skill_native" else "one env"
            note += (f"; used {ratios['cores_used']:.2f} cores at {ratios['cpu_efficiency']:.2f}x the "
                     f"{'skill-steps' if entry['kind'] == 'skill_native' else 'env-steps'} per CPU-second of {other}")
        rows.append([name, f"{entry['median']:.0f}", note])
    return rows


def render_table(result: dict[str, Any]) -> str:
    """The console summary: our envs with their ratios, then the references."""
    header, rows, align = _rows(result)
    parts = [markdown_table(header, rows, align)]
    ref = _reference_rows(result)
    if ref:
        parts.append(markdown_table(["reference", "steps/s", "what"], ref, "lrl"))
    return "\n\n".join(parts)


def _contention_line(result: dict[str, Any]) -> str | None:
    """How busy the machine was: load averages and the lowest CPU share of a single-process measurement."""
    m = result["machine"]
    measurements = result["measurements"].values()
    shares = [f for e in measurements if e["kind"] not in ("async", "native", "skill_native")  # several cores
              for f in e.get("cpu_fraction", [])]
    load = [x for x in (m.get("load_average_start"), m.get("load_average_end")) if x]
    if not shares and not load:
        return None
    parts = []
    if len(load) == 2:
        parts.append(f"1-min load average {load[0][0]:.2f} at start, {load[1][0]:.2f} at end")
    if shares:
        parts.append(f"lowest CPU share of a single-process measurement {min(shares):.2f} (1.00: a core to itself)")
    return "Contention: " + "; ".join(parts) + "."


def render_markdown(result: dict[str, Any]) -> str:
    """The leaderboard section, generated from a result dict (as loaded from the JSON) only."""
    m, cfg = result["machine"], result["config"]
    commit = (m.get("git_commit") or "unknown")[:10] + (" (dirty)" if m.get("git_dirty") else "")
    summary_rows = [
        [TARGET_TEXT[k], f"{s['min']:.2f}x ({s['min_env']})", f"{s['max']:.2f}x", f">= {s['target']}x",
         "✓" if s["met"] else "✗"]
        for k, s in result["summary"].items()
    ]
    lines = [
        "## Environment speed",
        "",
        f"Generated by `{result['command']}` on {m['date']} from `{cfg['out']}`.",
        f"Machine: {m.get('cpu_model') or m['machine']}, {m['cpus_usable']} usable CPUs, Python {m['python']}, "
        f"MuJoCo {m['mujoco']}, robosuite {m.get('robosuite')}, gymnasium-robotics {m.get('gymnasium_robotics')}; "
        f"commit {commit}. {cfg['repeats']} interleaved rounds of {cfg['steps']} steps "
        f"({cfg['robosuite_steps']} for robosuite) after {cfg['warmup']} warm-up steps.",
        "",
    ]
    contention = _contention_line(result)
    if contention:
        lines[-1:-1] = [contention]
    if summary_rows:
        lines += [markdown_table(["ratio", "worst (env)", "best", "target", "met"], summary_rows, "lrrrl"), ""]
    lines += [render_table(result), "", *[f"- {note}" for note in result["notes"]]]
    return "\n".join(lines)


def write_leaderboard_from_json(json_path: str | os.PathLike, leaderboard: str | os.PathLike) -> Path:
    """Regenerate the ``env_speed`` section of ``leaderboard`` from a saved result JSON."""
    import json

    result = json.loads(Path(json_path).read_text(encoding="utf-8"))
    if result.get("benchmark") != SECTION:
        raise ValueError(f"{json_path} is not an env_speed result (benchmark={result.get('benchmark')!r})")
    return write_section(leaderboard, SECTION, render_markdown(result))


# -------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``speed`` options (shared by ``skill-bench speed`` and ``python -m benchmarks.speed.env_speed``)."""
    g = parser.add_argument_group("env speed")
    g.add_argument("--steps", type=int, help="timed steps per measurement (default 2000; --quick 300)")
    g.add_argument("--robosuite-steps", type=int, help="timed steps per robosuite measurement (500; --quick 100)")
    g.add_argument("--warmup", type=int, help="untimed steps before each measurement (default 100; --quick 20)")
    g.add_argument("--repeats", type=int, help="interleaved rounds; rates are medians over them (3; --quick 1)")
    g.add_argument("--seed", type=int, default=0, help="seed of every env and action sampler (default 0)")
    g.add_argument("--envs", nargs="+", metavar="ID", help="our env ids to measure (default: all 9)")
    g.add_argument("--quick", action="store_true", help="small sizes for a smoke run (well under a minute)")
    g.add_argument("--no-robosuite", action="store_true", help="skip robosuite's Lift / TwoArmLift")
    g.add_argument("--no-fetch", action="store_true", help="skip FetchPush-v4")
    g.add_argument("--no-bare", action="store_true", help="skip bare mj_step")
    g.add_argument("--async-env", default=DEFAULT_ASYNC_ENV, metavar="ID",
                   help=f"env of the single vs async test ({DEFAULT_ASYNC_ENV})")
    g.add_argument("--no-async", action="store_true",
                   help="skip the single vs vector env comparisons (async, and the native / sync / skill rows)")
    g.add_argument("--num-async-envs", type=int, default=2, help="sub-envs of the async vector env (default 2)")
    g.add_argument("--native-envs", type=int, nargs="+", default=list(DEFAULT_NATIVE_NUM_ENVS), metavar="N",
                   help="sub-env counts of the native vector env and SyncVectorEnv rows, on the --async-env env "
                        f"(default {' '.join(map(str, DEFAULT_NATIVE_NUM_ENVS))})")
    g.add_argument("--no-native", action="store_true", help="skip the native / sync vector env rows")
    g.add_argument("--skill-native-env", default=DEFAULT_SKILL_NATIVE_ENV, metavar="ID",
                   help=f"skill env of the native vector skill env vs sequential skill envs row "
                        f"({DEFAULT_SKILL_NATIVE_ENV})")
    g.add_argument("--num-skill-native-envs", type=int, default=8, help="sub-envs of that row (default 8)")
    g.add_argument("--no-skill-native", action="store_true", help="skip the native vector skill env row")
    g.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"result JSON (default {DEFAULT_OUT})")
    g.add_argument("--leaderboard", type=Path, default=DEFAULT_LEADERBOARD,
                   help=f"Markdown file whose env_speed section is rewritten (default {DEFAULT_LEADERBOARD})")
    g.add_argument("--no-leaderboard", action="store_true", help="do not touch the leaderboard")
    g.add_argument("--no-progress", action="store_true", help="no progress bar or log lines on stderr")
    g.add_argument("--strict", action="store_true", help="exit with status 1 when a target is missed")


def config_from_args(args: argparse.Namespace) -> SpeedConfig:
    """Turn parsed :func:`add_arguments` options into a validated :class:`SpeedConfig`."""
    size_names = ("steps", "robosuite_steps", "warmup", "repeats")
    sizes = {k: getattr(args, k) for k in size_names if getattr(args, k) is not None}
    other: dict[str, Any] = dict(
        seed=args.seed,
        robosuite=not args.no_robosuite,
        fetch=not args.no_fetch,
        bare=not args.no_bare,
        async_env_id=None if args.no_async else args.async_env,
        num_async_envs=args.num_async_envs,
        native_num_envs=() if args.no_native or args.no_async else tuple(args.native_envs),
        skill_native_env_id=None if args.no_skill_native or args.no_async else args.skill_native_env,
        num_skill_native_envs=args.num_skill_native_envs,
        out=args.out,
        leaderboard=None if args.no_leaderboard else args.leaderboard,
        progress=not args.no_progress,
    )
    if args.envs:
        other["env_ids"] = tuple(args.envs)
    config = SpeedConfig.quick(**sizes, **other) if args.quick else SpeedConfig(**sizes, **other)
    return config.validate()


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """``skill-bench speed``: the benchmark with the options of :func:`add_arguments`."""
    return run_and_report(config_from_args(args), command=shlex.join(["skill-bench", *argv]), strict=args.strict)


def run_and_report(config: SpeedConfig, command: str, strict: bool = False) -> int:
    """Run the benchmark; the exit status is 1 only when ``strict`` and a target is missed."""
    result = run_benchmark(config, command=command)
    missed = [k for k, s in result["summary"].items() if not s["met"]]
    if missed:
        print(f"targets missed: {', '.join(missed)} (see {config.out})", file=sys.stderr)
    return 1 if (missed and strict) else 0

