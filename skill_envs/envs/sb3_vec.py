"""A stable-baselines3 ``VecEnv`` over a Gymnasium vector env (the native ones of :mod:`skill_envs.envs.vector`).

::

    from stable_baselines3 import PPO
    from skill_envs.envs.sb3_vec import make_sb3_vec_env

    venv = make_sb3_vec_env("SkillEnvs/Push-Sawyer-v0", num_envs=8, seed=0)
    PPO("MultiInputPolicy", venv).learn(10_000)

SB3's conventions, as its ``DummyVecEnv`` gives them: rewards ``float32``; ``dones = terminated |
truncated``; infos a list of one dict per sub-env, with ``info["TimeLimit.truncated"]`` and, where an
episode ended, ``info["terminal_observation"]`` (the returned observation is then the reset one, and the reset
info is in ``venv.reset_infos``); seeds from ``venv.seed(s)`` (sub-env ``i`` gets ``s + i``) and options from
``venv.set_options`` are used at the next ``reset()``. ``env_method("compute_reward", ...)`` reaches the
sub-envs, so ``HerReplayBuffer`` works (``replay_buffer_kwargs=dict(copy_info_dict=True)``: the rewards need
the infos). Wrap it in ``stable_baselines3.common.vec_env.VecMonitor`` for episode statistics.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common import env_util
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

__all__ = ["SB3VecEnv", "make_sb3_vec_env"]

_FINAL_KEYS = ("final_obs", "final_info")


class SB3VecEnv(VecEnv):
    """``vec_env`` (a ``gymnasium.vector.VectorEnv`` with ``metadata["autoreset_mode"] == SAME_STEP`` and a
    ``Dict`` or ``Box`` observation space) as a stable-baselines3 ``VecEnv``."""

    def __init__(self, vec_env: gym.vector.VectorEnv):
        mode = vec_env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"SB3VecEnv needs a vector env that resets an ended sub-env in the same step "
                f"(metadata['autoreset_mode'] == AutoresetMode.SAME_STEP), got {mode!r}: make it with "
                f"gym.make_vec(id, num_envs, vectorization_mode='vector_entry_point', autoreset_mode='same_step') "
                f"or use make_sb3_vec_env(id, num_envs)")
        self.vec_env = vec_env
        self._actions: np.ndarray | None = None
        super().__init__(vec_env.num_envs, vec_env.single_observation_space, vec_env.single_action_space)

    # --------------------------------------------------------------------------------- stepping
    def reset(self) -> VecEnvObs:
        seeds = list(self._seeds)
        groups: dict[str, list[int]] = {}
        for i, options in enumerate(self._options):
            groups.setdefault(repr(sorted(options.items(), key=str)), []).append(i)
        if len(groups) == 1:
            options = self._options[0] or None
            obs, infos = self.vec_env.reset(seed=seeds, options=options)
            self.reset_infos = _unbatch(infos, self.num_envs)
        else:  # different options per sub-env: one masked reset per distinct options
            self.vec_env.reset(seed=seeds)
            for rows in groups.values():
                mask = np.zeros(self.num_envs, dtype=np.bool_)
                mask[rows] = True
                obs, infos = self.vec_env.reset(seed=seeds, options={**self._options[rows[0]], "reset_mask": mask})
                for i, info in enumerate(_unbatch(infos, self.num_envs)):
                    if mask[i]:
                        self.reset_infos[i] = info
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, infos = self.vec_env.step(self._actions)
        dones = terminated | truncated
        step_infos = _unbatch(infos, self.num_envs)
        if dones.any():
            final_infos = _unbatch(infos.get("final_info", {}), self.num_envs)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = step_infos[i]
                step_infos[i] = final_infos[i]
                step_infos[i]["terminal_observation"] = infos["final_obs"][i]
        for i, info in enumerate(step_infos):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, step_infos

    def close(self) -> None:
        self.vec_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.vec_env.render())

    # ------------------------------------------------------------------------------- sub-envs
    def _sub_envs(self, indices: VecEnvIndices) -> list:
        envs = getattr(self.vec_env.unwrapped, "envs", None)
        if envs is None:
            raise AttributeError(f"{self.vec_env!r} does not expose its sub-environments (.envs)")
        return [envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [_attr(env, attr_name) for env in self._sub_envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._sub_envs(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [_attr(env, method_name)(*method_args, **method_kwargs) for env in self._sub_envs(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [env_util.is_wrapped(env, wrapper_class) for env in self._sub_envs(indices)]


def make_sb3_vec_env(env_id: str, num_envs: int, seed: int | None = None, **kwargs: Any) -> SB3VecEnv:
    """``SB3VecEnv`` of ``gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point",
    autoreset_mode="same_step", **kwargs)``; ``seed`` seeds its first ``reset()`` (sub-env ``i``: ``seed + i``)."""
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    venv = SB3VecEnv(vec)
    if seed is not None:
        venv.seed(seed)
    return venv


def _attr(env, name: str):
    return env.get_wrapper_attr(name) if hasattr(env, "get_wrapper_attr") else getattr(env, name)


def _unbatch(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector infos (arrays with ``_key`` masks) -> one dict per sub-env (SB3's), python scalars
    for numeric 0-d entries and copies of array rows; ``final_obs`` / ``final_info`` left out."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key in _FINAL_KEYS or (key.startswith("_") and key[1:] in infos):
            continue
        mask = infos.get(f"_{key}")
        if isinstance(value, dict):
            for i, sub in enumerate(_unbatch(value, n)):
                if mask is None or mask[i]:
                    out[i][key] = sub
            continue
        for i in range(n):
            if mask is not None and not mask[i]:
                continue
            item = value[i]
            if isinstance(item, np.ndarray):
                item = item.copy()
            elif isinstance(item, np.generic):
                item = item.item()
            out[i][key] = item
    return out
