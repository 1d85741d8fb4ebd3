"""Exploration: does a random policy in an action space move the object? (``skill-bench exploration``)

The layer below learning Push and Slide: SAC + HER learns from the episodes whose achieved goal (the red block)
moves, since only those relabel to goals that differ from where the block started. For each Push / Slide env and
each action space (``joint``: the low-level ``-v0`` env, one uniform joint action per low-level step; ``raw`` /
``whitened`` / ``prior`` / ``effect``: the ``-Skill-v0`` env in that space, one uniform action per skill step),
``episodes`` episodes of the uniform random policy run to the time limit on seeds ``first_seed + i`` (the action
space is seeded with the episode's seed, so an episode is the same whichever worker runs it). Every low-level step
is measured: how far the block's centre got from where it started (in the table plane), how close the end effector
came to the block, and final-step success. The number is the share of episodes whose block moved at least
``moved_cm``.

Raw results (per episode) go to ``<out>/<Task>-<Robot>/<space>.json``, keyed by the env, the action space and its
files' sha256 and the seeds, so a rerun skips what is stored; the leaderboard's ``exploration`` section is generated
from them.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import skill_envs  # noqa: F401  (registers the ids)
from benchmarks.experiments.learnability.cells import load_cell
from benchmarks.harness import options
from benchmarks.harness.sections import commit_label, markdown_table, package_path, write_section
from benchmarks.harness.stats import bootstrap_interval
from skill_envs.common import atomic_write_json, file_sha256, machine_info
from skill_envs.envs.skill import SKILL_ACTIONS
from skill_envs.registration import low_level_id, skill_id
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import shipped_model_path

SECTION = "exploration"
TASKS = ("Push", "Slide")
"""Tasks with an object to move (Reach's achieved goal is the end effector itself)."""
SPACES = ("joint", *SKILL_ACTIONS)
"""``joint``: the low-level env's joint actions; the others: the skill env's ``skill_action``."""
BOUNDED = ("whitened", "prior")
"""Spaces whose box ``action_bound`` widens."""


@dataclass
class ExplorationConfig:
    """Which envs and action spaces, how many random episodes, and where the raw results go."""

    robots: tuple[str, ...] = ROBOT_NAMES
    """Robots."""
    tasks: tuple[str, ...] = TASKS
    """Tasks (Push, Slide: the ones with an object to move)."""
    spaces: tuple[str, ...] = SPACES
    """Action spaces: joint (the low-level env) and the skill env's raw, whitened, prior, effect."""
    action_bound: float | None = None
    """Half-width of the whitened / prior box in standard deviations (the skill env's action_bound; none: the
    env's default, 2)."""
    episodes: int = 50
    """Random episodes per env and action space (seeds first_seed .. first_seed + episodes - 1)."""
    first_seed: int = 7_000_000
    """First episode seed (reset and action sampling)."""
    moved_cm: float = 2.0
    """An episode explores the object when the block's centre gets at least this far (cm, in the table plane)
    from where it started."""
    models: dict[str, str] = field(default_factory=dict)
    """Skill model file of a robot, ROBOT=PATH (repeatable; a robot not named uses the shipped model)."""
    out: str = "runs/exploration"
    """Folder of the raw per-(env, space) JSON files."""
    workers: int = 0
    """Worker processes (0: one per usable core)."""

    def model_path(self, robot: str) -> Path:
        return Path(self.models[robot]) if robot in self.models else shipped_model_path(robot)

    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.episodes))

    def env_kwargs(self, space: str) -> dict:
        """``gym.make`` keywords of ``space``'s env besides the skill model (none for ``joint``)."""
        if space == "joint":
            return {}
        bound = {"action_bound": float(self.action_bound)} if self.action_bound is not None and space in BOUNDED else {}
        return {"skill_action": space} | bound


