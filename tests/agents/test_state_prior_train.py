"""Fitting the state prior: state-dependent skills give a prior below the state-independent one's NLL."""

from __future__ import annotations

import numpy as np
import pytest

from agents.state_prior import StatePriorConfig, skill_pairs, train_state_prior
from skill_envs.data import Trajectory, read_corpus, write_corpus
from skill_envs.skills.model import load_skill_model
from skill_envs.skills.state_prior import load_state_prior


def _corpus(path, n=300, steps=42, seed=0):
    """Demos whose motion is decided by where they start: joint 0 below zero moves joint 1 one way, above zero
    the other way (so the skill is predictable from the start state, not from the corpus's mix)."""
    rng = np.random.default_rng(seed)
    trajs = []
    for i in range(n):
        states = np.zeros((steps + 1, 8))
        side = 1.0 if i % 3 else -1.0
        states[0, :7] = rng.normal(0, 0.05, 7)
        states[0, 0] = 0.4 * side
        states[:, 7] = 0.04
        velocity = rng.uniform(-0.02, 0.02, 7)  # every joint drifts at its own speed ...
        velocity[1] = side * rng.uniform(0.01, 0.03)  # ... but joint 1's direction is the start state's side
        for t in range(steps):
            states[t + 1, :7] = states[t, :7] + velocity + rng.normal(0, 0.002, 7)
        actions = np.zeros((steps, 8))
        actions[:, :7] = velocity / 0.05
        actions[:, 7] = -1.0
        trajs.append(Trajectory(states, actions=actions, task="synthetic", robot="Sawyer", source="skill_envs"))
    write_corpus(path, trajs, robot="Sawyer", env_args={})


def test_fitted_prior_beats_the_state_independent_one_and_loads(tmp_path):
    _corpus(tmp_path / "c.hdf5")
    config = StatePriorConfig(robot="Sawyer", corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / "p.pt"),
                              iterations=500, batch_size=64, hidden=64, layers=2)
    path, metrics = train_state_prior(config, command="test")
    assert metrics["valid_skills"] > 0 and metrics["train_skills"] > metrics["valid_skills"]
    assert metrics["valid_nll"] < metrics["marginal_valid_nll"] - 1.0, metrics
    assert metrics["history"][-1]["valid_nll"] < metrics["history"][0]["valid_nll"]
    model = load_skill_model("Sawyer")
    prior = load_state_prior(path, model)
    assert prior.provenance["command"] == "test" and prior.model_sha256 == model.file_sha256
    # the state matters: each skill is likelier under its own start state than under one of the other side
    states, skills = skill_pairs(model, [t.skill_states for t in read_corpus(tmp_path / "c.hdf5").trajectories])
    swapped = states.copy()
    swapped[:, 0] = -swapped[:, 0]
    assert (prior.log_prob(states, skills) > prior.log_prob(swapped, skills)).mean() > 0.9


def test_same_seed_same_prior(tmp_path):
    _corpus(tmp_path / "c.hdf5", n=20)
    runs = []
    for name in ("a", "b"):
        config = StatePriorConfig(robot="Sawyer", corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / f"{name}.pt"),
                                  iterations=20, batch_size=16, hidden=16, layers=1)
        runs.append(train_state_prior(config)[1]["valid_nll"])
    assert runs[0] == runs[1]


def test_bad_settings_and_missing_corpus_name_the_fix(tmp_path):
    with pytest.raises(ValueError, match="iterations=0"):
        StatePriorConfig(iterations=0)
    with pytest.raises(FileNotFoundError, match="skill-bench collect --robot Sawyer"):
        train_state_prior(StatePriorConfig(robot="Sawyer", corpus=str(tmp_path / "none.hdf5"), out=str(tmp_path / "p.pt")))


def test_card_lists_each_prior_with_its_numbers(tmp_path):
    from agents.state_prior import write_card

    _corpus(tmp_path / "c.hdf5", n=20)
    config = StatePriorConfig(robot="Sawyer", corpus=str(tmp_path / "c.hdf5"), out=str(tmp_path / "Sawyer.pt"),
                              iterations=10, batch_size=16, hidden=16, layers=1)
    _, metrics = train_state_prior(config, command="skill-bench train-prior --robot Sawyer")
    card = write_card(tmp_path).read_text()
    row = next(line for line in card.splitlines() if line.startswith("| Sawyer.pt"))
    assert f"{metrics['valid_nll']:.2f}" in row and f"{metrics['marginal_valid_nll']:.2f}" in row
    assert "`skill-bench train-prior --robot Sawyer`" in row and "not recorded" not in row
