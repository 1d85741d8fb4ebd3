"""The settings of a TVI run (:class:`TVIConfig`) and the named recipes the shipped models were made with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from skill_envs.skills.model import SkillArchitecture


@dataclass
class TVIRun:
    """What a TVI run reads and writes, and its seed (the first fields of :class:`TVIConfig`)."""

    corpus: str
    """Demonstration corpus (HDF5 written by ``skill-bench collect``)."""
    out: str
    """Where the trained skill model file is written."""
    run_dir: str = "runs/tvi"
    """Checkpoints and tensorboard logs."""
    seed: int = 0
    """Seed of every random choice (segments, batches, noise, initial weights)."""


@dataclass
class TVIConfig(SkillArchitecture, TVIRun):
    """Everything a TVI run depends on; the run folder's checkpoint is only resumed with the same config.

    Its fields, in order: the :class:`TVIRun` ones, the architecture of the written model
    (:class:`~skill_envs.skills.model.SkillArchitecture`, with its defaults except the termination network's
    size below), then the training settings. ``policy_type="reference"`` (:mod:`agents.tvi.reference`) trains
    only the ``pretrain_iterations`` stage, on demos that store the env's actions; ``encoder_type="flat"``
    needs it.
    """

    segmenter_hidden: int = field(default=32, kw_only=True)
    """Hidden size of the joint stage's termination network, smaller than a stored model's default (not in
    the paper: its encoder is also this network; see the module docstring)."""
    segmenter_layers: int = field(default=2, kw_only=True)
    """Layers of the termination network."""
    kl_weight: float = 1e-3
    """Weight of KL(q(z) || N(0, I)) (paper: 1e-3 MIME, 1e-4 Roboturk)."""
    lr: float = 1e-4
    """Adam learning rate of pre-training (paper: 1e-4)."""
    grad_clip: float = 1.0
    """Largest gradient norm per update (0: no clipping). Without it, lr 1e-3 spiked the validation NLL
    from -7.5 to +3.0 within 1,000 iterations in our Sawyer run."""
    joint_lr: float = 1e-4
    """Adam learning rate of the joint stage."""
    batch_size: int = 32
    """Segments (pre-training) or trajectories (joint stage) per batch."""
    pretrain_iterations: int = 12000
    """Pre-training iterations."""
    joint_iterations: int = 3000
    """Joint-stage iterations (0: ship the pre-training model, fixed-length segments)."""
    epsilon_start: float = 0.3
    """Epsilon-greedy probability of a random free ``b_t`` at the joint stage's start."""
    epsilon_end: float = 0.1
    """... and after ``epsilon_epochs`` epochs."""
    epsilon_epochs: int = 200
    """Epochs over which epsilon decays linearly (clipped to the run's length)."""
    baseline_beta: float = 0.9
    """Moving-average factor of the REINFORCE baseline."""
    train_policy_in_joint: bool = False
    """Also update the low-level policy in the joint stage (frozen by default)."""
    corrective_noise: float = 0.0
    """Ours, not the paper's (0: off). Pre-training feeds the policy states perturbed by a random walk whose
    steps have this std (in units of each dimension's per-step std) and asks for the corrective action
    back to the demo's next state (DART-like labels from the demo alone): the policy learns to undo its
    own closed-loop drift. The encoder still sees the clean segment."""
    start_noise: float = 0.0
    """Reference recipe: std (rad) of the noise on the decoder's start joints, the targets kept the demo's
    (0: off; see :func:`agents.tvi.reference.reference_batch`)."""
    threads: int = 1
    """torch intra-op threads (1 is fastest for these small LSTMs; run robots in parallel instead)."""
    checkpoint_every: int = 500
    """Iterations between checkpoints."""
    log_every: int = 50
    """Iterations between tensorboard scalars."""
    valid_every: int = 500
    """Iterations between validation NLLs."""


RECIPES: dict[str, dict[str, Any]] = {
    "paper": {"config": {}, "segmentation": "learned"},
    "shipped": {"config": {"policy_type": "reference", "encoder_type": "flat", "lr": 1e-3, "joint_iterations": 0,
                           "pretrain_iterations": 24000, "batch_size": 128, "decoder_hidden": 512,
                           "start_noise": 0.01, "valid_every": 2000, "checkpoint_every": 2000},
                "segmentation": "fixed"},
    "lstm": {"config": {"lr": 1e-3, "joint_iterations": 1000, "corrective_noise": 0.5}, "segmentation": "fixed"},
}
"""Named training recipes: :class:`TVIConfig` overrides plus the written model's ``segmentation``.

``paper`` is the paper's settings (the config defaults: TVI's LSTM policy, learned segments). ``shipped`` is
what the models in ``skill_envs/skills/models`` were trained with (``tests/skill_envs/test_skill_envs.py`` checks their
stored configs against it): the reference recipe (:mod:`agents.tvi.reference`: servo-target references
decoded from ``(s_0, z)``, a flat segment encoder, decoder noise on the start state), fixed 14-step skills.
``lstm`` is the first shipped models' recipe (TVI's LSTM policy with corrective noise 0.5, Adam 1e-3,
1,000 joint iterations, fixed segments): the corrective noise cut its closed-loop joint error on held-out
demos 3-6x (0.296 / 0.095 / 0.080 -> 0.050 / 0.027 / 0.020 rad, Sawyer / BaxterLeft / BaxterRight), but its
skills replayed the expert's Push and Slide demos in 5-30% of episodes (issue 16); the reference recipe's
replay numbers are in the leaderboard's ``skill_replay`` section.
"""


def recipe_config(recipe: str, **fields: Any) -> tuple[TVIConfig, str]:
    """``(TVIConfig, segmentation)`` of a named recipe; ``fields`` (corpus, out, ...) override it."""
    if recipe not in RECIPES:
        raise ValueError(f"unknown TVI recipe {recipe!r}; choose one of {sorted(RECIPES)}")
    chosen = RECIPES[recipe]
    return TVIConfig(**{**chosen["config"], **fields}), chosen["segmentation"]
