"""Network definitions of a TVI skill model (inference side; training lives in :mod:`agents.tvi`).

Three modules, sized as in the paper's appendix (hidden 48, z dim 16):

* :class:`SegmentEncoder` — pre-training stage: a bidirectional LSTM reads one segment of
  ``[s_t, a_t]`` and emits one diagonal Gaussian over ``z``.
* :class:`VariationalSegmenter` — joint stage: a bidirectional LSTM over a whole trajectory emits, per
  step, the logit of the termination variable ``b_t`` (a new skill starts there).
* :class:`LowLevelPolicy` — the latent-conditioned policy ``pi(a_t | s_t, a_{t-1}, z)``: an LSTM over
  ``[s_t, a_{t-1}, z]`` with a diagonal Gaussian head. Its hidden state starts at zero with every skill.

All inputs are normalised (see :class:`skill_envs.skills.model.Normaliser`).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def run_packed(lstm: nn.LSTM, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``lstm`` over the valid prefix of each row of ``x`` (B, L, in); padded outputs are zeros."""
    lengths = mask.sum(1).long().clamp_min(1).cpu()
    if bool((lengths == x.shape[1]).all()):
        return lstm(x)[0]
    packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False)
    out, _ = lstm(packed)
    return nn.utils.rnn.pad_packed_sequence(out, batch_first=True, total_length=x.shape[1])[0]


class SegmentEncoder(nn.Module):
    """``q(z | segment)``: bidirectional LSTM over ``[s_t, a_t]``; the mean over valid steps -> Gaussian."""

    def __init__(self, state_dim: int, z_dim: int, hidden: int = 48, layers: int = 4):
        super().__init__()
        self.lstm = nn.LSTM(2 * state_dim, hidden, num_layers=layers, batch_first=True, bidirectional=True)
        self.head = nn.Linear(2 * hidden, 2 * z_dim)

    def forward(self, states: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor):
        """``states``/``actions`` (B, L, D), ``mask`` (B, L) 1 on a prefix of valid steps -> ``(mean, log_std)``
        (B, z). Padding never reaches the valid steps (packed sequences), so a padded segment encodes as
        the same segment unpadded."""
        out = run_packed(self.lstm, torch.cat([states, actions], dim=-1), mask)
        weights = mask.unsqueeze(-1)
        pooled = (out * weights).sum(1) / weights.sum(1).clamp_min(1.0)
        mean, log_std = self.head(pooled).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


