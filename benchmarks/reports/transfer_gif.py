"""GIF of a task strategy and its zero-shot translation: the source policy on the source robot (left) beside
the same policy driving the target robot through the translator (right), closed loop, one evaluation seed.

Frames come from the low-level env (``render_mode="rgb_array"``) every ``every``-th low-level step inside the
skill steps, sparse by default; each half is 320x240 (the GIF 640 px wide), rendered with the backend
:mod:`skill_envs.rendering` picks (EGL first). Used by ``skill-bench transfer --gif``; callable on its own::

    from benchmarks.reports.transfer_gif import write_transfer_gif
    write_transfer_gif("runs/transfer/policies/BaxterRight/Push/ep500-seed0/policy.zip",
                       "BaxterRight", "Sawyer", "Push", translator, "push.gif")
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from agents.hrl import load_policy, policy_actor
from agents.transfer import task_skill_env, translated_task_env
from skill_envs.common import atomic_path


def record_frames(
    env, act: Callable[[Any, int, int], np.ndarray], seed: int, every: int = 2, infos: list | None = None
) -> tuple[list[np.ndarray], float]:
    """Runs one episode of a skill env (any wrappers) with ``act``; returns its frames and return.

    A frame after the reset, then one every ``every`` low-level steps (the skill env's low-level env is
    rendered from inside its skill steps). ``infos``, when given, receives the last step's info.
    """
    low = env.unwrapped.low_level
    frames: list[np.ndarray] = []
    count = 0
    original = low.step

    def rendering_step(action):
        nonlocal count
        out = original(action)
        count += 1
        if count % every == 0:
            frames.append(np.asarray(low.render()).copy())
        return out

    obs, _ = env.reset(seed=seed)
    frames.append(np.asarray(low.render()).copy())
    low.step = rendering_step
    total, step = 0.0, 0
    try:
        while True:
            obs, reward, terminated, truncated, info = env.step(act(obs, 0, step))
            total += float(reward)
            step += 1
            if terminated or truncated:
                if infos is not None:
                    infos.append(info)
                break
    finally:
        del low.step
    return frames, total


def side_by_side(left: list[np.ndarray], right: list[np.ndarray], labels: tuple[str, str]) -> list[np.ndarray]:
    """Pairs frames (the shorter run holds its last frame) with a label strip above each half."""
    n = max(len(left), len(right))
    out = []
    for i in range(n):
        a, b = left[min(i, len(left) - 1)], right[min(i, len(right) - 1)]
        height, width = a.shape[0], a.shape[1] + b.shape[1]
        canvas = Image.new("RGB", (width, height + 14), "white")
        canvas.paste(Image.fromarray(a), (0, 14))
        canvas.paste(Image.fromarray(b), (a.shape[1], 14))
        draw = ImageDraw.Draw(canvas)
        draw.text((3, 1), labels[0], fill="black")
        draw.text((a.shape[1] + 3, 1), labels[1], fill="black")
        out.append(np.asarray(canvas))
    return out


def write_transfer_gif(
    source_policy: str | os.PathLike,
    source: str,
    target: str,
    task: str,
    translator,
    path: str | os.PathLike,
    *,
    seed: int = 10_000,
    skill_models: dict[str, str] | None = None,
    every: int = 2,
    width: int = 320,
    height: int = 240,
    fps: int = 10,
) -> Path:
    """Writes the GIF (atomically) and returns its path."""
    skill_models = skill_models or {}
    render = {"render_mode": "rgb_array", "width": width, "height": height}
    source_env = task_skill_env(source, task, skill_models.get(source), **render)
    model = load_policy(source_policy, source_env.observation_space, source_env.action_space,
                        device="cpu")  # runs no code from the file; its settings are read from it as text
    act = policy_actor(model)
    target_env = translated_task_env(target, task, translator, skill_models.get(target),
                                     source_action_space=model.action_space, **render)
    try:
        left, source_return = record_frames(source_env, act, seed, every)
        right, target_return = record_frames(target_env, act, seed, every)
    finally:
        source_env.close()
        target_env.close()
    frames = side_by_side(left, right, (f"{source} (source) R={source_return:.1f}",
                                        f"{target} zero-shot R={target_return:.1f}"))
    return save_gif(frames, path, fps)


def save_gif(frames: list[np.ndarray], path: str | os.PathLike, fps: int = 10) -> Path:
    """Writes frames as a looping GIF, atomically; returns its path."""
    path = Path(path)
    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path, suffix=".tmp.gif") as tmp:  # a temp name the leftover cleaner (harness.locks) knows
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


__all__ = ["record_frames", "save_gif", "side_by_side", "write_transfer_gif"]
