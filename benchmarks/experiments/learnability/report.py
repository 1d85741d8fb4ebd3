"""The learnability report: the leaderboard's ``learnability`` section and ``curves.png``, from the cell files alone.

Per (task, robot, agent): the mean success over training seeds with a percentile bootstrap interval
(:func:`aggregate`), the issue-16 targets (:func:`target_checks`), and the learning curves (:func:`plot_curves`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot backend, safe headless

from benchmarks.experiments.learnability.cells import EXPLORING_EVAL_SEED, matching_cells
from benchmarks.experiments.learnability.config import (
    AGENT_LABEL,
    AGENTS,
    AHEAD_PAIRS,
    AHEAD_TASKS,
    DEMO_AGENTS,
    EVAL_SEED_BASE,
    NORMALIZE_OBS,
    SECTION,
    SIL_AGENTS,
    SKILL_AGENTS,
    TARGETS,
    TITLE,
    LearnabilityConfig,
    parse_env,
)
from benchmarks.harness.sections import (
    commit_label,
    markdown_table,
    package_path,
    save_png,
    success_panel,
    write_section,
)
from benchmarks.harness.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, bootstrap_interval
from skill_envs.common import file_sha256
from skill_envs.robots import ROBOT_NAMES


def _action_files(config: LearnabilityConfig) -> str:
    """What the action space reads besides the skill model, for the section's text."""
    robots = sorted({parse_env(e)[1] for e in config.envs}, key=ROBOT_NAMES.index)
    named = [f"`{package_path(path)}` ({file_sha256(path)[:10]})" for r in robots
             for path in config.action_files(r).values() if path.is_file()]
    if config.skill_action == "effect":
        return (" (a 4-D effect: the end effector's displacement over the skill in units of the robot's effect "
                "chart's cap, then the gripper opening to end with, run as the skill its chart picks from the "
                "robot's state, `skill_envs.skills.effect_chart`; charts " + ", ".join(named) + ")")
    if config.skill_action == "prior":
        return " (the state prior's coordinates; priors " + ", ".join(named) + ")"
    return ""

