"""Hierarchical RL on the skill-latent envs: a high-level Gaussian MLP policy picks a skill ``z`` every ``H``
low-level steps, trained with stable-baselines3 PPO (the paper's downstream RL, after Kulkarni et al. 2016).

The low-level policy is the robot's frozen TVI model inside :class:`~skill_envs.envs.skill.SkillEnv`; only
the high-level policy learns. It observes :class:`~skill_envs.wrappers_task.TaskObservationWrapper`'s
robot-agnostic task part plus the desired goal, so the same network runs on every robot (zero-shot transfer
through :class:`~skill_envs.wrappers.TranslatedSkillWrapper`, see :mod:`agents.transfer`).

Settings (the authors' downstream RL): clip 0.2, gamma 0.99, GAE lambda 0.97, learning rate 3e-4. The
authors use 3e-4 for the policy and 1e-3 for the value net; SB3's PPO has one optimiser and one learning
rate for both (shared Adam over the policy and value MLPs, which are separate networks here), so the value
net also learns at 3e-4.

Budgets are counted in **target-robot episodes** (the unit of the paper: HRL 500, fine-tuning 50). One PPO
rollout is ``episodes_per_update`` whole episodes (``n_steps`` = that many times the episode's length in skill
steps, which is fixed: the skill envs only time out), so a run of ``episodes`` episodes is exactly
``episodes / episodes_per_update`` PPO updates.

Time-outs are bootstrapped: a skill env ends an episode with ``truncated=True`` (never ``terminated``);
SB3's ``DummyVecEnv`` turns that into ``info["TimeLimit.truncated"] = truncated and not terminated`` and
``OnPolicyAlgorithm.collect_rollouts`` then adds ``gamma * V(terminal_observation)`` to the last reward
(SB3 issue #633), so GAE treats the cut-off as a non-terminal state. ``tests/agents/test_hrl.py`` checks
the flag reaches the rollout.

Example::

    import gymnasium as gym, skill_envs
    from agents.hrl import HRLConfig, evaluate, policy_actor, train_hrl
    from skill_envs.wrappers_task import TaskObservationWrapper

    make = lambda: TaskObservationWrapper(gym.make("SkillEnvs/Push-Sawyer-Skill-v0"))
    run = train_hrl(make(), HRLConfig(episodes=500, seed=0), run_dir="runs/hrl/push_sawyer")
    result = evaluate(make(), policy_actor(run.model), seeds=range(10_000, 10_010))
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import json
import os
import re
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import FloatSchedule
from stable_baselines3.common.vec_env import DummyVecEnv

from skill_envs.common import atomic_path, atomic_write_text

# ------------------------------------------------------------------------------------------- config


@dataclass
class HRLConfig:
    """PPO on a skill-latent env, with its budget in target-robot episodes."""

    episodes: int = 500
    """Training budget: number of (skill-env) episodes on the robot being trained."""
    seed: int = 0
    """Seeds PPO's networks and sampling and the training env's resets."""
    episodes_per_update: int = 10
    """Whole episodes per PPO rollout (``n_steps`` = this x the episode length in skill steps)."""
    n_steps: int | None = None
    """Skill steps per PPO rollout; ``None`` derives it from ``episodes_per_update``."""
    batch_size: int | None = None
    """PPO minibatch size; ``None`` uses ``n_steps // 2`` (two minibatches per epoch)."""
    n_epochs: int = 10
    """PPO epochs over each rollout."""
    learning_rate: float = 3e-4
    """Adam learning rate of the policy *and* value net (SB3 has one; the authors used 1e-3 for the value)."""
    gamma: float = 0.99
    """Discount per skill step."""
    gae_lambda: float = 0.97
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO clipping range."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 0.5
    """Gradient clipping norm."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layers of the Gaussian MLP policy and of the (separate) value MLP, tanh activations."""
    log_std_init: float = 0.0
    """Initial log std of the Gaussian policy (state-independent, learned)."""
    value_warmup_episodes: int = 0
    """The first this many episodes (a multiple of ``episodes_per_update``) train only the value net, with the
    policy frozen; they count in ``episodes``. For fine-tuning a transferred policy, whose critic was fit to
    another robot's returns: its first advantages would otherwise push the policy in arbitrary directions."""
    tensorboard_log: str | None = None
    """Tensorboard root directory (``None``: no tensorboard logs)."""
    device: str = "cpu"
    """Torch device of the policy."""
    verbose: int = 0
    """SB3 verbosity."""

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["hidden_sizes"] = list(self.hidden_sizes)
        return data

    def learning_key(self) -> dict[str, Any]:
        """The fields that change what is learned (not where logs go or how verbose it is)."""
        data = self.to_dict()
        for name in ("tensorboard_log", "verbose", "device"):
            data.pop(name)
        if not data["value_warmup_episodes"]:  # added later: off, it leaves the keys of earlier runs unchanged
            data.pop("value_warmup_episodes")
        return data


