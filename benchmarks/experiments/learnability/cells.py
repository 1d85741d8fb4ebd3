"""Learnability cells: one (env, agent, training seed) each, keyed, trained, evaluated and stored as JSON.

A cell's key (:func:`cell_key`) names everything that changes what the agent learns; :func:`run_cell` skips a
cell whose file holds the same key, else trains it (:func:`train_sac` or :func:`train_ppo`) and writes the file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents.demo_sac import (
    DAGGER_SEED_BASE,
    EXPERT_SEED_BASE,
    WINDOW_SEED_BASE,
    CloneConfig,
    DemoSAC,
    PriorKLPolicy,
    expert_clone_data,
    fit_prior,
)
from agents.expert_skills import ExpertSkills, collect_expert_actions, load_expert_skills
from agents.hrl import HRLConfig, evaluate, policy_actor, summary, train_hrl
from agents.sac_checkpoint import load_sac, read_checkpoint, save_sac
from agents.skill_clone import MixtureClone, MixtureCloneConfig, fit_mixture_clone
from agents.success_finetune import SELF_IMPROVE_SEED_BASE, VALIDATION_SEED_BASE, SelfImproveConfig, self_improve
from benchmarks.experiments.learnability.config import (
    AGENT_LABEL,
    AGENTS,
    DEMO_AGENTS,
    EVAL_SEED_BASE,
    JOINT_AGENTS,
    KEY_VERSION,
    MIXTURE_AGENTS,
    NORMALIZE_OBS,
    OBSERVATION,
    SIL_AGENTS,
    LearnabilityConfig,
    check_config,
    parse_env,
    sb3_ent_coef,
)
from benchmarks.harness.locks import computed_once
from skill_envs.common import atomic_write_json, file_sha256, machine_info
from skill_envs.registration import low_level_id, skill_id
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import load_skill_model
from skill_envs.tasks import TASKS
from skill_envs.wrappers_task import TaskDictObservationWrapper, TaskObservationWrapper


# ---------------------------------------------------------------------------------------- cell keys
def episode_length(task: str) -> int:
    """Low-level steps of one episode of ``task`` (every episode runs to this time limit)."""
    return int(TASKS[task].max_episode_steps)


def agent_settings(config: LearnabilityConfig, agent: str, task: str, robot: str) -> dict[str, Any]:
    """The settings of ``agent`` that change what it learns (they go into the cell key and the JSON)."""
    if agent == "ppo":
        hrl = HRLConfig(episodes=config.episodes, episodes_per_update=config.ppo_episodes_per_update)
        data = hrl.learning_key()
        data.pop("seed")
        return {"algorithm": "PPO (agents.hrl)", **data}
    if agent in MIXTURE_AGENTS:
        joint = agent in JOINT_AGENTS
        data = joint_data_key(config, task, robot) if joint else clone_data_key(config, task, robot)
        settings = {"algorithm": "mixture-density behaviour cloning (agents.skill_clone)",
                    "components": config.demo_mixture_components, "hidden": list(MixtureCloneConfig().hidden),
                    "goal_frame_features": config.demo_goal_frame,
                    "clone_fit_steps": config.demo_clone_steps, "clone_fit_seed": "the cell's training seed",
                    "clone_data": data, "training": "none: the clone is the policy"}
        if agent in SIL_AGENTS:
            sil = dataclasses.asdict(sil_config(config, agent))
            if sil["noise"] is None:  # draws from the mixture: the keys of the cells run before the option existed
                del sil["noise"]
            if not sil["relabel"]:  # likewise: the skills chosen, as before the option
                del sil["relabel"]
            if not sil["accumulate"]:  # likewise: each round its own successes only
                del sil["accumulate"]
            settings["training"] = {"method": "success-filtered self-imitation (agents.success_finetune."
                                              "self_improve), the best validated round kept",
                                    **sil, "seed": "the cell's training seed",
                                    "episode_seed_base": SELF_IMPROVE_SEED_BASE,
                                    "validation_seed_base": VALIDATION_SEED_BASE}
        return settings
    one_episode = episode_length(task)
    if agent not in JOINT_AGENTS:  # an episode in skill steps
        one_episode = -(-one_episode // _skill_length(config.model_path(robot)))
    starts = 100 if config.sac_learning_starts is None else config.sac_learning_starts
    starts = max(starts, one_episode)  # HER samples whole episodes: it cannot learn before the first one ends
    settings = {"algorithm": "SAC + HerReplayBuffer (stable-baselines3 defaults otherwise)",
                "policy": "MultiInputPolicy", "n_sampled_goal": config.sac_her_goals,
                "goal_selection_strategy": "future",
                "copy_info_dict": True, "learning_starts": starts}
    if config.sac_gradient_steps != 1:  # added later: SB3's default leaves the keys of earlier cells unchanged
        settings["gradient_steps"] = config.sac_gradient_steps
    if config.sac_gamma != 0.99:  # likewise
        settings["gamma"] = float(config.sac_gamma)
    if config.sac_normalize_obs:  # likewise (refused with the demo agents: check_config)
        settings["normalize_obs"] = dict(NORMALIZE_OBS)
    if agent not in DEMO_AGENTS:  # likewise; the demo agents tune their KL's coefficient toward --demo-target-kl
        if config.sac_ent_coef != "auto":
            settings["ent_coef"] = config.sac_ent_coef
        if config.sac_target_entropy is not None:
            settings["target_entropy"] = float(config.sac_target_entropy)
    if agent in DEMO_AGENTS:
        settings |= {"policy": "agents.demo_sac.PriorKLPolicy (KL to the cloned expert instead of entropy)",
                     "target_kl": config.demo_target_kl, "clone_fit_steps": config.demo_clone_steps,
                     "kl_coef": config.demo_kl_coef or "auto", "critic_warmup_episodes": config.demo_critic_warmup,
                     "actor_delay_steps": config.demo_critic_warmup * one_episode,
                     "clone_fit_seed": "the cell's training seed", "clone_data": clone_data_key(config, task, robot)}
        if config.demo_clone_loss != "nll":  # added later: the keys of likelihood clones stay as they were
            settings["clone_loss"] = config.demo_clone_loss
        if agent == "bc_demo":
            settings["training"] = "none: the clone is the policy"
    return settings


def sil_config(config: LearnabilityConfig, agent: str) -> SelfImproveConfig:
    """The self-imitation of ``agent``'s ``*_sil`` cell: every round is run (``target=1.0``: no early stop below
    perfect validation), within the cell's ``episodes``; ``--sil-relabel`` for the skill-space agent only,
    ``--sil-accumulate`` for both."""
    return SelfImproveConfig(rounds=config.sil_rounds, episodes=config.sil_round_episodes(), steps=config.sil_steps,
                             validation_episodes=config.sil_validation_episodes, target=1.0, noise=config.sil_noise,
                             relabel=config.sil_relabel and agent not in JOINT_AGENTS,
                             accumulate=config.sil_accumulate)


def clone_config(config: LearnabilityConfig) -> CloneConfig:
    return CloneConfig(expert_episodes=config.demo_expert_episodes, dagger_rounds=config.demo_dagger_rounds,
                       dagger_episodes=config.demo_dagger_episodes, steps=config.demo_clone_steps,
                       window_episodes=config.demo_window_episodes, loss=config.demo_clone_loss)


def clone_data_key(config: LearnabilityConfig, task: str, robot: str) -> dict[str, Any]:
    """What the expert data a ``sac_her_demo`` cell clones depend on (cells of every seed share them)."""
    key = {"env": skill_id(task, robot), "skill_action": config.skill_action,
           "skill_model_sha256": file_sha256(config.model_path(robot)),
           "expert_episodes": config.demo_expert_episodes, "expert_seed_base": EXPERT_SEED_BASE,
           "dagger_rounds": config.demo_dagger_rounds, "dagger_episodes": config.demo_dagger_episodes,
           "dagger_seed_base": DAGGER_SEED_BASE, "dagger_fit_steps": config.demo_clone_steps, "expert_variation": True}
    if config.demo_window_episodes:  # added later: the keys of data without windows stay as they were
        key |= {"window_episodes": config.demo_window_episodes, "window_seed_base": WINDOW_SEED_BASE}
    if config.demo_clone_loss != "nll" and config.demo_dagger_rounds:  # the DAgger refits' loss shapes the data
        key["dagger_fit_loss"] = config.demo_clone_loss
    key |= action_key(config, robot)
    if config.demo_layouts_of is not None:  # likewise: only data on another robot's layouts say so
        key["layouts_of"] = config.demo_layouts_of
    return key


def joint_data_key(config: LearnabilityConfig, task: str, robot: str) -> dict[str, Any]:
    """What the expert data of a ``bc_mixture_joint`` cell depend on: the expert's own low-level episodes on the
    seeds of ``bc_mixture``'s data (its closed-loop episodes' seeds, then its window episodes' seeds), as
    (observation, joint action) pairs; no skill model."""
    key = {"env": low_level_id(task, robot), "actions": "the expert's joint actions (agents.expert_skills."
           "collect_expert_actions)", "expert_episodes": config.demo_expert_episodes,
           "expert_seed_base": EXPERT_SEED_BASE, "expert_variation": True}
    if config.demo_window_episodes:
        key |= {"window_episodes": config.demo_window_episodes, "window_seed_base": WINDOW_SEED_BASE}
    return key


def joint_seeds(key: dict[str, Any]) -> list[int]:
    """The episode seeds of a :func:`joint_data_key`: the expert seeds, then the window seeds."""
    return ([key["expert_seed_base"] + i for i in range(key["expert_episodes"])]
            + [key["window_seed_base"] + i for i in range(key.get("window_episodes", 0))])


_SKILL_LENGTH: dict[str, int] = {}


def _skill_length(path: Path) -> int:
    """``H`` of a skill model file (loaded once per file content)."""
    sha = file_sha256(path)
    if sha not in _SKILL_LENGTH:
        _SKILL_LENGTH[sha] = int(load_skill_model(path).skill_length)
    return _SKILL_LENGTH[sha]


def cell_key(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int) -> dict[str, Any]:
    """What must match for a stored cell to count as this cell (see the module docstring)."""
    joint = agent in JOINT_AGENTS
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
        key["skill_model_sha256"] = file_sha256(path)  # the content, not the path: a moved file is the same
        key |= action_key(config, robot)
    return key


EFFECT_ACTION = "displacement / cap, then the gripper opening to end with; the closest of the components' skills"
"""What ``skill_action="effect"`` means in the code a cell ran (in the keys of effect cells: another meaning, another
key)."""


def action_key(config: LearnabilityConfig, robot: str) -> dict[str, Any]:
    """What a skill-space cell's action space reads besides the skill model: the sha256 of each file, and under
    ``effect`` what the action means, and the box's ``action_bound`` when given (nothing for ``raw`` / ``whitened``
    in the default box, so their keys stay as they were)."""
    key: dict[str, Any] = {f"{name}_sha256": file_sha256(path) for name, path in config.action_files(robot).items()}
    key |= config.env_kwargs()
    if config.skill_action == "effect":
        key["effect_action"] = EFFECT_ACTION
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
def load_cell_model(config: LearnabilityConfig, robot: str, sha256: str | None = None):
    """The robot's skill model, loaded once for a cell; ``ValueError`` when the file's content is no longer the
    one the cell's key names (the file was replaced since the key was made)."""
    path = config.model_path(robot)
    model = load_skill_model(path, robot)
    if sha256 is not None and model.file_sha256 != sha256:
        raise ValueError(f"skill model {path} changed during the run (sha256 {sha256[:10]} when the cell was keyed, "
                         f"{model.file_sha256[:10]} now); rerun once the file stays put")
    return model


