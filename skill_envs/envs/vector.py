"""Native vector environments: N sub-environments stepped together in one process.

Reached by ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` for every registered
id (the ids register these classes as their ``vector_entry_point``)::

    envs = gym.make_vec("SkillEnvs/Push-Sawyer-v0", num_envs=8, vectorization_mode="vector_entry_point")
    obs, infos = envs.reset(seed=0)          # sub-env i is seeded with 0 + i, as SyncVectorEnv does
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Design:

* The N sub-environments are the single-env classes themselves (unwrapped), so each step runs exactly the
  code a ``gym.make`` env runs. They share ONE compiled ``MjModel`` (``skill_envs.scene.build_model``
  caches it per robot and boxes; the model is never mutated) and each has its own ``MjData``.
* ``mujoco.mj_step`` releases the GIL, so the sub-environments' steps run on a small thread pool (one
  thread per usable CPU, at most N; the calling thread takes a share): while one thread is in Python
  (observation, reward, checks) another simulates.
* Skill-latent ids (:class:`SkillVectorEnv`): each low-level step of a skill calls the frozen low-level
  policy ONCE for all stepping sub-envs (``SkillModel.act`` on ``(B, 8)`` states, ``(B, 16)`` skills),
  then steps their low-level envs on the pool; the rest is :meth:`SkillEnv.step`'s logic line for line.
* Gymnasium's vector conventions: a ``Dict`` of stacked observations, ``float64`` rewards, ``bool``
  terminations / truncations, infos as a dict of arrays each with a ``_key`` mask (as
  :meth:`gymnasium.vector.VectorEnv._add_info` builds them). The time limit of the registered id
  (``max_episode_steps``) is applied per sub-env as ``TimeLimit`` does.
* Autoreset: ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP`` by default (Gymnasium's
  default: the step after an episode ends resets that sub-env, returning its reset observation, reward 0
  and its reset info); ``autoreset_mode="same_step"`` (final observation and info in
  ``infos["final_obs"]`` / ``infos["final_info"]``) and ``"disabled"`` are accepted as by
  :class:`gymnasium.vector.SyncVectorEnv`.
* Results are bit-identical to ``gym.vector.SyncVectorEnv([lambda: gym.make(id)] * N)`` given the same
  seeds and actions (``tests/skill_envs/test_vector_envs.py``). Two documented differences: an info entry whose arrays
  differ in shape between sub-envs (a skill step's ``achieved_goals`` when sub-envs ran different numbers of
  low-level steps, e.g. after a physics error or a partial ``reset_mask`` reset) becomes an object array
  instead of the ``ValueError`` ``SyncVectorEnv`` raises; and an exception inside a sub-env's step (a bad
  action is refused up front, before any sub-env steps) leaves the other sub-envs stepped: reset then.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_empty_array

from skill_envs.envs.low_level import LOW_LEVEL_ENVS
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.tasks import TASKS

__all__ = ["ManipulationVectorEnv", "NativeVectorEnv", "SkillVectorEnv", "usable_cpus"]


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


class _Pool:
    """Runs ``fn(i)`` for a list of sub-env indices on ``num_threads`` threads (the caller's included),
    in contiguous chunks; waits for all of them and re-raises the error of the lowest index."""

    def __init__(self, num_envs: int, num_threads: int | None):
        if num_threads is None:
            num_threads = usable_cpus()
        if not isinstance(num_threads, (int, np.integer)) or isinstance(num_threads, bool) or num_threads < 1:
            raise ValueError(f"num_threads={num_threads!r}; expected an int >= 1, or None for one per usable CPU")
        self.num_threads = int(min(num_threads, num_envs))
        self._executor = (ThreadPoolExecutor(self.num_threads - 1, thread_name_prefix="skill_envs-vector")
                          if self.num_threads > 1 else None)

    def run(self, fn: Callable[[int], None], indices: Sequence[int]) -> None:
        indices = list(indices)
        if self._executor is None or len(indices) < 2:
            for i in indices:
                fn(i)
            return
        parts = min(self.num_threads, len(indices))
        bounds = np.linspace(0, len(indices), parts + 1).round().astype(int)
        chunks = [indices[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
        errors: dict[int, BaseException] = {}

        def run_chunk(chunk: list[int]) -> None:
            for i in chunk:
                try:
                    fn(i)
                except BaseException as exc:  # noqa: BLE001 - re-raised below, after every thread is done
                    errors[i] = exc
                    return

        futures = [self._executor.submit(run_chunk, chunk) for chunk in chunks[1:]]
        run_chunk(chunks[0])
        for future in futures:
            future.result()
        if errors:
            raise errors[min(errors)]

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None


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
        if max_episode_steps is not None and not (
                isinstance(max_episode_steps, (int, np.integer)) and not isinstance(max_episode_steps, bool)
                and max_episode_steps > 0):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}; expected an int > 0, or None for no limit")
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        first = self.envs[0]
        self.metadata = dict(first.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._pool = _Pool(self.num_envs, num_threads)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset_envs = np.zeros(self.num_envs, dtype=np.bool_)
        self._last_obs: list[dict[str, np.ndarray] | None] = [None] * self.num_envs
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
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"If seeds are passed as a list the length must match num_envs={n} but got "
                                 f"length={len(seeds)}.")
        mask = np.ones(n, dtype=np.bool_)
        if options is not None and "reset_mask" in options:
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
        rows = np.flatnonzero(mask).tolist()
        if not self._was_reset and len(rows) < n:
            raise ResetNeeded("reset(options={'reset_mask': ...}) before the first full reset(); call reset() first")
        out: dict[int, tuple] = {}

        def reset_one(i: int) -> None:
            out[i] = self.envs[i].reset(seed=seeds[i], options=options)

        self._pool.run(reset_one, rows)
        infos: dict[str, Any] = {}
        for i in rows:
            self._last_obs[i], info = out[i]
            self._elapsed[i] = 0
            self._autoreset_envs[i] = False
            infos = self._add_info(infos, info, i)
        self._was_reset = True
        return self._batch_obs(self._last_obs), infos

    def step(self, actions):
        """Step every sub-env with its row of ``actions`` (autoresetting per ``metadata["autoreset_mode"]``)."""
        if not self._was_reset:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        actions = self._check_actions(actions)
        n, mode = self.num_envs, self.autoreset_mode
        resetting = self._autoreset_envs.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(n, np.bool_)
        if mode == AutoresetMode.DISABLED and self._autoreset_envs.any():
            ended = np.flatnonzero(self._autoreset_envs).tolist()
            raise RuntimeError(f"autoreset_mode=DISABLED: sub-envs {ended} ended their episode; reset them with "
                               f"reset(options={{'reset_mask': mask}}) before stepping")
        stepping = np.flatnonzero(~resetting).tolist()
        rewards = np.zeros(n, dtype=np.float64)
        terminations = np.zeros(n, dtype=np.bool_)
        truncations = np.zeros(n, dtype=np.bool_)
        results = self._step_rows(actions, stepping) if stepping else {}
        finals: dict[int, tuple] = {}
        for i in stepping:
            obs, reward, terminated, truncated, info = results[i]
            self._elapsed[i] += 1
            if self.max_episode_steps is not None and self._elapsed[i] >= self.max_episode_steps:
                truncated = True
            rewards[i], terminations[i], truncations[i] = reward, terminated, truncated
            self._last_obs[i] = obs
            if mode == AutoresetMode.SAME_STEP and (terminated or truncated):
                finals[i] = (obs, info)
        to_reset = np.flatnonzero(resetting).tolist() + list(finals)
        reset_out: dict[int, tuple] = {}
        if to_reset:
            def reset_one(i: int) -> None:
                reset_out[i] = self.envs[i].reset()

            self._pool.run(reset_one, to_reset)
        infos: dict[str, Any] = {}
        for i in range(n):  # in sub-env order, as SyncVectorEnv adds them
            if i in reset_out:
                self._elapsed[i] = 0
                if i in finals:
                    infos = self._add_info(infos, {"final_obs": finals[i][0], "final_info": finals[i][1]}, i)
                self._last_obs[i], info = reset_out[i]
            else:
                info = results[i][4]
            infos = self._add_info(infos, info, i)
        self._autoreset_envs = terminations | truncations
        return self._batch_obs(self._last_obs), rewards, terminations, truncations, infos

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
    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> dict[int, tuple]:
        """Step sub-envs ``rows`` with ``actions[i]``; ``{i: (obs, reward, terminated, truncated, info)}``."""
        raise NotImplementedError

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

    def _batch_obs(self, observations: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        batch = create_empty_array(self.single_observation_space, n=self.num_envs, fn=np.zeros)
        for key, array in batch.items():
            for i, obs in enumerate(observations):
                array[i] = obs[key]
        return batch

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


class ManipulationVectorEnv(NativeVectorEnv):
    """``num_envs`` copies of ``SkillEnvs/<Task>-<Robot>-v0`` stepped together (see the module docstring).

    Args:
        num_envs: Sub-environments.
        robot, task: As the single env's (the id fixes them).
        max_episode_steps: Per sub-env time limit; ``None``: the registered id's (the task's 50 / 120 / 200).
        autoreset_mode, num_threads: See :class:`NativeVectorEnv`.
        **env_kwargs: Every other keyword of the single env (``reward_type``, ``render_mode``, ...).
    """

    def __init__(self, num_envs: int = 1, robot: str = "Sawyer", task: str = "Reach",
                 max_episode_steps: int | None = None, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 num_threads: int | None = None, **env_kwargs: Any):
        _check_num_envs(num_envs)
        if task not in LOW_LEVEL_ENVS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(LOW_LEVEL_ENVS)}")
        env_class = LOW_LEVEL_ENVS[task]
        envs = [env_class(robot=robot, **env_kwargs) for _ in range(int(num_envs))]
        assert all(env.model is envs[0].model for env in envs)  # one compiled model, N MjData
        if max_episode_steps is None:
            max_episode_steps = TASKS[task].max_episode_steps
        self.robot_name, self.task_name = robot, task
        super().__init__(envs, max_episode_steps, autoreset_mode, num_threads)

    @property
    def model(self):
        """The one compiled ``MjModel`` every sub-environment simulates (read-only)."""
        return self.envs[0].model

    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> dict[int, tuple]:
        # refuse a bad action before any sub-env steps (each env.step checks its row again)
        finite = np.isfinite(actions[rows]).all(axis=1) if actions.dtype.kind in "iuf" else None
        if finite is None or not finite.all():
            for k, i in enumerate(rows):
                if finite is None or not finite[k]:
                    _check_row(self.envs[i], actions[i], i)
        out: dict[int, tuple] = {}
        envs = self.envs

        def step_one(i: int) -> None:
            out[i] = envs[i].step(actions[i])

        self._pool.run(step_one, rows)
        return out


class SkillVectorEnv(NativeVectorEnv):
    """``num_envs`` copies of ``SkillEnvs/<Task>-<Robot>-Skill-v0`` stepped together.

    Every sub-env executes its skill with the same frozen skill model; each low-level step of a vector step
    is one batched ``SkillModel.act`` call for all stepping sub-envs (their skills start together), then
    their low-level steps on the thread pool. Otherwise :meth:`SkillEnv.step`, line for line.

    Args:
        num_envs: Sub-environments.
        robot, task, skill_model: As :class:`~skill_envs.envs.skill.SkillEnv`'s (the model is loaded once).
        max_episode_steps: Per sub-env time limit in skill steps; ``None``: the registered id's.
        autoreset_mode, num_threads: See :class:`NativeVectorEnv`.
        **low_level_kwargs: Every other keyword goes to the low-level envs.
    """

    def __init__(self, num_envs: int = 1, robot: str = "Sawyer", task: str = "Reach", skill_model=None,
                 max_episode_steps: int | None = None, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 num_threads: int | None = None, **low_level_kwargs: Any):
        from skill_envs.envs.skill import SkillEnv
        from skill_envs.registration import SHIPPED_SKILL_LENGTH
        from skill_envs.skills.model import SkillModel, load_skill_model

        _check_num_envs(num_envs)
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
        if skill_model is None:
            skill_model = load_skill_model(robot)
        elif not isinstance(skill_model, SkillModel):
            skill_model = load_skill_model(skill_model)
        envs = [SkillEnv(robot=robot, task=task, skill_model=skill_model, **low_level_kwargs)
                for _ in range(int(num_envs))]
        assert all(env.low_level.model is envs[0].low_level.model for env in envs)
        if max_episode_steps is None:
            max_episode_steps = math.ceil(TASKS[task].max_episode_steps / SHIPPED_SKILL_LENGTH)
        self.skill_model = skill_model
        self.skill_length = int(skill_model.skill_length)
        self.robot_name, self.task_name = robot, task
        super().__init__(envs, max_episode_steps, autoreset_mode, num_threads)

    @property
    def model(self):
        """The one compiled ``MjModel`` every sub-environment's low-level env simulates (read-only)."""
        return self.envs[0].low_level.model

    def _step_rows(self, actions: np.ndarray, rows: list[int]) -> dict[int, tuple]:
        envs = [self.envs[i] for i in rows]
        for i, env in zip(rows, envs):  # SkillEnv.step's refusals, before any sub-env steps
            if not env._started:
                raise RuntimeError(f"sub-env {i}: step() called before reset(); call env.reset() first")
            if env._low_level_steps >= env.episode_low_level_steps or env.low_level._broken:
                why = ("the physics diverged in the previous step" if env.low_level._broken else
                       f"all {env.episode_low_level_steps} low-level steps of the episode are used")
                raise RuntimeError(f"sub-env {i}: step() called after the episode ended: {why}; reset it first")
        z = np.stack([_check_row(env, actions[i], i) for i, env in zip(rows, envs)])
        model, lows = self.skill_model, [env.low_level for env in envs]
        b = len(rows)
        hidden, prev = None, np.zeros((b, model.config.state_dim))
        state = np.stack([low.robot.skill_state(low.data) for low in lows])
        totals = [0.0] * b
        achieved: list[list[np.ndarray]] = [[] for _ in range(b)]
        eefs: list[list[np.ndarray]] = [[] for _ in range(b)]
        last: list[tuple | None] = [None] * b
        truncated = [False] * b
        steps = [min(env.skill_length, env.episode_low_level_steps - env._low_level_steps) for env in envs]
        running = [k for k in range(b) if steps[k] > 0]
        t = 0
        low_actions: list[np.ndarray | None] = [None] * b
        stepped: dict[int, tuple] = {}

        def low_step(k: int) -> None:
            stepped[k] = lows[k].step(low_actions[k])

        while running:
            delta, hidden = model.act(state, prev, z, hidden)  # one batched call for every sub-env
            for k in running:
                low_actions[k], envs[k]._gripper_command = model.mapping.env_action(delta[k], envs[k]._gripper_command)
            stepped.clear()
            self._pool.run(low_step, running)
            still = []
            for k in running:
                obs, reward, _, broken, info = last[k] = stepped[k]
                totals[k] += reward
                envs[k]._low_level_steps += 1
                achieved[k].append(obs["achieved_goal"])
                eefs[k].append(info["eef_pos"])
                new_state = lows[k].robot.skill_state(lows[k].data)
                prev[k], state[k] = new_state - state[k], new_state
                if broken:
                    truncated[k] = True
                elif t + 1 < steps[k]:
                    still.append(k)
            running = still
            t += 1
        out: dict[int, tuple] = {}
        for k, (i, env) in enumerate(zip(rows, envs)):
            obs, _, _, _, info = last[k]
            trunc = truncated[k] or env._low_level_steps >= env.episode_low_level_steps
            info = dict(info)
            info["low_level_steps"] = len(achieved[k])
            info["total_low_level_steps"] = env._low_level_steps
            info["achieved_goals"] = np.asarray(achieved[k])
            info["eef_positions"] = np.asarray(eefs[k])
            info["low_level_reward_sum"] = totals[k]
            reward = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            out[i] = (obs, reward, False, trunc, info)
        return out


# ---------------------------------------------------------------------------------------- helpers
def _autoreset_mode(value) -> AutoresetMode:
    """An ``AutoresetMode``, its value (``"NextStep"``) or its snake-case name (``"next_step"``)."""
    if isinstance(value, AutoresetMode):
        return value
    for mode in AutoresetMode:
        if value in (mode.value, mode.name, mode.name.lower()):
            return mode
    raise ValueError(f"autoreset_mode={value!r}; expected one of "
                     f"{[m.name.lower() for m in AutoresetMode]} or a gymnasium.vector.AutoresetMode")


def _check_num_envs(num_envs) -> None:
    if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r}; expected an int >= 1")


def _check_row(env, action, i: int) -> np.ndarray:
    """The single env's own action check on sub-env ``i``'s row, its error naming the sub-env."""
    try:
        return env._check_z(action) if hasattr(env, "_check_z") else ManipulationEnv._check_action(env, action)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"sub-env {i}: {exc}") from None