def episode_skill_steps(env: gym.Env) -> int:
    """Length of an episode of ``env`` in skill steps (the skill env's own limit or its ``TimeLimit``)."""
    unwrapped = env.unwrapped
    steps = getattr(unwrapped, "max_skill_steps", None)
    if steps is None:
        raise ValueError(f"{unwrapped!r} is not a skill-latent env (no max_skill_steps); use SkillEnvs/...-Skill-v0")
    spec = getattr(env, "spec", None) or getattr(unwrapped, "spec", None)
    limit = getattr(spec, "max_episode_steps", None) if spec is not None else None
    return int(min(steps, limit)) if limit else int(steps)


def rollout_steps(config: HRLConfig, env: gym.Env) -> tuple[int, int]:
    """``(n_steps, batch_size)`` of ``config`` on ``env``."""
    n_steps = config.n_steps or config.episodes_per_update * episode_skill_steps(env)
    batch_size = config.batch_size or max(n_steps // 2, 1)
    return int(n_steps), int(batch_size)


def check_config(config: HRLConfig) -> None:
    """Raises ``ValueError`` (with the values) when the budget does not split into whole updates."""
    if config.episodes < 0:
        raise ValueError(f"episodes={config.episodes} must be >= 0")
    if config.episodes_per_update < 1:
        raise ValueError(f"episodes_per_update={config.episodes_per_update} must be >= 1")
    if config.n_steps is None and config.episodes % config.episodes_per_update:
        raise ValueError(
            f"episodes={config.episodes} is not a multiple of episodes_per_update={config.episodes_per_update}: "
            "pick a budget that splits into whole PPO rollouts"
        )
    warmup = config.value_warmup_episodes
    if warmup < 0 or (config.n_steps is None and warmup % config.episodes_per_update):
        raise ValueError(f"value_warmup_episodes={warmup} must be >= 0 and a multiple of "
                         f"episodes_per_update={config.episodes_per_update}")


# --------------------------------------------------------------------------------------- the policy
def make_ppo(env: gym.Env, config: HRLConfig):
    """A fresh SB3 PPO with a Gaussian MLP policy on ``env`` (a flat-Box observation env, one copy)."""
    check_config(config)
    n_steps, batch_size = rollout_steps(config, env)
    return PPO(
        "MlpPolicy", _vec_env(env), learning_rate=config.learning_rate, n_steps=n_steps, batch_size=batch_size,
        n_epochs=config.n_epochs, gamma=config.gamma, gae_lambda=config.gae_lambda, clip_range=config.clip_range,
        ent_coef=config.ent_coef, vf_coef=config.vf_coef, max_grad_norm=config.max_grad_norm,
        policy_kwargs=policy_kwargs(config), tensorboard_log=config.tensorboard_log, seed=config.seed,
        device=config.device, verbose=config.verbose,
    )


def policy_kwargs(config: HRLConfig) -> dict[str, Any]:
    """The SB3 ``policy_kwargs`` of :func:`make_ppo`'s Gaussian MLP policy."""
    return {"net_arch": {"pi": list(config.hidden_sizes), "vf": list(config.hidden_sizes)},
            "activation_fn": torch.nn.Tanh, "log_std_init": config.log_std_init}


class PolicyFileError(ValueError):
    """A policy file that cannot be loaded without running code from it, or that is not a policy file."""


def _file_data(path: str | os.PathLike) -> dict[str, Any]:
    """The ``data`` JSON of an SB3 ``.zip`` (read as text: nothing in it is unpickled)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return json.loads(archive.read("data"))
    except (OSError, zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise PolicyFileError(f"{path} is not an SB3 policy file ({err}); delete it to train it again") from None


def pickled_entries(path: str | os.PathLike, data: dict[str, Any] | None = None) -> set[str]:
    """The entries of an SB3 ``.zip`` whose values are pickled (SB3 unpickles them, running code, on load);
    ``data``: the file's ``data`` JSON when already read."""
    data = _file_data(path) if data is None else data
    return {key for key, value in data.items() if isinstance(value, dict) and ":serialized:" in value}


_ACTIVATIONS = {repr(cls): cls for cls in (torch.nn.Tanh, torch.nn.ReLU)}
"""The activations a policy file may name (by the ``repr`` SB3 writes beside the pickle)."""


def file_settings(path: str | os.PathLike, data: dict[str, Any] | None = None) -> tuple[dict[str, Any], float, float]:
    """``(policy_kwargs, learning_rate, clip_range)`` of a :func:`make_ppo` policy file, read from the plain
    text SB3 writes beside each pickle (``ast.literal_eval`` of the reprs, activations from a fixed list);
    ``data``: the file's ``data`` JSON when already read."""
    data = _file_data(path) if data is None else data
    try:
        kwargs = data["policy_kwargs"]
        arch = kwargs["net_arch"]
        arch = ast.literal_eval(arch) if isinstance(arch, str) else arch
        arch = {key: [int(units) for units in arch[key]] for key in ("pi", "vf")}  # plain lists of widths only
        settings = {"net_arch": arch, "activation_fn": _ACTIVATIONS[kwargs["activation_fn"]],
                    "log_std_init": float(kwargs["log_std_init"])}
        clip = re.fullmatch(r"ConstantSchedule\(val=([-+0-9.eE]+)\)", data["clip_range"]["value_schedule"])
        return settings, float(data["learning_rate"]), float(clip.group(1))
    except (KeyError, TypeError, ValueError, SyntaxError, AttributeError) as err:
        raise PolicyFileError(f"{path}: its policy settings are not those agents.hrl.make_ppo writes ({err!r}); "
                              "delete it to train it again") from None


def trusted_objects(path: str | os.PathLike, observation_space: gym.Space, action_space: gym.Space,
                    config: HRLConfig | None = None, data: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every pickled entry of a :func:`make_ppo` policy file, rebuilt here, so that loading takes these instead
    of unpickling the file's (SB3 ``custom_objects``): the policy class and buffer class are this module's,
    the spaces the env's, the policy settings and schedules ``config``'s (None: read as text from the file,
    :func:`file_settings`). Buffers and the last observation start empty; SB3 refills them when training
    continues."""
    if config is None:
        kwargs, learning_rate, clip_range = file_settings(path, data)
    else:
        kwargs, learning_rate, clip_range = policy_kwargs(config), config.learning_rate, config.clip_range
    return {"policy_class": ActorCriticPolicy, "policy_kwargs": kwargs,
            "observation_space": observation_space, "action_space": action_space,
            "rollout_buffer_class": RolloutBuffer, "clip_range": FloatSchedule(clip_range),
            "lr_schedule": FloatSchedule(learning_rate), "_last_obs": None, "_last_episode_starts": None,
            "ep_info_buffer": None, "ep_success_buffer": None}


def load_policy(path: str | os.PathLike, observation_space: gym.Space, action_space: gym.Space,
                config: HRLConfig | None = None, **load_kwargs):
    """``PPO.load`` that runs no code from the file: the weights are read as tensors only (SB3 loads them
    with ``weights_only=True``) and every pickled entry is replaced by :func:`trusted_objects`. A file with a
    pickled entry this module does not write is refused with :class:`PolicyFileError` naming it."""
    data = _file_data(path)  # read once for both checks
    objects = {**trusted_objects(path, observation_space, action_space, config, data),
               **load_kwargs.pop("custom_objects", {})}
    unknown = pickled_entries(path, data) - set(objects)
    if unknown:
        raise PolicyFileError(f"{path} holds pickled entries {sorted(unknown)} that loading would run as code; it "
                              "was not written by agents.hrl.save_policy: delete it to train it again")
    return PPO.load(path, custom_objects=objects, **load_kwargs)


def load_ppo(path: str | os.PathLike, env: gym.Env, config: HRLConfig, *, seed: int | None = None):
    """Loads a saved PPO onto ``env`` to continue training, with ``config``'s rollout and PPO settings.

    The weights, the Gaussian's log std and the optimiser state come from the file; ``n_steps``,
    ``batch_size`` and the other PPO settings from ``config`` (so fine-tuning counts its own episodes).
    """
    check_config(config)
    n_steps, batch_size = rollout_steps(config, env)
    model = load_policy(
        path, env.observation_space, env.action_space, config, env=_vec_env(env), device=config.device,
        custom_objects={"n_steps": n_steps, "batch_size": batch_size, "n_epochs": config.n_epochs,
                        "gamma": config.gamma, "gae_lambda": config.gae_lambda, "ent_coef": config.ent_coef,
                        "vf_coef": config.vf_coef, "max_grad_norm": config.max_grad_norm,
                        "learning_rate": config.learning_rate, "clip_range": config.clip_range,
                        "tensorboard_log": config.tensorboard_log, "verbose": config.verbose},
    )  # load applies these before building the rollout buffer and schedules, then loads the weights
    model.set_random_seed(config.seed if seed is None else seed)
    return model


def _vec_env(env: gym.Env) -> DummyVecEnv:
    monitored = Monitor(env, info_keywords=("is_success",))
    return DummyVecEnv([lambda: monitored])


def policy_actor(model) -> Callable[[np.ndarray, int, int], np.ndarray]:
    """The deterministic (mean) action of a PPO policy as an ``act(obs, episode, step)`` for :func:`evaluate`."""

    def act(obs: np.ndarray, episode: int, step: int) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    return act


# --------------------------------------------------------------------------------------- evaluation
def evaluate(env: gym.Env, act: Callable[[Any, int, int], np.ndarray], seeds: Iterable[int]) -> dict[str, Any]:
    """The one evaluation of the harness: one episode per seed, ``act(obs, episode_index, step_index)``.

    Every method (source, HRL, zero-shot closed and open loop, fine-tuned) is scored by this function on
    the same seeds. Returns raw per-episode lists (``seeds``, ``returns``, ``successes`` = the last step's
    ``info["is_success"]``, ``lengths`` in skill steps, ``skills`` = the actions sent to ``env``, as lists)
    and the summary ``mean_return``, ``std_return``, ``success_rate``.
    """
    seeds = [int(s) for s in seeds]
    returns, successes, lengths, skills = [], [], [], []
    start = time.perf_counter()
    for episode, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed)
        total, step, sent, success = 0.0, 0, [], 0.0
        while True:
            action = np.asarray(act(obs, episode, step), dtype=np.float32)
            sent.append(action.tolist())
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            step += 1
            success = float(info.get("is_success", 0.0))
            if terminated or truncated:
                break
        returns.append(total)
        successes.append(success)
        lengths.append(step)
        skills.append(sent)
    return {
        "seeds": seeds,
        "returns": returns,
        "successes": successes,
        "lengths": lengths,
        "skills": skills,
        "mean_return": float(np.mean(returns)) if returns else float("nan"),
        "std_return": float(np.std(returns)) if returns else float("nan"),
        "success_rate": float(np.mean(successes)) if successes else float("nan"),
        "wall_s": time.perf_counter() - start,
    }


def summary(result: dict[str, Any]) -> dict[str, Any]:
    """An :func:`evaluate` result without the per-step skills (for learning-curve points)."""
    return {k: v for k, v in result.items() if k != "skills"}


# ----------------------------------------------------------------------------------------- training
@dataclass
class TrainRun:
    """What :func:`train_hrl` returns."""

    model: Any
    """The trained SB3 PPO."""
    episodes: int
    """Training episodes done."""
    episode_returns: list[float] = field(default_factory=list)
    """Return of every training episode (stochastic policy), in order."""
    episode_successes: list[float] = field(default_factory=list)
    """Final-step ``is_success`` of every training episode."""
    curve: list[dict[str, Any]] = field(default_factory=list)
    """Evaluation points: ``{"episodes": n, **summary(evaluate(...))}`` at the requested episode counts."""
    wall_s: float = 0.0
    """Training time, evaluations included, summed over resumed runs."""
    resumed_from: int = 0
    """Episodes already done in a checkpoint this run resumed from (0: started fresh)."""

    def progress(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "episode_returns": self.episode_returns,
                "episode_successes": self.episode_successes, "curve": self.curve, "wall_s": self.wall_s}


def train_hrl(
    env: gym.Env,
    config: HRLConfig,
    *,
    init: str | os.PathLike | None = None,
    run_dir: str | os.PathLike | None = None,
    identity: dict[str, Any] | None = None,
    eval_env: gym.Env | None = None,
    eval_seeds: Sequence[int] = (),
    evaluate_at: Iterable[int] = (),
    run_name: str = "hrl",
) -> TrainRun:
    """Trains (or fine-tunes) a high-level policy on ``env`` for ``config.episodes`` episodes.

    Args:
        env: a flat-observation skill env, e.g. ``TaskObservationWrapper(gym.make(...-Skill-v0))``, possibly
            with a :class:`~skill_envs.wrappers.TranslatedSkillWrapper` inside (fine-tuning).
        config: PPO settings and the episode budget.
        init: a saved PPO (``.zip``) to start from (fine-tuning); ``None`` starts from scratch.
        run_dir: where ``checkpoint.zip`` and ``progress.json`` go after every evaluation point; a rerun with
            the same ``config``, ``init`` and ``identity`` resumes from there (an unfinished episode restarts).
        identity: JSON-able facts that must match for a checkpoint to be resumed (skill model and
            translator hashes, ...).
        eval_env, eval_seeds, evaluate_at: the learning curve: :func:`evaluate` of the deterministic policy on
            ``eval_env`` with ``eval_seeds`` when the episodes done reach each count in ``evaluate_at``
            (``0`` = before training).
        run_name: tensorboard run name.
    """
    check_config(config)
    points = sorted({int(p) for p in evaluate_at if 0 <= int(p) <= config.episodes})
    if points and eval_env is None:
        raise ValueError("evaluate_at needs an eval_env (and eval_seeds)")
    key = {"config": config.learning_key(), "init": None if init is None else str(init),
           "identity": identity or {}, "eval_seeds": list(eval_seeds), "evaluate_at": points}
    run_dir = Path(run_dir) if run_dir is not None else None
    checkpoint = run_dir / "checkpoint.zip" if run_dir else None
    progress_file = run_dir / "progress.json" if run_dir else None

    run, fresh = None, True
    if progress_file is not None and progress_file.is_file() and checkpoint.is_file():
        saved = json.loads(progress_file.read_text())
        if saved.get("key") == _jsonable(key):
            model = load_ppo(checkpoint, env, config, seed=config.seed + int(saved["episodes"]))
            run = TrainRun(model, int(saved["episodes"]), saved["episode_returns"], saved["episode_successes"],
                           saved["curve"], float(saved["wall_s"]), resumed_from=int(saved["episodes"]))
            fresh = False
    if run is None:
        model = load_ppo(init, env, config) if init is not None else make_ppo(env, config)
        run = TrainRun(model, 0)

    start = time.perf_counter() - run.wall_s
    recorder = _EpisodeRecorder(run)
    n_steps = model.n_steps

    def checkpoint_now() -> None:
        run.wall_s = time.perf_counter() - start
        if run_dir is None:
            return
        run_dir.mkdir(parents=True, exist_ok=True)
        _atomic_save_model(model, checkpoint)
        _atomic_write_json(progress_file, {"key": key, **run.progress()})

    def evaluate_due() -> None:
        done = {p["episodes"] for p in run.curve}
        due = [p for p in points if p <= run.episodes and p not in done]
        if due:  # one evaluation for all points passed at once (overshoot only when episodes end early)
            result = summary(evaluate(eval_env, policy_actor(model), eval_seeds))
            for p in due:
                run.curve.append({"episodes": p, "at_episodes": run.episodes, **result})
            checkpoint_now()

    evaluate_due()
    first = fresh
    while run.episodes < config.episodes:
        with _policy_frozen(model, run.episodes < config.value_warmup_episodes):
            model.learn(n_steps, callback=recorder, reset_num_timesteps=first, tb_log_name=run_name,
                        log_interval=1, progress_bar=False)
        first = False
        evaluate_due()
    run.wall_s = time.perf_counter() - start
    if run_dir is not None:
        checkpoint_now()
    return run


def policy_parameters(model) -> list[torch.nn.Parameter]:
    """The actor's parameters of an SB3 PPO ``MlpPolicy`` (policy MLP, action head, log std), not the critic's."""
    policy = model.policy
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]
    if not policy.share_features_extractor:
        params += list(policy.pi_features_extractor.parameters())
    return params


@contextlib.contextmanager
def _policy_frozen(model, frozen: bool):
    """Within the block, PPO's updates leave the actor unchanged (no gradients reach it) when ``frozen``."""
    params = policy_parameters(model) if frozen else []
    for param in params:
        param.requires_grad_(False)
    try:
        yield
    finally:
        for param in params:
            param.requires_grad_(True)


class _EpisodeRecorder(BaseCallback):
    """Counts finished episodes (``Monitor``'s ``info["episode"]``) into a :class:`TrainRun`."""

    def __init__(self, run: TrainRun):
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            episode = info.get("episode")
            if episode is not None:
                self.run.episodes += 1
                self.run.episode_returns.append(float(episode["r"]))
                self.run.episode_successes.append(float(info.get("is_success", 0.0)))
        return True


def episodes_to_reach(curve: Sequence[dict[str, Any]], threshold: float) -> int | None:
    """First ``episodes`` of a learning curve whose ``mean_return`` is ``>= threshold`` (``None``: never)."""
    for point in sorted(curve, key=lambda p: p["episodes"]):
        if point["mean_return"] >= threshold:
            return int(point["episodes"])
    return None


# ------------------------------------------------------------------------------------------ helpers
def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj))


def _atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1))  # no final newline: the progress files of earlier runs


def _atomic_save_model(model, path: Path) -> None:
    with atomic_path(path, suffix=".tmp.zip") as tmp:  # SB3 appends .zip to any other name
        model.save(tmp)


def save_policy(model, path: str | os.PathLike) -> Path:
    """Saves a PPO atomically to ``path`` (a ``.zip``)."""
    path = Path(path)
    _atomic_save_model(model, path)
    return path


__all__ = [
    "HRLConfig",
    "TrainRun",
    "check_config",
    "episode_skill_steps",
    "episodes_to_reach",
    "evaluate",
    "PolicyFileError",
    "load_policy",
    "load_ppo",
    "file_settings",
    "pickled_entries",
    "policy_kwargs",
    "trusted_objects",
    "make_ppo",
    "policy_actor",
    "rollout_steps",
    "save_policy",
    "summary",
    "train_hrl",
]