def make_env(config: LearnabilityConfig, task: str, robot: str, agent: str, model=None) -> gym.Env:
    """The env ``agent`` trains (and is evaluated) on; ``model``: the skill model (default: loaded from the file)."""
    if agent in JOINT_AGENTS:
        return gym.make(low_level_id(task, robot))
    model = load_cell_model(config, robot) if model is None else model
    env = gym.make(skill_id(task, robot), skill_model=model, skill_action=config.skill_action,
                   **config.action_files(robot), **config.env_kwargs())
    if agent == "ppo":
        return TaskObservationWrapper(env)
    if agent == "sac_her_task":
        return TaskDictObservationWrapper(env)
    return env


def _evaluation(env: gym.Env, act: Callable, seeds: list[int]) -> dict[str, Any]:
    return summary(evaluate(env, act, seeds))


def _curve_point(episodes: int, low_level_steps: int, result: dict[str, Any]) -> dict[str, Any]:
    return {"episodes": int(episodes), "low_level_steps": int(low_level_steps), "success_rate": result["success_rate"],
            "mean_return": result["mean_return"], "eval_episodes": len(result["seeds"])}


def _first(result: dict[str, Any], n: int) -> dict[str, Any]:
    """The summary of the first ``n`` episodes of an evaluation."""
    returns, successes = result["returns"][:n], result["successes"][:n]
    return {"seeds": result["seeds"][:n], "returns": returns, "successes": successes,
            "mean_return": float(np.mean(returns)), "success_rate": float(np.mean(successes))}


