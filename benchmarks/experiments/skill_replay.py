"""Skill replay: do a robot's skills execute its demonstrations? (``skill-bench skill-replay``)

For each of the 9 envs, the scripted expert runs ``episodes`` episodes on evaluation seeds that no corpus
holds (corpora use seeds ``0 .. demos - 1``; these start at ``first_seed``), recorded to the time limit
(``record_demo(..., full_episode=True)``) with the corpus's own expert variation and action noise. Each
demo is encoded by the robot's skill model and replayed through the registered
``SkillEnvs/<Task>-<Robot>-Skill-v0`` env exactly as an agent acts: reset with the demo's seed, then
one ``z`` per skill step, the skill active at low-level step ``k * H`` of the demo, the low-level policy
running closed loop. The number is final-step ``info["is_success"]`` of the replay beside the expert's
own on the same seeds (target: the replay reaches at least 90% of the expert's success, per env).

Raw results (per episode) go to ``<out>/<Task>-<Robot>.json``, one file per env, keyed by the config and
the model file's sha256, so a re-run with the same inputs skips finished envs; a contact sheet of a few
replays goes to ``<out>/replays.png``; the leaderboard's ``skill_replay`` section is generated from the
raw files.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot backend, safe headless
from tqdm import tqdm

import skill_envs  # noqa: F401  (registers the ids)
from agents.expert_skills import expert_skill_rollout
from benchmarks.commands.collect import CollectConfig
from benchmarks.harness import options
from benchmarks.harness.sections import commit_label, markdown_table, package_path, save_png, write_section
from benchmarks.harness.stats import ratio_interval
from skill_envs.common import atomic_write_json, file_sha256, machine_info
from skill_envs.demos import record_demo
from skill_envs.envs.skill import SKILL_ACTIONS
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import SkillModel, load_skill_model, shipped_model_path
from skill_envs.tasks import TASKS

SECTION = "skill_replay"


@dataclass
class SkillReplayConfig:
    """What to replay, with which models, and where the raw results go."""

    robots: tuple[str, ...] = ROBOT_NAMES
    """Robots to replay on."""
    tasks: tuple[str, ...] = tuple(TASKS)
    """Tasks to replay (Reach, Push, Slide)."""
    episodes: int = 50
    """Expert demos per env (seeds ``first_seed .. first_seed + episodes - 1``)."""
    first_seed: int = 100_000
    """First evaluation seed: above every corpus seed (a corpus of N demos uses seeds 0 .. N - 1)."""
    vary: bool = CollectConfig.vary
    """Draw the expert's speeds, heights and posture per demo, as the corpora do."""
    action_noise: float = 0.0
    """Noise on the expert's joint actions (the corpora add ``CollectConfig.action_noise`` as augmentation;
    the expert's own demos have none)."""
    models: dict[str, str] = field(default_factory=dict)
    """Skill model file of a robot, ROBOT=PATH (repeatable; a robot not named uses the model shipped in the
    package)."""
    out: str = "runs/skill_replay"
    """Folder of the raw per-env JSON files and the contact sheet."""
    target: float = 0.9
    """Replay success should reach this fraction of the expert's, on every env."""
    sheet_rows: int = 3
    """Replays drawn in the contact sheet (0: none)."""
    workers: int = 0
    """Worker processes (0: one per usable core)."""
    skill_action: str = "raw"
    """The skill env's action space the replays act in: ``raw`` (the encoded ``z`` itself), or ``whitened`` /
    ``prior`` / ``effect``, where each encoded ``z`` is written as that space's action (the env's
    ``action_from_skill``; for ``effect`` the effect the chart's forward model predicts for it) and the env runs
    the skill it maps that action to: the ceiling of an agent that acts in that space."""
    action_bound: float | None = None
    """Half-width of the ``whitened`` / ``prior`` action box in standard deviations (the env's ``action_bound``;
    default the env's, 2)."""

    def env_kwargs(self) -> dict:
        """The skill env's keywords besides the model: the action space, and its bound when given."""
        return {"skill_action": self.skill_action} | (
            {"action_bound": self.action_bound} if self.action_bound is not None else {})

    def model_path(self, robot: str) -> Path:
        return Path(self.models[robot]) if robot in self.models else shipped_model_path(robot)

    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.episodes))


