"""Record scripted-expert demonstrations: per step the skill state, action, observation, reward and skill label.

A demonstration is one seeded episode of :class:`~skill_envs.expert.ScriptedExpert` in a low-level env.
The per-step skill label is the name of the expert's primitive that chose the action; it is ground
truth for evaluation only (no learner sees it).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from skill_envs.expert import ScriptedExpert, varied_config

SKILL_LABELS: tuple[str, ...] = ("reach", "descend", "push", "lift", "retreat", "rest")
"""Label vocabulary: index ``i`` in a demo's ``labels`` is the skill ``SKILL_LABELS[i]``."""


@dataclass
class Demo:
    """One recorded episode; arrays are per step (``T`` steps; ``skill_states`` has ``T + 1`` rows)."""

    env_id: str
    seed: int
    skill_states: np.ndarray  # (T + 1, 8): 7 arm joints + gripper opening, before each step and at the end
    actions: np.ndarray  # (T, 8): the env actions, float64 as stepped
    observations: np.ndarray  # (T + 1, obs_dim)
    rewards: np.ndarray  # (T,)
    dones: np.ndarray  # (T,): 1 at the last step
    labels: np.ndarray  # (T,): index into SKILL_LABELS of the skill that chose each action
    success: bool

    @property
    def task(self) -> str:
        return self.env_id.split("/")[-1].split("-")[0]


def record_demo(
    env_id: str, seed: int, env: gym.Env | None = None, *, vary: bool = False, action_noise: float = 0.0
) -> Demo:
    """Run the expert for one episode of ``env_id`` reset with ``seed`` and record it.

    ``vary`` draws the expert's speeds, heights and arm posture (:func:`varied_config`) and
    ``action_noise`` adds Gaussian noise of that scale to the joint part of each action, both from a
    generator seeded with ``seed``: the demo stays a function of its seed.
    """
    env = env if env is not None else gym.make(env_id)
    unwrapped = env.unwrapped
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng([seed, 0x5EED])
    expert = ScriptedExpert(env, varied_config(rng) if vary else None)
    states = [unwrapped.robot.skill_state(unwrapped.data)]
    observations = [obs["observation"]]
    actions, rewards, labels = [], [], []
    while True:
        action = expert.act(obs)
        if action_noise:
            action[:-1] = np.clip(action[:-1] + rng.normal(0.0, action_noise, action.shape[0] - 1), -1.0, 1.0)
        labels.append(SKILL_LABELS.index(expert.skill))
        obs, reward, terminated, truncated, info = env.step(action)
        actions.append(action)
        rewards.append(reward)
        states.append(unwrapped.robot.skill_state(unwrapped.data))
        observations.append(obs["observation"])
        if terminated or truncated:
            break
    dones = np.zeros(len(actions), dtype=np.int8)
    dones[-1] = 1
    return Demo(
        env_id=env_id,
        seed=seed,
        skill_states=np.asarray(states),
        actions=np.asarray(actions, dtype=np.float64),  # exactly what was stepped: replays reproduce the demo
        observations=np.asarray(observations),
        rewards=np.asarray(rewards),
        dones=dones,
        labels=np.asarray(labels, dtype=np.int16),
        success=bool(info["is_success"]),
    )