def _normalized(env: gym.Env, settings: dict) -> tuple[gym.Env | VecNormalize, Callable[[Any], Any]]:
    """The env SAC trains on, and the map from a raw observation to the policy's input: ``env`` itself and the
    identity, or (``normalize_obs`` in the settings) ``env`` under SB3's ``VecNormalize`` and its current scaling.
    The replay buffer keeps the raw observations: HER relabels and computes rewards on raw goals, and each batch is
    scaled by the statistics of the moment it is drawn."""
    scaling = settings.get("normalize_obs")
    if not scaling:
        return env, lambda obs: obs
    vec = VecNormalize(DummyVecEnv([lambda: Monitor(env)]), norm_obs=scaling["norm_obs"],
                       norm_reward=scaling["norm_reward"], clip_obs=scaling["clip_obs"])
    return vec, vec.normalize_obs


def _sac(env: gym.Env | VecNormalize, settings: dict, seed: int, demo: bool) -> SAC:
    extra = {"ent_coef": sb3_ent_coef(settings.get("ent_coef", "auto")),
             "target_entropy": settings.get("target_entropy", "auto")}
    if demo:
        extra = {"target_entropy": -float(settings["target_kl"]), "ent_coef": settings.get("kl_coef", "auto"),
                 "actor_delay": settings.get("actor_delay_steps", 0)}
    extra["gamma"] = settings.get("gamma", 0.99)
    algorithm, policy = (DemoSAC, PriorKLPolicy) if demo else (SAC, "MultiInputPolicy")
    return algorithm(policy, env, replay_buffer_class=HerReplayBuffer,
                     replay_buffer_kwargs={"copy_info_dict": True, "n_sampled_goal": settings["n_sampled_goal"],
                                           "goal_selection_strategy": settings["goal_selection_strategy"]},
                     learning_starts=settings["learning_starts"], gradient_steps=settings.get("gradient_steps", 1),
                     seed=seed, device="cpu", verbose=0, **extra)


