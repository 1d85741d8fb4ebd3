"""An effect chart: skills addressed by what they do to the end effector, ``z = chart(s, e)``.

A skill's raw latent says nothing an agent can read about where the arm goes; the state prior's coordinates
(:mod:`skill_envs.skills.state_prior`) keep the agent on skills the corpus used but are as opaque. The chart
addresses a skill by its **effect** ``e``: the end effector's displacement over the skill (x, y, z, metres)
and the change of the gripper opening, each in units of ``cap``. An *action* of the chart is the displacement
in those units (``[-1, 1]``: up to the 95th percentile of the robot's play) and, as its fourth value, the
gripper opening the skill should end with (-1 closed, +1 open; the chart asks for the change from the opening
now, so every action is one the gripper can do). It holds two networks, both
reading the robot's skill state ``s`` where the skill starts (joints and gripper; never the task's goal or
objects, so hindsight relabelling stays exact):

* the **inverse** ``p(z | s, e)``, a Gaussian mixture (``torch.distributions.MixtureSameFamily``): the skills
  the robot ran from states like ``s`` that had effects like ``e``, one component per kind;
* the **forward** model ``e = f(s, z)``, an MLP: the effect a skill is predicted to have.

The chart's skill for an effect is, of the inverse's component means, the one whose forward-predicted effect
is nearest the one asked for (a skill the robot ran, not an average of unlike ones; measured on Sawyer's Reach
env, uniform actions: 1.2 / 1.1 / 1.2 tenths of a cap off in x / y / z against 1.4 / 1.2 / 1.9 for the most
probable component's mean). :meth:`EffectChart.to_action` writes a skill back as the action that asks for its
predicted effect.

Both are fitted (:func:`agents.effect_chart.train_effect_chart`) on the robot's own skill env: skills drawn from
its state prior, executed closed loop, each paired with the effect it had. ``SkillEnv(skill_action="effect")``
acts through the chart. A chart file belongs to one skill model file (its sha256 is recorded and checked).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

from skill_envs.common import atomic_path
from skill_envs.skills.model import SkillModel, SkillModelError, load_model_companion

CHARTS_DIR = Path(__file__).parent / "charts"
FORMAT = "skill_envs.effect_chart/1"
EFFECT_DIM = 4
"""End-effector displacement (x, y, z) over the skill, then the change of the gripper opening."""
LOG_STD_RANGE = (-7.0, 2.0)


class EffectChartError(SkillModelError):
    """A chart file that is missing, malformed, or fitted to another skill model."""


def _mlp(width_in: int, hidden: int, layers: int) -> nn.Sequential:
    blocks: list[nn.Module] = []
    for _ in range(layers):
        blocks += [nn.Linear(width_in, hidden), nn.ReLU()]
        width_in = hidden
    return nn.Sequential(*blocks)


class EffectChartNet(nn.Module):
    """The inverse mixture ``p(z | s, u)`` and the forward MLP ``u = f(s, z)`` over normalised inputs.

    ``s`` is the skill model's normalised skill state, ``u`` the effect in cap units (effect / cap; see
    :meth:`EffectChart.units` for an action's). Inputs are standardised by the fixed buffers ``*_shift`` /
    ``*_scale`` the trainer sets from its data."""

    def __init__(self, state_dim: int, z_dim: int, hidden: int = 256, layers: int = 2, components: int = 5):
        super().__init__()
        self.state_dim, self.z_dim, self.hidden = state_dim, z_dim, hidden
        self.layers, self.components = layers, components
        self.register_buffer("inverse_shift", torch.zeros(state_dim + EFFECT_DIM))
        self.register_buffer("inverse_scale", torch.ones(state_dim + EFFECT_DIM))
        self.register_buffer("forward_shift", torch.zeros(state_dim + z_dim))
        self.register_buffer("forward_scale", torch.ones(state_dim + z_dim))
        self.inverse_trunk = _mlp(state_dim + EFFECT_DIM, hidden, layers)
        self.inverse_head = nn.Linear(hidden, components * (1 + 2 * z_dim))
        self.forward_net = nn.Sequential(_mlp(state_dim + z_dim, hidden, layers), nn.Linear(hidden, EFFECT_DIM))

    def _inverse_params(self, states: torch.Tensor, units: torch.Tensor):
        """The mixture's ``logits (..., K)``, component ``means (..., K, z)`` and ``log_std (..., K, z)``."""
        x = (torch.cat([states, units], -1) - self.inverse_shift) * self.inverse_scale
        out = self.inverse_head(self.inverse_trunk(x))
        k, d = self.components, self.z_dim
        logits = out[..., :k]
        means = out[..., k:k + k * d].reshape(*out.shape[:-1], k, d)
        log_std = out[..., k + k * d:].reshape(*out.shape[:-1], k, d).clamp(*LOG_STD_RANGE)
        return logits, means, log_std

    def inverse(self, states: torch.Tensor, units: torch.Tensor) -> MixtureSameFamily:
        logits, means, log_std = self._inverse_params(states, units)
        return MixtureSameFamily(Categorical(logits=logits), Independent(Normal(means, log_std.exp()), 1))

    def mode(self, states: torch.Tensor, units: torch.Tensor) -> torch.Tensor:
        """The mean of each row's most probable component."""
        logits, means, _ = self._inverse_params(states, units)
        best = logits.argmax(-1)
        return torch.take_along_dim(means, best[..., None, None], dim=-2)[..., 0, :]

    def closest(self, states: torch.Tensor, units: torch.Tensor) -> torch.Tensor:
        """Of each row's component means, the one whose forward-predicted effect is nearest the one asked for.
        (The means straight from the head: building the mixture, with its argument checks, cost more than the
        networks on every skill step.)"""
        _, means, _ = self._inverse_params(states, units)  # (..., K, z)
        predicted = self.effect(states[..., None, :].expand(*means.shape[:-1], states.shape[-1]), means)
        best = ((predicted - units[..., None, :]) ** 2).sum(-1).argmin(-1)
        return torch.take_along_dim(means, best[..., None, None], dim=-2)[..., 0, :]

    def effect(self, states: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Predicted effects in cap units."""
        return self.forward_net((torch.cat([states, z], -1) - self.forward_shift) * self.forward_scale)


class FastClosest:
    """:meth:`EffectChartNet.closest` in numpy (float64), for acting in an env loop.

    A torch call per skill step cost 0.5-2 ms (its intra-op threads wait on a busy core), more than the skill
    env's whole budget for the chart; these few products do not. The inputs' standardisation is folded into
    each network's first layer and only the head's mean columns are kept (the closest rule reads neither the
    mixture weights nor the spreads). Built from the net's weights when the chart is made."""

    def __init__(self, net: EffectChartNet):
        def layers(modules, scale, shift):
            linears = [m for m in modules if isinstance(m, nn.Linear)]
            out = []
            for i, m in enumerate(linears):
                w = m.weight.detach().double().numpy().T.copy()
                b = m.bias.detach().double().numpy().copy()
                if i == 0:  # (x - shift) * scale @ w + b = x @ (scale[:, None] * w) + (b - (shift * scale) @ w)
                    s, t = scale.detach().double().numpy(), shift.detach().double().numpy()
                    b = b - (t * s) @ w
                    w = w * s[:, None]
                out.append((np.ascontiguousarray(w), b))
            return out

        k, d = net.components, net.z_dim
        self.inverse = layers([*net.inverse_trunk, net.inverse_head], net.inverse_scale, net.inverse_shift)
        w, b = self.inverse[-1]
        self.inverse[-1] = (np.ascontiguousarray(w[:, k:k + k * d]), b[k:k + k * d])
        self.forward = layers(list(net.forward_net.modules()), net.forward_scale, net.forward_shift)
        self.components, self.z_dim = k, d

    @staticmethod
    def _mlp(layers, x):
        # einsum, not @: OpenBLAS threads these tiny products, which costs milliseconds on a busy machine
        for i, (w, b) in enumerate(layers):
            x = np.einsum("bi,ij->bj", x, w) + b
            if i < len(layers) - 1:
                x = np.maximum(x, 0.0)
        return x

    def __call__(self, states: np.ndarray, units: np.ndarray) -> np.ndarray:
        """Normalised skill states ``(B, state_dim)`` and effects in cap units ``(B, 4)`` -> skills ``(B, z)``."""
        batch, k = len(states), self.components
        means = self._mlp(self.inverse, np.concatenate([states, units], 1)).reshape(batch, k, self.z_dim)
        rows = np.concatenate([np.repeat(states, k, 0), means.reshape(batch * k, self.z_dim)], 1)
        predicted = self._mlp(self.forward, rows).reshape(batch, k, -1)
        best = ((predicted - units[:, None, :]) ** 2).sum(-1).argmin(-1)
        return means[np.arange(batch), best]


class EffectChart:
    """The chart of one skill model: ``to_skill(s, a)`` / ``to_action(s, z)`` convert between an action ``a`` in
    ``[-1, 1]^4`` (displacement / ``cap``, then the gripper opening to end with) and a skill."""

    def __init__(self, net: EffectChartNet, model: SkillModel, cap, model_sha256: str | None,
                 provenance: dict | None = None):
        if net.state_dim != model.config.state_dim or net.z_dim != model.z_dim:
            raise EffectChartError(
                f"chart of state_dim {net.state_dim}, z_dim {net.z_dim} does not fit the {model.robot} skill model "
                f"(state_dim {model.config.state_dim}, z_dim {model.z_dim})")
        cap = np.asarray(cap, dtype=np.float64)
        if cap.shape != (EFFECT_DIM,) or not (np.isfinite(cap).all() and (cap > 0).all()):
            raise EffectChartError(f"chart cap {cap.tolist()}: expected {EFFECT_DIM} positive finite effect sizes")
        self.net = net.eval()
        self._closest = FastClosest(net)  # the weights as they are now: a chart is built once its net is fitted
        self.model = model
        self.cap = cap
        self.model_sha256 = model_sha256
        self.provenance = provenance or {}
        self.file_sha256: str | None = None

    @property
    def robot(self) -> str:
        return self.model.robot

    def _normalised(self, states) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        if states.shape[-1] != self.net.state_dim:
            raise ValueError(f"skill states of shape {states.shape}; expected (..., {self.net.state_dim}) for "
                             f"{self.robot}")
        return self.model.normaliser.state(states)

    def _states(self, states) -> torch.Tensor:
        return torch.as_tensor(self._normalised(states), dtype=torch.float32)

    def units(self, states, actions) -> np.ndarray:
        """Actions at skill states -> the effects they ask for, in cap units (the networks' coordinates): the
        displacement as it is, the gripper's target opening ``(a + 1) / 2`` less the opening now (the skill
        state's last value, in ``[0, 1]``)."""
        states, units = np.asarray(states, dtype=np.float64), np.array(actions, dtype=np.float64)
        units[..., 3] = ((units[..., 3] + 1.0) / 2.0 - states[..., -1]) / self.cap[3]
        return units

    def action_of(self, states, units) -> np.ndarray:
        """The inverse of :meth:`units`: effects in cap units at skill states -> actions (not clipped)."""
        states, actions = np.asarray(states, dtype=np.float64), np.array(units, dtype=np.float64)
        actions[..., 3] = 2.0 * (states[..., -1] + actions[..., 3] * self.cap[3]) - 1.0
        return actions

    def to_skill(self, states, actions) -> np.ndarray:
        """Actions at skill states -> the chart's skills (float64; :meth:`EffectChartNet.closest`, computed in
        numpy by :class:`FastClosest`)."""
        normalised, units = self._normalised(states), self.units(states, actions)
        lead = normalised.shape[:-1]
        z = self._closest(normalised.reshape(-1, self.net.state_dim), units.reshape(-1, EFFECT_DIM))
        return z.reshape(*lead, self.net.z_dim)

    @torch.no_grad()
    def predicted_units(self, states, z) -> np.ndarray:
        """Skills at skill states -> their effects in cap units, as the forward model predicts them."""
        z = torch.as_tensor(np.asarray(z, dtype=np.float64), dtype=torch.float32)
        return self.net.effect(self._states(states), z).double().numpy()

    def to_action(self, states, z) -> np.ndarray:
        """Skills at skill states -> the actions that ask for the effects the forward model predicts for them (not
        clipped)."""
        return self.action_of(states, self.predicted_units(states, z))

    def effect(self, states, z) -> np.ndarray:
        """The predicted effect of skills in metres (and the gripper opening's change)."""
        return self.predicted_units(states, z) * self.cap

    @torch.no_grad()
    def log_prob(self, states, actions, z) -> np.ndarray:
        """``log p(z | s, a)`` per row (nats), ``a`` an action."""
        units = torch.as_tensor(self.units(states, actions), dtype=torch.float32)
        z = torch.as_tensor(np.asarray(z, dtype=np.float64), dtype=torch.float32)
        return self.net.inverse(self._states(states), units).log_prob(z).double().numpy()

    def save(self, path: str | os.PathLike) -> Path:
        """Weights, shape, cap and the skill model's sha256 in one file, written atomically."""
        path = Path(path)
        blob = {"format": FORMAT, "robot": self.robot, "model_sha256": self.model_sha256 or "",
                "shape": json.dumps({"state_dim": self.net.state_dim, "z_dim": self.net.z_dim,
                                     "hidden": self.net.hidden, "layers": self.net.layers,
                                     "components": self.net.components}),
                "cap": json.dumps(self.cap.tolist()), "provenance": json.dumps(self.provenance),
                "weights": self.net.state_dict()}
        with atomic_path(path) as tmp:
            torch.save(blob, tmp)
        return path


def shipped_chart_path(robot: str) -> Path:
    return CHARTS_DIR / f"{robot}.pt"


def load_effect_chart(path: str | os.PathLike, model: SkillModel) -> EffectChart:
    """Read a chart file for ``model``; :class:`EffectChartError` names what is wrong with it.

    Read with ``torch.load(weights_only=True)``. The file's recorded skill model sha256 must equal
    ``model.file_sha256``: a chart of other skills would run other skills than the effects it is asked for.
    """
    def build(blob: dict) -> EffectChart:
        net = EffectChartNet(**json.loads(blob["shape"]))
        net.load_state_dict(blob["weights"])
        return EffectChart(net, model, json.loads(blob["cap"]), blob["model_sha256"] or None,
                           json.loads(blob["provenance"]))

    train = f"skill-bench train-chart --robot {model.robot}"
    _, chart, chart.file_sha256 = load_model_companion(
        path, model, file_format=FORMAT, kind="effect chart", error=EffectChartError, build=build,
        missing=f"train one with `{train}`, or use skill_action='prior'", retrain=f"retrain it with `{train}`",
        mismatch=f"train a chart for this model (`{train} --model <model file>`)")
    return chart


__all__ = ["CHARTS_DIR", "EFFECT_DIM", "EffectChart", "EffectChartError", "EffectChartNet", "load_effect_chart",
           "shipped_chart_path"]
