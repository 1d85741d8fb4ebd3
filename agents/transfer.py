"""Zero-shot task-strategy transfer: the environments and actors that let a source robot's high-level policy
(or its recorded skill sequence) drive a target robot through a translator.

* :func:`task_skill_env` -- ``TaskObservationWrapper(gym.make("SkillEnvs/<Task>-<Robot>-Skill-v0"))``: the
  env a high-level policy is trained and evaluated on (flat, robot-agnostic observation).
* :func:`translated_task_env` -- the same for the target robot with a
  :class:`~skill_envs.wrappers.TranslatedSkillWrapper` inside: it takes *source* skills. Closed-loop zero-shot
  is the source policy acting on it; fine-tuning is PPO from the source policy's weights on it.
* :func:`open_loop_actor` -- replays the skill sequences the source policy chose on the source robot (same
  evaluation seeds) without looking at the target's observations (the paper's zero-shot replay).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import skill_envs  # noqa: F401 - registers the env ids
from skill_envs.registration import skill_id
from skill_envs.translators import Translator
from skill_envs.wrappers import TranslatedSkillWrapper
from skill_envs.wrappers_task import TaskObservationWrapper


def task_skill_env(robot: str, task: str, skill_model: Any = None, **env_kwargs: Any) -> gym.Env:
    """The flat-observation skill env of ``robot`` on ``task`` (``skill_model``: ``None`` = shipped, or a path)."""
    return TaskObservationWrapper(gym.make(skill_id(task, robot), skill_model=skill_model, **env_kwargs))


def translated_task_env(
    target_robot: str,
    task: str,
    translator: Translator,
    skill_model: Any = None,
    source_action_space: spaces.Box | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """The target robot's flat-observation skill env that takes source skills through ``translator``.

    ``source_action_space``: the source policy's action space, a symmetric ``Box``: its bound becomes the
    wrapper's ``source_bound`` (SB3 loads a policy only onto an env with the same action space); ``None``
    keeps :class:`~skill_envs.wrappers.TranslatedSkillWrapper`'s default (the shipped source model's bound).
    """
    bound = None
    if source_action_space is not None:
        if not isinstance(source_action_space, spaces.Box) or not np.allclose(-source_action_space.low,
                                                                              source_action_space.high):
            raise ValueError(f"source_action_space {source_action_space} must be a symmetric Box")
        bound = float(source_action_space.high.max())
    env = TranslatedSkillWrapper(
        gym.make(skill_id(task, target_robot), skill_model=skill_model, **env_kwargs), translator, source_bound=bound
    )
    return TaskObservationWrapper(env)


def open_loop_actor(skill_sequences: Sequence[Sequence[Sequence[float]]]) -> Callable[[Any, int, int], np.ndarray]:
    """An ``act(obs, episode, step)`` that ignores ``obs`` and returns ``skill_sequences[episode][step]``.

    The sequences are the source policy's skills on the source robot (``evaluate(...)["skills"]``, episode
    ``i`` run with the same seed as the target's episode ``i``). A target episode longer than its recorded
    sequence (another skill length ``H``, or a source episode cut short) holds the last skill.
    """
    sequences = [np.asarray(seq, dtype=np.float32) for seq in skill_sequences]

    def act(obs: Any, episode: int, step: int) -> np.ndarray:
        if episode >= len(sequences):
            raise ValueError(
                f"open-loop replay has {len(sequences)} recorded episodes; episode {episode} was asked for "
                "(evaluate with the same seeds the source sequences were recorded with)"
            )
        seq = sequences[episode]
        return seq[min(step, len(seq) - 1)]

    return act


__all__ = ["open_loop_actor", "task_skill_env", "translated_task_env"]