def clone_data(config: LearnabilityConfig, task: str, robot: str, settings: dict, env: gym.Env):
    """The expert data of a ``sac_her_demo`` cell: read from ``<out>/demos`` when a file of the same key is
    there, else collected (the expert, then the DAgger rounds) and written there with its record."""
    data_key = settings["clone_data"]

    def collect():
        if data_key["env"] == low_level_id(task, robot):  # bc_mixture_joint: the expert's joint actions
            data = collect_expert_actions(data_key["env"], joint_seeds(data_key), progress=False)
            return data, [{"round": 0, "acting": "expert, joint actions", "episodes": len(data.seeds),
                           "success_rate": float(np.mean(data.successes)), "pairs": len(data)}]
        env_kwargs = {"skill_model": str(config.model_path(robot))}
        if "layouts_of" in data_key:
            env_kwargs["layouts_of"] = data_key["layouts_of"]
        env_kwargs |= {name: str(path) for name, path in config.action_files(robot).items()} | config.env_kwargs()
        return expert_clone_data(data_key["env"], lambda: _sac(env, settings, 0, True), clone_config(config),
                                 skill_action=config.skill_action, progress=False, **env_kwargs)

    folder = Path(config.out) / "demos" / f"{task}-{robot}"
    path = folder / f"{key_hash(data_key)}.npz"
    record = path.with_suffix(".json")

    def read() -> tuple[ExpertSkills, dict] | None:
        stored = load_cell(record) if record.is_file() else None
        if stored is not None and stored.get("key") == data_key and path.is_file():
            try:
                return load_expert_skills(path), stored
            except ValueError:
                pass  # unreadable: collect again
        return None

    def compute() -> tuple[ExpertSkills, dict]:
        start = time.perf_counter()
        data, rounds = collect()
        data.save(path)
        stored = {"key": data_key, "rounds": rounds, "pairs": len(data), "wall_s": time.perf_counter() - start,
                  "machine": machine_info()}
        atomic_write_json(record, stored)
        return data, stored

    return computed_once(folder, ".lock", read, compute)[0]