# ------------------------------------------------------------------------------------------ replay
_MODELS: dict[tuple[str, str], SkillModel] = {}
_ENVS: dict[str, gym.Env] = {}


def _model(path: str, robot: str) -> SkillModel:
    key = (str(path), robot)
    if key not in _MODELS:
        _MODELS[key] = load_skill_model(path, robot)
    return _MODELS[key]


def _env(env_id: str, **kwargs) -> gym.Env:
    if kwargs:
        return gym.make(env_id, **kwargs)
    if env_id not in _ENVS:
        _ENVS[env_id] = gym.make(env_id)
    return _ENVS[env_id]


def replay_skills(model: SkillModel, skill_states: np.ndarray, skill_env: gym.Env, seed: int,
                  frames: list | None = None) -> dict:
    """Encode one demo's skill states and replay them through ``skill_env`` (reset with ``seed``): one ``z``
    per skill step, the skill the demo is in at low-level step ``k * H`` (sent as it is to a raw-action env,
    else as the env's ``action_from_skill`` of it at the state the step starts from). Returns the final-step
    success, whether any step succeeded, the return and the skill steps taken; ``frames`` collects renders."""
    z, _ = model.encode(skill_states)
    env = skill_env.unwrapped
    as_action = (lambda skill: skill) if env.skill_action == "raw" else env.action_from_skill
    obs, info = skill_env.reset(seed=seed)
    if frames is not None:
        frames.append(skill_env.render())
    total, any_success, steps = 0.0, False, 0
    horizon = model.skill_length
    truncated = False
    while not truncated:
        step_z = z[min(steps * horizon, len(z) - 1)]
        obs, reward, terminated, truncated, info = skill_env.step(as_action(step_z))
        total += float(reward)
        steps += 1
        any_success = any_success or bool(info["is_success"])
        if frames is not None:
            frames.append(skill_env.render())
        truncated = truncated or terminated
    return {"success": bool(info["is_success"]), "any_success": any_success, "return": total, "skill_steps": steps,
            "final_distance": float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))}


def replay_expert_closed_loop(model: SkillModel, skill_env: gym.Env, seed: int, vary: bool) -> dict:
    """The expert's strategy executed in skill space, closed loop at the skill level
    (:func:`agents.expert_skills.expert_skill_rollout`): at every skill step the scripted expert plans its next
    ``H`` steps from the robot's *actual* state, that segment is encoded into one ``z`` and the skill env runs
    it. This is what a high-level policy that has learned the expert's skill choices can do; the open-loop
    replay of :func:`replay_skills` cannot react to anything that drifts. ``model`` must be the env's skill
    model. Returns what :func:`replay_skills` returns."""
    if skill_env.unwrapped.skill_model is not model:
        raise ValueError("replay_expert_closed_loop: skill_env runs another skill model than the one given")
    return expert_skill_rollout(skill_env, seed, vary)


def replay_episode(job: tuple) -> dict:
    """One (robot, task, seed) job: the expert's demo on that seed, its open-loop replay in skill space and
    the expert's closed-loop execution in skill space."""
    robot, task, seed, model_path, vary, action_noise, env_kwargs = job
    model = _model(model_path, robot)
    low_id, skill_id = f"SkillEnvs/{task}-{robot}-v0", f"SkillEnvs/{task}-{robot}-Skill-v0"
    demo = record_demo(low_id, seed, _env(low_id), vary=vary, action_noise=action_noise, full_episode=True)
    key = f"{skill_id}|{model_path}|{sorted(env_kwargs.items())}"
    if key not in _ENVS:
        _ENVS[key] = gym.make(skill_id, skill_model=model, **env_kwargs)
    replay = replay_skills(model, demo.skill_states, _ENVS[key], seed)
    closed = replay_expert_closed_loop(model, _ENVS[key], seed, vary)
    return {"seed": seed, "expert_success": bool(demo.success), **{f"replay_{k}": v for k, v in replay.items()},
            **{f"closed_{k}": v for k, v in closed.items()}}


