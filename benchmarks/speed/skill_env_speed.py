"""Skill-latent env overhead: the frozen policy's inference on top of the ``H`` low-level steps it drives.

In one run, interleaved round by round, for each chosen ``SkillEnvs/<Task>-<Robot>-Skill-v0``:

* ``skill``  ``env.step(z)`` with random skills: ``H`` policy evaluations + ``H`` low-level env steps;
* ``anchor`` the same env's low-level env stepped ``H`` times with the actions the policy produced (recorded
  in the same round, replayed), i.e. the low-level work alone.

A round's overhead is ``time(skill) / time(anchor) - 1``; the reported figure is the median over rounds
(target: :data:`TARGET`). ``skill-bench skill-speed [--envs ...] [--rounds N] [--skills N]``
(:class:`SkillSpeedConfig`).
"""

from __future__ import annotations

import argparse
import shlex
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import skill_envs
from benchmarks.harness import options
from benchmarks.harness.options import add_config_arguments
from benchmarks.harness.sections import commit_label, markdown_table, write_section
from skill_envs.common import atomic_write_json, machine_info
from skill_envs.envs.skill import SKILL_ACTIONS

TARGET = 0.25
"""The largest median policy overhead a skill env may have (25%)."""
DEFAULT_OUT = "runs/speed/skill_env_speed.json"
DEFAULT_LEADERBOARD = "leaderboard.md"


@dataclass(frozen=True)
class SkillSpeedConfig:
    """What :func:`benchmark` measures."""

    env_ids: tuple[str, ...] = ("SkillEnvs/Push-Sawyer-Skill-v0", "SkillEnvs/Push-BaxterLeft-Skill-v0")
    """Skill-latent envs to measure (their shipped skill models)."""
    rounds: int = 5
    """Interleaved rounds; the overhead is the median over them."""
    skills: int = 40
    """Skill steps per round."""
    skill_actions: tuple[str, ...] = ("raw",)
    """Action spaces measured per env (raw, whitened, prior, effect): a skill step of prior / effect also runs the
    network that maps the action to its skill, so its overhead is measured apart; uniform random actions of each
    space's box."""

    def __post_init__(self) -> None:
        if self.rounds < 1 or self.skills < 1:
            raise ValueError(f"--rounds {self.rounds} and --skills {self.skills} must be >= 1")
        bad = [a for a in self.skill_actions if a not in SKILL_ACTIONS]
        if bad or not self.skill_actions or len(set(self.skill_actions)) != len(self.skill_actions):
            raise ValueError(f"--skill-actions {' '.join(self.skill_actions) or '(none)'}: pass distinct values of "
                             f"{', '.join(SKILL_ACTIONS)}")


def result_label(env_id: str, skill_action: str) -> str:
    """The key of one measurement in the JSON: the env id for ``raw`` (as before there were others), else
    ``<env id> skill_action=<space>``."""
    return env_id if skill_action == "raw" else f"{env_id} skill_action={skill_action}"


def _time_skill_steps(env, skills: np.ndarray, seed: int) -> tuple[float, list[np.ndarray], int]:
    """Time skill steps; record the low-level actions they sent (by wrapping the low-level step)."""
    low = env.unwrapped.low_level
    sent: list[np.ndarray] = []
    original = low.step

    def recording_step(action):
        sent.append(np.array(action))
        return original(action)

    env.reset(seed=seed)
    low.step = recording_step
    try:
        start = time.perf_counter()
        for z in skills:
            _, _, terminated, truncated, _ = env.step(z)
            if terminated or truncated:
                env.reset()
        elapsed = time.perf_counter() - start
    finally:
        del low.step
    return elapsed, sent, len(sent)


def _time_low_level(env, actions: list[np.ndarray], seed: int) -> float:
    """Time the low-level env alone replaying ``actions``, reset every skill episode's low-level budget."""
    low = env.unwrapped.low_level
    budget = env.unwrapped.episode_low_level_steps
    low.reset(seed=seed)
    start = time.perf_counter()
    for t, action in enumerate(actions):
        low.step(action)
        if (t + 1) % budget == 0:
            low.reset()
    return time.perf_counter() - start