def _clone_record(config: LearnabilityConfig, stored: dict, report, fit_s: float, eval_s: float) -> dict[str, Any]:
    """What a demo cell stores of its clone: the data's record, the episode counts, the fit and its times."""
    return {"data": {"rounds": stored["rounds"], "pairs": stored["pairs"], "collect_wall_s": stored["wall_s"]},
            "expert_episodes": config.demo_expert_episodes,
            "dagger_episodes": config.demo_dagger_rounds * config.demo_dagger_episodes,
            "window_episodes": config.demo_window_episodes, "fit": dataclasses.asdict(report),
            "wall_s": {"data_and_fit": fit_s, "eval": eval_s}}


def checkpoint_path(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int, key: dict) -> Path:
    """Where a SAC cell keeps its checkpoint while it trains (removed once the cell's file is written)."""
    return Path(config.out) / "work" / f"{task}-{robot}" / agent / f"seed{seed}-{key_hash(key)}" / "checkpoint.pt"


def _resume(model, path: Path, key: dict) -> dict[str, Any] | None:
    """The caller's state of the checkpoint at ``path`` restored into ``model``, or ``None`` (no checkpoint, or
    one of other settings: the cell starts afresh and overwrites it). An unreadable file raises with the fix."""
    if not path.is_file():
        return None
    checkpoint = read_checkpoint(path)
    if checkpoint[0]["state"].get("key") != json.loads(json.dumps(key)):
        return None
    return load_sac(model, path, checkpoint)