def _fingerprint(config: SkillReplayConfig, robot: str, task: str) -> dict:
    path = config.model_path(robot)
    fingerprint = {"robot": robot, "task": task, "seeds": [config.first_seed, config.episodes], "vary": config.vary,
                   "action_noise": config.action_noise, "model": str(path),
                   "model_sha256": file_sha256(path)}
    if config.env_kwargs() != {"skill_action": "raw"}:  # only then, so raw results stored before keep their key
        env = gym.make(f"SkillEnvs/{task}-{robot}-Skill-v0", skill_model=str(path), **config.env_kwargs())  # checks
        fingerprint |= config.env_kwargs()
        fingerprint["action_files"] = {name: companion.file_sha256 for name in ("state_prior", "effect_chart")
                                       if (companion := getattr(env.unwrapped, name)) is not None}
        env.close()
    return fingerprint


def run(config: SkillReplayConfig, progress: bool = True) -> dict[str, dict]:
    """Replay every env (skipping those whose raw file has the same fingerprint); returns env -> result."""
    if config.episodes < 1:
        raise ValueError(f"episodes={config.episodes}; pass at least 1")
    if config.skill_action not in SKILL_ACTIONS:
        raise ValueError(f"skill_action={config.skill_action!r}; expected one of {list(SKILL_ACTIONS)}")
    unknown = sorted(set(config.models) - set(ROBOT_NAMES))
    if unknown:
        raise ValueError(f"--model names unknown robots {unknown}; robots are {list(ROBOT_NAMES)}")
    for robot in config.robots:
        if not config.model_path(robot).is_file():
            raise FileNotFoundError(f"skill model {config.model_path(robot)} for {robot} does not exist")
    out = Path(config.out)
    results: dict[str, dict] = {}
    todo = []
    for robot in config.robots:
        for task in config.tasks:
            name, fingerprint = f"{task}-{robot}", _fingerprint(config, robot, task)
            path = out / f"{name}.json"
            if path.exists():
                stored = json.loads(path.read_text())
                if stored.get("fingerprint") == fingerprint:
                    results[name] = stored
                    continue
            todo.append((name, fingerprint))
    out.mkdir(parents=True, exist_ok=True)  # after the fingerprints: the env refuses a bad action space first
    jobs = [(fp["robot"], fp["task"], seed, fp["model"], config.vary, config.action_noise, config.env_kwargs())
            for _, fp in todo for seed in config.seeds()]
    workers = config.workers or len(os.sched_getaffinity(0))
    if jobs:
        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            episodes = list(tqdm(pool.imap(replay_episode, jobs, chunksize=2), total=len(jobs),
                                 desc="skill replay", disable=not progress))
        machine = machine_info()
        for i, (name, fingerprint) in enumerate(todo):
            chunk = episodes[i * config.episodes:(i + 1) * config.episodes]
            payload = {"fingerprint": fingerprint, "machine": machine, "episodes": chunk, **summarise(chunk)}
            atomic_write_json(out / f"{name}.json", payload)
            results[name] = payload
    return results


def summarise(episodes: list[dict]) -> dict:
    """Success rates of the expert, the open-loop replay and the closed-loop execution; ``retained`` is a
    replay's success over the expert's."""
    expert = float(np.mean([e["expert_success"] for e in episodes]))
    out = {"expert_success": expert}
    for kind in ("replay", "closed"):
        rate = float(np.mean([e[f"{kind}_success"] for e in episodes]))
        out |= {f"{kind}_success": rate,
                f"{kind}_any_success": float(np.mean([e[f"{kind}_any_success"] for e in episodes])),
                f"{kind}_return": float(np.mean([e[f"{kind}_return"] for e in episodes])),
                f"{kind}_retained": rate / expert if expert > 0 else float("nan")}
    return out


