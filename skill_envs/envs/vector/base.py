""":class:`NativeVectorEnv`: the Gymnasium vector API (seeding, autoreset, time limits, infos) over N
sub-environments whose batched step a subclass provides (:meth:`NativeVectorEnv._step_rows`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_empty_array

from skill_envs.envs.vector.pool import Pool

__all__ = ["NativeVectorEnv", "RowResults"]


class RowResults(Protocol):
    """What :meth:`NativeVectorEnv._step_rows` returns for the stepped sub-envs ``rows`` (row ``j`` is
    sub-env ``rows[j]``): each field has ``len(rows)`` rows."""

    obs: dict[str, np.ndarray]
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    regular: np.ndarray
    """Rows whose info dict is exactly ``{key: info[key][j] for key in info}`` (batched into the vector infos
    without a dict per row); the others' come from :meth:`info_of`."""
    info: dict[str, np.ndarray]

    def info_of(self, j: int) -> dict[str, Any]: ...


class NativeVectorEnv(VectorEnv):
    """Shared machinery of :class:`ManipulationVectorEnv` and :class:`SkillVectorEnv`.

    Args:
        envs: The N unwrapped sub-environments (same spaces).
        max_episode_steps: Per sub-env time limit (``None``: none), as ``gym.make``'s ``TimeLimit``.
        autoreset_mode: ``"next_step"`` (default), ``"same_step"`` or ``"disabled"`` (or the
            ``gymnasium.vector.AutoresetMode`` / its value, e.g. ``"SameStep"``).
        num_threads: Threads stepping the sub-envs (the calling one included); ``None``: one per usable
            CPU, at most ``num_envs``; 1 steps them one after another in the calling thread.
    """

    def __init__(self, envs: list[gym.Env], max_episode_steps: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, num_threads: int | None = None):
        super().__init__()
        self._pool = None
        self.envs = list(envs)
        self.num_envs = len(self.envs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.max_episode_steps = _check_limit(max_episode_steps)
        first = self.envs[0]
        self.metadata = dict(first.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._pool = Pool(self.num_envs, num_threads)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset_envs = np.zeros(self.num_envs, dtype=np.bool_)
        self._obs = create_empty_array(self.single_observation_space, n=self.num_envs, fn=np.zeros)  # private
        self._was_reset = False

    @property
    def num_threads(self) -> int:
        """Threads stepping the sub-environments (the calling one included)."""
        return self._pool.num_threads

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """The sub-environments' seeds."""
        return tuple(env.np_random_seed for env in self.envs)

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """The sub-environments' random generators."""
        return tuple(env.np_random for env in self.envs)

    # -------------------------------------------------------------------------------------- API
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset the sub-environments; ``seed`` ``s`` seeds sub-env ``i`` with ``s + i`` (a list: one seed
        each). ``options`` go to every sub-env, except ``options["reset_mask"]`` (a ``(num_envs,)`` bool
        array): only those sub-envs are reset, as in :class:`gymnasium.vector.SyncVectorEnv`."""
        seeds = _seeds(seed, self.num_envs)
        options, mask = _reset_mask(options, self.num_envs)
        rows = np.flatnonzero(mask).tolist()
        if not self._was_reset and len(rows) < self.num_envs:
            raise ResetNeeded("reset(options={'reset_mask': ...}) before the first full reset(); call reset() first")
        out = self._reset_rows(rows, seeds, options)
        obs = {key: value.copy() for key, value in self._obs.items()}
        infos: dict[str, Any] = {}
        for i in rows:
            row_obs, info = out[i]
            for key, value in obs.items():
                value[i] = row_obs[key]
            self._elapsed[i] = 0
            self._autoreset_envs[i] = False
            infos = self._add_info(infos, info, i)
        self._obs, self._was_reset = obs, True
        return {key: value.copy() for key, value in obs.items()}, infos

    def step(self, actions):
        """Step every sub-env with its row of ``actions`` (autoresetting per ``metadata["autoreset_mode"]``)."""
        if not self._was_reset:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        actions = self._check_actions(actions)
        n, mode = self.num_envs, self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._autoreset_envs.any():
            ended = np.flatnonzero(self._autoreset_envs).tolist()
            raise RuntimeError(f"autoreset_mode=DISABLED: sub-envs {ended} ended their episode; reset them with "
                               f"reset(options={{'reset_mask': mask}}) before stepping")
        resetting = self._autoreset_envs.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(n, np.bool_)
        everyone = not resetting.any()
        stepping = list(range(n)) if everyone else np.flatnonzero(~resetting).tolist()
        rows = slice(None) if everyone else stepping  # a slice is cheaper to index with than a list
        rewards = np.zeros(n, dtype=np.float64)
        terminations = np.zeros(n, dtype=np.bool_)
        truncations = np.zeros(n, dtype=np.bool_)
        result = self._step_rows(actions, stepping) if stepping else None
        finals: dict[int, int] = {}  # SAME_STEP: sub-env -> its row in result, for the ones that ended
        if result is None:
            obs = {key: value.copy() for key, value in self._obs.items()}
        else:
            rewards[rows], terminations[rows], truncations[rows] = result.rewards, result.terminated, result.truncated
            self._elapsed[rows] += 1
            if self.max_episode_steps is not None:
                truncations[rows] |= self._elapsed[rows] >= self.max_episode_steps
            if everyone:  # the result's arrays are the vector env's own from here on
                obs = {key: result.obs[key] for key in self._obs}
            else:
                obs = {key: value.copy() for key, value in self._obs.items()}
                for key, value in obs.items():
                    value[rows] = result.obs[key]
            if mode == AutoresetMode.SAME_STEP:
                ended = terminations[rows] | truncations[rows]
                finals = {stepping[j]: j for j in np.flatnonzero(ended).tolist()}
        to_reset = finals if everyone else np.flatnonzero(resetting).tolist() + list(finals)
        reset_out = self._reset_rows(list(to_reset), [None] * n, None) if to_reset else {}
        infos = _batched_infos(result, stepping, set(reset_out), n)
        others = bool(reset_out) or (result is not None and not result.regular.all())
        row_of = dict(zip(stepping, range(len(stepping)))) if others else {}
        for i in range(n) if others else ():
            # the other infos, in sub-env order, as SyncVectorEnv adds them
            if i in reset_out:
                self._elapsed[i] = 0
                if i in finals:
                    j = finals[i]
                    final_obs = {key: value[j].copy() for key, value in result.obs.items()}
                    infos = self._add_info(infos, {"final_obs": final_obs, "final_info": result.info_of(j)}, i)
                row_obs, info = reset_out[i]
                for key, value in obs.items():
                    value[i] = row_obs[key]
                infos = self._add_info(infos, info, i)
            elif not result.regular[row_of[i]]:
                infos = self._add_info(infos, result.info_of(row_of[i]), i)
        self._autoreset_envs = terminations | truncations
        self._obs = obs
        return {key: value.copy() for key, value in obs.items()}, rewards, terminations, truncations, infos

    def render(self) -> tuple:
        """Each sub-environment's frame (``render_mode="rgb_array"``), as ``SyncVectorEnv`` returns them."""
        return tuple(env.render() for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of every sub-env (or read the attribute ``name`` if it is not callable)."""
        results = []
        for env in self.envs:
            function = getattr(env, name)
            results.append(function(*args, **kwargs) if callable(function) else function)
        return tuple(results)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every sub-env."""
        return self.call(name)

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        """Set attribute ``name`` of the sub-envs: one value for all, or a list / tuple of one per sub-env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"Values must be a list or tuple with length equal to the number of environments. "
                             f"Got `{len(values)}` values for {self.num_envs} environments.")
        for env, value in zip(self.envs, values):
            setattr(env, name, value)

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The sub-environments' ``compute_reward`` (they are all the same function of its arguments)."""
        return self.envs[0].compute_reward(achieved_goal, desired_goal, info)

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.close()
        for env in getattr(self, "envs", []):
            env.close()

    # ---------------------------------------------------------------------------------- helpers
    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> RowResults:
        """Step sub-envs ``rows`` with ``actions[i]``."""
        raise NotImplementedError

    def _reset_rows(self, rows: list[int], seeds: list, options) -> dict[int, tuple]:
        """``{i: sub-env i's reset(seed=seeds[i], options=options)}`` for ``rows``, on the pool."""
        out: dict[int, tuple] = {}

        def reset_one(i: int) -> None:
            out[i] = self.envs[i].reset(seed=seeds[i], options=options)

        if rows:
            self._pool.run(reset_one, rows)
        return out

    def _check_actions(self, actions) -> np.ndarray:
        try:
            actions = np.asarray(actions)
        except (TypeError, ValueError) as exc:  # ragged nested sequences
            raise ValueError(f"actions are not an array of numbers ({exc}); expected shape "
                             f"{(self.num_envs, *self.single_action_space.shape)}") from None
        want = (self.num_envs, *self.single_action_space.shape)
        if actions.shape != want:
            raise ValueError(f"actions have shape {actions.shape}; expected {want}: one row of shape "
                             f"{self.single_action_space.shape} per sub-environment")
        return actions

    def _add_info(self, vector_infos: dict[str, Any], env_info: dict[str, Any], env_num: int) -> dict[str, Any]:
        """:meth:`VectorEnv._add_info`, except that an array entry whose shape differs between sub-envs
        turns into an object array of the sub-envs' arrays (``VectorEnv._add_info`` raises ``ValueError``)."""
        for key, value in env_info.items():
            array = vector_infos.get(key)
            if isinstance(value, np.ndarray) and isinstance(array, np.ndarray) and array.dtype != object \
                    and array.shape[1:] != value.shape:
                ragged = np.full(self.num_envs, None, dtype=object)
                for j in np.flatnonzero(vector_infos[f"_{key}"]):
                    ragged[j] = array[j]
                vector_infos[key] = ragged  # an element of an object array takes the whole array
            super()._add_info(vector_infos, {key: value}, env_num)
        return vector_infos


# ---------------------------------------------------------------------------------------- helpers
def _batched_infos(result: RowResults | None, stepping: list[int], resetting: set[int], n: int) -> dict[str, Any]:
    """The vector infos of the stepped rows with a regular info (not reset in this step), without a dict
    per row: what :meth:`VectorEnv._add_info` builds from their dicts (arrays of the first value's type
    with a ``_key`` mask; every regular value of a key has one type and shape)."""
    if result is None or not result.info:
        return {}
    regular = result.regular
    if resetting:
        regular = regular & np.array([i not in resetting for i in stepping], dtype=np.bool_)
    if len(stepping) == n and not resetting and regular.all():  # the common case: every sub-env
        infos: dict[str, Any] = {}
        for key, values in result.info.items():
            infos[key], infos[f"_{key}"] = values, np.ones(n, dtype=np.bool_)
        return infos
    if not regular.any():
        return {}
    rows = np.asarray(stepping)[regular]
    infos = {}
    for key, values in result.info.items():
        array = np.zeros((n, *values.shape[1:]), dtype=values.dtype)
        array[rows] = values[regular]
        mask = np.zeros(n, dtype=np.bool_)
        mask[rows] = True
        infos[key], infos[f"_{key}"] = array, mask
    return infos


def _autoreset_mode(value) -> AutoresetMode:
    """An ``AutoresetMode``, its value (``"NextStep"``) or its snake-case name (``"next_step"``)."""
    if isinstance(value, AutoresetMode):
        return value
    for mode in AutoresetMode:
        if value in (mode.value, mode.name, mode.name.lower()):
            return mode
    raise ValueError(f"autoreset_mode={value!r}; expected one of "
                     f"{[m.name.lower() for m in AutoresetMode]} or a gymnasium.vector.AutoresetMode")


def _check_limit(max_episode_steps) -> int | None:
    if max_episode_steps is not None and not (
            isinstance(max_episode_steps, (int, np.integer)) and not isinstance(max_episode_steps, bool)
            and max_episode_steps > 0):
        raise ValueError(f"max_episode_steps={max_episode_steps!r}; expected an int > 0, or None for no limit")
    return None if max_episode_steps is None else int(max_episode_steps)


def _seeds(seed, n: int) -> list:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"If seeds are passed as a list the length must match num_envs={n} but got "
                         f"length={len(seeds)}.")
    return seeds


def _reset_mask(options, n: int) -> tuple[dict | None, np.ndarray]:
    """``options`` less ``"reset_mask"``, and the mask (all True without one), checked as SyncVectorEnv does."""
    if options is None or "reset_mask" not in options:
        return options, np.ones(n, dtype=np.bool_)
    options = dict(options)
    mask = options.pop("reset_mask")
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"`options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
    if not np.any(mask):
        raise ValueError(f"`options['reset_mask']` must contain a boolean array with at least one True "
                         f"value, got reset_mask={mask}")
    return options, mask


def _check_num_envs(num_envs) -> None:
    if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r}; expected an int >= 1")
