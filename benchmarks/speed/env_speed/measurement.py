"""The env speed benchmark's measurements: the cases of a run (:func:`build_cases`), one timed measurement
(:func:`measure`), interleaved rounds (:func:`run_rounds`), the ratios to the references and their summary,
and :func:`run_benchmark`, which does all of it and writes the result."""

from __future__ import annotations

import os
import shlex
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import gymnasium_robotics  # already imported by skill_envs (its GoalEnv base class)
from tqdm.auto import tqdm

import skill_envs  # noqa: F401  (registers the SkillEnvs ids)
from benchmarks.harness.sections import write_section
from benchmarks.speed.env_speed.config import (
    FETCH_ID,
    NATIVE_LINEAR_ENVS,
    ROBOSUITE_REFS,
    SCHEMA_VERSION,
    SECTION,
    SKILL_STEP_LOW_LEVEL_STEPS,
    TARGETS,
    SpeedConfig,
)
from benchmarks.speed.env_speed.report import NATIVE_NOTES, NOTES, render_markdown, render_table
from benchmarks.speed.env_speed.steppers import (
    BareStepper,
    GymStepper,
    RobosuiteStepper,
    Stepper,
    ThreadedBareStepper,
    VectorStepper,
    make_robosuite_env,
    model_label,
    robosuite_model_of,
    robot_of,
)
from skill_envs.common import atomic_write_json, machine_info
from skill_envs.envs.vector.pool import usable_cpus


@dataclass
class Case:
    """One measured thing: a name, its kind, how many steps a measurement times, and its stepper."""

    name: str
    kind: str  # ours | bare | bare_threads | bare_lockstep | robosuite | fetch | single | async | native | sync
    #            | skill_native | skill_seq
    steps: int
    stepper: Stepper
    meta: dict[str, Any] = field(default_factory=dict)
    warmup: int | None = None  # None: the config's


Progress = Callable[[str], None]
"""A progress-line printer (:func:`_logger`)."""


def _ours_cases(config: SpeedConfig, progress: Progress) -> list[Case]:
    """Our envs, each followed by bare ``mj_step`` on its model (once per distinct model)."""
    cases: list[Case] = []
    bare_seen: set[str] = set()
    for i, env_id in enumerate(config.env_ids):
        progress(f"make {env_id}")
        env = gym.make(env_id)
        robot = robot_of(env_id)
        label = model_label(env)
        cases.append(Case(env_id, "ours", config.steps, GymStepper(env, config.seed + i),
                          {"robot": robot, "model": label}))
        if config.bare and label not in bare_seen:
            bare_seen.add(label)
            cases.append(Case(label, "bare", config.steps, BareStepper(env), {"robot": robot}))
    return cases


def _robosuite_cases(config: SpeedConfig, progress: Progress) -> list[Case]:
    """robosuite's reference env of each robot model among our envs."""
    cases: list[Case] = []
    for model in sorted({robosuite_model_of(robot_of(e)) for e in config.env_ids}):
        env_name, robots = ROBOSUITE_REFS[model]
        progress(f"make robosuite {env_name}-{robots}")
        env = make_robosuite_env(env_name, robots, config.seed)
        cases.append(Case(f"robosuite:{env_name}-{robots}", "robosuite", config.robosuite_steps,
                          RobosuiteStepper(env, config.seed), {"robot": model}))
    return cases


def _fetch_case(config: SpeedConfig, progress: Progress) -> Case:
    """Gymnasium-Robotics' FetchPush."""
    gym.register_envs(gymnasium_robotics)
    progress(f"make {FETCH_ID}")
    return Case(FETCH_ID, "fetch", config.steps, GymStepper(gym.make(FETCH_ID), config.seed))


def _vector_case(env_id: str, n: int, mode: str, kind: str, steps: int, seed: int, progress: Progress,
                 warmup: int | None = None, meta: dict[str, Any] | None = None) -> Case:
    """``gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)`` as a case named ``<kind><n>:<env_id>``."""
    progress(f"make_vec {env_id} x{n} ({mode})")
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
    return Case(f"{kind}{n}:{env_id}", kind, steps, VectorStepper(vec, seed), {"num_envs": n, **(meta or {})},
                warmup=warmup)


def _vector_cases(config: SpeedConfig, env_id: str, progress: Progress, measured: set[str]) -> list[Case]:
    """One ``env_id`` env, the async vector env, then the native and Sync vector envs at each N; with bare
    ``mj_step`` on, before the native ones the threaded bare ``mj_step`` ceilings of their model (and its
    one-thread rate where ``measured``, the names of the cases so far, lacks it)."""
    n, seed = config.num_async_envs, config.seed
    progress(f"make_vec {env_id} x{n}")
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="async")
    single = gym.make(env_id)
    label = model_label(single)
    cases = [Case(f"single:{env_id}", "single", config.steps, GymStepper(single, seed)),
             Case(f"async{n}:{env_id}", "async", config.steps, VectorStepper(vec, seed), {"num_envs": n})]
    threads = usable_cpus()
    if config.bare and config.native_num_envs and threads > 1:
        if label not in measured:
            cases.append(Case(label, "bare", config.steps, BareStepper(single), {"robot": robot_of(env_id)}))
        for lockstep, kind, name in ((False, "bare_threads", "threads"), (True, "bare_lockstep", "lockstep")):
            cases.append(Case(f"{name}{threads}:{label}", kind, config.steps,
                              ThreadedBareStepper(single, threads, seed, lockstep),
                              {"model": label, "threads": threads}))
    for n in config.native_num_envs:
        for mode, kind in (("vector_entry_point", "native"), ("sync", "sync")):
            cases.append(_vector_case(env_id, n, mode, kind, config.steps, seed, progress,
                                      meta={"model": label, "threads": min(n, threads)} if kind == "native" else {}))
    return cases