def measure(env_ids, rounds: int, n_skills: int, seed: int = 0, skill_actions=("raw",)) -> dict:
    """Per env and action space (:func:`result_label`): the overhead of each round, its median, the low-level
    steps/s of skill steps and ``H``."""
    results = {}
    for env_id, skill_action in ((e, a) for e in env_ids for a in skill_actions):
        env = gym.make(env_id, skill_action=skill_action)
        rng = np.random.default_rng(seed)
        space = env.action_space
        overheads, steps_per_s = [], []
        _time_skill_steps(env, rng.uniform(space.low, space.high, (3, space.shape[0])), seed)  # warm-up
        for r in range(rounds):
            skills = rng.uniform(space.low, space.high, (n_skills, space.shape[0])).astype(np.float32)
            skill_time, actions, n_low = _time_skill_steps(env, skills, seed + r)
            anchor_time = _time_low_level(env, actions, seed + r)
            overheads.append(skill_time / anchor_time - 1.0)
            steps_per_s.append(n_low / skill_time)
        results[result_label(env_id, skill_action)] = {
            "overheads": overheads, "median_overhead": float(np.median(overheads)),
            "low_level_steps_per_s": float(np.median(steps_per_s)), "skill_length": env.unwrapped.skill_length,
            "env_id": env_id, "skill_action": skill_action}
        env.close()
    return results


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench skill-speed``: the fields of :class:`SkillSpeedConfig`, then the output files."""
    add_config_arguments(parser, SkillSpeedConfig, rename={"env_ids": "envs"},
                         overrides={"env_ids": {"choices": skill_envs.SKILL_IDS},
                                    "skill_actions": {"choices": SKILL_ACTIONS}})
    parser.add_argument("--out", default=DEFAULT_OUT, help="result JSON (default: %(default)s)")
    parser.add_argument("--leaderboard", default=DEFAULT_LEADERBOARD,
                        help="Markdown file whose skill_env_speed section is rewritten; '' to skip "
                             "(default: %(default)s)")


def benchmark(config: SkillSpeedConfig, command: str) -> dict[str, Any]:
    """Measure ``config``; the result as written to JSON and read by :func:`section_body`."""
    return {"command": command, "machine": machine_info(), "target": TARGET, "rounds": config.rounds,
            "skills": config.skills,
            "results": measure(list(config.env_ids), config.rounds, config.skills, skill_actions=config.skill_actions)}


def section_body(result: dict) -> str:
    """The ``skill_env_speed`` leaderboard section from the raw JSON this module writes."""
    machine, target = result["machine"], result["target"]
    rows = []
    spaces = any(res.get("skill_action", "raw") != "raw" for res in result["results"].values())
    for label, res in result["results"].items():
        met = "✓" if res["median_overhead"] <= target else "✗"
        space = [f"`{res.get('skill_action', 'raw')}`"] if spaces else []  # a raw-only run keeps its old table
        rows.append([res.get("env_id", label), *space, str(res["skill_length"]),
                     f"{res['median_overhead']:+.1%} {met}", f"{res['low_level_steps_per_s']:.0f}"])
    commit = commit_label(machine)
    return ("## Skill-latent env overhead\n\n"
            f"Generated by `{result['command']}` on {machine.get('date', '?')}; commit {commit}; "
            f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs. Overhead = time of "
            f"skill steps / time of the same low-level actions replayed on the low-level env - 1, median of "
            f"{result['rounds']} rounds of {result['skills']} skills.\n\n"
            + ("A `prior` / `effect` skill step also runs the network that maps its action to the skill; each "
               "action space samples its own box uniformly.\n\n" if spaces else "")
            + markdown_table(["env", *(["action space"] if spaces else []), "H",
                              f"policy overhead (<= {target:.0%})", "low-level steps/s"], rows,
                             "llrrr" if spaces else "lrrr")
            + "\n")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """``skill-bench skill-speed``: measure, write the JSON, print one line per env, update the leaderboard."""
    config = options.config_from_args(SkillSpeedConfig, args, rename={"env_ids": "envs"})
    result = benchmark(config, shlex.join(["skill-bench", *argv]))
    atomic_write_json(args.out, result)
    for label, res in result["results"].items():
        print(f"{label}: policy overhead {res['median_overhead']:+.1%} (target <= {TARGET:.0%}), "
              f"{res['low_level_steps_per_s']:.0f} low-level steps/s")
    if args.leaderboard:
        write_section(args.leaderboard, "skill_env_speed", section_body(result))
    return 0