def train_sac(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int, key: dict) -> dict[str, Any]:
    """Trains one SAC + HER cell; returns its results (final evaluation, curve, training episodes, counts).
    A ``sac_her_demo`` cell first clones the expert's skill choices into the actor (and keeps a KL to them).

    Every ``config.checkpoint_every`` training episodes the model, its replay buffer and the progress so far are
    saved (:mod:`agents.sac_checkpoint`, at an episode's end); a rerun of an unfinished cell resumes from there,
    reseeded with ``seed + episodes done`` and from a fresh episode, as a resumed PPO cell does."""
    joint, demo = agent in JOINT_AGENTS, agent in DEMO_AGENTS
    model = None if joint else load_cell_model(config, robot, key["skill_model_sha256"])
    env, eval_env = make_env(config, task, robot, agent, model), make_env(config, task, robot, agent, model)
    settings = key["settings"]
    budget_steps = config.episodes * episode_length(task)
    per_episode = episode_length(task) if joint else env.unwrapped.max_skill_steps
    train_env, scaled = _normalized(env, settings)
    model = _sac(train_env, settings, seed, demo)
    act = lambda obs, episode, step: model.predict(scaled(obs), deterministic=True)[0]
    ckpt = checkpoint_path(config, task, robot, agent, seed, key)
    saved = _resume(model, ckpt, key) if agent != "bc_demo" else None
    clone: dict[str, Any] | None = None if saved is None else saved["clone"]
    if demo and saved is None:
        t = time.perf_counter()
        data, stored = clone_data(config, task, robot, settings, env)
        report = fit_prior(model, data, steps=config.demo_clone_steps, seed=seed, loss=config.demo_clone_loss)
        fit_s = time.perf_counter() - t
        t = time.perf_counter()
        # bc_demo: the clone is the trained policy, its final evaluation below is this one
        alone = _evaluation(eval_env, act, config.eval_seeds()) if agent != "bc_demo" else None
        clone = _clone_record(config, stored, report, fit_s, time.perf_counter() - t)
        if alone is not None:
            clone |= {"success_rate": alone["success_rate"], "mean_return": alone["mean_return"],
                      "successes": alone["successes"]}
    curve_seeds = config.eval_seeds()[: config.curve_episodes]
    state = {"episodes": 0, "low_level_steps": 0, "returns": [], "successes": [], "curve": [], "eval_s": 0.0,
             "train_s": 0.0, "resumed_from": []}
    if saved is not None:
        state = saved["progress"]
        state["resumed_from"].append(state["episodes"])
        model.set_random_seed(seed + state["episodes"])  # new streams: the resumed run is not the unbroken one
        _print(f"  {task}-{robot} {agent} seed {seed}: resumed from {ckpt} at {state['episodes']} episodes")
    points = [p for p in config.curve_points() if saved is None or p > state["episodes"]]
    boundary = {"last_done": False, "saved_at": state["episodes"]}

    def evaluate_due() -> None:
        while points and points[0] <= state["episodes"]:
            points.pop(0)
            t = time.perf_counter()
            result = _evaluation(eval_env, act, curve_seeds)
            state["eval_s"] += time.perf_counter() - t
            state["curve"].append(_curve_point(state["episodes"], state["low_level_steps"], result))
            _print(f"  {task}-{robot} {agent} seed {seed}: {state['episodes']} episodes, success "
                   f"{result['success_rate']:.0%} on {len(curve_seeds)} curve seeds")

    def within_budget() -> bool:
        return state["low_level_steps"] < budget_steps if joint else state["episodes"] < config.episodes

    class Progress(BaseCallback):
        def _on_rollout_start(self) -> None:
            # After the last step's transition is stored and its updates are done: an episode's end is a
            # point a resumed run can start from.
            due = config.checkpoint_every and state["episodes"] - boundary["saved_at"] >= config.checkpoint_every
            if boundary["last_done"] and due and within_budget():
                state["train_s"] += time.perf_counter() - clock["start"]
                clock["start"] = time.perf_counter()
                save_sac(model, ckpt, {"key": key, "progress": state, "clone": clone})
                boundary["saved_at"] = state["episodes"]

        def _on_step(self) -> bool:
            boundary["last_done"] = False
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                state["low_level_steps"] += int(info.get("low_level_steps", 1))
                if done:
                    boundary["last_done"] = True
                    state["episodes"] += 1
                    state["returns"].append(float(info["episode"]["r"]) if "episode" in info else float("nan"))
                    state["successes"].append(float(info.get("is_success", 0.0)))
            evaluate_due()
            return within_budget()

    if agent == "bc_demo":  # the clone is the policy: no training episode, the curve is its one point
        points = []
    evaluate_due()
    clock = {"start": time.perf_counter()}
    if agent != "bc_demo":
        # The callback stops at the budget; the total only bounds a run whose episodes end early (physics blow-ups).
        model.learn(total_timesteps=2 * config.episodes * per_episode + 1, callback=Progress(), progress_bar=False,
                    reset_num_timesteps=saved is None)
    train_s = state["train_s"] + time.perf_counter() - clock["start"]
    t = time.perf_counter()
    final = _evaluation(eval_env, act, config.eval_seeds())
    if agent == "bc_demo":
        clone |= {"success_rate": final["success_rate"], "mean_return": final["mean_return"],
                  "successes": final["successes"]}
    final_s = time.perf_counter() - t
    last = _first(final, config.curve_episodes)
    state["curve"].append(_curve_point(state["episodes"], state["low_level_steps"], last))
    env.close(), eval_env.close()
    result = {"final": final, "curve": state["curve"], "train_episodes": state["episodes"], "clone": clone,
              "low_level_steps": state["low_level_steps"], "agent_steps": int(model.num_timesteps),
              "training_returns": state["returns"], "training_successes": state["successes"],
              "wall_s": {"train_incl_curve": train_s, "curve_eval": state["eval_s"], "final_eval": final_s}}
    if state["resumed_from"]:  # only then: an unbroken cell's file reads as it did before checkpoints
        result["resumed_from_episodes"] = state["resumed_from"]
    return result


