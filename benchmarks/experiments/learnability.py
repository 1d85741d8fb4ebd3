"""Learnability: how fast do off-the-shelf agents learn the tasks in skill space? (``skill-bench learnability``)

One **cell** is (env, agent, training seed). Agents:

* ``sac_her`` -- stable-baselines3 SAC + HER (``n_sampled_goal=4``, ``"future"``, ``copy_info_dict=True``: a
  skill step's reward sums its 14 low-level rewards, so relabelling needs the step's info) on the skill env
  ``SkillEnvs/<Task>-<Robot>-Skill-v0``, observing the **full** ``Dict`` observation (task part +
  proprioception + goals);
* ``sac_her_task`` (opt-in) -- the same on the **task** part of the observation only (the ``Dict`` kept, its
  ``observation`` cut to the robot-agnostic prefix), to measure what proprioception adds;
* ``ppo`` -- the harness's high-level PPO (:mod:`agents.hrl`) on
  :class:`~skill_envs.wrappers_task.TaskObservationWrapper` of the skill env (**task** part + desired goal,
  flat), as the transfer harness trains it;
* ``sac_her_joint`` -- SAC + HER as ``sac_her`` on the low-level env ``SkillEnvs/<Task>-<Robot>-v0`` (8-D joint
  actions, **full** observation), for as many **low-level steps** as the skill-space runs use: ``episodes`` x
  the task's episode length (Reach 50, Push 120, Slide 200), i.e. the same number of episodes.

Every agent trains ``episodes`` episodes (default 500, the HRL budget) per training seed, and is scored by
:func:`agents.hrl.evaluate` (the harness's one evaluation) with deterministic actions on ``eval_episodes``
fixed evaluation seeds ``1_000_000 + i``: final-step ``info["is_success"]`` and the episode return. A learning
curve evaluates every ``curve_every`` episodes on the first ``curve_episodes`` of those seeds (the last point
is the final evaluation's first ``curve_episodes`` episodes: the same policy on the same seeds).

Files (``--out``, default ``runs/learnability``)::

    cells/<Task>-<Robot>/<agent>/seed<k>-<key hash>.json   one finished cell: key, results, curve, timings,
                                                           low-level steps, machine, command
    work/<Task>-<Robot>/ppo/seed<k>-<key hash>/            PPO checkpoint + progress (resumes mid-training)
    curves.png                                             success vs low-level steps, one panel per env

A cell's key holds the env, agent, seed, budgets, evaluation seeds, agent settings, ``skill_action`` and the
skill model file's sha256 (none for ``sac_her_joint``, which uses no skill model; the path is recorded beside
the key); a rerun skips every cell whose file holds the same key. A cell loads its skill model once and refuses
to run when the file's content is no longer the one its key names. The leaderboard's ``learnability`` section
(and ``curves.png``) is built only from the cell files under ``--out`` whose key matches the current settings, of
any env, agent or seed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from benchmarks.experiments.skill_spaces import file_sha256

SECTION = "learnability"
AGENTS = ("sac_her", "ppo", "sac_her_joint", "sac_her_task")
"""Every agent; ``sac_her_task`` is opt-in (not in :data:`DEFAULT_AGENTS`)."""
DEFAULT_AGENTS = ("sac_her", "ppo", "sac_her_joint")
SKILL_AGENTS = ("sac_her", "sac_her_task", "ppo")
"""Agents that act in skill space (the targets are theirs)."""
OBSERVATION = {"sac_her": "full", "sac_her_task": "task", "ppo": "task", "sac_her_joint": "full"}
"""What each agent observes: ``full`` = task part + proprioception (the env's ``Dict``), ``task`` = the
robot-agnostic task part (+ goals) only."""
AGENT_LABEL = {"sac_her": "SAC+HER, skill space", "sac_her_task": "SAC+HER, skill space",
               "ppo": "PPO HRL, skill space", "sac_her_joint": "SAC+HER, joint space"}
TARGETS = {"Reach": 0.9, "Push": 0.7, "Slide": 0.5}
"""Issue 16: success in skill space after 500 episodes, on every robot."""
AHEAD_TASKS = ("Push", "Slide")
"""Issue 16: skill space ahead of joint space at equal low-level steps on these tasks."""
EVAL_SEED_BASE = 1_000_000
"""Evaluation episode ``i`` is ``reset(seed=EVAL_SEED_BASE + i)`` for every agent and cell."""
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
KEY_VERSION = 1


# ------------------------------------------------------------------------------------------- config
@dataclass
class LearnabilityConfig:
    """Which cells to run, their budgets and where the files go."""

    envs: tuple[str, ...] = ()
    """Skill env ids (``()``: all 9); ``sac_her_joint`` runs on each one's low-level twin."""
    agents: tuple[str, ...] = DEFAULT_AGENTS
    episodes: int = 500
    """Training episodes per cell (the joint-space agent: this many episodes' low-level steps)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds (SB3 ``seed=``: networks, sampling, the training env's resets)."""
    eval_episodes: int = 100
    """Final evaluation: one episode per seed ``EVAL_SEED_BASE + i``."""
    curve_every: int = 100
    """Learning-curve evaluation every this many episodes (0: final evaluation only)."""
    curve_episodes: int = 20
    """Episodes of each learning-curve evaluation (the first of the evaluation seeds)."""
    skill_models: dict[str, str] = field(default_factory=dict)
    """Skill model file per robot (others: the shipped model)."""
    skill_action: str = "raw"
    """The skill envs' action space: ``raw`` (the skill z) or ``whitened`` (needs a model with a skill prior)."""
    out: str = "runs/learnability"
    threads: int = 1
    """Torch threads."""
    ppo_episodes_per_update: int = 10
    """Whole episodes per PPO rollout (``episodes`` must be a multiple)."""
    sac_learning_starts: int | None = None
    """SAC's random-action steps before learning (``None``: SB3's 100); at least one episode (HER needs one)."""
    sac_gradient_steps: int = 1
    """SAC gradient steps per env step (SB3's 1). At equal low-level steps a skill-space SAC gets ``H`` times fewer
    updates than a joint-space one; ``H`` (14) here gives it about as many."""

    def __post_init__(self) -> None:
        from skill_envs.registration import SKILL_IDS

        self.envs = tuple(self.envs) or tuple(SKILL_IDS)
        self.agents, self.seeds = tuple(self.agents), tuple(int(s) for s in self.seeds)

    def model_path(self, robot: str) -> Path:
        from skill_envs.skills.model import shipped_model_path

        return Path(self.skill_models[robot]) if robot in self.skill_models else shipped_model_path(robot)

    def eval_seeds(self) -> list[int]:
        return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + self.eval_episodes))

    def curve_points(self) -> list[int]:
        """Episode counts of the learning-curve evaluations before the final one (0 = before training)."""
        if not self.curve_every:
            return []
        return [p for p in range(0, self.episodes, self.curve_every)]