def aggregate(cells: list[dict]) -> dict[tuple[str, str, str], dict[str, Any]]:
    """(task, robot, agent) -> mean success over training seeds with its bootstrap interval, returns, counts."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for cell in cells:
        k = cell["key"]
        groups.setdefault((k["task"], k["robot"], k["agent"]), []).append(cell)
    out = {}
    for name, group in groups.items():
        rates = [c["success_rate"] for c in group]
        returns = [c["mean_return"] for c in group]
        lo, hi = bootstrap_interval(rates)
        out[name] = {"seeds": [c["key"]["seed"] for c in group], "rates": rates, "success": float(np.mean(rates)),
                     "ci": (lo, hi), "return": float(np.mean(returns)), "return_std": float(np.std(returns)),
                     "low_level_steps": int(np.mean([c["low_level_steps"] for c in group])),
                     "episodes": int(np.mean([c["train_episodes"] for c in group])),
                     "wall_s": float(np.mean([c["wall_s_total"] for c in group])),
                     "observation": group[0]["observation"], "cells": group}
    return out


def target_checks(stats: dict[tuple[str, str, str], dict]) -> dict[str, Any]:
    """The issue-16 checks on aggregated results.

    * per (task, robot): ``target`` -- the best skill-space agent's mean success >= ``TARGETS[task]``
      (``None`` when no skill-space agent has results), with that agent's name;
    * per (task, robot) of Push / Slide: ``ahead`` -- per pair of :data:`AHEAD_PAIRS` (keyed by the skill-space
      agent), the skill-space agent has a higher mean success than its joint-space twin (``sac_her`` vs
      ``sac_her_joint``: same learner, observation and low-level steps; ``bc_mixture`` vs ``bc_mixture_joint``:
      same clone, observation and expert episodes); a pair is absent unless both have results;
    * per task: True when all three robots meet the target, False when one measured robot misses it, ``None``
      while robots are unmeasured and none missed; ``ahead`` (and ``ahead_<agent>`` per pair): True when every
      Push / Slide env has a measured pair and each is ahead, False when one measured pair is not.
    """
    tasks, robots = list(TARGETS), list(ROBOT_NAMES)
    envs = sorted({(t, r) for t, r, _ in stats}, key=lambda e: (tasks.index(e[0]), robots.index(e[1])))
    per_env: dict[tuple[str, str], dict[str, Any]] = {}
    for task, robot in envs:
        skill = [(stats[(task, robot, a)]["success"], a) for a in SKILL_AGENTS if (task, robot, a) in stats]
        entry: dict[str, Any] = {"target": None, "best": None, "best_success": None, "ahead": {}}
        if skill:
            best, agent = max(skill, key=lambda s: (s[0], -SKILL_AGENTS.index(s[1])))
            entry |= {"target": best >= TARGETS[task], "best": agent, "best_success": best}
        for skill, joint in AHEAD_PAIRS:
            if task in AHEAD_TASKS and (task, robot, skill) in stats and (task, robot, joint) in stats:
                entry["ahead"][skill] = stats[(task, robot, skill)]["success"] > stats[(task, robot, joint)]["success"]
        per_env[(task, robot)] = entry
    per_task: dict[str, Any] = {}
    for task in TARGETS:
        marks = [per_env.get((task, r), {}).get("target") for r in ROBOT_NAMES]
        per_task[task] = False if False in marks else (True if all(m is True for m in marks) else None)
    every_env = len(AHEAD_TASKS) * len(ROBOT_NAMES)
    for skill, _ in AHEAD_PAIRS:
        marks = [e["ahead"][skill] for (t, _), e in per_env.items() if t in AHEAD_TASKS and skill in e["ahead"]]
        per_task[f"ahead_{skill}"] = False if False in marks else (True if len(marks) == every_env else None)
    pair_marks = [per_task[f"ahead_{skill}"] for skill, _ in AHEAD_PAIRS]
    per_task["ahead"] = False if False in pair_marks else (True if True in pair_marks else None)
    return {"per_env": per_env, "per_task": per_task}


def _mark(value: bool | None, pending: str = "—") -> str:
    return pending if value is None else ("✓" if value else "✗")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def _pct(x: float) -> str:
    """A percentage, with one decimal where a whole number would hide it (69.5% is not the 70% a target asks)."""
    value = 100 * x
    return f"{value:.0f}%" if abs(value - round(value)) < 0.05 else f"{value:.1f}%"


AGENT_COLOURS = {"sac_her": "tab:blue", "sac_her_task": "tab:cyan", "ppo": "tab:green", "sac_her_joint": "tab:red",
                 "sac_her_demo": "tab:purple", "bc_demo": "tab:gray", "bc_mixture": "tab:brown",
                 "bc_mixture_joint": "tab:pink", "bc_mixture_sil": "tab:orange", "bc_mixture_joint_sil": "tab:olive"}
"""The curve colour of every agent in :data:`AGENTS`."""


EXPLORING_PROSE = (" **exploring**: the trained `*_sil` clone acting as it explored in its rounds (sampled from a "
                   f"generator seeded {EXPLORING_EVAL_SEED:,} + the training seed) on the same evaluation seeds, "
                   "beside the deterministic policy whose success is the one reported and compared (—: a cell run "
                   "before this evaluation existed).")


def demo_table(stats: dict[tuple[str, str, str], dict]) -> str:
    """Per demo agent and env: the expert data's rounds, the clone alone and the agent after training."""
    rows, exploring = [], False
    for (task, robot, agent), s in stats.items():
        clones = [c.get("clone") for c in s["cells"]]
        if agent not in DEMO_AGENTS or not all(clones):
            continue
        rounds = clones[0]["data"]["rounds"]
        acting = " → ".join(f"{_pct(r['success_rate'])}" for r in rounds)
        alone = [c["success_rate"] for c in clones]
        windows = clones[0].get("window_episodes", 0)
        rows.append([f"`{task}-{robot}`", f"`{agent}`", acting,
                     f"{clones[0]['expert_episodes']} + {windows} + {clones[0]['dagger_episodes']}",
                     _pct(float(np.mean(alone))), ", ".join(_pct(a) for a in alone), _pct(s["success"]),
                     ", ".join(_pct(r) for r in s["rates"])])
        sampled = [c["exploring"]["success_rate"] for c in s["cells"] if c.get("exploring")]
        exploring |= bool(sampled)
        rows[-1].append(f"{_pct(float(np.mean(sampled)))} ({', '.join(_pct(r) for r in sampled)})"
                        if len(sampled) == len(s["cells"]) else "—")
    if not rows:
        return ""
    header = ["env", "agent", "expert, then clone per DAgger round (data episodes)",
              "expert + window + DAgger episodes", "clone alone", "per seed", "after training", "per seed"]
    if not exploring:  # the sections of cells run before the exploring evaluation read as they did
        return markdown_table(header, [r[:-1] for r in rows], "llrrrrrr")
    return markdown_table([*header, "after training, exploring (per seed)"], rows, "llrrrrrrr")


