"""Shared fixtures of the benchmark tests: tiny labelled corpora with untrained skill models."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import torch

from skill_envs.data import CorpusDemo, Trajectory, write_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.robots import get_robot_spec
from skill_envs.skills import ActionMapping, Normaliser, SkillModel, SkillModelConfig
from skill_envs.skills.networks import VariationalSegmenter


def make_tiny_robot(tmp_path: Path, robot: str, seed: int, demos: int = 8,
                    steps: tuple[int, int] = (30, 45)) -> tuple[str, str]:
    """``("Robot=corpus.hdf5", "Robot=model.pt")``: a tiny labelled Reach corpus (random-walk skill states
    from the robot's home pose, 4 labelled segments per demo; each demo with the env id and seed that
    ``collect`` records) and an untrained skill model with a segmenter."""
    torch.manual_seed(seed)
    normaliser = Normaliser(np.full(8, -3.0), np.full(8, 3.0), np.full(8, 0.01))
    model = SkillModel(SkillModelConfig(robot=robot), normaliser, ActionMapping(), segmenter=VariationalSegmenter(8))
    model_path = model.save(tmp_path / f"{robot}.pt")
    rng = np.random.default_rng(seed)
    home = np.append(get_robot_spec(robot).home, 1.0)
    written = []
    for i in range(demos):
        n = int(rng.integers(*steps))
        states = home + np.cumsum(rng.normal(0, 0.01, (n, 8)), axis=0)
        states[:, 7] = np.clip(states[:, 7], 0, 1)
        labels = np.repeat(np.arange(4), int(np.ceil(n / 4)))[:n]
        traj = Trajectory(states, task="Reach", robot=robot, source="skill_envs", labels=labels)
        written.append(CorpusDemo(traj, attrs={"env_id": f"SkillEnvs/Reach-{robot}-v0", "seed": i}))
    corpus = write_corpus(tmp_path / f"{robot}.hdf5", written, robot=robot, env_args={}, label_names=SKILL_LABELS)
    return f"{robot}={corpus}", f"{robot}={model_path}"


@pytest.fixture
def tiny_robot() -> Callable[..., tuple[str, str]]:
    """:func:`make_tiny_robot`, for tests that build their own pairs."""
    return make_tiny_robot