def parse_env(env_id: str) -> tuple[str, str]:
    """``(task, robot)`` of a skill or low-level id; ``ValueError`` listing the ids otherwise."""
    from skill_envs.registration import LOW_LEVEL_IDS, SKILL_IDS

    if env_id not in SKILL_IDS and env_id not in LOW_LEVEL_IDS:
        raise ValueError(f"--envs {env_id!r} is not a skill_envs id; expected skill ids like {SKILL_IDS[0]} "
                         f"(or their low-level twins), one of: {', '.join(SKILL_IDS)}")
    task, robot = env_id.split("/")[1].split("-")[:2]
    return task, robot


def check_config(config: LearnabilityConfig) -> None:
    """Raises ``ValueError`` naming the option for every bad setting, before anything runs or is written."""
    for env_id in config.envs:
        parse_env(env_id)
    unknown = [a for a in config.agents if a not in AGENTS]
    if unknown or not config.agents:
        raise ValueError(f"--agents {','.join(config.agents) or '(none)'}: unknown {unknown or 'empty list'}; "
                         f"agents are {','.join(AGENTS)}")
    if len(set(config.agents)) != len(config.agents):
        raise ValueError(f"--agents {','.join(config.agents)} names an agent twice")
    if config.episodes < 1:
        raise ValueError(f"--episodes {config.episodes}; pass at least 1")
    if not config.seeds or min(config.seeds) < 0 or len(set(config.seeds)) != len(config.seeds):
        raise ValueError(f"--seeds {list(config.seeds)}: pass distinct non-negative integers, e.g. --seeds 0,1,2")
    if config.eval_episodes < 1:
        raise ValueError(f"--eval-episodes {config.eval_episodes}; pass at least 1")
    if config.curve_every < 0:
        raise ValueError(f"--curve-every {config.curve_every}; pass 0 (no curve) or a positive episode count")
    if not 1 <= config.curve_episodes <= config.eval_episodes:
        raise ValueError(f"--curve-episodes {config.curve_episodes} must be in 1..--eval-episodes "
                         f"({config.eval_episodes}): the curve uses the first of the evaluation seeds")
    if config.threads < 1:
        raise ValueError(f"--threads {config.threads}; pass at least 1")
    if config.skill_action not in ("raw", "whitened"):
        raise ValueError(f"--skill-action {config.skill_action!r}; expected raw or whitened")
    if config.sac_gradient_steps < 1:
        raise ValueError(f"--sac-gradient-steps {config.sac_gradient_steps}; pass at least 1")
    if config.sac_learning_starts is not None and config.sac_learning_starts < 0:
        raise ValueError(f"--sac-learning-starts {config.sac_learning_starts}; pass >= 0")
    if "ppo" in config.agents:
        if config.ppo_episodes_per_update < 1 or config.episodes % config.ppo_episodes_per_update:
            raise ValueError(f"--episodes {config.episodes} is not a multiple of --ppo-episodes-per-update "
                             f"{config.ppo_episodes_per_update} (PPO trains on whole rollouts of that many episodes)")
        bad = [p for p in config.curve_points() if p % config.ppo_episodes_per_update]
        if bad:
            raise ValueError(f"--curve-every {config.curve_every} is not a multiple of --ppo-episodes-per-update "
                             f"{config.ppo_episodes_per_update}: PPO can only be evaluated between rollouts")
    from skill_envs.skills.model import ROBOTS

    unknown_robots = sorted(set(config.skill_models) - set(ROBOTS))
    if unknown_robots:
        raise ValueError(f"--skill-model names unknown robots {unknown_robots}; robots are {list(ROBOTS)}")
    if any(a in SKILL_AGENTS for a in config.agents):
        for robot in sorted({parse_env(e)[1] for e in config.envs}):
            path = config.model_path(robot)
            if not path.is_file():
                raise FileNotFoundError(f"no skill model for {robot} at {path}: pass --skill-model {robot}=PATH")
            if config.skill_action == "whitened":
                from skill_envs.skills.model import load_skill_model

                if load_skill_model(path, robot).prior is None:
                    raise ValueError(f"--skill-action whitened needs skill models with a skill prior; the {robot} "
                                     f"model {path} has none (use --skill-action raw, or a model trained by the "
                                     "reference recipe)")