def check_config(config: ExplorationConfig) -> None:
    """``ValueError`` / ``FileNotFoundError`` naming the option for every bad setting, before anything runs."""
    for name, values, allowed in (("--robots", config.robots, ROBOT_NAMES), ("--tasks", config.tasks, TASKS),
                                  ("--spaces", config.spaces, SPACES)):
        bad = [v for v in values if v not in allowed]
        if bad or not values or len(set(values)) != len(values):
            reach = "; Reach has no object to move" if "Reach" in bad else ""
            raise ValueError(f"{name} {' '.join(values) or '(none)'}: pass distinct values of {', '.join(allowed)}"
                             + (f" ({', '.join(bad)} is not one{reach})" if bad else ""))
    if config.episodes < 1:
        raise ValueError(f"--episodes {config.episodes}; pass at least 1")
    if config.first_seed < 0:
        raise ValueError(f"--first-seed {config.first_seed}; pass a non-negative seed")
    if not (np.isfinite(config.moved_cm) and config.moved_cm > 0):
        raise ValueError(f"--moved-cm {config.moved_cm}; pass a positive distance in cm, e.g. 2")
    if config.action_bound is not None:
        if not any(s in BOUNDED for s in config.spaces):
            raise ValueError(f"--action-bound {config.action_bound:g} with --spaces {' '.join(config.spaces)}: the "
                             "bound widens the whitened / prior box; add one of them or drop --action-bound")
        if not (np.isfinite(config.action_bound) and config.action_bound > 0):
            raise ValueError(f"--action-bound {config.action_bound}; pass a positive number of standard deviations")
    if config.workers < 0:
        raise ValueError(f"--workers {config.workers}; pass 0 (one per core) or more")
    unknown = sorted(set(config.models) - set(ROBOT_NAMES))
    if unknown:
        raise ValueError(f"--model names unknown robots {unknown}; robots are {list(ROBOT_NAMES)}")
    if any(s != "joint" for s in config.spaces):
        for robot in config.robots:
            if not config.model_path(robot).is_file():
                raise FileNotFoundError(f"no skill model for {robot} at {config.model_path(robot)}: pass --model "
                                        f"{robot}=PATH")


# ------------------------------------------------------------------------------------------ episodes
_ENVS: dict[tuple, gym.Env] = {}


def _env(env_id: str, kwargs: tuple) -> gym.Env:
    if (env_id, kwargs) not in _ENVS:
        _ENVS[(env_id, kwargs)] = gym.make(env_id, **dict(kwargs))
    return _ENVS[(env_id, kwargs)]


def random_episode(env: gym.Env, seed: int) -> dict:
    """One episode of the uniform random policy on ``env`` (reset and the action space seeded with ``seed``), to
    the time limit. Every low-level step counts (a skill env's info lists them): the block's largest distance in
    the table plane from where it started, the end effector's closest approach to it, and success."""
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    start = np.asarray(obs["achieved_goal"], dtype=float)[:2]
    farthest, closest = 0.0, float(np.linalg.norm(np.asarray(info["eef_pos"]) - obs["achieved_goal"]))
    any_success, low_level_steps, done = False, 0, False
    while not done:
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        goals = np.asarray(info.get("achieved_goals", [obs["achieved_goal"]]), dtype=float)
        hands = np.asarray(info.get("eef_positions", [info["eef_pos"]]), dtype=float)
        farthest = max(farthest, float(np.linalg.norm(goals[:, :2] - start, axis=1).max()))
        closest = min(closest, float(np.linalg.norm(hands - goals, axis=1).min()))
        low_level_steps += int(info.get("low_level_steps", 1))
        any_success = any_success or bool(info["is_success"])
        done = terminated or truncated
    return {"seed": int(seed), "farthest_cm": 100 * farthest, "closest_cm": 100 * closest,
            "success": bool(info["is_success"]), "any_success": any_success, "low_level_steps": low_level_steps}


def _job(job: tuple) -> dict:
    env_id, kwargs, seed = job
    return random_episode(_env(env_id, kwargs), seed)


def _make_kwargs(config: ExplorationConfig, robot: str, space: str) -> tuple:
    kwargs = config.env_kwargs(space)
    if space != "joint":
        kwargs = {"skill_model": str(config.model_path(robot))} | kwargs
    return tuple(sorted(kwargs.items()))


def _fingerprint(config: ExplorationConfig, robot: str, task: str, space: str) -> dict:
    """What a stored result must match: the env and its keywords, the files they read (by sha256), the seeds."""
    env_id = low_level_id(task, robot) if space == "joint" else skill_id(task, robot)
    fingerprint = {"env": env_id, "space": space, "seeds": [config.first_seed, config.episodes],
                   "policy": "uniform random: the action space seeded with the episode's seed, one sample per step",
                   "env_kwargs": config.env_kwargs(space)}
    if space != "joint":
        env = gym.make(env_id, **dict(_make_kwargs(config, robot, space)))  # refuses a bad space / file, naming it
        skill = env.unwrapped
        fingerprint["files_sha256"] = {"skill_model": file_sha256(config.model_path(robot))} | {
            name: companion.file_sha256 for name in ("state_prior", "effect_chart")
            if (companion := getattr(skill, name)) is not None}
        fingerprint["model"] = package_path(config.model_path(robot))
        env.close()
    return fingerprint