# ------------------------------------------------------------------------------------------ pictures
def contact_sheet(config: SkillReplayConfig, path: Path, columns: int = 5) -> Path | None:
    """A PNG of ``sheet_rows`` replays (Push and Slide first), ``columns`` frames each over the episode;
    ``None`` (with a printed reason) when no rendering backend works."""
    if config.sheet_rows <= 0:
        return None
    order = [(r, t) for t in ("Push", "Slide", "Reach") if t in config.tasks for r in config.robots]
    rows = []
    try:
        for robot, task in order[: config.sheet_rows]:
            model = _model(str(config.model_path(robot)), robot)
            seed = config.first_seed
            demo = record_demo(f"SkillEnvs/{task}-{robot}-v0", seed, vary=config.vary,
                               action_noise=config.action_noise, full_episode=True)
            env = gym.make(f"SkillEnvs/{task}-{robot}-Skill-v0", skill_model=model, **config.env_kwargs(),
                           render_mode="rgb_array", width=320, height=240)
            frames: list = []
            result = replay_skills(model, demo.skill_states, env, seed, frames)
            env.close()
            pick = np.linspace(0, len(frames) - 1, columns).round().astype(int)
            rows.append((f"{task}-{robot} seed {seed}: expert {'solved' if demo.success else 'failed'}, "
                         f"open-loop replay {'solved' if result['success'] else 'failed'}", [frames[i] for i in pick], pick))
    except Exception as exc:  # a missing rendering backend must not lose the numbers
        print(f"skill replay: contact sheet skipped ({type(exc).__name__}: {exc})")
        return None
    fig = Figure(figsize=(2.4 * columns, 2.1 * len(rows)))
    axes = fig.subplots(len(rows), columns, squeeze=False)
    for r, (title, frames, pick) in enumerate(rows):
        for c, frame in enumerate(frames):
            ax = axes[r, c]
            ax.imshow(frame)
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_xlabel(f"skill step {pick[c]}", fontsize=7)
        axes[r, 0].set_title(title, fontsize=8, loc="left")
    fig.tight_layout()
    save_png(fig, path, dpi=90)
    return path


# ------------------------------------------------------------------------------------------ report
def leaderboard_section(results: dict[str, dict], config: SkillReplayConfig, command: str,
                        sheet: str | None = None) -> str:
    """The ``skill_replay`` section, from the raw per-env results."""
    rows, met, surely = [], {"replay": 0, "closed": 0}, {"replay": 0, "closed": 0}
    for name, r in results.items():
        cells = [f"`{name}`", f"{r['expert_success']:.0%}"]
        for kind in ("replay", "closed"):
            ok = r["expert_success"] > 0 and r[f"{kind}_success"] >= config.target * r["expert_success"]
            met[kind] += ok
            low, high = ratio_interval([e[f"{kind}_success"] for e in r["episodes"]],
                                       [e["expert_success"] for e in r["episodes"]])
            surely[kind] += bool(low >= config.target)
            cells += [f"{r[f'{kind}_success']:.0%}",
                      f"{r[f'{kind}_retained']:.0%} [{low:.0%}, {high:.0%}] {'✓' if ok else '✗'}",
                      f"{r[f'{kind}_any_success']:.0%}"]
        rows.append(cells + [f"{r['replay_return']:.1f} / {r['closed_return']:.1f}", str(len(r["episodes"]))])
    any_result = next(iter(results.values()))
    machine = any_result["machine"]
    commit = commit_label(machine)
    models = sorted({f"`{package_path(r['fingerprint']['model'])}` ({r['fingerprint']['model_sha256'][:10]})"
                     for r in results.values()})
    if config.skill_action == "raw":
        heading, space = "## Skill replay: encoded expert demos executed in skill space", ""
    else:
        files = sorted({f"{r['fingerprint']['robot']}'s `{name}` {sha[:10]}" for r in results.values()
                        for name, sha in r["fingerprint"].get("action_files", {}).items()})
        bound = f", action_bound={config.action_bound:g}" if config.action_bound is not None else ""
        heading = (f"## Skill replay in the `{config.skill_action}` action space{f' ({bound[2:]})' if bound else ''}:"
                   " encoded expert demos executed as that space's actions")
        space = (f" **Action space `{config.skill_action}`** "
                 f"(`gym.make(..., skill_action='{config.skill_action}'{bound})`;"
                 f" {', '.join(files) or 'no file besides the model'}): every encoded `z` is sent as that space's "
                 "action for it (the env's `action_from_skill` at the state the step starts from; for `effect`, "
                 "the effect the chart's forward model predicts for it) and runs as the skill the env maps that "
                 "action to, so the columns are the ceiling of an agent that acts in this space.")
    target = f"(>= {config.target:.0%})"
    table = markdown_table(["env", "expert", "open-loop replay", f"retained {target}", "at any step",
                            "closed loop", f"retained {target}", "at any step", "return (open / closed)", "demos"],
                           rows, "lrrrrrrrrr")
    text = (
        heading + "\n\n"
        f"Generated by `{command}`; commit {commit}; {machine.get('cpu_model', '?')}, "
        f"{machine.get('cpus_usable', '?')} usable CPUs, {machine.get('date', '?')}. The expert's demos on seeds "
        f"{config.first_seed}-{config.first_seed + config.episodes - 1} (no corpus holds them; the corpus's "
        f"expert variation, action noise {config.action_noise}), recorded to the time limit. **Open-loop replay**: "
        "each demo is encoded by the robot's skill model and its skills are sent to the registered `-Skill-v0` env "
        "one `z` per skill step (the skill the demo is in at that step), the low-level policy running closed loop. "
        "**Closed loop**: at every skill step the expert plans its next `H` steps from the robot's actual state "
        "(in a copy of the simulation), that segment is encoded into one `z`, and the skill env runs it: what a "
        "high-level policy that learned the expert's skill choices can do. Success is `info['is_success']` at "
        f"the last step; *retained* = replay success / the expert's on the same demos [95% paired percentile "
        f"bootstrap over the demos]. Models: {', '.join(models)}.{space} "
        f"**Target (replay >= {config.target:.0%} of the "
        f"expert) met on {met['replay']} of {len(results)} envs open loop, {met['closed']} of {len(results)} closed "
        f"loop; with the interval's lower end at the target or above: {surely['replay']} and {surely['closed']}.**"
        "\n\n" + table + "\n"
    )
    if sheet:
        text += f"\n![Replays in skill space]({sheet})\n"
    return text


