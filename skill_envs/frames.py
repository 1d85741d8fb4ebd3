"""Workspace frames: a target robot's table positions seen from a source robot's workspace.

The robots place their objects in different parts of the table (the object ranges of
:mod:`skill_envs.robots`: Sawyer y in (-0.15, 0.15), BaxterLeft (0.15, 0.30), BaxterRight (-0.30, -0.15)),
so a source strategy run on the target robot reads positions it never saw. A :class:`WorkspaceMap` maps
the target's table frame onto the source's: ``p_S = c_S + L (p_T - c_T)`` with ``c`` the centres of the
robots' object ranges and ``L`` diagonal, either ``shift`` (``L = I``: distances and directions kept) or
``mirror`` (``L = diag(1, -1, 1)``: for the two arms of one robot, whose poses and ranges mirror each other).
Distances stay metric either way, so the tasks' success thresholds mean the same in both frames.

:class:`SourceFrameObservation` is the target env's task observation (its robot-agnostic ``observation``
prefix and the goals, as ``TaskDictObservationWrapper`` cuts it) mapped into the source's frame.

Measured (issue 17, Push, a mixture clone of the source expert on task observations, 100 evaluation seeds):
see :mod:`agents.effect_translator`.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from skill_envs.robots import get_robot_spec

FRAME_KINDS = ("shift", "mirror")
GOAL_KEYS = ("achieved_goal", "desired_goal")


@dataclass(frozen=True)
class WorkspaceMap:
    """``p_S = centre_source + linear * (p_T - centre_target)`` for table positions, ``v_S = linear * v_T`` for
    displacements and velocities (``linear`` is a diagonal of +-1, so the map is its own kind of inverse)."""

    source: str
    target: str
    kind: str
    centre_source: np.ndarray
    centre_target: np.ndarray
    linear: np.ndarray

    def position(self, p: np.ndarray) -> np.ndarray:
        """Target-frame positions ``(..., 3)`` in the source frame."""
        return self.centre_source + self.linear * (np.asarray(p, dtype=np.float64) - self.centre_target)

    def vector(self, v: np.ndarray) -> np.ndarray:
        """Target-frame displacements ``(..., 3)`` in the source frame."""
        return self.linear * np.asarray(v, dtype=np.float64)

    def vector_back(self, v: np.ndarray) -> np.ndarray:
        """Source-frame displacements ``(..., 3)`` in the target frame."""
        return np.asarray(v, dtype=np.float64) / self.linear


def _centre(robot: str) -> np.ndarray:
    spec = get_robot_spec(robot)
    return np.array([np.mean(spec.object_x_range), np.mean(spec.object_y_range), 0.0])


def default_kind(source: str, target: str) -> str:
    """``mirror`` between the two arms of one robot model, ``shift`` otherwise."""
    a, b = get_robot_spec(source), get_robot_spec(target)
    return "mirror" if a.model_name == b.model_name and a.arm != b.arm else "shift"


def workspace_map(source: str, target: str, kind: str | None = None) -> WorkspaceMap:
    """The map from ``target``'s table frame onto ``source``'s (``kind`` None: :func:`default_kind`)."""
    kind = default_kind(source, target) if kind is None else kind
    if kind not in FRAME_KINDS:
        raise ValueError(f"workspace map kind {kind!r}; expected one of {', '.join(FRAME_KINDS)}")
    linear = np.array([1.0, -1.0, 1.0]) if kind == "mirror" else np.ones(3)
    return WorkspaceMap(source, target, kind, _centre(source), _centre(target), linear)


def task_layout(env: gym.Env) -> tuple[int, dict[str, slice]]:
    """``(task_obs_dim, layout)`` of a SkillEnvs env (low-level or skill-latent, possibly wrapped)."""
    low = env.unwrapped
    low = getattr(low, "low_level", low)
    layout = getattr(low, "observation_layout", None)
    if layout is None:
        raise ValueError(f"{env!r} has no observation_layout: pass a SkillEnvs env")
    return int(low.task_obs_dim), dict(layout)


def robot_of(env: gym.Env) -> str:
    """The robot name of a SkillEnvs env (low-level or skill-latent, possibly wrapped)."""
    low = env.unwrapped
    spec = getattr(getattr(low, "low_level", low), "robot_spec", None)
    if spec is None:
        raise ValueError(f"{env!r} is not a SkillEnvs env (no robot_spec): wrap a SkillEnvs env")
    return spec.name


def task_observations(observations: dict, task_dim: int) -> dict[str, np.ndarray]:
    """The task Dict of observations (one or a batch): ``observation`` cut to ``task_dim``, and the goals."""
    return {"observation": np.asarray(observations["observation"])[..., :task_dim],
            **{k: np.asarray(observations[k]) for k in GOAL_KEYS}}


def task_space(space: gym.spaces.Dict, task_dim: int) -> gym.spaces.Dict:
    """The space of :func:`map_task_observation`'s Dicts for an env of goal Dict ``space``."""
    missing = {"observation", *GOAL_KEYS} - set(space.spaces)
    if missing:
        raise ValueError(f"a source-frame observation needs a goal Dict with {sorted(missing)}; got {sorted(space.spaces)}")
    spaces = dict(space.spaces)
    spaces["observation"] = gym.spaces.Box(-np.inf, np.inf, (task_dim,), dtype=np.float32)
    for key in GOAL_KEYS:
        spaces[key] = gym.spaces.Box(-np.inf, np.inf, spaces[key].shape, dtype=np.float32)
    return gym.spaces.Dict(spaces)


def map_task_observation(mapping: WorkspaceMap, observation: dict, task_dim: int,
                         layout: dict[str, slice]) -> dict[str, np.ndarray]:
    """The task Dict (``observation`` cut to ``task_dim``, the goals) of one target observation, or a batch, in
    the source frame: ``*_rel_pos`` and ``*_vel`` entries as vectors, other ``*_pos`` entries and the goals as
    positions, the rest (gripper opening) unchanged."""
    flat = np.array(task_observations(observation, task_dim)["observation"], dtype=np.float64)
    for name, part in layout.items():
        if part.stop > task_dim or not name.endswith(("_pos", "_vel")):
            continue
        if part.stop - part.start != 3:
            raise ValueError(f"observation entry {name!r} has {part.stop - part.start} values; a table position "
                             "or vector has 3")
        is_vector = name.endswith(("_rel_pos", "_vel"))
        flat[..., part] = (mapping.vector if is_vector else mapping.position)(flat[..., part])
    out = {"observation": flat.astype(np.float32)}
    for key in GOAL_KEYS:
        out[key] = mapping.position(observation[key]).astype(np.float32)
    return out


class SourceFrameObservation(gym.ObservationWrapper):
    """A target env's goal Dict observation as the source robot's env would show the same task: the
    ``observation`` cut to its task part and every table position, vector and goal mapped by
    :func:`workspace_map` (``kind`` None: mirror between the arms of one robot, shift otherwise)."""

    def __init__(self, env: gym.Env, source_robot: str, kind: str | None = None):
        super().__init__(env)
        self.mapping = workspace_map(source_robot, robot_of(env), kind)
        self.task_dim, self.layout = task_layout(env)
        self.observation_space = task_space(env.observation_space, self.task_dim)

    def observation(self, observation: dict) -> dict:
        return map_task_observation(self.mapping, observation, self.task_dim, self.layout)


__all__ = ["FRAME_KINDS", "SourceFrameObservation", "WorkspaceMap", "default_kind", "map_task_observation",
           "robot_of", "task_layout", "task_observations", "task_space", "workspace_map"]