def resumed_cells(cells: list[dict]) -> list[str]:
    """``env agent seed N at E episodes`` of each cell that resumed from a checkpoint (SAC: a list of episode
    counts; PPO: one count, 0 when it ran unbroken)."""
    lines = []
    for c in cells:
        at = c.get("resumed_from_episodes") or []
        at = [at] if isinstance(at, int) else at
        if at:
            key = c["key"]
            task, robot = parse_env(key["env"])
            lines.append(f"`{task}-{robot}` `{key['agent']}` seed {key['seed']} at {', '.join(map(str, at))} episodes")
    return lines


def learnability_section(config: LearnabilityConfig, cells: list[dict], command: str,
                         curves_link: str | None = None, title: str = TITLE) -> str:
    """The ``learnability`` section (headed ``title``), from the cell files alone."""
    head = f"## {title}\n\n"
    if not cells:
        return head + f"No finished cells under `{config.out}` for these settings yet (`{command}`).\n"
    stats = aggregate(cells)
    checks = target_checks(stats)
    rows = []
    for (task, robot, agent), s in stats.items():
        lo, hi = s["ci"]
        target = ""
        if agent in SKILL_AGENTS:
            target = f"≥{_pct(TARGETS[task])} {_mark(s['success'] >= TARGETS[task])}"
        rows.append([f"`{task}-{robot}`", f"`{agent}` ({AGENT_LABEL[agent]})", s["observation"],
                     _pct(s["success"]), f"{_pct(lo)}–{_pct(hi)}" if len(s["rates"]) > 1 else "n=1",
                     ", ".join(_pct(r) for r in s["rates"]), f"{s['return']:.2f} ± {s['return_std']:.2f}",
                     str(s["episodes"]), f"{s['low_level_steps']:,}", target, _duration(s["wall_s"])])
    table = markdown_table(["env", "agent", "obs", "success", "95% CI", "per seed", "return", "episodes",
                            "low-level steps", "target", "wall / seed"], rows, "lllrrrrrrlr")
    target_rows = []
    for (task, robot), e in checks["per_env"].items():
        best = (f"{_pct(e['best_success'])} (`{e['best']}`) {_mark(e['target'])}" if e["best"] else "—")
        ahead = []
        for skill, joint in AHEAD_PAIRS:
            if task not in AHEAD_TASKS:
                ahead.append("n/a (Reach)")
            elif skill in e["ahead"]:
                ahead.append(f"{_pct(stats[(task, robot, skill)]['success'])} vs "
                             f"{_pct(stats[(task, robot, joint)]['success'])} {_mark(e['ahead'][skill])}")
            else:
                ahead.append("—")
        target_rows.append([f"`{task}-{robot}`", f"≥{_pct(TARGETS[task])}", best, *ahead])
    targets = markdown_table(["env", "target (skill space)", "best skill-space agent",
                              *(f"skill vs joint: `{skill}` vs `{joint}`" for skill, joint in AHEAD_PAIRS)],
                             target_rows, "lrr" + "r" * len(AHEAD_PAIRS))
    summary = "; ".join(f"{task} ≥ {_pct(TARGETS[task])} on every robot {_mark(checks['per_task'][task], 'pending')}"
                        for task in TARGETS)
    summary += "; skill ahead of joint on Push and Slide: " + ", ".join(
        f"`{skill}` vs `{joint}` {_mark(checks['per_task'][f'ahead_{skill}'], 'pending')}"
        for skill, joint in AHEAD_PAIRS)
    machine = cells[0]["machine"]
    by_commit: dict[str, set[str]] = {}
    for c in cells:  # cells of one section may come from runs at several commits
        by_commit.setdefault(commit_label(c["machine"]), set()).add(c["key"]["agent"])
    commit = f"commit {commit_label(machine)}" if len(by_commit) == 1 else "commits " + ", ".join(
        f"{label} ({', '.join(f'`{a}`' for a in sorted(agents, key=AGENTS.index))})"
        for label, agents in by_commit.items())
    models = sorted({f"`{package_path(c['skill_model']['path'])}` ({c['skill_model']['sha256'][:10]})"
                     for c in cells if c.get("skill_model")})
    seeds_n = sorted({len(s["rates"]) for s in stats.values()})
    text = (
        head
        + f"Generated by `{command}` from the cell files under `{config.out}` (of any env whose key matches); {commit}; "
        f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs (shared with other jobs), "
        f"{machine.get('date', '?')}. Each agent trains {config.episodes} episodes per training seed "
        "(`sac_her_joint`: the same number of **low-level** steps, episodes x episode length, on the joint-space "
        "`-v0` env); `sac_her` and `sac_her_joint` are stable-baselines3 SAC + `HerReplayBuffer` "
        f"(`n_sampled_goal={config.sac_her_goals}`, `future`, `copy_info_dict=True`, "
        f"`gradient_steps={config.sac_gradient_steps}` per env step, `ent_coef={config.sac_ent_coef}`"
        + ("" if config.sac_target_entropy is None else f", `target_entropy={config.sac_target_entropy:g}`")
        + ("" if config.sac_gamma == 0.99 else f", `gamma={config.sac_gamma:g}`")
        + (", observations and goals scaled by SB3's `VecNormalize` (`norm_reward="
           f"{NORMALIZE_OBS['norm_reward']}`, `clip_obs={NORMALIZE_OBS['clip_obs']:g}`)"
           if config.sac_normalize_obs else "")
        + ", SB3's other defaults), `ppo` the transfer harness's "
        "high-level PPO (`agents.hrl`). **obs**: `full` = the env's Dict observation (task part + proprioception), "
        "`task` = the robot-agnostic task part + goal only (`TaskObservationWrapper`, as the transfer harness). "
        f"Skill action space: `{config.skill_action}`{_action_files(config)}"
        + ("" if config.action_bound is None else f", box ±{config.action_bound:g} standard deviations "
           "(`action_bound`; the env's default is ±2)")
        + ". "
        "**success**: final-step `info['is_success']` of the "
        f"deterministic policy on {config.eval_episodes} fixed evaluation seeds ({EVAL_SEED_BASE}.."
        f"{EVAL_SEED_BASE + config.eval_episodes - 1}), averaged over training seeds (n = "
        f"{'/'.join(map(str, seeds_n))}); **95% CI**: percentile bootstrap of that mean over the per-seed rates "
        f"({BOOTSTRAP_RESAMPLES:,} resamples, `numpy.random.default_rng({BOOTSTRAP_SEED})`; coarse with "
        "few seeds, none with one). "
        "**return**: mean evaluation return over seeds ± its std over seeds. Skill models: "
        f"{', '.join(models) or '—'}.\n\n"
        f"**Targets (issue 16): {summary}.** A target counts the best skill-space agent; skill vs joint compares "
        "`sac_her` with `sac_her_joint` (same learner and observation, equal low-level steps) and `bc_mixture` with "
        "`bc_mixture_joint` (the same mixture clone and observation fitted on the same expert episodes: their "
        "skills, encoded by the skill model, or their joint actions; no training step for either) and "
        "`bc_mixture_sil` with `bc_mixture_joint_sil` (those two clones, then trained by the same self-imitation for "
        "equal episodes, so equal low-level steps); — = not measured."
        "\n\n" + table + "\n\n" + targets + "\n"
    )
    resumed = resumed_cells(cells)
    if resumed:
        text += ("\nResumed from a checkpoint after a run was stopped (the random streams restart there, so these "
                 "cells' numbers are not those of an unbroken run; *wall / seed* counts the last run only): "
                 + "; ".join(resumed) + ".\n")
    demo = demo_table(stats)
    if demo:
        text += ("\n**Agents that start from the expert's skills** (`agents.demo_sac`): before any training episode "
                 "the agent clones the scripted expert's closed-loop skill choices (offline expert episodes on seeds "
                 "2,000,000+; with *window* episodes, also the expert's own low-level episodes on seeds 4,000,000+, "
                 "every step of which is a pair: the observation and the encoding of the expert's next H steps; "
                 "then DAgger rounds in which the clone acts and the expert labels the states it "
                 "reaches; those episodes are not in the training budget and are listed here). `bc_demo` is that "
                 "clone, with no training episode (its *after training* is the clone); `bc_mixture` is a "
                 "Gaussian-mixture clone (`agents.skill_clone`: the most probable component's mean acts), for "
                 "labels the observation leaves multimodal, reading the goal-frame features too unless "
                 "`--no-demo-goal-frame` (the gap to the goal, the push direction, the end effector along and "
                 "across it); `bc_mixture_joint` is the same clone in joint space: fitted on the expert's own "
                 "low-level episodes on the same seeds (closed-loop seeds, then window seeds), every step a pair of "
                 "the observation and the expert's joint action, and acting in the `-v0` env (its expert row is "
                 "the expert's success in joint space); `bc_mixture_sil` / `bc_mixture_joint_sil` train those clones "
                 f"for the cell's episodes by success-filtered self-imitation in their own env ("
                 f"`agents.success_finetune.self_improve`: {config.sil_rounds} rounds of "
                 f"{config.sil_round_episodes()} episodes sampled from the clone ("
                 + ("drawn from its mixture" if config.sil_noise is None else
                    f"its deterministic action plus {config.sil_noise:g} times the most probable component's "
                    "standard deviation of Gaussian noise") + "), each followed by "
                 f"{config.sil_steps} Adam steps on "
                 + ("the successful episodes' pairs of every round so far" if config.sil_accumulate else
                    "its successful episodes' pairs") + " beside the expert data"
                 + (" (in skill space every low-level step's observation and the skill the robot executed from "
                    "there, encoded by the skill model: hindsight relabelling of the skills chosen)"
                    if config.sil_relabel else "") + "; "
                 + ("the last round's weights are kept, with no validation episode" if not
                    config.sil_validation_episodes else
                    f"the weights of the best round by deterministic success on {config.sil_validation_episodes} "
                    "validation seeds, 7,000,000+, are kept; the validations count in the episodes")
                 + "; the only signal is each episode's final-step success); `sac_her_demo` freezes the `bc_demo` "
                 "clone as the prior and trains SAC + HER with a KL to it in place of the entropy (`target_entropy = "
                 f"-{config.demo_target_kl}`). **clone alone**: the clone before any training episode, on the same "
                 "evaluation seeds." + (EXPLORING_PROSE if any(c.get("exploring") for c in cells) else "") + "\n\n"
                 + demo + "\n")
    if curves_link:
        every = f"every {config.curve_every} episodes" if config.curve_every else "at the end only"
        sil = sorted({c["key"]["agent"] for c in cells if c["key"]["agent"] in SIL_AGENTS})
        if sil:  # self_improve has no point between its start and its end
            every += f"; {', '.join(f'`{a}`' for a in sil)} before and after training only"
        text += (f"\nLearning curves (success on the first {config.curve_episodes} evaluation seeds {every}, "
                 "against low-level steps; mean over seeds, band = min..max):\n\n"
                 f"![Learnability curves]({curves_link})\n")
    return text