_BY_HAND = ("models",)
"""Fields whose option is declared by hand (a ``dict`` field: ``--model ROBOT=PATH``, repeatable)."""
_NOT_OPTIONS = ("vary", "action_noise", "target")
"""Fields kept at their defaults by the command: the expert's demos as the corpora record them, the target."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench skill-replay``: the fields of :class:`SkillReplayConfig`, and where the section
    goes."""
    options.add_config_arguments(parser, SkillReplayConfig, exclude=_BY_HAND + _NOT_OPTIONS, overrides={
        "robots": {"choices": list(ROBOT_NAMES)}, "tasks": {"choices": list(TASKS)},
        "skill_action": {"choices": list(SKILL_ACTIONS)}})
    parser.add_argument("--model", action="append", default=[], metavar="ROBOT=PATH",
                        help=options.field_help(SkillReplayConfig)["models"])
    parser.add_argument("--leaderboard", default="leaderboard.md", help="Markdown file whose section is regenerated")
    parser.add_argument("--no-leaderboard", action="store_true", help="do not touch any leaderboard file")
    parser.add_argument("--sheet-link", default=None,
                        help="path of the contact sheet as the leaderboard links it (default: the written file)")
    parser.add_argument("--section", default=None,
                        help=f"leaderboard section written (default {SECTION!r}; {SECTION}_<skill action> for another "
                             "action space, so the raw section stays)")


def config_from_args(args: argparse.Namespace) -> SkillReplayConfig:
    """The config of the parsed options; ``ValueError`` for a ``--model`` that is not ROBOT=PATH."""
    return options.config_from_args(SkillReplayConfig, args, exclude=_BY_HAND + _NOT_OPTIONS,
                                    models=options.robot_items(args.model, "--model"))


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    config = config_from_args(args)
    results = run(config)
    sheet = contact_sheet(config, Path(config.out) / "replays.png")
    for name, r in results.items():
        print(f"{name:20s} expert {r['expert_success']:.0%}  open-loop replay {r['replay_success']:.0%} "
              f"(retained {r['replay_retained']:.0%})  closed loop {r['closed_success']:.0%} "
              f"(retained {r['closed_retained']:.0%})")
    if not args.no_leaderboard:
        link = args.sheet_link or (str(sheet) if sheet else None)
        section = args.section or (SECTION if config.skill_action == "raw" else f"{SECTION}_{config.skill_action}"
                                   + (f"_bound{config.action_bound:g}" if config.action_bound is not None else ""))
        write_section(args.leaderboard, section, leaderboard_section(results, config,
                                                                     shlex.join(["skill-bench", *argv]), link))
    return 0
