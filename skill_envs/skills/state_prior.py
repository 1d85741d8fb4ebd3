"""A state-conditioned skill prior ``p(z | s)`` (SPiRL's skill prior) and the action coordinates it defines.

The prior is a full-covariance Gaussian over a robot's skills given the robot's skill state (joints and
gripper) where the skill starts, fitted to the skills its skill model encodes from the corpus. It reads the
robot's own state only, never the task's goal, so an action's skill does not change when hindsight
relabelling swaps the goal. ``SkillEnv(skill_action="prior")`` acts in its coordinates:
``z = mean(s) + scale_tril(s) @ u``; a box in ``u`` holds the skills the corpus used from states like ``s``.

A prior file belongs to one skill model file: it records that file's sha256, and :func:`load_state_prior`
refuses a prior whose model is not the one given. :func:`agents.state_prior.train_state_prior` writes them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.distributions import MultivariateNormal

from skill_envs.common import atomic_path
from skill_envs.skills.model import SkillModel, SkillModelError, load_model_companion

PRIORS_DIR = Path(__file__).parent / "priors"
FORMAT = "skill_envs.state_prior/1"
MIN_STD = 1e-3


class StatePriorError(SkillModelError):
    """A prior file that is missing, malformed, or fitted to another skill model."""


class StatePriorNet(nn.Module):
    """MLP: normalised skill state ``(B, state_dim)`` -> Gaussian ``mean (B, z_dim)``, ``scale_tril (B, z_dim, z_dim)``."""

    def __init__(self, state_dim: int, z_dim: int, hidden: int = 256, layers: int = 2):
        super().__init__()
        self.state_dim, self.z_dim, self.hidden, self.layers = state_dim, z_dim, hidden, layers
        blocks: list[nn.Module] = []
        width = state_dim
        for _ in range(layers):
            blocks += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        self.trunk = nn.Sequential(*blocks)
        self.mean = nn.Linear(width, z_dim)
        self.tril = nn.Linear(width, z_dim * (z_dim + 1) // 2)
        rows, cols = torch.tril_indices(z_dim, z_dim)
        self.register_buffer("_rows", rows, persistent=False)
        self.register_buffer("_cols", cols, persistent=False)

    def forward(self, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(states)
        flat = self.tril(h)
        tril = flat.new_zeros(*flat.shape[:-1], self.z_dim, self.z_dim)
        tril[..., self._rows, self._cols] = flat
        diagonal = nn.functional.softplus(torch.diagonal(tril, dim1=-2, dim2=-1)) + MIN_STD
        tril = torch.tril(tril, diagonal=-1) + torch.diag_embed(diagonal)
        return self.mean(h), tril

    def distribution(self, states: torch.Tensor) -> MultivariateNormal:
        mean, tril = self(states)
        return MultivariateNormal(mean, scale_tril=tril)


class StatePrior:
    """``p(z | s)`` of one skill model: ``to_skill(s, u)`` / ``to_action(s, z)`` convert coordinates."""

    def __init__(self, net: StatePriorNet, model: SkillModel, model_sha256: str | None, provenance: dict | None = None):
        if net.state_dim != model.config.state_dim or net.z_dim != model.z_dim:
            raise StatePriorError(
                f"prior of state_dim {net.state_dim}, z_dim {net.z_dim} does not fit the {model.robot} skill model "
                f"(state_dim {model.config.state_dim}, z_dim {model.z_dim})")
        self.net = net.eval()
        self.model = model
        self.model_sha256 = model_sha256
        self.provenance = provenance or {}
        self.file_sha256: str | None = None

    @property
    def robot(self) -> str:
        return self.model.robot

    @torch.no_grad()
    def params(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw skill states ``(..., state_dim)`` -> ``mean (..., z_dim)``, ``scale_tril (..., z_dim, z_dim)``."""
        mean, tril = self.net(self._normalised(states))
        return mean.double().numpy(), tril.double().numpy()

    def _normalised(self, states: np.ndarray) -> torch.Tensor:
        """Raw skill states -> the network's input (the skill model's normalisation), shape checked."""
        states = np.asarray(states, dtype=np.float64)
        if states.shape[-1] != self.net.state_dim:
            raise ValueError(f"skill states of shape {states.shape}; expected (..., {self.net.state_dim}) for "
                             f"{self.robot}")
        return torch.as_tensor(self.model.normaliser.state(states), dtype=torch.float32)

    def to_skill(self, states: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Prior coordinates ``u`` at skill states ``states`` -> skills ``z = mean(s) + scale_tril(s) @ u``."""
        mean, tril = self.params(states)
        return mean + np.einsum("...ij,...j->...i", tril, np.asarray(u, dtype=np.float64))

    def to_action(self, states: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Skills ``z`` at ``states`` -> their prior coordinates ``u`` (the inverse of :meth:`to_skill`)."""
        mean, tril = self.params(states)
        centred = np.asarray(z, dtype=np.float64) - mean
        return np.linalg.solve(tril, centred[..., None])[..., 0]

    @torch.no_grad()
    def log_prob(self, states: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``log p(z | s)`` per row (nats)."""
        return self.net.distribution(self._normalised(states)).log_prob(torch.as_tensor(z, dtype=torch.float32)).double().numpy()

    def save(self, path: str | os.PathLike) -> Path:
        """Weights, shape and the skill model's sha256 in one file, written atomically."""
        path = Path(path)
        blob = {"format": FORMAT, "robot": self.robot, "model_sha256": self.model_sha256 or "",
                "shape": json.dumps({"state_dim": self.net.state_dim, "z_dim": self.net.z_dim,
                                     "hidden": self.net.hidden, "layers": self.net.layers}),
                "provenance": json.dumps(self.provenance), "weights": self.net.state_dict()}
        with atomic_path(path) as tmp:
            torch.save(blob, tmp)
        return path


def shipped_prior_path(robot: str) -> Path:
    return PRIORS_DIR / f"{robot}.pt"


def load_state_prior(path: str | os.PathLike, model: SkillModel) -> StatePrior:
    """Read a prior file for ``model``; :class:`StatePriorError` names what is wrong with it.

    Read with ``torch.load(weights_only=True)`` (no code runs from the file). The file's recorded skill model
    sha256 must equal ``model.file_sha256``: a prior fitted to other skills would map actions to wrong ones.
    """
    def build(blob: dict) -> StatePrior:
        net = StatePriorNet(**json.loads(blob["shape"]))
        net.load_state_dict(blob["weights"])
        return StatePrior(net, model, blob["model_sha256"] or None, json.loads(blob["provenance"]))

    train = f"skill-bench train-prior --robot {model.robot}"
    _, prior, prior.file_sha256 = load_model_companion(
        path, model, file_format=FORMAT, kind="state prior", error=StatePriorError, build=build,
        missing=f"train one with `{train}`, or use skill_action='whitened' (the model's state-independent prior)",
        retrain=f"retrain it with `{train}`",
        mismatch=f"retrain the prior for this model (`{train} --model <model file>`)")
    return prior