def plot_curves(cells: list[dict], path: str | os.PathLike) -> Path | None:
    """``success vs low-level steps`` per env (one panel each), one line per agent (mean over seeds, min..max
    band); written atomically. ``None`` when no cell has a curve of two points or more (``bc_demo`` cells
    train no episode: their curve is one point, shown in the tables instead)."""
    cells = [c for c in cells if len(c["curve"]) > 1]
    if not cells:
        return None
    stats = aggregate(cells)
    envs = list(dict.fromkeys((t, r) for t, r, _ in stats))
    cols = min(3, len(envs))
    rows = -(-len(envs) // cols)
    fig = Figure(figsize=(4.2 * cols, 3.0 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    colours = AGENT_COLOURS
    for ax, (task, robot) in zip(axes.flat, envs):
        for agent in AGENTS:
            s = stats.get((task, robot, agent))
            if s is None:
                continue
            curves = [c["curve"] for c in s["cells"]]
            n = min(len(c) for c in curves)
            x = np.mean([[p["low_level_steps"] for p in c[:n]] for c in curves], axis=0)
            y = np.array([[p["success_rate"] for p in c[:n]] for c in curves])
            ax.plot(x, y.mean(axis=0), marker="o", ms=3, color=colours[agent],
                    label=f"{agent} ({s['observation']} obs)")
            if len(curves) > 1:
                ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=colours[agent], alpha=0.15)
        ax.axhline(TARGETS[task], color="grey", lw=0.8, ls="--")
        success_panel(ax, f"{task}-{robot}", "low-level steps")
    for ax in list(axes.flat)[len(envs):]:
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    save_png(fig, path, dpi=90)
    return path


def write_report(config: LearnabilityConfig, command: str, leaderboard: str | None, section: str = SECTION,
                 title: str = TITLE, figure: str | os.PathLike | None = None) -> tuple[Path | None, str]:
    """Draws the curves (to ``figure``, default ``<out>/curves.png``) and (``leaderboard`` not ``None``) writes
    ``section`` headed ``title``, linking the picture; returns (png, section text)."""
    cells = matching_cells(config)
    png = plot_curves(cells, Path(config.out) / "curves.png" if figure is None else Path(figure))
    link = None
    if png is not None:
        base = Path(leaderboard).resolve().parent if leaderboard else Path.cwd()
        link = os.path.relpath(png.resolve(), base)
    text = learnability_section(config, cells, command, link, title)
    if leaderboard:
        write_section(leaderboard, section, text)
    return png, text



__all__ = ["aggregate", "bootstrap_interval", "learnability_section", "plot_curves", "target_checks",
           "write_report"]