# ---------------------------------------------------------------------------------------- cell keys
_SHA_CACHE: dict[tuple[str, float, int], str] = {}


def _model_sha256(path: Path) -> str:
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime, stat.st_size)
    if key not in _SHA_CACHE:
        _SHA_CACHE[key] = file_sha256(path)
    return _SHA_CACHE[key]


def episode_length(task: str) -> int:
    """Low-level steps of one episode of ``task`` (every episode runs to this time limit)."""
    from skill_envs.tasks import TASKS

    return int(TASKS[task].max_episode_steps)


def agent_settings(config: LearnabilityConfig, agent: str, task: str, robot: str) -> dict[str, Any]:
    """The settings of ``agent`` that change what it learns (they go into the cell key and the JSON)."""
    if agent == "ppo":
        from agents.hrl import HRLConfig

        hrl = HRLConfig(episodes=config.episodes, episodes_per_update=config.ppo_episodes_per_update)
        data = hrl.learning_key()
        data.pop("seed")
        return {"algorithm": "PPO (agents.hrl)", **data}
    one_episode = episode_length(task)
    if agent != "sac_her_joint":  # an episode in skill steps
        one_episode = -(-one_episode // _skill_length(config.model_path(robot)))
    starts = 100 if config.sac_learning_starts is None else config.sac_learning_starts
    starts = max(starts, one_episode)  # HER samples whole episodes: it cannot learn before the first one ends
    settings = {"algorithm": "SAC + HerReplayBuffer (stable-baselines3 defaults otherwise)",
                "policy": "MultiInputPolicy", "n_sampled_goal": 4, "goal_selection_strategy": "future",
                "copy_info_dict": True, "learning_starts": starts}
    if config.sac_gradient_steps != 1:  # added later: SB3's default leaves the keys of earlier cells unchanged
        settings["gradient_steps"] = config.sac_gradient_steps
    return settings


_SKILL_LENGTH: dict[str, int] = {}


def _skill_length(path: Path) -> int:
    """``H`` of a skill model file (loaded once per file content)."""
    sha = _model_sha256(path)
    if sha not in _SKILL_LENGTH:
        from skill_envs.skills.model import load_skill_model

        _SKILL_LENGTH[sha] = int(load_skill_model(path).skill_length)
    return _SKILL_LENGTH[sha]


def cell_key(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int) -> dict[str, Any]:
    """What must match for a stored cell to count as this cell (see the module docstring)."""
    from skill_envs.registration import low_level_id, skill_id

    joint = agent == "sac_her_joint"
    key: dict[str, Any] = {
        "version": KEY_VERSION, "task": task, "robot": robot, "agent": agent, "seed": int(seed),
        "env": low_level_id(task, robot) if joint else skill_id(task, robot),
        "episodes": config.episodes, "eval_seeds": [EVAL_SEED_BASE, config.eval_episodes],
        "curve": {"every": config.curve_every, "episodes": config.curve_episodes},
        "observation": OBSERVATION[agent], "settings": agent_settings(config, agent, task, robot),
    }
    if joint:
        key["low_level_steps_budget"] = config.episodes * episode_length(task)
    else:
        path = config.model_path(robot)
        key["skill_action"] = config.skill_action
        key["skill_model_sha256"] = _model_sha256(path)  # the content, not the path: a moved file is the same
    return key


def key_hash(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]


def cell_path(out: str | os.PathLike, key: dict) -> Path:
    name = f"seed{key['seed']}-{key_hash(key)}.json"
    return Path(out) / "cells" / f"{key['task']}-{key['robot']}" / key["agent"] / name


def load_cell(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------------------------------ agents
class TaskDictObservation(gym.ObservationWrapper):
    """The goal env's ``Dict`` with its ``observation`` cut to the robot-agnostic task part (for HER)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        from skill_envs.wrappers_task import _task_obs_dim_of

        self.task_obs_dim = _task_obs_dim_of(env.unwrapped)
        spaces = dict(env.observation_space.spaces)
        old = spaces["observation"]
        spaces["observation"] = gym.spaces.Box(old.low[: self.task_obs_dim], old.high[: self.task_obs_dim],
                                               dtype=old.dtype)
        self.observation_space = gym.spaces.Dict(spaces)

    def observation(self, observation: dict) -> dict:
        return {**observation, "observation": np.asarray(observation["observation"])[: self.task_obs_dim]}


def load_cell_model(config: LearnabilityConfig, robot: str, sha256: str | None = None):
    """The robot's skill model, loaded once for a cell; ``ValueError`` when the file's content is no longer the
    one the cell's key names (the file was replaced since the key was made)."""
    from skill_envs.skills.model import load_skill_model

    path = config.model_path(robot)
    model = load_skill_model(path, robot)
    if sha256 is not None and model.file_sha256 != sha256:
        raise ValueError(f"skill model {path} changed during the run (sha256 {sha256[:10]} when the cell was keyed, "
                         f"{model.file_sha256[:10]} now); rerun once the file stays put")
    return model


def make_env(config: LearnabilityConfig, task: str, robot: str, agent: str, model=None) -> gym.Env:
    """The env ``agent`` trains (and is evaluated) on; ``model``: the skill model (default: loaded from the file)."""
    from skill_envs.registration import low_level_id, skill_id

    if agent == "sac_her_joint":
        return gym.make(low_level_id(task, robot))
    model = load_cell_model(config, robot) if model is None else model
    env = gym.make(skill_id(task, robot), skill_model=model, skill_action=config.skill_action)
    if agent == "ppo":
        from skill_envs.wrappers_task import TaskObservationWrapper

        return TaskObservationWrapper(env)
    if agent == "sac_her_task":
        return TaskDictObservation(env)
    return env


def _evaluation(env: gym.Env, act: Callable, seeds: list[int]) -> dict[str, Any]:
    from agents.hrl import evaluate, summary

    return summary(evaluate(env, act, seeds))


def _curve_point(episodes: int, low_level_steps: int, result: dict[str, Any]) -> dict[str, Any]:
    return {"episodes": int(episodes), "low_level_steps": int(low_level_steps), "success_rate": result["success_rate"],
            "mean_return": result["mean_return"], "eval_episodes": len(result["seeds"])}


def _first(result: dict[str, Any], n: int) -> dict[str, Any]:
    """The summary of the first ``n`` episodes of an evaluation."""
    returns, successes = result["returns"][:n], result["successes"][:n]
    return {"seeds": result["seeds"][:n], "returns": returns, "successes": successes,
            "mean_return": float(np.mean(returns)), "success_rate": float(np.mean(successes))}


def train_sac(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int, key: dict) -> dict[str, Any]:
    """Trains one SAC + HER cell; returns its results (final evaluation, curve, training episodes, counts)."""
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback

    joint = agent == "sac_her_joint"
    model = None if joint else load_cell_model(config, robot, key["skill_model_sha256"])
    env, eval_env = make_env(config, task, robot, agent, model), make_env(config, task, robot, agent, model)
    settings = key["settings"]
    budget_steps = config.episodes * episode_length(task)
    per_episode = episode_length(task) if joint else env.unwrapped.max_skill_steps
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(copy_info_dict=True, n_sampled_goal=settings["n_sampled_goal"],
                                          goal_selection_strategy=settings["goal_selection_strategy"]),
                learning_starts=settings["learning_starts"], gradient_steps=settings.get("gradient_steps", 1),
                seed=seed, device="cpu", verbose=0)
    act = lambda obs, episode, step: model.predict(obs, deterministic=True)[0]  # noqa: E731
    curve_seeds = config.eval_seeds()[: config.curve_episodes]
    points = config.curve_points()
    state = {"episodes": 0, "low_level_steps": 0, "returns": [], "successes": [], "curve": [], "eval_s": 0.0}

    def evaluate_due() -> None:
        while points and points[0] <= state["episodes"]:
            points.pop(0)
            t = time.perf_counter()
            result = _evaluation(eval_env, act, curve_seeds)
            state["eval_s"] += time.perf_counter() - t
            state["curve"].append(_curve_point(state["episodes"], state["low_level_steps"], result))

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                state["low_level_steps"] += int(info.get("low_level_steps", 1))
                if done:
                    state["episodes"] += 1
                    state["returns"].append(float(info["episode"]["r"]) if "episode" in info else float("nan"))
                    state["successes"].append(float(info.get("is_success", 0.0)))
            evaluate_due()
            if joint:
                return state["low_level_steps"] < budget_steps
            return state["episodes"] < config.episodes

    evaluate_due()
    start = time.perf_counter()
    # The callback stops at the budget; the total only bounds a run whose episodes end early (physics blow-ups).
    model.learn(total_timesteps=2 * config.episodes * per_episode + 1, callback=Progress(), progress_bar=False)
    train_s = time.perf_counter() - start
    t = time.perf_counter()
    final = _evaluation(eval_env, act, config.eval_seeds())
    final_s = time.perf_counter() - t
    last = _first(final, config.curve_episodes)
    state["curve"].append(_curve_point(state["episodes"], state["low_level_steps"], last))
    env.close(), eval_env.close()
    return {"final": final, "curve": state["curve"], "train_episodes": state["episodes"],
            "low_level_steps": state["low_level_steps"], "agent_steps": int(model.num_timesteps),
            "training_returns": state["returns"], "training_successes": state["successes"],
            "wall_s": {"train_incl_curve": train_s, "curve_eval": state["eval_s"], "final_eval": final_s}}


def train_ppo(config: LearnabilityConfig, task: str, robot: str, seed: int, key: dict) -> dict[str, Any]:
    """Trains one PPO HRL cell with :func:`agents.hrl.train_hrl` (checkpointed: resumes mid-training)."""
    from agents.hrl import HRLConfig, policy_actor, train_hrl

    model = load_cell_model(config, robot, key["skill_model_sha256"])
    env, eval_env = make_env(config, task, robot, "ppo", model), make_env(config, task, robot, "ppo", model)
    hrl = HRLConfig(episodes=config.episodes, seed=seed, episodes_per_update=config.ppo_episodes_per_update)
    run_dir = Path(config.out) / "work" / f"{task}-{robot}" / "ppo" / f"seed{seed}-{key_hash(key)}"
    start = time.perf_counter()
    run = train_hrl(env, hrl, run_dir=run_dir, identity=key, eval_env=eval_env,
                    eval_seeds=config.eval_seeds()[: config.curve_episodes], evaluate_at=config.curve_points(),
                    run_name="learnability")
    train_s = time.perf_counter() - start
    t = time.perf_counter()
    final = _evaluation(eval_env, policy_actor(run.model), config.eval_seeds())
    final_s = time.perf_counter() - t
    length = episode_length(task)
    curve = [_curve_point(p["at_episodes"], p["at_episodes"] * length, p) for p in run.curve]
    curve.append(_curve_point(run.episodes, run.episodes * length, _first(final, config.curve_episodes)))
    env.close(), eval_env.close()
    return {"final": final, "curve": curve, "train_episodes": run.episodes,
            "low_level_steps": run.episodes * length, "agent_steps": int(run.model.num_timesteps),
            "training_returns": run.episode_returns, "training_successes": run.episode_successes,
            "resumed_from_episodes": run.resumed_from,
            "wall_s": {"train_incl_curve": train_s, "train_total_incl_resumed": run.wall_s, "final_eval": final_s}}


def run_cell(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int, *, command: str = "",
             machine: dict | None = None) -> tuple[dict, bool]:
    """Runs (or finds) one cell; returns ``(cell, ran)``, ``ran`` False when a finished file was reused."""
    from benchmarks.harness.sections import atomic_write_json

    key = cell_key(config, task, robot, agent, seed)
    path = cell_path(config.out, key)
    stored = load_cell(path) if path.is_file() else None
    if stored is not None and stored.get("key") == key:
        return stored, False
    start = time.perf_counter()
    if agent == "ppo":
        result = train_ppo(config, task, robot, seed, key)
    else:
        result = train_sac(config, task, robot, agent, seed, key)
    final = result.pop("final")
    if machine is None:
        from skill_envs.common import machine_info

        machine = machine_info()
    import stable_baselines3
    import torch

    cell = {
        "key": key, "agent_label": AGENT_LABEL[agent], "observation": OBSERVATION[agent],
        "skill_model": None if agent == "sac_her_joint" else {"path": str(config.model_path(robot)),
                                                              "sha256": key["skill_model_sha256"]},
        "success_rate": final["success_rate"], "mean_return": final["mean_return"], "std_return": final["std_return"],
        "eval": {"seeds": final["seeds"], "successes": final["successes"], "returns": final["returns"],
                 "lengths": final["lengths"]},
        **result,
        "wall_s_total": time.perf_counter() - start,
        "threads": config.threads,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
        "machine": machine, "command": command,
    }
    atomic_write_json(path, cell)
    return cell, True


def _print(line: str) -> None:
    print(line, flush=True)


def run(config: LearnabilityConfig, command: str = "", progress: Callable[[str], None] | None = _print) -> list[dict]:
    """Every requested cell (finished ones skipped); returns the cells in order."""
    import torch

    from skill_envs.common import machine_info

    check_config(config)
    torch.set_num_threads(config.threads)
    machine = machine_info()
    cells = []
    for env_id in config.envs:
        task, robot = parse_env(env_id)
        for agent in config.agents:
            for seed in config.seeds:
                cell, ran = run_cell(config, task, robot, agent, seed, command=command, machine=machine)
                cells.append(cell)
                if progress is not None:
                    how = f"{cell['wall_s_total']:.0f} s" if ran else "done before, skipped"
                    progress(f"{task}-{robot} {agent} seed {seed}: success {cell['success_rate']:.0%}, return "
                             f"{cell['mean_return']:.2f} ({cell['low_level_steps']} low-level steps; {how})")
    return cells


# ------------------------------------------------------------------------------------------- report
def matching_cells(config: LearnabilityConfig) -> list[dict]:
    """The cell files under ``config.out`` whose key is the key the current settings give (any env / agent /
    seed), ordered by task, robot, agent, seed."""
    from skill_envs.skills.model import ROBOTS
    from skill_envs.tasks import TASKS

    found = []
    for path in sorted((Path(config.out) / "cells").glob("*/*/seed*-*.json")):
        cell = load_cell(path)
        key = (cell or {}).get("key")
        if not isinstance(key, dict) or key.get("task") not in TASKS or key.get("robot") not in ROBOTS \
                or key.get("agent") not in AGENTS:
            continue
        if key.get("agent") != "sac_her_joint" and not config.model_path(key["robot"]).is_file():
            continue
        if key == cell_key(config, key["task"], key["robot"], key["agent"], key["seed"]):
            found.append(cell)
    tasks, robots = list(TASKS), list(ROBOTS)
    found.sort(key=lambda c: (tasks.index(c["key"]["task"]), robots.index(c["key"]["robot"]),
                              AGENTS.index(c["key"]["agent"]), c["key"]["seed"]))
    return found


def bootstrap_interval(values, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                       level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (resampled with replacement, seeded)."""
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return float(values[0]), float(values[0])
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(resamples, len(values)))].mean(axis=1)
    alpha = (1 - level) / 2
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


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
    * per (task, robot) of Push / Slide: ``ahead`` -- ``sac_her`` in skill space has a higher mean success than
      ``sac_her_joint`` (same learner, observation and low-level steps; ``None`` unless both have results);
    * per task: ``every_robot`` -- True when all three robots meet the target, False when one measured robot
      misses it, ``None`` while robots are unmeasured and none missed.
    """
    from skill_envs.skills.model import ROBOTS

    tasks, robots = list(TARGETS), list(ROBOTS)
    envs = sorted({(t, r) for t, r, _ in stats}, key=lambda e: (tasks.index(e[0]), robots.index(e[1])))
    per_env: dict[tuple[str, str], dict[str, Any]] = {}
    for task, robot in envs:
        skill = [(stats[(task, robot, a)]["success"], a) for a in SKILL_AGENTS if (task, robot, a) in stats]
        entry: dict[str, Any] = {"target": None, "best": None, "best_success": None, "ahead": None}
        if skill:
            best, agent = max(skill, key=lambda s: (s[0], -SKILL_AGENTS.index(s[1])))
            entry |= {"target": best >= TARGETS[task], "best": agent, "best_success": best}
        if task in AHEAD_TASKS and (task, robot, "sac_her") in stats and (task, robot, "sac_her_joint") in stats:
            skill, joint = stats[(task, robot, "sac_her")], stats[(task, robot, "sac_her_joint")]
            entry["ahead"] = skill["success"] > joint["success"]
        per_env[(task, robot)] = entry
    per_task: dict[str, Any] = {}
    for task in TARGETS:
        marks = [per_env.get((task, r), {}).get("target") for r in ROBOTS]
        per_task[task] = False if False in marks else (True if all(m is True for m in marks) else None)
    ahead_marks = [e["ahead"] for (t, _), e in per_env.items() if t in AHEAD_TASKS]
    per_task["ahead"] = False if False in ahead_marks else (
        True if len(ahead_marks) == len(AHEAD_TASKS) * len(ROBOTS) and all(ahead_marks) else None)
    return {"per_env": per_env, "per_task": per_task}


def _mark(value: bool | None, pending: str = "—") -> str:
    return pending if value is None else ("✓" if value else "✗")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def learnability_section(config: LearnabilityConfig, cells: list[dict], command: str,
                         curves_link: str | None = None) -> str:
    """The ``learnability`` section, from the cell files alone."""
    from benchmarks.harness.sections import markdown_table

    head = "## Learnability: success after a fixed budget, skill space vs joint space\n\n"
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
        ahead = "n/a (Reach)" if task not in AHEAD_TASKS else _mark(e["ahead"])
        if task in AHEAD_TASKS and e["ahead"] is not None:
            skill, joint = stats[(task, robot, "sac_her")]["success"], stats[(task, robot, "sac_her_joint")]["success"]
            ahead = f"{_pct(skill)} vs {_pct(joint)} {ahead}"
        target_rows.append([f"`{task}-{robot}`", f"≥{_pct(TARGETS[task])}", best, ahead])
    targets = markdown_table(["env", "target (skill space)", "best skill-space agent", "SAC+HER skill vs joint"],
                             target_rows, "lrrr")
    summary = "; ".join(f"{task} ≥ {_pct(TARGETS[task])} on every robot {_mark(checks['per_task'][task], 'pending')}"
                        for task in TARGETS)
    summary += f"; skill ahead of joint on Push and Slide {_mark(checks['per_task']['ahead'], 'pending')}"
    machine = cells[0]["machine"]
    commit = (machine.get("git_commit") or "unknown")[:10] + (" (dirty)" if machine.get("git_dirty") else "")
    models = sorted({f"`{c['skill_model']['path']}` ({c['skill_model']['sha256'][:10]})"
                     for c in cells if c.get("skill_model")})
    seeds_n = sorted({len(s["rates"]) for s in stats.values()})
    text = (
        head
        + f"Generated by `{command}` from the cell files under `{config.out}`; commit {commit}; "
        f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs (shared with other jobs), "
        f"{machine.get('date', '?')}. Each agent trains {config.episodes} episodes per training seed "
        "(`sac_her_joint`: the same number of **low-level** steps, episodes x episode length, on the joint-space "
        "`-v0` env); `sac_her` and `sac_her_joint` are stable-baselines3 SAC + `HerReplayBuffer` "
        f"(`n_sampled_goal=4`, `future`, `copy_info_dict=True`, `gradient_steps={config.sac_gradient_steps}` per "
        "env step, SB3's other defaults), `ppo` the transfer harness's "
        "high-level PPO (`agents.hrl`). **obs**: `full` = the env's Dict observation (task part + proprioception), "
        "`task` = the robot-agnostic task part + goal only (`TaskObservationWrapper`, as the transfer harness). "
        f"Skill action space: `{config.skill_action}`. **success**: final-step `info['is_success']` of the "
        f"deterministic policy on {config.eval_episodes} fixed evaluation seeds ({EVAL_SEED_BASE}.."
        f"{EVAL_SEED_BASE + config.eval_episodes - 1}), averaged over training seeds (n = "
        f"{'/'.join(map(str, seeds_n))}); **95% CI**: percentile bootstrap of that mean over the per-seed rates "
        f"({BOOTSTRAP_RESAMPLES:,} resamples, `numpy.random.default_rng({BOOTSTRAP_SEED})`; coarse with "
        "few seeds, none with one). "
        "**return**: mean evaluation return over seeds ± its std over seeds. Skill models: "
        f"{', '.join(models) or '—'}.\n\n"
        f"**Targets (issue 16): {summary}.** A target counts the best skill-space agent; skill vs joint compares "
        "`sac_her` with `sac_her_joint` (same learner and observation, equal low-level steps); — = not measured."
        "\n\n" + table + "\n\n" + targets + "\n"
    )
    if curves_link:
        every = f"every {config.curve_every} episodes" if config.curve_every else "at the end only"
        text += (f"\nLearning curves (success on the first {config.curve_episodes} evaluation seeds {every}, "
                 "against low-level steps; mean over seeds, band = min..max):\n\n"
                 f"![Learnability curves]({curves_link})\n")
    return text


def plot_curves(cells: list[dict], path: str | os.PathLike) -> Path | None:
    """``success vs low-level steps`` per env (one panel each), one line per agent (mean over seeds, min..max
    band); written atomically. ``None`` when there are no cells."""
    if not cells:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = aggregate(cells)
    envs = list(dict.fromkeys((t, r) for t, r, _ in stats))
    cols = min(3, len(envs))
    rows = -(-len(envs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    colours = {"sac_her": "tab:blue", "sac_her_task": "tab:cyan", "ppo": "tab:green", "sac_her_joint": "tab:red"}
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
        ax.set_title(f"{task}-{robot}", fontsize=9)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("low-level steps", fontsize=8)
        ax.set_ylabel("success", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, loc="upper left")
    for ax in list(axes.flat)[len(envs):]:
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    try:
        fig.savefig(tmp, dpi=90)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if tmp.exists():
            tmp.unlink()
    return path


def write_report(config: LearnabilityConfig, command: str, leaderboard: str | None) -> tuple[Path | None, str]:
    """Draws ``curves.png`` and (``leaderboard`` not ``None``) writes the section; returns (png, section text)."""
    from benchmarks.harness.sections import write_section

    cells = matching_cells(config)
    png = plot_curves(cells, Path(config.out) / "curves.png")
    link = None
    if png is not None:
        base = Path(leaderboard).resolve().parent if leaderboard else Path.cwd()
        link = os.path.relpath(png.resolve(), base)
    text = learnability_section(config, cells, command, link)
    if leaderboard:
        write_section(leaderboard, SECTION, text)
    return png, text


# ----------------------------------------------------------------------------------------------- CLI
def _split(values: list[str]) -> list[str]:
    return [part for value in values for part in value.split(",") if part]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = LearnabilityConfig()
    parser.add_argument("--envs", nargs="+", default=None, metavar="ID",
                        help="skill env ids (default: all 9 SkillEnvs/<Task>-<Robot>-Skill-v0)")
    parser.add_argument("--agents", nargs="+", default=[",".join(DEFAULT_AGENTS)],
                        help=f"comma-separated agents of {','.join(AGENTS)} (default {','.join(DEFAULT_AGENTS)})")
    parser.add_argument("--episodes", type=int, default=d.episodes, help="training episodes per cell")
    parser.add_argument("--seeds", nargs="+", default=["0,1,2"], help="training seeds, e.g. 0,1,2")
    parser.add_argument("--eval-episodes", type=int, default=d.eval_episodes,
                        help=f"final evaluation episodes (seeds {EVAL_SEED_BASE} + i)")
    parser.add_argument("--curve-every", type=int, default=d.curve_every,
                        help="learning-curve evaluation every N episodes (0: none)")
    parser.add_argument("--curve-episodes", type=int, default=d.curve_episodes,
                        help="evaluation episodes of each learning-curve point")
    parser.add_argument("--skill-model", action="append", default=[], metavar="ROBOT=PATH",
                        help="skill model file of a robot (repeatable; default: the shipped models)")
    parser.add_argument("--skill-action", default=d.skill_action, choices=("raw", "whitened"))
    parser.add_argument("--ppo-episodes-per-update", type=int, default=d.ppo_episodes_per_update,
                        help="whole episodes per PPO rollout")
    parser.add_argument("--sac-learning-starts", type=int, default=None,
                        help="SAC random-action steps before learning (default 100; raised to one episode if below)")
    parser.add_argument("--sac-gradient-steps", type=int, default=d.sac_gradient_steps,
                        help="SAC gradient steps per env step (default 1; 14 gives skill-space SAC about as many "
                             "updates as joint-space SAC at equal low-level steps)")
    parser.add_argument("--out", default=d.out, help="folder of the cell files and curves.png")
    parser.add_argument("--leaderboard", default=None, help="Markdown file whose section is regenerated "
                                                            "(default leaderboard.md)")
    parser.add_argument("--no-leaderboard", action="store_true", help="do not touch any leaderboard file")
    parser.add_argument("--threads", type=int, default=d.threads, help="torch threads")


def config_from_args(args: argparse.Namespace) -> LearnabilityConfig:
    models = {}
    for item in args.skill_model:
        robot, sep, path = item.partition("=")
        if not sep or not robot or not path:
            raise ValueError(f"--skill-model {item!r}; expected ROBOT=PATH, e.g. "
                             "--skill-model Sawyer=runs/tvi/Sawyer.pt")
        if robot in models:
            raise ValueError(f"--skill-model names {robot} twice")
        models[robot] = path
    seeds = []
    for text in _split(args.seeds):
        try:
            seeds.append(int(text))
        except ValueError:
            raise ValueError(f"--seeds {text!r} is not an integer; pass e.g. --seeds 0,1,2") from None
    from skill_envs.registration import skill_id

    envs = [skill_id(*parse_env(e)) for e in (args.envs or [])]  # a low-level id names its skill twin
    if len(set(envs)) != len(envs):
        raise ValueError(f"--envs names an env twice: {args.envs}")
    config = LearnabilityConfig(
        envs=tuple(envs), agents=tuple(_split(args.agents)), episodes=args.episodes, seeds=tuple(seeds),
        eval_episodes=args.eval_episodes, curve_every=args.curve_every, curve_episodes=args.curve_episodes,
        skill_models=models, skill_action=args.skill_action, out=args.out, threads=args.threads,
        ppo_episodes_per_update=args.ppo_episodes_per_update, sac_learning_starts=args.sac_learning_starts,
        sac_gradient_steps=args.sac_gradient_steps)
    check_config(config)
    return config


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    from benchmarks.harness.paths import check_output_path

    if args.no_leaderboard and args.leaderboard is not None:
        raise ValueError("--leaderboard and --no-leaderboard contradict each other; pass one")
    config = config_from_args(args)
    leaderboard = None if args.no_leaderboard else (args.leaderboard or "leaderboard.md")
    check_output_path(config.out, "--out", folder=True)
    if leaderboard:
        check_output_path(leaderboard, "--leaderboard", name="leaderboard.md")
    from benchmarks.commands.collect import exclusive_lock

    command = shlex.join(["skill-bench", *argv])
    Path(config.out).mkdir(parents=True, exist_ok=True)

    def busy(holder: str, path: str) -> Exception:
        return ValueError(f"another skill-bench learnability run holds {path} ({holder}); wait for it or pass "
                          "another --out")

    with exclusive_lock(Path(config.out) / ".learnability.lock", busy):
        start = time.perf_counter()
        run(config, command=command)
        png, _ = write_report(config, command, leaderboard)
    print(f"learnability: {time.perf_counter() - start:.0f} s; cells under {config.out}/cells"
          + (f", curves {png}" if png else "") + (f", section '{SECTION}' of {leaderboard}" if leaderboard else ""))
    return 0


__all__ = [
    "AGENTS",
    "LearnabilityConfig",
    "aggregate",
    "bootstrap_interval",
    "cell_key",
    "check_config",
    "learnability_section",
    "matching_cells",
    "plot_curves",
    "run",
    "run_cell",
    "target_checks",
    "write_report",
]