def train_ppo(config: LearnabilityConfig, task: str, robot: str, seed: int, key: dict) -> dict[str, Any]:
    """Trains one PPO HRL cell with :func:`agents.hrl.train_hrl` (checkpointed: resumes mid-training)."""
    model = load_cell_model(config, robot, key["skill_model_sha256"])
    env, eval_env = make_env(config, task, robot, "ppo", model), make_env(config, task, robot, "ppo", model)
    hrl = HRLConfig(episodes=config.episodes, seed=seed, episodes_per_update=config.ppo_episodes_per_update)
    run_dir = Path(config.out) / "work" / f"{task}-{robot}" / "ppo" / f"seed{seed}-{key_hash(key)}"
    start = time.perf_counter()
    trained = train_hrl(env, hrl, run_dir=run_dir, identity=key, eval_env=eval_env,
                        eval_seeds=config.eval_seeds()[: config.curve_episodes], evaluate_at=config.curve_points(),
                        run_name="learnability")
    train_s = time.perf_counter() - start
    t = time.perf_counter()
    final = _evaluation(eval_env, policy_actor(trained.model), config.eval_seeds())
    final_s = time.perf_counter() - t
    length = episode_length(task)
    curve = [_curve_point(p["at_episodes"], p["at_episodes"] * length, p) for p in trained.curve]
    curve.append(_curve_point(trained.episodes, trained.episodes * length, _first(final, config.curve_episodes)))
    env.close(), eval_env.close()
    return {"final": final, "curve": curve, "train_episodes": trained.episodes,
            "low_level_steps": trained.episodes * length, "agent_steps": int(trained.model.num_timesteps),
            "training_returns": trained.episode_returns, "training_successes": trained.episode_successes,
            "resumed_from_episodes": trained.resumed_from,
            "wall_s": {"train_incl_curve": train_s, "train_total_incl_resumed": trained.wall_s,
                       "final_eval": final_s}}


def train_mixture(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int,
                  key: dict) -> dict[str, Any]:
    """A mixture cell: the expert data (shared with the other demo agents of the same data key), the mixture clone
    fitted with the cell's seed, and its evaluation; no training episode for ``bc_mixture`` / ``bc_mixture_joint``.
    A ``*_sil`` cell then trains the clone by self-imitation in its env (:func:`sil_config`, the cell's
    ``episodes``) and is evaluated again: its ``clone`` record is the clone before that training."""
    model = None if agent in JOINT_AGENTS else load_cell_model(config, robot, key["skill_model_sha256"])
    env = make_env(config, task, robot, agent, model)
    settings = key["settings"]
    t = time.perf_counter()
    data, stored = clone_data(config, task, robot, settings, env)
    clone = MixtureClone(env.observation_space, env.action_space,
                         MixtureCloneConfig(settings["components"], tuple(settings["hidden"]),
                                            settings["goal_frame_features"]))
    report = fit_mixture_clone(clone, data, steps=config.demo_clone_steps, seed=seed)
    fit_s = time.perf_counter() - t
    act = lambda obs, episode, step: clone.predict(obs, deterministic=True)[0]
    t = time.perf_counter()
    alone = _evaluation(env, act, config.eval_seeds())
    alone_s = time.perf_counter() - t
    clone_record = _clone_record(config, stored, report, fit_s, alone_s) | {
        "success_rate": alone["success_rate"], "mean_return": alone["mean_return"], "successes": alone["successes"]}
    curve = [_curve_point(0, 0, _first(alone, config.curve_episodes))]
    result = {"final": alone, "train_episodes": 0, "low_level_steps": 0, "agent_steps": 0, "training_returns": [],
              "training_successes": [], "wall_s": {"train_incl_curve": 0.0, "curve_eval": 0.0, "final_eval": alone_s}}
    if agent in SIL_AGENTS:
        t = time.perf_counter()
        trained = self_improve(clone, data, env, sil_config(config, agent), seed=seed)
        train_s = time.perf_counter() - t
        t = time.perf_counter()
        final = _evaluation(env, act, config.eval_seeds())
        steps = trained.episodes * episode_length(task)
        per_episode = episode_length(task) if agent in JOINT_AGENTS else env.unwrapped.max_skill_steps
        curve.append(_curve_point(trained.episodes, steps, _first(final, config.curve_episodes)))
        final_s = time.perf_counter() - t
        t = time.perf_counter()
        exploring = _exploring_evaluation(config, env, clone, seed)
        result |= {"final": final, "train_episodes": trained.episodes, "low_level_steps": steps,
                   "agent_steps": trained.episodes * int(per_episode),
                   "training_successes": [x for r in trained.round_successes for x in r],
                   "self_imitation": dataclasses.asdict(trained), "exploring": exploring}
        result["wall_s"] |= {"train_incl_curve": train_s, "final_eval": final_s,
                             "exploring_eval": time.perf_counter() - t}
    env.close()
    return result | {"curve": curve, "clone": clone_record}


