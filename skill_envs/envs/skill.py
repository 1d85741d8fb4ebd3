"""Skill-latent environments: the action is a skill ``z``, executed by the robot's frozen low-level policy.

Registered as ``SkillEnvs/<Task>-<Robot>-Skill-v0``.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any

import gymnasium as gym
import numpy as np

from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.skills.effect_chart import EFFECT_DIM, EffectChart, load_effect_chart, shipped_chart_path
from skill_envs.skills.model import SkillModel, load_skill_model
from skill_envs.skills.state_prior import StatePrior, load_state_prior, shipped_prior_path
from skill_envs.tasks import TASKS

SKILL_ACTIONS = ("raw", "whitened", "prior", "effect")
"""The skill env's action parameterisations (``skill_action=``)."""
ACTION_WORDS = {"raw": "a skill latent z", "whitened": "a whitened skill",
                "prior": "a skill in the state prior's coordinates",
                "effect": "a skill's effect: end-effector displacement x, y, z over the chart's cap, then the gripper "
                          "opening to end with"}


def _companion(given, model: SkillModel, keyword: str, kind: type, load, shipped):
    """The ``keyword`` argument as given (a ``kind`` object of this model, or a file for ``load``), or the file
    ``shipped(robot)`` of the robot's shipped model: the state prior of ``"prior"``, the chart of ``"effect"``."""
    if isinstance(given, kind):
        if given.model is not model and given.model_sha256 != model.file_sha256:
            raise ValueError(f"{keyword} belongs to another {given.robot} skill model "
                             f"({(given.model_sha256 or 'in memory')[:10]}); pass the {keyword} of this one")
        return given
    return load(shipped(model.robot) if given is None else given, model)