def _skill_vector_cases(config: SpeedConfig, env_id: str, progress: Progress) -> list[Case]:
    """The sequential ``env_id`` skill envs, then the native vector skill env, timed in skill-steps."""
    n = config.num_skill_native_envs
    skill_steps = max(n, config.steps // SKILL_STEP_LOW_LEVEL_STEPS)
    warmup = min(config.warmup, n)  # one vector step: a skill step is 14 env steps
    cases = [_vector_case(env_id, n, mode, kind, skill_steps, config.seed, progress, warmup=warmup)
             for mode, kind in (("sync", "skill_seq"), ("vector_entry_point", "skill_native"))]
    low_level = cases[0].stepper.env.envs[0].unwrapped.low_level  # the model every sub-env simulates
    cases[1].meta.update({"model": model_label(low_level), "threads": min(n, usable_cpus())})
    return cases


def build_cases(config: SpeedConfig, progress: Progress = lambda _: None) -> list[Case]:
    """Create every env of the run (the slow part of start-up), in measurement order."""
    cases = _ours_cases(config, progress)
    if config.robosuite:
        cases += _robosuite_cases(config, progress)
    if config.fetch:
        cases.append(_fetch_case(config, progress))
    if config.async_env_id is not None:
        cases += _vector_cases(config, config.async_env_id, progress, {c.name for c in cases})
        if config.skill_native_env_id is not None:
            cases += _skill_vector_cases(config, config.skill_native_env_id, progress)
    return cases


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
    """``num`` / ``den`` like :func:`_plain_ratio`, with the target ``TARGETS[target_key]`` and whether it is met."""
    ratio, target = _plain_ratio(raw, num, den), TARGETS[target_key]
    return {**ratio, "target": target, "met": ratio["value"] >= target}


def _first_of(raw: dict[str, dict[str, Any]], kind: str) -> str | None:
    """The name of the first measurement of ``kind`` (None: there is none)."""
    return next((k for k, v in raw.items() if v["kind"] == kind), None)


def _reference_ratios(raw: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each of our envs against robosuite (same robot model), FetchPush and bare ``mj_step`` on its model."""
    ratios: dict[str, dict[str, Any]] = {}
    robosuite = {v["robot"]: k for k, v in raw.items() if v["kind"] == "robosuite"}
    fetch = _first_of(raw, "fetch")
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
    return ratios


def _vector_ratios(raw: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The async, native and Sync vector envs against one env; the native skill env against sequential ones."""
    ratios: dict[str, dict[str, Any]] = {}
    single, vec = _first_of(raw, "single"), _first_of(raw, "async")
    if single and vec:
        ratios[vec] = {"async_speedup": _ratio(raw, vec, single, "async_speedup"), **_cpu_efficiency(raw, vec, single)}
    for name, entry in raw.items():  # the threaded bare mj_step ceilings against one thread
        if entry["kind"] in ("bare_threads", "bare_lockstep") and entry["model"] in raw:
            ratios[name] = {"thread_scaling": _plain_ratio(raw, name, entry["model"])}
    for name, entry in raw.items():  # native / Sync vector envs at each N against the one env
        if single and entry["kind"] in ("native", "sync"):
            r = {"speedup": _plain_ratio(raw, name, single), **_cpu_efficiency(raw, name, single)}
            if entry["kind"] == "native" and entry.get("num_envs") == 2:
                r["native_speedup"] = _ratio(raw, name, single, "native_speedup")
            if entry["kind"] == "native" and entry.get("model") in raw:  # against linear scaling of bare mj_step
                linear = _plain_ratio(raw, name, entry["model"], scale=1.0 / entry["threads"])
                if entry["num_envs"] == NATIVE_LINEAR_ENVS:
                    linear = {**linear, "target": TARGETS["native_linear"],
                              "met": linear["value"] >= TARGETS["native_linear"]}
                r["native_linear"] = linear
            ratios[name] = r
    skill_native, skill_seq = _first_of(raw, "skill_native"), _first_of(raw, "skill_seq")
    if skill_native and skill_seq:
        entry = raw[skill_native]
        ratios[skill_native] = {"skill_native_speedup": _ratio(raw, skill_native, skill_seq, "skill_native_speedup"),
                                **_cpu_efficiency(raw, skill_native, skill_seq)}
        if entry.get("model") in raw:  # the speed-up were the native skill env nothing but mj_step on its threads
            ratios[skill_native]["ceiling"] = _plain_ratio(
                raw, entry["model"], skill_seq, scale=entry["threads"] / SKILL_STEP_LOW_LEVEL_STEPS)
    return ratios


def compute_ratios(raw: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Ratios of our envs to their references and of the vector envs to one env (or to sequential skill envs),
    each the median of per-round ratios."""
    return {**_reference_ratios(raw), **_vector_ratios(raw)}


def _plain_ratio(raw: dict[str, dict], num: str, den: str, scale: float = 1.0) -> dict[str, Any]:
    """The rate of ``num`` over that of ``den`` (times ``scale``): the median over rounds of the per-round
    ratios."""
    per_round = [scale * a / b for a, b in zip(raw[num]["rates"], raw[den]["rates"])]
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
        values = {env: r[key]["value"] for env, r in ratios.items() if key in r and "target" in r[key]}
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


def _logger(enabled: bool) -> Progress:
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
