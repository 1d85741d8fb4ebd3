"""The scripted expert acting in skill space, and the demonstrations of skill choices it leaves.

At every skill step the expert plans its next ``H`` low-level steps from the robot's *actual* state (in a
copy of the simulation), the segment it would drive is encoded into one ``z`` by the env's skill model, and
the skill env runs that skill. :func:`expert_skill_rollout` is one such episode; :func:`collect_expert_skills`
records many as ``(observation, action)`` pairs in the env's own action coordinates (raw, whitened or the
state prior's), the data :mod:`agents.demo_sac` clones and regularises toward.

:func:`collect_expert_windows` is a cheaper, denser source of the same pairs: the expert's own low-level
episodes (no planning copies), every step of which starts a window of ``H`` steps that the skill model
encodes.

:func:`collect_expert_actions` records the same expert episodes in joint space: every low-level step is a pair
of the observation and the expert's own joint action, for clones that act without a skill model.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from skill_envs.common import atomic_path
from skill_envs.demos import record_demo
from skill_envs.expert import ScriptedExpert, varied_config

FORMAT = "skill_envs.expert_skills/1"


def expert_skill_rollout(skill_env: gym.Env, seed: int, vary: bool,
                         record: list[tuple[dict, np.ndarray]] | None = None,
                         act: Callable[[dict], np.ndarray] | None = None, noise: float = 0.0) -> dict:
    """One episode of the expert choosing skills closed loop in ``skill_env`` (reset with ``seed``).

    ``vary`` draws the expert variation ``record_demo`` draws for this seed. ``record`` collects each skill
    step's ``(observation, action)``, the action in ``skill_env``'s action coordinates (the encoded skill,
    clipped to the action box: what the env then runs). Returns the final-step success, whether any step
    succeeded, the return, the skill steps taken and the final goal distance.

    ``act`` (DAgger): a policy ``act(observation) -> action``; the env then runs the policy's action while the
    expert still plans (and ``record`` labels) from the state the policy reached. The expert carries its
    phase from one plan to the next, reading the simulation afresh at each, so it recovers from where the
    policy took it. The result is then the policy's.

    ``noise`` (DART): the env runs the expert's action plus Gaussian noise of this many half-widths of the
    action box (clipped to the box), drawn from ``default_rng([seed, 0xDA27])``; ``record`` keeps the clean
    label, so a clone sees states a little off the expert's path and the skill that leads back.
    """
    env = skill_env.unwrapped
    obs, info = skill_env.reset(seed=seed)
    low = env.low_level
    rng = np.random.default_rng([seed, 0x5EED])  # the expert variation record_demo draws for this seed
    expert = ScriptedExpert(low, varied_config(rng) if vary else None)
    total, any_success, steps, truncated = 0.0, False, 0, False
    horizon = env.skill_length
    noise_rng = np.random.default_rng([seed, 0xDA27])
    half_width = (skill_env.action_space.high - skill_env.action_space.low) / 2
    while not truncated:
        remaining = env.episode_low_level_steps - int(info["total_low_level_steps"])
        look_env, look_expert = copy.deepcopy((low, expert))  # one memo: the copy acts in the copied sim
        states = [look_env.robot.skill_state(look_env.data)]
        for _ in range(max(2, min(horizon, remaining))):
            look_env.step(look_expert.act(None))
            states.append(look_env.robot.skill_state(look_env.data))
        expert, look_expert.env = look_expert, low  # the expert goes on from its plan's end, in the real sim
        action = env.action_from_skill(env.skill_model.encode_segment(np.asarray(states)))
        if record is not None:
            record.append(({k: np.array(v, copy=True) for k, v in obs.items()}, action))
        if act is not None:
            action = act(obs)
        elif noise > 0:
            action = np.clip(action + noise * half_width * noise_rng.standard_normal(action.shape),
                             skill_env.action_space.low, skill_env.action_space.high).astype(action.dtype)
        obs, reward, terminated, truncated, info = skill_env.step(action)
        total += float(reward)
        steps += 1
        any_success = any_success or bool(info["is_success"])
        truncated = truncated or terminated
    return {"success": bool(info["is_success"]), "any_success": any_success, "return": total, "skill_steps": steps,
            "final_distance": float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))}


@dataclass
class ExpertSkills:
    """Skill-step pairs of expert episodes: ``observations[key] (N, ...)``, ``actions (N, action_dim)`` (skills
    in the env's action coordinates, or joint actions where ``skill_action`` is ``"joint"``), ``episode (N,)``
    (the index into ``seeds``/``successes`` of each pair's episode)."""

    env_id: str
    skill_action: str
    observations: dict[str, np.ndarray]
    actions: np.ndarray
    episode: np.ndarray
    seeds: np.ndarray
    successes: np.ndarray
    model_sha256: str

    def __len__(self) -> int:
        return len(self.actions)

    def extend(self, other: ExpertSkills) -> ExpertSkills:
        """These pairs followed by ``other``'s (same env and action coordinates), episodes renumbered."""
        ours, theirs = (self.env_id, self.skill_action, self.model_sha256), (other.env_id, other.skill_action,
                                                                               other.model_sha256)
        if ours != theirs:
            raise ValueError(f"cannot join expert skills of {other.env_id} ({other.skill_action}, model "
                             f"{other.model_sha256[:10]}) to {self.env_id} ({self.skill_action}, model "
                             f"{self.model_sha256[:10]})")
        return ExpertSkills(self.env_id, self.skill_action,
                            {k: np.concatenate([v, other.observations[k]]) for k, v in self.observations.items()},
                            np.concatenate([self.actions, other.actions]),
                            np.concatenate([self.episode, other.episode + len(self.seeds)]),
                            np.concatenate([self.seeds, other.seeds]),
                            np.concatenate([self.successes, other.successes]),
                            self.model_sha256)

    def successful(self) -> ExpertSkills:
        """Only the pairs of the episodes that succeeded (episodes renumbered in their order)."""
        kept = np.flatnonzero(self.successes)
        index = np.full(len(self.seeds), -1, dtype=np.int64)
        index[kept] = np.arange(len(kept))
        rows = index[self.episode] >= 0
        return ExpertSkills(self.env_id, self.skill_action, {k: v[rows] for k, v in self.observations.items()},
                            self.actions[rows], index[self.episode[rows]], self.seeds[kept], self.successes[kept],
                            self.model_sha256)

    def save(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"obs.{k}": v for k, v in self.observations.items()}
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, format=np.array(FORMAT), env_id=np.array(self.env_id), skill_action=np.array(self.skill_action),
                     actions=self.actions, episode=self.episode, seeds=self.seeds, successes=self.successes,
                     model_sha256=np.array(self.model_sha256), **arrays)
        return path


def load_expert_skills(path: str | os.PathLike) -> ExpertSkills:
    """Reads a file :meth:`ExpertSkills.save` wrote: ``FileNotFoundError`` when it is missing, ``ValueError``
    naming the fix when it is corrupt, foreign, ragged or holds NaN / inf."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"expert skill file {path} does not exist; write it with collect_expert_skills")
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path} is not a readable expert skill file ({exc}); collect it again") from exc
    if "format" not in arrays or str(arrays["format"]) != FORMAT:
        raise ValueError(f"{path} is not an expert skill file (format {FORMAT!r}); collect it again")
    observations = {k[4:]: v for k, v in arrays.items() if k.startswith("obs.")}
    try:
        data = ExpertSkills(str(arrays["env_id"]), str(arrays["skill_action"]), observations, arrays["actions"],
                            arrays["episode"], arrays["seeds"], arrays["successes"], str(arrays["model_sha256"]))
    except KeyError as exc:
        raise ValueError(f"{path} lacks the array {exc}; collect it again") from exc
    if len(data.actions) == 0 or any(len(v) != len(data.actions) for v in observations.values()):
        raise ValueError(f"{path} has {len(data.actions)} actions and observation arrays of other lengths; "
                         "collect it again")
    bad = [k for k, v in [("actions", data.actions), *observations.items()] if not np.isfinite(v).all()]
    if bad:
        raise ValueError(f"{path} holds NaN or inf in {bad}; collect it again")
    return data


_ENV: dict = {}


def _worker_init() -> None:
    torch.set_num_threads(1)


def _episode(job: tuple) -> tuple[dict, list]:
    env_id, kwargs, seed, vary, policy, noise = job
    name = repr((env_id, sorted(kwargs.items())))
    if name not in _ENV:
        _ENV.clear()
        _ENV[name] = gym.make(env_id, **kwargs)
    record: list = []
    act = None if policy is None else (lambda obs: policy.predict(obs, deterministic=True)[0])
    return expert_skill_rollout(_ENV[name], seed, vary, record, act, noise), record


def collect_expert_skills(env_id: str, seeds: list[int], *, skill_action: str = "raw", vary: bool = True,
                          policy=None, noise: float = 0.0, workers: int = 0, progress: bool = True,
                          **env_kwargs) -> ExpertSkills:
    """Runs :func:`expert_skill_rollout` on ``env_id`` (a ``-Skill-v0`` id, built with ``skill_action`` and
    ``env_kwargs``, e.g. ``skill_model=`` a path) for each seed, in ``workers`` processes (0: one per usable
    core), and returns every skill step's pair. Episodes come back in seed order, whatever the workers.
    ``policy`` (an SB3 policy, ``predict(obs, deterministic=True)``) acts instead of the expert (DAgger);
    the expert labels its states and ``successes`` are the policy's. ``noise``: see :func:`expert_skill_rollout`."""
    if not seeds:
        raise ValueError("seeds is empty; pass the seeds of the expert episodes to record")
    kwargs = {"skill_action": skill_action, **env_kwargs}
    model_sha = _model_sha(env_id, kwargs)
    jobs = [(env_id, kwargs, int(s), vary, policy, float(noise)) for s in seeds]
    desc = f"{'dagger' if policy is not None else 'expert'} {env_id}"
    return _gather(env_id, skill_action, model_sha, seeds, jobs, _episode, workers, desc, progress)


def _model_sha(env_id: str, kwargs: dict) -> str:
    probe = gym.make(env_id, **kwargs)
    sha = probe.unwrapped.skill_model.file_sha256 or ""
    probe.close()
    return sha


def _gather(env_id: str, skill_action: str, model_sha: str, seeds: list[int], jobs: list, run: Callable,
            workers: int, desc: str, progress: bool) -> ExpertSkills:
    """Runs ``run(job)`` for each job (in spawn workers when more than one) and stacks the pairs."""
    workers = min(workers or len(os.sched_getaffinity(0)), len(jobs))
    if workers > 1:
        with mp.get_context("spawn").Pool(workers, initializer=_worker_init) as pool:
            results = list(tqdm(pool.imap(run, jobs, chunksize=4), total=len(jobs), desc=desc,
                                disable=not progress))
    else:
        results = [run(j) for j in tqdm(jobs, desc=desc, disable=not progress)]
    obs_keys = list(results[0][1][0][0])
    observations = {k: np.stack([o[k] for _, rec in results for o, _ in rec]).astype(np.float32) for k in obs_keys}
    actions = np.stack([a for _, rec in results for _, a in rec]).astype(np.float32)
    episode = np.concatenate([np.full(len(rec), i) for i, (_, rec) in enumerate(results)]).astype(np.int64)
    return ExpertSkills(env_id, skill_action, observations, actions, episode, np.asarray(seeds, dtype=np.int64),
                        np.array([r["success"] for r, _ in results]), model_sha)


class _KeepObservations(gym.Wrapper):
    """Keeps every Dict observation of the episode (``record_demo`` stores the flat ``observation`` only)."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.kept = [obs]
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        self.kept.append(out[0])
        return out


def _window_episode(job: tuple) -> tuple[dict, list]:
    env_id, kwargs, seed, vary = job
    name = repr(("windows", env_id, sorted(kwargs.items())))
    if name not in _ENV:
        _ENV.clear()
        skill_env = gym.make(env_id, **kwargs)
        low = skill_env.unwrapped.low_level  # the skill env steps it without a time limit: add the episode's
        limited = gym.wrappers.TimeLimit(low, skill_env.unwrapped.episode_low_level_steps)
        _ENV[name] = (skill_env, _KeepObservations(limited))
    skill_env, low = _ENV[name]
    env = skill_env.unwrapped
    demo = record_demo(env_id.replace("-Skill-v0", "-v0"), seed, low, vary=vary, full_episode=True)
    actions = window_skills(env, demo.skill_states)
    record = [({k: np.array(v, copy=True) for k, v in low.kept[t].items()}, actions[t])
              for t in range(len(actions))]
    return {"success": bool(demo.success)}, record


def window_skills(skill_env, states: np.ndarray) -> np.ndarray:
    """The skill of every window of a low-level path: ``states`` ``(T + 1, state_dim)`` are the robot's skill
    states along ``T`` low-level steps; row ``t`` of the result is the skill model's encoding of
    ``states[t : t + H + 1]`` (shorter at the path's end) in ``skill_env``'s action coordinates (raw, whitened, the
    state prior's or the effect chart's), clipped to its action box: ``(T, action_dim)`` float32."""
    env = skill_env.unwrapped
    states = np.asarray(states)
    if states.ndim != 2 or len(states) < 2 or states.shape[1] != env.skill_model.config.state_dim:
        raise ValueError(f"states of shape {states.shape}; expected (T + 1, {env.skill_model.config.state_dim}) "
                         "skill states with T >= 1 low-level steps")
    horizon, steps = env.skill_length, len(states) - 1
    z = env.skill_model.encode_segments([states[t:t + horizon + 1] for t in range(steps)])  # last ones shorter
    if env.skill_action == "raw":
        actions = z
    elif env.skill_action == "prior":
        actions = env.state_prior.to_action(states[:steps], z)
    elif env.skill_action == "effect":
        actions = env.effect_chart.to_action(states[:steps], z)
    else:
        actions = env.skill_model.prior.to_whitened(z)
    return np.clip(actions, env.action_space.low, env.action_space.high).astype(np.float32)


def collect_expert_windows(env_id: str, seeds: list[int], *, skill_action: str = "raw", vary: bool = True,
                           workers: int = 0, progress: bool = True, **env_kwargs) -> ExpertSkills:
    """The expert's own low-level episodes of ``env_id``'s task (``record_demo(..., full_episode=True)`` on
    the skill env's low-level env, reset with each seed), every step ``t`` of which is a pair: the Dict
    observation at ``t`` and the skill model's encoding of the expert's next ``H`` steps (shorter at the
    episode's end), in the env's action coordinates as :func:`collect_expert_skills` records them.

    An episode costs one simulation step per pair instead of the ``2 H`` of a closed-loop skill step, and
    gives ``H`` times the pairs; its states are the expert's own path rather than the skill env's. Episodes
    run in ``workers`` spawn processes (0: one per usable core) and come back in seed order."""
    if not seeds:
        raise ValueError("seeds is empty; pass the seeds of the expert episodes to record")
    kwargs = {"skill_action": skill_action, **env_kwargs}
    model_sha = _model_sha(env_id, kwargs)
    jobs = [(env_id, kwargs, int(s), vary) for s in seeds]
    return _gather(env_id, skill_action, model_sha, seeds, jobs, _window_episode, workers,
                   f"expert windows {env_id}", progress)


JOINT_ACTIONS = "joint"
"""The ``skill_action`` of :func:`collect_expert_actions`'s data: the expert's low-level joint actions."""


def _action_episode(job: tuple) -> tuple[dict, list]:
    env_id, seed, vary = job
    name = repr(("actions", env_id))
    if name not in _ENV:
        _ENV.clear()
        _ENV[name] = _KeepObservations(gym.make(env_id))
    env = _ENV[name]
    demo = record_demo(env_id, seed, env, vary=vary, full_episode=True)
    actions = np.clip(demo.actions, env.action_space.low, env.action_space.high).astype(np.float32)
    record = [({k: np.array(v, copy=True) for k, v in env.kept[t].items()}, actions[t]) for t in range(len(actions))]
    return {"success": bool(demo.success)}, record


def collect_expert_actions(env_id: str, seeds: list[int], *, vary: bool = True, workers: int = 0,
                           progress: bool = True) -> ExpertSkills:
    """The expert's own episodes of the low-level env ``env_id`` (a ``-v0`` id; ``record_demo(...,
    full_episode=True)`` reset with each seed, under the id's time limit) as joint-space pairs: every step's Dict
    observation and the joint action the expert took there (clipped to the action box). The data of a clone
    that acts in joint space, on the same episodes :func:`collect_expert_windows` encodes into skills.
    ``skill_action`` is :data:`JOINT_ACTIONS` and ``model_sha256`` empty (no skill model). Episodes run in
    ``workers`` spawn processes (0: one per usable core) and come back in seed order."""
    if not seeds:
        raise ValueError("seeds is empty; pass the seeds of the expert episodes to record")
    if env_id.endswith("-Skill-v0") or not env_id.startswith("SkillEnvs/"):
        raise ValueError(f"collect_expert_actions records joint actions of a low-level env; {env_id!r} is not "
                         "one: pass its SkillEnvs/<Task>-<Robot>-v0 id")
    jobs = [(env_id, int(s), vary) for s in seeds]
    return _gather(env_id, JOINT_ACTIONS, "", seeds, jobs, _action_episode, workers,
                   f"expert actions {env_id}", progress)