def result_path(config: ExplorationConfig, robot: str, task: str, space: str) -> Path:
    bound = f"_bound{config.action_bound:g}" if config.action_bound is not None and space in BOUNDED else ""
    return Path(config.out) / f"{task}-{robot}" / f"{space}{bound}.json"


def run(config: ExplorationConfig, progress: bool = True) -> dict[tuple[str, str, str], dict]:
    """Every (task, robot, space) result, stored ones (same fingerprint) read back; returns them in order."""
    check_config(config)
    cells, todo = {}, []
    for task in config.tasks:
        for robot in config.robots:
            for space in config.spaces:
                fingerprint, path = _fingerprint(config, robot, task, space), result_path(config, robot, task, space)
                stored = load_cell(path)  # None when missing or unreadable: run again
                if stored is not None and stored.get("fingerprint") == fingerprint:
                    cells[(task, robot, space)] = stored
                else:
                    todo.append(((task, robot, space), fingerprint))
                    cells[(task, robot, space)] = None
    jobs = [(fp["env"], _make_kwargs(config, name[1], name[2]), seed) for name, fp in todo for seed in config.seeds()]
    if jobs:
        workers = min(config.workers or len(os.sched_getaffinity(0)), len(jobs))
        with mp.get_context("spawn").Pool(workers) as pool:
            episodes = list(tqdm(pool.imap(_job, jobs, chunksize=2), total=len(jobs), desc="exploration",
                                 disable=not progress))
        machine = machine_info()
        for i, (name, fingerprint) in enumerate(todo):
            payload = {"fingerprint": fingerprint, "machine": machine,
                       "episodes": episodes[i * config.episodes:(i + 1) * config.episodes]}
            atomic_write_json(result_path(config, name[1], name[0], name[2]), payload)
            cells[name] = payload
    return cells


def summarise(episodes: list[dict], moved_cm: float) -> dict:
    """Share of episodes whose block moved ``moved_cm`` (with a 95% percentile bootstrap interval over the
    episodes), the block's and the hand's distances, success."""
    moved = [float(e["farthest_cm"] >= moved_cm) for e in episodes]
    low, high = bootstrap_interval(moved)
    return {"moved": float(np.mean(moved)), "moved_ci": (low, high),
            "farthest_median_cm": float(np.median([e["farthest_cm"] for e in episodes])),
            "farthest_mean_cm": float(np.mean([e["farthest_cm"] for e in episodes])),
            "closest_median_cm": float(np.median([e["closest_cm"] for e in episodes])),
            "success": float(np.mean([e["success"] for e in episodes])),
            "any_success": float(np.mean([e["any_success"] for e in episodes])),
            "low_level_steps": int(np.mean([e["low_level_steps"] for e in episodes]))}


