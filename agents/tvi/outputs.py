"""What a TVI run writes besides the model's weights, shared by both recipes (:mod:`agents.tvi.train` and
:mod:`agents.tvi.reference`): its resumable checkpoint, the model's skill bound and its provenance."""

from __future__ import annotations

import json
import os
import platform
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from agents.tvi.config import TVIConfig
from skill_envs.common import atomic_path, atomic_write_text, git_commit
from skill_envs.skills.model import SkillModel


def save_checkpoint(blob: dict, path: Path) -> None:
    """``torch.save`` of a checkpoint ``blob``, atomically (a killed run never leaves half a checkpoint)."""
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)


def training_provenance(cfg: TVIConfig, command: str, train_demos: int, valid_demos: int, state: dict) -> dict:
    """What a trained model file records of its run (``state``: the loop's iteration, elapsed, history)."""
    return {
        "command": command, "commit": git_commit(short=True) or "unknown", "seed": cfg.seed,
        "corpus": str(cfg.corpus), "train_demos": train_demos, "valid_demos": valid_demos,
        "iterations": state["iteration"], "train_seconds": round(state["elapsed"], 1),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus",
        "tvi_config": asdict(cfg), "history": state["history"][-5:],
    }


def write_provenance(run_dir: Path, provenance: dict, history: list[dict]) -> Path:
    """``<run_dir>/provenance.json``: the model file's provenance with the run's whole validation history."""
    return atomic_write_text(run_dir / "provenance.json",
                             json.dumps({**provenance, "history": history}, indent=2, default=str))


def skill_bound(model: SkillModel, trajectories, max_trajectories: int = 300) -> float:
    """Bound of the skill-latent action space: 1.1 x the 99.5th percentile of |z| over encoded demos."""
    z = np.concatenate([model.encode(t.skill_states)[0] for t in trajectories[:max_trajectories] if len(t) > 2])
    return float(max(1.0, round(1.1 * np.percentile(np.abs(z), 99.5), 1)))
