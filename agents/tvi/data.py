"""TVI's view of a corpus: normalised state/action arrays, random segments, and length-bucketed batches."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from skill_envs.data import Trajectory
from skill_envs.skills.model import ActionMapping, Normaliser

SEGMENT_LENGTHS = (12, 13, 14, 15, 16)
SEGMENT_PROBS = (0.1, 0.2, 0.4, 0.2, 0.1)
"""Pre-training segment lengths and their probabilities (TVI's 12-16 step segments, centred on the
14-step skill length)."""


def fit_normaliser(trajectories: list[Trajectory]) -> Normaliser:
    """Min-max state statistics and the per-dimension std of normalised state differences."""
    states = np.concatenate([t.skill_states for t in trajectories])
    low, high = states.min(0), states.max(0)
    partial = Normaliser(low, high, np.ones_like(low))
    deltas = np.concatenate([np.diff(partial.state(t.skill_states), axis=0) for t in trajectories])
    return Normaliser(low, high, np.maximum(deltas.std(0), 1e-4))


def fit_action_mapping(trajectories: list[Trajectory], env_action_scale: float = 0.1) -> ActionMapping:
    """Least-squares joint gain of the servos (realised change / commanded change) from demos that store
    the env's own actions; the default mapping when none do (e.g. MIME / Roboturk files)."""
    commanded, realised, gripper = [], [], []
    for traj in trajectories:
        if traj.actions.shape[1] != 8 or traj.actions.shape[0] != len(traj) - 1:
            continue
        commanded.append(env_action_scale * traj.actions[:, :7])
        deltas = np.diff(traj.skill_states, axis=0)
        realised.append(deltas[:, :7])
        gripper.append(np.abs(deltas[:, 7]))
    if not commanded:
        return ActionMapping(env_action_scale=env_action_scale)
    c, r = np.concatenate(commanded), np.concatenate(realised)
    gain = np.clip((c * r).sum(0) / np.maximum((c * c).sum(0), 1e-12), 0.05, 1.0)
    # the opening jitters by ~1e-3 while held; a real open/close moves it by ~0.1 a step
    threshold = max(0.01, 0.3 * float(np.percentile(np.concatenate(gripper), 99)))
    return ActionMapping(gain, env_action_scale, threshold)


@dataclass
class Prepared:
    """One trajectory as TVI sees it: normalised states ``s_0..s_{T-1}`` and actions ``a_0..a_{T-1}``."""

    states: np.ndarray  # (T, D) float32
    actions: np.ndarray  # (T, D) float32, a_t = (s_{t+1} - s_t) normalised
    labels: np.ndarray | None  # (T,) ground truth, evaluation only

    def __len__(self) -> int:
        return len(self.actions)


def prepare(trajectories: list[Trajectory], normaliser: Normaliser, min_steps: int = 2) -> list[Prepared]:
    out = []
    for traj in trajectories:
        if len(traj) - 1 < min_steps:
            continue
        states = normaliser.state(traj.skill_states).astype(np.float32)
        actions = normaliser.action(np.diff(traj.skill_states, axis=0)).astype(np.float32)
        labels = None if traj.labels is None else np.asarray(traj.labels[:-1])
        out.append(Prepared(states[:-1], actions, labels))
    return out


def segment_batch(data: list[Prepared], batch_size: int, rng: np.random.Generator):
    """Random segments of 12-16 steps: ``states, actions, prev_actions`` (B, 16, D) and ``mask`` (B, 16)."""
    max_len = max(SEGMENT_LENGTHS)
    dim = data[0].states.shape[1]
    states = np.zeros((batch_size, max_len, dim), np.float32)
    actions = np.zeros_like(states)
    mask = np.zeros((batch_size, max_len), np.float32)
    for row in range(batch_size):
        traj = data[rng.integers(len(data))]
        length = min(int(rng.choice(SEGMENT_LENGTHS, p=SEGMENT_PROBS)), len(traj))
        start = int(rng.integers(len(traj) - length + 1))
        states[row, :length] = traj.states[start:start + length]
        actions[row, :length] = traj.actions[start:start + length]
        mask[row, :length] = 1.0
    prev = np.zeros_like(actions)
    prev[:, 1:] = actions[:, :-1]
    return tuple(torch.from_numpy(a) for a in (states, actions, prev, mask))


def length_batches(data: list[Prepared], batch_size: int, rng: np.random.Generator) -> list[np.ndarray]:
    """One epoch of trajectory indices, batched by similar length (sorted, chunked, shuffled chunks)."""
    order = np.argsort([len(d) + rng.random() for d in data], kind="stable")
    batches = [order[i:i + batch_size] for i in range(0, len(order), batch_size)]
    return [batches[i] for i in rng.permutation(len(batches))]


def pad_trajectories(data: list[Prepared], index: np.ndarray):
    """Whole trajectories padded to the longest: ``states, actions`` (B, T, D), ``mask`` (B, T)."""
    chosen = [data[i] for i in index]
    steps = max(len(d) for d in chosen)
    dim = chosen[0].states.shape[1]
    states = np.zeros((len(chosen), steps, dim), np.float32)
    actions = np.zeros_like(states)
    mask = np.zeros((len(chosen), steps), np.float32)
    for row, d in enumerate(chosen):
        states[row, : len(d)] = d.states
        actions[row, : len(d)] = d.actions
        mask[row, : len(d)] = 1.0
    return torch.from_numpy(states), torch.from_numpy(actions), torch.from_numpy(mask)
