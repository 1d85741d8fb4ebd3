"""Record scripted-expert demonstrations: per step the skill state, action, observation, reward, skill label
and skill-instance (segment) index.

A demonstration is one seeded episode of :class:`~skill_envs.expert.ScriptedExpert` in a low-level env
(or of a directed skill program, :func:`record_program_demo`). The per-step skill label is the name of
the primitive that chose the action, the segment index counts the skill instances (a new one at every
skill start, also where two instances of one skill follow each other); both are ground truth for
evaluation only (no learner sees them).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from skill_envs.directed import DIRECTED_TASKS, MAX_PROGRAM_STEPS, ProgramRunner, Trace, observe
from skill_envs.expert import ScriptedExpert, varied_config

SKILL_LABELS: tuple[str, ...] = (
    "reach", "descend", "push", "lift", "retreat", "rest",
    # directed-task repertoire (skill_envs.repertoire), appended: indices above stay valid
    "grasp", "place", "push_left", "push_right", "push_forward", "slide", "rotate_wrist", "return_to_rest",
)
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
    task_name: str | None = None  # directed task (record_program_demo); None: the env id's task
    segments: np.ndarray | None = None  # (T,): skill-instance index of each action, 0, 1, ... in order

    @property
    def task(self) -> str:
        if self.task_name is not None:
            return self.task_name
        return self.env_id.split("/")[-1].split("-")[0]


@dataclass
class _Rollout:
    """What one recorded episode collects, step by step."""

    states: list
    observations: list
    actions: list
    rewards: list
    labels: list
    instances: list  # the policy's skill-instance id per step (renumbered 0, 1, ... by _demo)
    info: dict


def _roll_out(env: gym.Env, obs: dict, policy, rng: np.random.Generator, action_noise: float, on_step=None,
              stop=None) -> _Rollout:
    """Step ``env`` with ``policy()`` -> ``(action or None, skill name, skill-instance id)`` until it ends,
    the policy stops, or ``stop(info)`` (checked after each step) says so.

    ``action_noise`` adds seeded Gaussian noise to the joint part of each action; ``on_step()`` runs
    after every step (and once before the first), e.g. to trace the state for a success test.
    """
    unwrapped = env.unwrapped
    out = _Rollout([unwrapped.robot.skill_state(unwrapped.data)], [obs["observation"]], [], [], [], [], {})
    if on_step:
        on_step()
    while True:
        action, skill, instance = policy(obs)
        if action is None:
            break
        if action_noise:
            action[:-1] = np.clip(action[:-1] + rng.normal(0.0, action_noise, action.shape[0] - 1), -1.0, 1.0)
        out.labels.append(SKILL_LABELS.index(skill))
        out.instances.append(instance)
        obs, reward, terminated, truncated, out.info = env.step(action)
        out.actions.append(action)
        out.rewards.append(reward)
        out.states.append(unwrapped.robot.skill_state(unwrapped.data))
        out.observations.append(obs["observation"])
        if on_step:
            on_step()
        if terminated or truncated or (stop is not None and stop(out.info)):
            break
    return out


def segment_indices(labels, instances) -> np.ndarray:
    """Per-step segment index 0, 1, ...: a new segment wherever the instance id or the label changes."""
    labels, instances = np.asarray(labels), np.asarray(instances)
    if labels.size == 0:
        return np.zeros(0, dtype=np.int32)
    change = (np.diff(labels) != 0) | (np.diff(instances) != 0)
    return np.concatenate([[0], np.cumsum(change)]).astype(np.int32)


def _demo(env_id: str, seed: int, rollout: _Rollout, success: bool, task_name: str | None = None) -> Demo:
    steps = len(rollout.actions)
    dones = np.zeros(steps, dtype=np.int8)
    dones[-1:] = 1
    return Demo(
        env_id=env_id,
        seed=seed,
        skill_states=np.asarray(rollout.states),
        # float64, exactly what was stepped: replaying the actions reproduces the demo
        actions=np.asarray(rollout.actions, dtype=np.float64).reshape(steps, -1),
        observations=np.asarray(rollout.observations),
        rewards=np.asarray(rollout.rewards, dtype=np.float64),
        dones=dones,
        labels=np.asarray(rollout.labels, dtype=np.int16),
        success=success,
        task_name=task_name,
        segments=segment_indices(rollout.labels, rollout.instances),
    )


POST_SUCCESS_STEPS = 4
"""Steps :func:`record_demo` keeps recording after the task is first solved (if the expert's motion is
finished by then; otherwise until it is)."""


def record_demo(
    env_id: str,
    seed: int,
    env: gym.Env | None = None,
    *,
    vary: bool = False,
    action_noise: float = 0.0,
    full_episode: bool = False,
    post_success_steps: int = POST_SUCCESS_STEPS,
) -> Demo:
    """Run the expert for one episode of ``env_id`` reset with ``seed`` and record it.

    The recording ends at the first step that is at least ``post_success_steps`` after the task was
    first solved (``info["is_success"]``) and at which the task is solved and the expert's motion is
    finished (:attr:`ScriptedExpert.finished`: at the block in Reach, risen off the blocks in Push and
    Slide), or at the env's time limit; ``full_episode`` records up to the time limit instead (the
    expert then holds its last pose, in repeated instances of its last skill). ``success`` is
    ``info["is_success"]`` at the last recorded step.

    ``vary`` draws the expert's speeds, heights and arm posture (:func:`varied_config`) and
    ``action_noise`` adds Gaussian noise of that scale to the joint part of each action, both from a
    generator seeded with ``seed``: the demo stays a function of its seed.
    """
    if post_success_steps < 0:
        raise ValueError(f"post_success_steps={post_success_steps}; pass 0 or more")
    env = env if env is not None else gym.make(env_id)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng([seed, 0x5EED])
    expert = ScriptedExpert(env, varied_config(rng) if vary else None)
    solved_at: list[int] = []  # step count when the task was first solved
    steps = [0]

    def policy(obs):
        action = expert.act(obs)
        return action, expert.step_skill, expert.segment

    def stop(info) -> bool:
        steps[0] += 1
        solved = bool(info.get("is_success", False))
        if solved and not solved_at:
            solved_at.append(steps[0])
        return solved and expert.finished and steps[0] >= solved_at[0] + post_success_steps

    rollout = _roll_out(env, obs, policy, rng, action_noise, stop=None if full_episode else stop)
    return _demo(env_id, seed, rollout, bool(rollout.info.get("is_success", False)))


def record_program_demo(
    task_name: str,
    robot: str,
    seed: int,
    env: gym.Env | None = None,
    *,
    vary: bool = False,
    action_noise: float = 0.0,
) -> Demo:
    """Run the directed task ``task_name`` (:data:`skill_envs.directed.DIRECTED_TASKS`) on ``robot`` for one
    episode of its scene env reset with ``seed`` and record it as :func:`record_demo` does.

    The episode ends when the program's last skill finishes (or the env truncates: pass an ``env``
    whose time limit is at least :data:`~skill_envs.directed.MAX_PROGRAM_STEPS`, or none). ``success`` is
    the program's own test; ``Demo.task`` is ``task_name``. ``vary`` draws the motion backend's arm
    posture (:func:`varied_config`) and the program's free choices (e.g. the wrist's turning sense), and
    ``action_noise`` adds Gaussian noise to the joint part of each action, both from a generator seeded
    with ``seed``.
    """
    if task_name not in DIRECTED_TASKS:
        raise KeyError(f"unknown directed task {task_name!r}; known: {sorted(DIRECTED_TASKS)}")
    task = DIRECTED_TASKS[task_name]
    env_id = task.env_id(robot)
    env = env if env is not None else gym.make(env_id, max_episode_steps=MAX_PROGRAM_STEPS)
    unwrapped = env.unwrapped
    scene_task = env_id.split("/")[-1].split("-")[0]
    if unwrapped.robot.name != robot or unwrapped.task.name != scene_task:
        raise ValueError(
            f"{task_name} on {robot} runs in {env_id}; the env given is {unwrapped.task.name} on {unwrapped.robot.name}"
        )
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng([seed, 0x5EED])
    runner = ProgramRunner(task, env, varied_config(rng) if vary else None, rng if vary else None)
    traced = []
    rollout = _roll_out(env, obs, lambda obs: (runner.act(obs), runner.skill, runner.segment), rng, action_noise,
                        on_step=lambda: traced.append(observe(unwrapped)))
    eef, objects, yaw, gap = (np.asarray(column) for column in zip(*traced))
    trace = Trace(eef=eef, objects=objects, yaw=yaw, home_gap=gap, skills=[SKILL_LABELS[i] for i in rollout.labels])
    success = bool(task.success(trace)) and "physics_error" not in rollout.info
    return _demo(env_id, seed, rollout, success, task_name)


def segment_lengths(labels: np.ndarray) -> list[int]:
    """Lengths of the runs of equal consecutive values: of a demo's ``segments`` (one per skill instance),
    or of its ``labels`` (two instances of one skill in a row then count as one run)."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(labels)) + 1
    return np.diff(np.concatenate([[0], cuts, [labels.size]])).tolist()