class SkillEnv(gym.Env):
    """A low-level Reach / Push / Slide env driven in the robot's learned skill space.

    ## Description
    Same scene, task, observation and goals as ``SkillEnvs/<Task>-<Robot>-v0``. One step takes a skill
    latent ``z`` and runs the robot's frozen TVI low-level policy ``pi(a | s, a_prev, z)`` closed loop for
    ``H`` low-level steps (``H = skill_model.skill_length``, 14 for the shipped models), or until the
    low-level episode ends.

    ## Action Space
    ``skill_action="raw"`` (default): ``Box(-z_bound, z_bound, (z_dim,), float32)``, the skill latent
    itself (``z_dim`` 16 and ``z_bound`` from the skill model, the range its encoder uses on its corpus).
    ``skill_action="whitened"``: ``Box(-WHITENED_BOUND, WHITENED_BOUND, (z_dim,), float32)``, coordinates
    ``u`` of the corpus's skill distribution (``z = mean + transform @ u``, the model's
    :class:`~skill_envs.skills.SkillPrior`): a uniform or Gaussian ``u`` is a skill like the corpus's,
    where most of the raw box lies far from any skill the low-level policy was trained on.
    ``skill_action="prior"``: the same box, in coordinates of the state-conditioned skill prior
    ``p(z | s)`` (:class:`~skill_envs.skills.state_prior.StatePrior`, SPiRL's prior), ``z = mean(s) +
    scale_tril(s) @ u`` at the robot's skill state ``s`` where the step starts: the skills the corpus used from
    states like this one. It reads the robot's state only (never the goal), so hindsight relabelling stays exact.
    ``skill_action="effect"``: ``Box(-1, 1, (4,), float32)``, the skill's **effect**: the end effector's
    displacement (x, y, z) over the step in units of the robot's
    :class:`~skill_envs.skills.effect_chart.EffectChart` ``cap`` (the 95th percentile of its play's displacements,
    5-10 cm), then the gripper opening the step should end with (-1 closed, +1 open); the chart, fitted on the
    robot's own executed skills, picks the skill that has that effect from the robot's state (never the goal, so
    hindsight relabelling stays exact here too).
    :meth:`skill_from_action` and :meth:`action_from_skill` convert between an action and its skill.

    ## Observation Space
    The low-level env's ``Dict(observation, achieved_goal, desired_goal)``, unchanged.

    ## Rewards
    The sum of the ``H`` low-level rewards, each evaluated against the step's final desired goal (a block
    the robot pushes into can move the goal a little within a step; ``info["low_level_reward_sum"]`` is
    the sum of the rewards the low-level env returned). ``info["achieved_goals"]`` and
    ``info["eef_positions"]`` hold each low-level step's achieved goal and end-effector position, so
    ``compute_reward`` re-sums them for any desired goal (hindsight relabelling stays exact);
    ``info["low_level_steps"]`` is the number of low-level steps this step ran and
    ``info["total_low_level_steps"]`` the episode's so far. With ``record_low_level=True`` (a keyword, and an
    attribute that may be switched between episodes) the info also holds the step's path:
    ``info["low_level_observations"]``, each low-level step's observation (a dict of arrays, one row per
    low-level step; the last row is the observation returned), and ``info["skill_states"]``, the robot's skill
    state at the step's start and after each low-level step (``(low_level_steps + 1, state_dim)``): what the
    skill model encodes, for relabelling a step's stretch with the skill that was executed.

    ## Starting State
    As the low-level env's (``reset(seed=...)`` is passed through).

    ## Episode End
    Truncated when the low-level episode's time limit (Reach 50, Push 120, Slide 200 steps) is used up;
    the registered ``max_episode_steps`` is that limit over ``H``, rounded up. A physics blow-up in the
    low-level env truncates too.

    ## Arguments
    ``robot``, ``task``; ``skill_model``: ``None`` (the model shipped for the robot), a model file path, or
    a :class:`~skill_envs.skills.SkillModel`; ``skill_action``: ``"raw"``, ``"whitened"`` (needs a model
    with a skill prior) or ``"prior"``; ``state_prior`` (for ``"prior"``): ``None`` (the prior shipped for the
    shipped model), a prior file path, or a :class:`~skill_envs.skills.state_prior.StatePrior` of this skill
    model; ``effect_chart`` (for ``"effect"``): the same for the chart
    (:class:`~skill_envs.skills.effect_chart.EffectChart`); ``action_bound`` (for ``"whitened"`` / ``"prior"``):
    the box's half-width in standard deviations (default ``WHITENED_BOUND``, 2: in 16 dimensions about half of a
    Gaussian's samples have some coordinate beyond 2, so a wider box reaches more of the corpus's skills; 3.5 keeps
    99% of a Gaussian's); every other keyword goes to the low-level env
    (:class:`~skill_envs.envs.manipulation.ManipulationEnv`). ``record_low_level``: see Rewards.

    ## Version History
    * v0: initial version.
    """

    metadata = ManipulationEnv.metadata
    WHITENED_BOUND = 2.0
    """Bound of the whitened action box (in standard deviations of the corpus's skills)."""

    def __init__(self, robot: str = "Sawyer", task: str = "Reach",
                 skill_model: SkillModel | str | os.PathLike | None = None, skill_action: str = "raw",
                 state_prior: StatePrior | str | os.PathLike | None = None,
                 effect_chart: EffectChart | str | os.PathLike | None = None, action_bound: float | None = None,
                 record_low_level: bool = False, **low_level_kwargs: Any):
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
        if skill_action not in SKILL_ACTIONS:
            raise ValueError(f"skill_action={skill_action!r}; expected 'raw' (the skill z), 'whitened', 'prior' or "
                             "'effect'")
        if state_prior is not None and skill_action != "prior":
            raise ValueError(f"state_prior is given but skill_action={skill_action!r}; pass skill_action='prior'")
        if effect_chart is not None and skill_action != "effect":
            raise ValueError(f"effect_chart is given but skill_action={skill_action!r}; pass skill_action='effect'")
        if action_bound is not None:
            if skill_action not in ("whitened", "prior"):
                raise ValueError(f"action_bound={action_bound!r} is given but skill_action={skill_action!r}; it is the "
                                 "half-width of the 'whitened' / 'prior' box (the raw box is the model's z_bound, the "
                                 "effect box [-1, 1])")
            if isinstance(action_bound, bool) or not (isinstance(action_bound, numbers.Real)
                                                      and np.isfinite(action_bound) and action_bound > 0):
                raise ValueError(f"action_bound={action_bound!r}; expected a positive finite number of standard "
                                 f"deviations (default {self.WHITENED_BOUND})")
        if not isinstance(record_low_level, bool):
            raise TypeError(f"record_low_level={record_low_level!r}; pass True or False")
        self._init_kwargs = {"robot": robot, "task": task, "skill_model": skill_model, "skill_action": skill_action,
                             "state_prior": state_prior, "effect_chart": effect_chart, "action_bound": action_bound,
                             **low_level_kwargs}
        self.record_low_level = record_low_level
        if skill_model is None:
            model = load_skill_model(robot)
        elif isinstance(skill_model, SkillModel):
            model = skill_model
        else:
            model = load_skill_model(skill_model)
        if model.robot != robot:
            raise ValueError(
                f"skill_model is trained for robot {model.robot!r}, but this env's robot is {robot!r}: "
                f"pass the {robot} model (or skill_model=None for the shipped one)"
            )
        self.skill_model = model
        self.low_level = ManipulationEnv(robot=robot, task=task, **low_level_kwargs)
        self.render_mode = self.low_level.render_mode
        self.skill_length = int(model.skill_length)
        self.episode_low_level_steps = int(TASKS[task].max_episode_steps)
        self.max_skill_steps = math.ceil(self.episode_low_level_steps / self.skill_length)
        if skill_action == "whitened" and model.prior is None:
            raise ValueError(
                f"skill_action='whitened' needs a skill model with a skill prior; the {robot} model "
                f"{getattr(model, 'file_sha256', None) or '(in memory)'} has none: use skill_action='raw', or a "
                "model trained by the reference recipe (skill-bench train-skills --policy-type reference)"
            )
        self.state_prior: StatePrior | None = None
        if skill_action == "prior":
            self.state_prior = _companion(state_prior, model, "state_prior", StatePrior, load_state_prior,
                                          shipped_prior_path)
        self.effect_chart: EffectChart | None = None
        if skill_action == "effect":
            self.effect_chart = _companion(effect_chart, model, "effect_chart", EffectChart, load_effect_chart,
                                           shipped_chart_path)
        self.skill_action = skill_action
        self._z_bound = float(model.config.z_bound)
        if skill_action == "effect":
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(EFFECT_DIM,), dtype=np.float32)
        else:
            bound = self._z_bound if skill_action == "raw" else float(action_bound or self.WHITENED_BOUND)
            self.action_space = gym.spaces.Box(-bound, bound, shape=(model.z_dim,), dtype=np.float32)
        self.observation_space = self.low_level.observation_space
        self._low_level_steps = 0
        self._gripper_command = -1.0
        self._started = False

    @property
    def robot(self):
        return self.low_level.robot

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.low_level.reset(seed=seed, options=options)
        self._low_level_steps = 0
        self._gripper_command = -1.0  # the gripper is open after a reset
        self._started = True
        info["total_low_level_steps"] = 0
        return obs, info

    def _check_z(self, z) -> np.ndarray:
        raw = np.asarray(z) if not isinstance(z, (str, bytes, dict, set)) else None
        if raw is None or raw.dtype.kind not in "fiu":
            kind = type(z).__name__ if raw is None else f"{raw.dtype} array"
            raise TypeError(f"skill action is a {kind}; expected real numbers in {self.action_space} "
                            f"({ACTION_WORDS[self.skill_action]})")
        z = raw.astype(np.float64)
        if z.shape != self.action_space.shape:
            raise ValueError(
                f"skill action has shape {z.shape}; expected {self.action_space.shape}: "
                f"{ACTION_WORDS[self.skill_action]} of the {self.skill_model.robot} skill model"
            )
        if not np.isfinite(z).all():
            raise ValueError(f"skill action contains NaN or inf: {z.tolist()}; pass finite values")
        return self.skill_from_action(np.clip(z, self.action_space.low, self.action_space.high))

    def skill_from_action(self, action) -> np.ndarray:
        """The skill ``z`` an action runs (the action itself for ``skill_action="raw"``), within ``z_bound``."""
        action = np.asarray(action, dtype=np.float64)
        if self.skill_action == "raw":
            return action
        if self.skill_action == "prior":
            z = self.state_prior.to_skill(self._skill_state(), action)
        elif self.skill_action == "effect":
            z = self.effect_chart.to_skill(self._skill_state(), action)
        else:
            z = self.skill_model.prior.to_skill(action)
        return np.clip(z, -self._z_bound, self._z_bound)

    def action_from_skill(self, z) -> np.ndarray:
        """The action (of this env's action space, clipped to it) that runs skill ``z`` (or the nearest one)."""
        z = np.asarray(z, dtype=np.float64)
        if self.skill_action == "raw":
            action = z
        elif self.skill_action == "prior":
            action = self.state_prior.to_action(self._skill_state(), z)
        elif self.skill_action == "effect":
            action = self.effect_chart.to_action(self._skill_state(), z)
        else:
            action = self.skill_model.prior.to_whitened(z)
        return np.clip(action, self.action_space.low, self.action_space.high).astype(self.action_space.dtype)

    def _skill_state(self) -> np.ndarray:
        """The robot's skill state now (where the next skill starts)."""
        return self.low_level.robot.skill_state(self.low_level.data)

    def step(self, action):
        if not self._started:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if self._low_level_steps >= self.episode_low_level_steps or self.low_level._broken:
            why = ("the physics diverged in the previous step" if self.low_level._broken else
                   f"all {self.episode_low_level_steps} low-level steps of the episode are used "
                   f"({self._low_level_steps} run; the previous step returned truncated=True)")
            raise RuntimeError(f"step() called after the episode ended: {why}; call env.reset() before stepping again")
        z = self._check_z(action)
        env, model = self.low_level, self.skill_model
        hidden, prev = None, np.zeros(model.config.state_dim)
        state = env.robot.skill_state(env.data)
        total, achieved, eefs = 0.0, [], []
        record = self.record_low_level
        observations, states = ([], [state]) if record else (None, None)
        steps = min(self.skill_length, self.episode_low_level_steps - self._low_level_steps)
        truncated = False
        for _ in range(steps):
            delta, hidden = model.act(state, prev, z, hidden)
            low_action, self._gripper_command = model.mapping.env_action(delta, self._gripper_command)
            obs, reward, _, broken, info = env.step(low_action)
            total += reward
            self._low_level_steps += 1
            achieved.append(obs["achieved_goal"])
            eefs.append(info["eef_pos"])
            new_state = env.robot.skill_state(env.data)
            prev, state = new_state - state, new_state
            if record:
                observations.append(obs)
                states.append(new_state)
            if broken:
                truncated = True
                break
        truncated = truncated or self._low_level_steps >= self.episode_low_level_steps
        info = dict(info)
        info["low_level_steps"] = len(achieved)
        info["total_low_level_steps"] = self._low_level_steps
        info["achieved_goals"] = np.asarray(achieved)
        info["eef_positions"] = np.asarray(eefs)
        info["low_level_reward_sum"] = total
        if record:
            info["low_level_observations"] = {k: np.stack([o[k] for o in observations]) for k in obs}
            info["skill_states"] = np.asarray(states)
        # The GoalEnv contract is exact: reward == compute_reward(achieved, desired, info), bit for bit.
        reward = self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        return obs, reward, False, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        """Sum of the low-level rewards of the step(s) ``info`` describes, for ``desired_goal``.

        ``achieved_goal`` is the step's final achieved goal (it equals ``info["achieved_goals"][-1]``);
        batched over a sequence of infos as stable-baselines3's HER passes them.
        """
        task = self.low_level.task
        if isinstance(info, dict):
            missing = [key for key in ("achieved_goals", "eef_positions") if key not in info]
            if missing:
                raise ValueError(
                    f"SkillEnv.compute_reward needs the skill step's info dict, but info lacks {missing} (it has "
                    f"keys {sorted(info)}): a skill step's reward sums its {self.skill_length} low-level rewards, "
                    f"computed from each low-level step's achieved goal and end-effector position, which "
                    f"(achieved_goal, desired_goal) alone do not determine. Pass the info that step() returned; "
                    f"with stable-baselines3's HerReplayBuffer, pass replay_buffer_kwargs=dict(copy_info_dict=True)"
                )
            terms = task.reward_terms(info["achieved_goals"], np.asarray(desired_goal)[None], info["eef_positions"])
            return float(np.sum(sum(terms.values())))
        desired = np.asarray(desired_goal)
        return np.array([self.compute_reward(None, desired[i], one) for i, one in enumerate(info)])

    def render(self):
        return self.low_level.render()

    def close(self):
        self.low_level.close()

    def __getstate__(self):
        return {"init_kwargs": self._init_kwargs, "low_level": self.low_level,
                "low_level_steps": self._low_level_steps, "gripper_command": self._gripper_command,
                "started": self._started, "np_random": self._np_random, "np_random_seed": self._np_random_seed,
                "record_low_level": self.record_low_level}

    def __setstate__(self, state):
        kwargs = dict(state["init_kwargs"])
        SkillEnv.__init__(self, **kwargs)
        self.low_level = state["low_level"]
        self._low_level_steps = state["low_level_steps"]
        self._gripper_command = state["gripper_command"]
        self._started = state["started"]
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        self.record_low_level = state.get("record_low_level", False)
