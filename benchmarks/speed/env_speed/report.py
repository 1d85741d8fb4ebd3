"""The env speed benchmark's tables: the console summary (:func:`render_table`) and the ``env_speed``
leaderboard section (:func:`render_markdown`), both generated from the result dict alone, and the notes the
result carries."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from benchmarks.harness.sections import commit_label, markdown_table, write_section
from benchmarks.speed.env_speed.config import (
    NATIVE_LINEAR_ENVS,
    SECTION,
    SKILL_STEP_LOW_LEVEL_STEPS,
    TARGET_TEXT,
    TARGETS,
)
from skill_envs.scene import N_SUBSTEPS

NOTES = [  # stored in each result JSON; the leaderboard shows a result's own notes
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


NATIVE_NOTES = [  # added to NOTES when a run has native vector env rows
    "native / sync: total env-steps/s of gym.make_vec(num_envs=N, vectorization_mode='vector_entry_point') "
    "(skill_envs.envs.vector: one process, the sub-envs' mj_step on a thread pool of one thread per usable CPU) "
    "and of vectorization_mode='sync', same env, vs the same one gym.make env; the 2-env native target "
    f"(>= {TARGETS['native_speedup']:g}x) is set for an idle 2-core machine.",
    f"skill_native / skill_seq: total skill-steps/s (each {SKILL_STEP_LOW_LEVEL_STEPS} low-level steps) of the "
    "native vector skill env (one batched policy call per low-level step for all sub-envs) vs a SyncVectorEnv of "
    "as many gym.make skill envs, stepped one after another; target >= "
    f"{TARGETS['skill_native_speedup']:g}x at N = 8 on an idle 2-core machine.",
    "threadsK / lockstepK: bare mj_step on K threads (K = usable CPUs), each thread its own MjData of the native "
    "env's model: free-running (each thread its share of the steps, no waiting: the machine's scaling of mj_step "
    "over K threads) and in lockstep (every step one call of the native env's thread pool that steps each MjData "
    "once and waits for all, as the native vector env steps: that scaling less the hand-off). The native rows' "
    "'of linear' is their rate / (their threads x one-thread bare mj_step), target >= "
    f"{TARGETS['native_linear']:g} at N = {NATIVE_LINEAR_ENVS}; the skill row's 'ceiling' is the speed-up a native "
    "skill env would have were it nothing but mj_step on its threads (threads x bare rate / "
    f"{SKILL_STEP_LOW_LEVEL_STEPS} over the sequential skill envs' rate): a target above it cannot be met on "
    "this machine.",
]

REFERENCE_LABELS = {
    "bare": "ceiling", "robosuite": "robosuite, JOINT_POSITION", "fetch": "gymnasium-robotics",
    "bare_threads": "bare mj_step on threads, free-running, total steps/s",
    "bare_lockstep": "bare mj_step on threads in lockstep (the native env's pool), total steps/s",
    "single": "one env", "async": "total env-steps/s", "native": "native vector env, total env-steps/s",
    "sync": "SyncVectorEnv, total env-steps/s", "skill_native": "native vector skill env, total skill-steps/s",
    "skill_seq": "SyncVectorEnv of skill envs (sequential), total skill-steps/s"}
"""Measurement kind -> what the reference table says it is."""
TARGETED_AGAINST = {"async_speedup": "vs one env", "native_speedup": "vs one env",
                    "skill_native_speedup": "vs the sequential skill envs"}
"""Vector-env ratio with a target -> what it compares with."""


def _at_least(key: str) -> str:
    """``(>=4x)``: the target of ratio ``key``."""
    return f"(>={TARGETS[key]:g}x)"


def _fmt_ratio(r: dict[str, Any] | None) -> str:
    """``1.23x ✓``: a ratio and whether it meets its target."""
    if r is None:
        return "-"
    return f"{r['value']:.2f}x {'✓' if r['met'] else '✗'}"


def _rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]], str]:
    """Header, rows and alignment of the table of our envs and their ratios to the references."""
    raw, ratios = result["measurements"], result["ratios"]
    header = ["env", "steps/s", f"vs robosuite {_at_least('vs_robosuite')}", f"vs FetchPush {_at_least('vs_fetch')}",
              f"vs bare mj_step {_at_least('vs_bare')}"]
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


def _reference_note(entry: dict[str, Any], ratios: dict[str, Any]) -> str:
    """The ``what`` cell of a reference row: its kind, its ratio and, for vector envs, the CPU they used."""
    key = next((k for k in TARGETED_AGAINST if k in ratios), None)
    note = REFERENCE_LABELS[entry["kind"]]
    if key:
        note += f", {_fmt_ratio(ratios[key])} {TARGETED_AGAINST[key]} {_at_least(key)}"
    elif "speedup" in ratios:
        note += f", {ratios['speedup']['value']:.2f}x vs one env"
    elif "thread_scaling" in ratios:
        note += f", {ratios['thread_scaling']['value']:.2f}x one thread ({entry['threads']} threads)"
    linear = ratios.get("native_linear")
    if linear is not None:
        met = f" {'✓' if linear['met'] else '✗'} (>={linear['target']:g})" if "target" in linear else ""
        note += f", {linear['value']:.2f} of linear ({entry['threads']} threads x bare){met}"
    if "ceiling" in ratios:
        note += f" (ceiling {ratios['ceiling']['value']:.2f}x: {entry['threads']} threads of bare mj_step)"
    if ratios.get("cpu_efficiency") is not None:
        skill = entry["kind"] == "skill_native"
        other = "the sequential skill envs" if skill else "one env"
        note += (f"; used {ratios['cores_used']:.2f} cores at {ratios['cpu_efficiency']:.2f}x the "
                 f"{'skill-steps' if skill else 'env-steps'} per CPU-second of {other}")
    return note


def _reference_rows(result: dict[str, Any]) -> list[list[str]]:
    """Rows of every measurement but our envs: the references and the vector envs."""
    return [[name, f"{entry['median']:.0f}", _reference_note(entry, result["ratios"].get(name, {}))]
            for name, entry in result["measurements"].items() if entry["kind"] != "ours"]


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
    several = ("async", "native", "skill_native", "bare_threads", "bare_lockstep")  # kinds that use several cores
    shares = [f for e in measurements if e["kind"] not in several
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
    commit = commit_label(m)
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
    result = json.loads(Path(json_path).read_text(encoding="utf-8"))
    if result.get("benchmark") != SECTION:
        raise ValueError(f"{json_path} is not an env_speed result (benchmark={result.get('benchmark')!r})")
    return write_section(leaderboard, SECTION, render_markdown(result))