class VariationalSegmenter(nn.Module):
    """Joint-stage ``q(b_{1:T} | trajectory)``: per-step logit of the termination variable ``b_t``.

    The skill ``z`` of each segment it cuts comes from the :class:`SegmentEncoder` applied to that
    segment (see :mod:`agents.tvi.train` for why).
    """

    def __init__(self, state_dim: int, hidden: int = 48, layers: int = 4):
        super().__init__()
        self.lstm = nn.LSTM(2 * state_dim, hidden, num_layers=layers, batch_first=True, bidirectional=True)
        self.head = nn.Linear(2 * hidden, 1)

    def forward(self, states: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """(B, T, D) each (``mask`` (B, T): valid prefix, default all) -> ``b_logits`` (B, T)."""
        x = torch.cat([states, actions], dim=-1)
        out = self.lstm(x)[0] if mask is None else run_packed(self.lstm, x, mask)
        return self.head(out)[..., 0]


class LowLevelPolicy(nn.Module):
    """``pi(a_t | s_t, a_{t-1}, z)``: 3-layer LSTM, diagonal Gaussian over the (normalised) action."""

    def __init__(self, state_dim: int, z_dim: int, hidden: int = 48, layers: int = 3):
        super().__init__()
        self.lstm = nn.LSTM(2 * state_dim + z_dim, hidden, num_layers=layers, batch_first=True)
        self.mean = nn.Linear(hidden, state_dim)
        self.log_std = nn.Linear(hidden, state_dim)

    def forward(self, states, prev_actions, z, hidden=None):
        """(B, L, D), (B, L, D), (B, L, z) -> ``(mean, log_std)`` (B, L, D) and the LSTM's hidden state."""
        out, hidden = self.lstm(torch.cat([states, prev_actions, z], dim=-1), hidden)
        return self.mean(out), self.log_std(out).clamp(LOG_STD_MIN, LOG_STD_MAX), hidden


def gaussian_nll(mean: torch.Tensor, log_std: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood of ``target`` under a diagonal Gaussian, summed over the last dim."""
    return torch.distributions.Normal(mean, log_std.exp()).log_prob(target).neg().sum(-1)


def kl_to_standard_normal(mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """``KL(N(mean, std) || N(0, I))`` summed over the last dim."""
    posterior = torch.distributions.Normal(mean, log_std.exp())
    prior = torch.distributions.Normal(torch.zeros_like(mean), torch.ones_like(mean))
    return torch.distributions.kl_divergence(posterior, prior).sum(-1)


class FastPolicyStep:
    """One step of a :class:`LowLevelPolicy` in numpy (the mean action only), for acting in an env loop.

    A torch call per control step costs more than the simulation step; these few small matrix products
    do not. Per layer the input and recurrent weights are stacked into one matrix and the gates reordered
    to (i, f, o, g), with the (i, f, o) columns halved (exact in floating point) so that one ``tanh`` over
    all gates gives both ``sigmoid(a) = (1 + tanh(a / 2)) / 2`` and ``tanh(g)``: a layer is one product and
    two ``tanh``. With ``input_scale`` /
    ``input_shift`` the input's affine normalisation ``(x - shift) * scale`` is folded into the first layer,
    and with ``output_scale`` the output's scaling into the head, so callers pass raw values.
    ``hidden`` is ``None`` (a skill's start) or the ``(h, c)`` arrays, each ``(layers, B, hidden)``.
    """

    def __init__(self, policy: LowLevelPolicy, input_scale=None, input_shift=None, output_scale=None):
        lstm = policy.lstm
        n = lstm.hidden_size
        order = np.concatenate([np.arange(0, 2 * n), np.arange(3 * n, 4 * n), np.arange(2 * n, 3 * n)])
        self.layers = []
        for k in range(lstm.num_layers):
            w_ih = getattr(lstm, f"weight_ih_l{k}").detach().double().numpy().T  # (in, 4n)
            w_hh = getattr(lstm, f"weight_hh_l{k}").detach().double().numpy().T  # (n, 4n)
            bias = (getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")).detach().double().numpy()
            if k == 0 and input_scale is not None:
                scale = np.asarray(input_scale, dtype=np.float64)
                shift = np.zeros_like(scale) if input_shift is None else np.asarray(input_shift, dtype=np.float64)
                w_ih = w_ih * scale[:, None]
                bias = bias - shift @ w_ih
            half = np.r_[np.full(3 * n, 0.5), np.ones(n)]  # sigmoid(a) = (1 + tanh(a / 2)) / 2 on i, f, o
            stacked = np.vstack([w_ih, w_hh])[:, order] * half
            self.layers.append((np.ascontiguousarray(stacked), bias[order] * half))
        self.hidden_size = n
        w_mean = policy.mean.weight.detach().double().numpy().T
        b_mean = policy.mean.bias.detach().double().numpy()
        if output_scale is not None:
            w_mean = w_mean * np.asarray(output_scale, dtype=np.float64)[None, :]
            b_mean = b_mean * np.asarray(output_scale, dtype=np.float64)
        self.w_mean, self.b_mean = np.ascontiguousarray(w_mean), b_mean

    def __call__(self, x: np.ndarray, hidden=None):
        """``x`` (B, input) -> ``(mean (B, out), (h, c))``."""
        n = self.hidden_size
        if hidden is None:
            h = np.zeros((len(self.layers), x.shape[0], n))
            c = np.zeros_like(h)
        else:
            h, c = hidden[0].copy(), hidden[1].copy()
        for k, (weights, bias) in enumerate(self.layers):
            # einsum, not @: OpenBLAS threads these tiny products, which costs milliseconds on a busy machine
            t = np.tanh(np.einsum("bi,ij->bj", np.concatenate([x, h[k]], axis=1), weights) + bias)
            ifo = 0.5 * (1.0 + t[:, : 3 * n])
            c[k] = ifo[:, n:2 * n] * c[k] + ifo[:, :n] * t[:, 3 * n:]
            h[k] = x = ifo[:, 2 * n:] * np.tanh(c[k])
        return np.einsum("bi,ij->bj", x, self.w_mean) + self.b_mean, (h, c)


class ReferenceDecoder(nn.Module):
    """``p(reference | s_0, z)``: an MLP from a skill's start state and ``z`` to its servo targets.

    The output is the skill's whole reference, ``horizon`` steps of ``state_dim`` values (normalised:
    each joint's commanded position minus the start state's, then the gripper command; see
    :class:`skill_envs.skills.model.ReferenceScale`), as a diagonal Gaussian's mean and log-std. The joint
    servos track the reference, so a skill's error does not build up over its steps as chained deltas do.
    """

    def __init__(self, state_dim: int, z_dim: int, hidden: int = 256, layers: int = 3, horizon: int = 16):
        super().__init__()
        self.state_dim, self.horizon = state_dim, horizon
        widths = [state_dim + z_dim] + [hidden] * layers
        blocks: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            blocks += [nn.Linear(a, b), nn.Tanh()]
        self.body = nn.Sequential(*blocks)
        self.mean = nn.Linear(hidden, horizon * state_dim)
        self.log_std = nn.Parameter(torch.full((horizon, state_dim), -1.0))

    def forward(self, start_states: torch.Tensor, z: torch.Tensor):
        """(B, state_dim), (B, z_dim) -> ``(mean, log_std)`` (B, horizon, state_dim)."""
        mean = self.mean(self.body(torch.cat([start_states, z], dim=-1))).view(-1, self.horizon, self.state_dim)
        return mean, self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).expand_as(mean)


class FastReferenceDecoder:
    """The :class:`ReferenceDecoder`'s mean in numpy (float64), for acting in an env loop."""

    def __init__(self, decoder: ReferenceDecoder):
        self.layers = [(m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
                       for m in decoder.body if isinstance(m, nn.Linear)]
        self.w_mean = decoder.mean.weight.detach().double().numpy().T.copy()
        self.b_mean = decoder.mean.bias.detach().double().numpy().copy()
        self.horizon, self.state_dim = decoder.horizon, decoder.state_dim

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``x`` (B, state_dim + z_dim) normalised -> mean reference (B, horizon, state_dim)."""
        for weights, bias in self.layers:
            x = np.tanh(np.einsum("bi,ij->bj", x, weights) + bias)
        out = np.einsum("bi,ij->bj", x, self.w_mean) + self.b_mean
        return out.reshape(len(x), self.horizon, self.state_dim)


class FlatSegmentEncoder(nn.Module):
    """``q(z | segment)`` for fixed-length skills: an MLP over the whole flattened ``[s_t, a_t]`` segment.

    A reference decoder has to reproduce each step of a skill, and a mean-pooled LSTM blurs *when* things
    happen; this encoder sees every step in its place. Segments shorter than ``length`` (a trajectory's
    last skill) are padded with their last state and zero actions, so a padded segment encodes as the
    segment that holds still after its end.
    """

    def __init__(self, state_dim: int, z_dim: int, length: int, hidden: int = 256, layers: int = 2):
        super().__init__()
        self.length = length
        widths = [2 * state_dim * length] + [hidden] * layers
        blocks: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            blocks += [nn.Linear(a, b), nn.Tanh()]
        self.body = nn.Sequential(*blocks)
        self.head = nn.Linear(hidden, 2 * z_dim)

    def forward(self, states: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor):
        """(B, L, D) each, ``mask`` (B, L) 1 on a prefix of valid steps (``L <= length``) -> ``(mean, log_std)``."""
        batch, steps, dim = states.shape
        if steps > self.length:
            if bool(mask[:, self.length:].any()):
                raise ValueError(f"a segment of {int(mask.sum(1).max())} steps is longer than this encoder's "
                                 f"{self.length}")
            states, actions, mask = states[:, : self.length], actions[:, : self.length], mask[:, : self.length]
        elif steps < self.length:
            pad = self.length - steps
            states = torch.cat([states, states.new_zeros(batch, pad, dim)], dim=1)
            actions = torch.cat([actions, actions.new_zeros(batch, pad, dim)], dim=1)
            mask = torch.cat([mask, mask.new_zeros(batch, pad)], dim=1)
        last = (mask.sum(1).long().clamp_min(1) - 1)
        final = states[torch.arange(batch), last].unsqueeze(1)
        keep = mask.unsqueeze(-1)
        states = states * keep + final * (1 - keep)
        actions = actions * keep
        mean, log_std = self.head(self.body(torch.cat([states, actions], dim=-1).flatten(1))).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