EXPLORING_EVAL_SEED = 8_000_000
"""Seed of the generator (``+ training seed``) the exploring policy samples from on the evaluation seeds."""


def _exploring_evaluation(config: LearnabilityConfig, env: gym.Env, clone: MixtureClone, seed: int) -> dict:
    """The trained ``*_sil`` clone acting as it explored in its rounds (``--sil-noise``, or drawn from its mixture)
    on the same evaluation seeds as the deterministic policy; its skills from a generator seeded
    ``EXPLORING_EVAL_SEED + seed``. Reported beside the deterministic success, never in its place."""
    generator = torch.Generator().manual_seed(EXPLORING_EVAL_SEED + seed)

    def act(obs, episode, step):
        with torch.no_grad():
            return clone.act(clone.flatten(obs), False, generator, config.sil_noise)[0].numpy()

    return _evaluation(env, act, config.eval_seeds())


def run_cell(config: LearnabilityConfig, task: str, robot: str, agent: str, seed: int, *, command: str = "",
             machine: dict | None = None) -> tuple[dict, bool]:
    """Runs (or finds) one cell; returns ``(cell, ran)``, ``ran`` False when a finished file was reused."""
    key = cell_key(config, task, robot, agent, seed)
    path = cell_path(config.out, key)
    stored = load_cell(path) if path.is_file() else None
    if stored is not None and stored.get("key") == key:
        return stored, False
    start = time.perf_counter()
    if agent == "ppo":
        result = train_ppo(config, task, robot, seed, key)
    elif agent in MIXTURE_AGENTS:
        result = train_mixture(config, task, robot, agent, seed, key)
    else:
        result = train_sac(config, task, robot, agent, seed, key)
    final = result.pop("final")
    if machine is None:
        machine = machine_info()
    cell = {
        "key": key, "agent_label": AGENT_LABEL[agent], "observation": OBSERVATION[agent],
        "skill_model": None if agent in JOINT_AGENTS else {"path": str(config.model_path(robot)),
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
    if agent not in ("ppo", *MIXTURE_AGENTS):  # the SAC checkpoint's work is in the cell's file now
        checkpoint = checkpoint_path(config, task, robot, agent, seed, key)
        checkpoint.unlink(missing_ok=True)
        with contextlib.suppress(OSError):  # its folder, unless something else is in it
            checkpoint.parent.rmdir()
    return cell, True


def _print(line: str) -> None:
    print(line, flush=True)


def run(config: LearnabilityConfig, command: str = "", progress: Callable[[str], None] | None = _print) -> list[dict]:
    """Every requested cell (finished ones skipped); returns the cells in order."""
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


# --------------------------------------------------------------------------------------- stored cells
def matching_cells(config: LearnabilityConfig) -> list[dict]:
    """The cell files under ``config.out`` whose key is the key the current settings give (any env / agent /
    seed), ordered by task, robot, agent, seed."""
    found = []
    for path in sorted((Path(config.out) / "cells").glob("*/*/seed*-*.json")):
        cell = load_cell(path)
        key = (cell or {}).get("key")
        if not isinstance(key, dict) or key.get("task") not in TASKS or key.get("robot") not in ROBOT_NAMES \
                or key.get("agent") not in AGENTS:
            continue
        if key.get("agent") not in JOINT_AGENTS and not config.model_path(key["robot"]).is_file():
            continue
        if key == cell_key(config, key["task"], key["robot"], key["agent"], key["seed"]):
            found.append(cell)
    tasks, robots = list(TASKS), list(ROBOT_NAMES)
    found.sort(key=lambda c: (tasks.index(c["key"]["task"]), robots.index(c["key"]["robot"]),
                              AGENTS.index(c["key"]["agent"]), c["key"]["seed"]))
    return found



__all__ = ["agent_settings", "cell_key", "cell_path", "episode_length", "joint_data_key", "key_hash",
           "load_cell", "load_cell_model", "make_env", "matching_cells", "run", "run_cell", "train_mixture", "train_ppo",
           "train_sac"]