# ------------------------------------------------------------------------------------------ report
def leaderboard_section(cells: dict[tuple[str, str, str], dict], config: ExplorationConfig, command: str) -> str:
    """The section: a row per (env, space), and per env how the best skill space compares with joint space."""
    rows, ahead = [], []
    for (task, robot, space), cell in cells.items():
        s = summarise(cell["episodes"], config.moved_cm)
        bound = config.env_kwargs(space).get("action_bound")
        label = f"`{space}`" + (f" ±{bound:g}" if bound is not None else "")
        low, high = s["moved_ci"]
        rows.append([f"`{task}-{robot}`", label, f"{s['moved']:.0%}", f"{low:.0%}–{high:.0%}",
                     f"{s['farthest_mean_cm']:.1f}", f"{s['closest_median_cm']:.1f}", f"{s['success']:.0%}",
                     f"{s['any_success']:.0%}", str(len(cell["episodes"])), f"{s['low_level_steps']}"])
    for task in config.tasks:
        for robot in config.robots:
            found = {space: summarise(c["episodes"], config.moved_cm) for (t, r, space), c in cells.items()
                     if (t, r) == (task, robot)}
            skill = {space: s for space, s in found.items() if space != "joint"}
            if "joint" in found and skill:
                best = max(skill, key=lambda space: skill[space]["moved"])
                joint = found["joint"]
                above = skill[best]["moved_ci"][0] > joint["moved_ci"][1]
                ahead.append(f"`{task}-{robot}` {skill[best]['moved']:.0%} (`{best}`) vs {joint['moved']:.0%}"
                             f"{' ✓' if above else ''}")
    machine = next(iter(cells.values()))["machine"]
    files = sorted({f"`{c['fingerprint']['model']}` ({c['fingerprint']['files_sha256']['skill_model'][:10]})"
                    for c in cells.values() if "model" in c["fingerprint"]})
    table = markdown_table(["env", "action space", f"block moved ≥ {config.moved_cm:g} cm", "95% CI",
                            "farthest (cm, mean)", "closest hand (cm, median)", "success", "at any step", "episodes",
                            "low-level steps"], rows, "llrrrrrrrr")
    text = (
        "## Exploration: does a uniform random policy in each action space move the block?\n\n"
        f"Generated by `{command}`; commit {commit_label(machine)}; {machine.get('cpu_model', '?')}, "
        f"{machine.get('cpus_usable', '?')} usable CPUs, {machine.get('date', '?')}. Per env and action space, "
        f"{config.episodes} episodes (seeds {config.first_seed}..{config.first_seed + config.episodes - 1}) of "
        "the uniform random policy to the time limit: `joint` samples the low-level `-v0` env's joint box every "
        "low-level step, the skill spaces sample the `-Skill-v0` env's box (`skill_action=...`) every skill step "
        "(the frozen low-level policy runs the H steps), so both spend the same low-level steps. **block moved**: "
        "episodes in which the red block's centre got that far from where it started in the table plane, at any "
        "low-level step (95% percentile bootstrap over the episodes): SAC + HER learns pushing only from those, "
        "since the others relabel every goal to where the block already is. **closest hand**: the end "
        "effector's closest approach to the block's centre. **success**: final-step `is_success`. Skill models: "
        f"{', '.join(files) or 'none (joint space only)'}.\n\n"
        + (f"**Best skill space vs joint space (share of episodes that move the block; ✓ = intervals apart):** "
           f"{'; '.join(ahead)}.\n\n" if ahead else "")
        + table + "\n"
    )
    return text


_BY_HAND = ("models",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench exploration``: the fields of :class:`ExplorationConfig`, and where the section
    goes."""
    options.add_config_arguments(parser, ExplorationConfig, exclude=_BY_HAND, overrides={
        "robots": {"choices": list(ROBOT_NAMES)}, "tasks": {"choices": list(TASKS)},
        "spaces": {"choices": list(SPACES)}})
    parser.add_argument("--model", action="append", default=[], metavar="ROBOT=PATH",
                        help=options.field_help(ExplorationConfig)["models"])
    parser.add_argument("--leaderboard", default=None, help="Markdown file whose section is regenerated (default "
                                                            "leaderboard.md)")
    parser.add_argument("--no-leaderboard", action="store_true", help="do not touch any leaderboard file")
    parser.add_argument("--section", default=None,
                        help=f"leaderboard section written (default {SECTION!r}, {SECTION}_bound<B> with "
                             "--action-bound)")


def config_from_args(args: argparse.Namespace) -> ExplorationConfig:
    config = options.config_from_args(ExplorationConfig, args, exclude=_BY_HAND,
                                      models=options.robot_items(args.model, "--model"))
    check_config(config)
    return config


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    if args.no_leaderboard and args.leaderboard is not None:
        raise ValueError("--leaderboard and --no-leaderboard contradict each other; pass one")
    section = options.check_section(args.section or SECTION + (
        f"_bound{args.action_bound:g}" if args.action_bound is not None else ""))
    config = config_from_args(args)
    cells = run(config)
    for (task, robot, space), cell in cells.items():
        s = summarise(cell["episodes"], config.moved_cm)
        print(f"{task}-{robot:12s} {space:9s} block moved >= {config.moved_cm:g} cm in {s['moved']:.0%} of "
              f"{len(cell['episodes'])} episodes (farthest {s['farthest_mean_cm']:.1f} cm on average), success "
              f"{s['success']:.0%}")
    if not args.no_leaderboard:
        text = leaderboard_section(cells, config, shlex.join(["skill-bench", *argv]))
        write_section(args.leaderboard or "leaderboard.md", section, text)
    return 0


__all__ = ["SECTION", "SPACES", "TASKS", "ExplorationConfig", "add_arguments", "check_config", "config_from_args",
           "leaderboard_section", "random_episode", "run", "run_from_args", "summarise"]
