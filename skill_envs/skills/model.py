"""A frozen TVI skill model: encode demonstrations into skills, execute a skill with its low-level policy.

A :class:`SkillModel` bundles the networks of :mod:`skill_envs.skills.networks`, the robot it was trained
for, its :class:`SkillModelConfig`, the corpus's min-max :class:`Normaliser` and the
:class:`ActionMapping` that turns the policy's skill-state deltas into the low-level env's 8-D actions.
One file (``save`` / ``load``) holds all of it, versioned.

Example::

    model = load_skill_model("Sawyer")            # the model shipped with the package
    z, starts = model.encode(trajectory.skill_states)
    hidden, prev = None, np.zeros(8)
    delta, hidden = model.act(state, prev, z[0], hidden)   # one low-level step of skill z[0]

Training lives in :mod:`agents.tvi`; this module needs only torch.
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from skill_envs.common import atomic_path
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.networks import (
    FastPolicyStep,
    FastReferenceDecoder,
    FlatSegmentEncoder,
    LowLevelPolicy,
    ReferenceDecoder,
    SegmentEncoder,
    VariationalSegmenter,
)

FORMAT = "skill_envs.skill_model"
VERSION = 1
SHIPPED_DIR = Path(__file__).resolve().parent / "models"
ROBOTS = ROBOT_NAMES  # the robots with a shipped skill model: all of them


class SkillModelError(ValueError):
    """A skill model file is missing, corrupt, of another format or version, or for another robot."""


@dataclass(kw_only=True)
class SkillArchitecture:
    """Network sizes and skill lengths of a skill model (the paper's appendix sizes).

    :class:`SkillModelConfig` stores them with the model; :class:`agents.tvi.train.TVIConfig` trains with
    them (both inherit these fields, so each default is written here once).
    """

    z_dim: int = 16
    """Skill latent width."""
    hidden: int = 48
    """LSTM hidden size of every network."""
    encoder_layers: int = 4
    """Layers of the (bidirectional) encoders."""
    policy_layers: int = 3
    """Layers of the low-level policy LSTM."""
    min_skill_length: int = 12
    """A skill lasts at least this many steps (``b_t`` forced to 0 before)."""
    max_skill_length: int = 16
    """A skill lasts at most this many steps (``b_t`` forced to 1 there)."""
    skill_length: int = 14
    """``H``: low-level steps one skill-latent env step runs the policy for (and the segment length of a
    pre-training-only model)."""
    segmenter_hidden: int = 48
    """LSTM hidden size of the joint stage's termination network."""
    segmenter_layers: int = 4
    """Layers of the termination network (bidirectional)."""
    policy_type: str = "lstm"
    """How a skill is executed: ``"lstm"`` (TVI's closed-loop policy ``pi(a | s, a_prev, z)`` emitting
    skill-state changes, chained step by step) or ``"reference"`` (a :class:`ReferenceDecoder` turns the
    skill's start state and ``z`` into the servo targets of its steps, which the joint servos track)."""
    decoder_hidden: int = 256
    """Width of the reference decoder's MLP (``policy_type="reference"``)."""
    decoder_layers: int = 3
    """Hidden layers of the reference decoder's MLP."""
    encoder_type: str = "lstm"
    """``"lstm"`` (TVI's bidirectional :class:`SegmentEncoder`) or ``"flat"`` (a
    :class:`FlatSegmentEncoder` over whole ``skill_length``-step segments; fixed segmentation only)."""


@dataclass
class SkillModelRobot:
    """The robot a skill model is for and its skill-state width (the first fields of :class:`SkillModelConfig`)."""

    robot: str
    """Robot whose corpus the model was trained on."""
    state_dim: int = 8
    """Skill-state width: 7 arm joints + gripper opening."""


@dataclass
class SkillModelConfig(SkillArchitecture, SkillModelRobot):
    """A skill model's robot, its :class:`SkillArchitecture`, and how it segments and bounds skills."""

    segmentation: str = "learned"
    """How :meth:`SkillModel.encode` cuts trajectories into skills: ``"learned"`` (the joint stage's
    termination network) or ``"fixed"`` (``skill_length`` steps each, the pre-training segments)."""
    z_bound: float = 3.0
    """Bound of the skill-latent action space (set at training from the encoder's range on the corpus)."""


@dataclass
class Normaliser:
    """Min-max normalisation of skill states (to ``[0, 1]`` per dimension) and the policy's action scale.

    The skill-learning action is the difference of consecutive *normalised* states, divided by
    ``action_scale`` (its per-dimension standard deviation over the corpus) so the policy's Gaussian
    head works on unit-scale targets.
    """

    state_min: np.ndarray
    state_max: np.ndarray
    action_scale: np.ndarray
    reference_scale: np.ndarray | None = None
    """Per-dimension scale of a reference decoder's outputs: joint targets minus the skill's start state,
    in normalised state units, are divided by it (the gripper command's entry is 1); ``None`` for an
    LSTM-policy model."""

    def __post_init__(self):
        self.state_min = np.asarray(self.state_min, dtype=np.float64)
        self.state_max = np.asarray(self.state_max, dtype=np.float64)
        self.action_scale = np.asarray(self.action_scale, dtype=np.float64)
        if self.reference_scale is not None:
            self.reference_scale = np.asarray(self.reference_scale, dtype=np.float64)
        self.span = np.maximum(self.state_max - self.state_min, 1e-6)

    def state(self, states: np.ndarray) -> np.ndarray:
        return (np.asarray(states, dtype=np.float64) - self.state_min) / self.span

    def action(self, raw_deltas: np.ndarray) -> np.ndarray:
        """Raw skill-state deltas -> the policy's action units."""
        return np.asarray(raw_deltas, dtype=np.float64) / self.span / self.action_scale

    def raw_action(self, actions: np.ndarray) -> np.ndarray:
        """The policy's action units -> raw skill-state deltas (radians, gripper opening)."""
        return np.asarray(actions, dtype=np.float64) * self.action_scale * self.span

    def to_dict(self) -> dict:
        out = {k: getattr(self, k).tolist() for k in ("state_min", "state_max", "action_scale")}
        if self.reference_scale is not None:
            out["reference_scale"] = self.reference_scale.tolist()
        return out


@dataclass
class ActionMapping:
    """Skill-state delta -> low-level env action (8-D: 7 scaled joint deltas + gripper command).

    The env's servos move a joint about ``joint_gain`` of a commanded change within one step, so a
    wanted change ``d`` is commanded as ``d / (joint_gain * env_action_scale)``. The gripper command
    switches to closed (+1) when the wanted opening change is below ``-gripper_threshold``, to open (-1)
    above ``+gripper_threshold``, and otherwise holds.
    """

    joint_gain: np.ndarray = field(default_factory=lambda: np.full(7, 0.5))
    env_action_scale: float = 0.1
    gripper_threshold: float = 0.01

    def __post_init__(self):
        self.joint_gain = np.asarray(self.joint_gain, dtype=np.float64)

    def env_action(self, delta: np.ndarray, gripper_command: float) -> tuple[np.ndarray, float]:
        """``delta`` (8,) raw skill-state change -> (env action (8,), the gripper command now held)."""
        joints = np.clip(delta[:7] / (self.joint_gain * self.env_action_scale), -1.0, 1.0)
        if delta[7] < -self.gripper_threshold:
            gripper_command = 1.0
        elif delta[7] > self.gripper_threshold:
            gripper_command = -1.0
        return np.append(joints, gripper_command), gripper_command

    def to_dict(self) -> dict:
        return {"joint_gain": self.joint_gain.tolist(), "env_action_scale": self.env_action_scale,
                "gripper_threshold": self.gripper_threshold}


@dataclass
class SkillPrior:
    """The corpus's skill distribution as a Gaussian, and the whitened coordinates ``u`` it defines.

    ``z = mean + transform @ u``; ``transform = V sqrt(Lambda)`` from the eigendecomposition of the encoded
    corpus skills' covariance (eigenvalues floored at ``floor``), so ``u ~ N(0, I)`` draws skills like the
    corpus's, and a box in ``u`` is an ellipsoid-shaped region of skills the low-level policy has seen,
    not a box in ``z`` whose corners lie far from any skill. :func:`fit_skill_prior` fits one.
    """

    mean: np.ndarray
    transform: np.ndarray

    def __post_init__(self):
        self.mean = np.asarray(self.mean, dtype=np.float64)
        self.transform = np.asarray(self.transform, dtype=np.float64)
        self._inverse = np.linalg.inv(self.transform)

    def to_skill(self, u: np.ndarray) -> np.ndarray:
        """Whitened coordinates ``u`` (..., z_dim) -> skills ``z``."""
        return self.mean + np.asarray(u, dtype=np.float64) @ self.transform.T

    def to_whitened(self, z: np.ndarray) -> np.ndarray:
        """Skills ``z`` (..., z_dim) -> whitened coordinates ``u``."""
        return (np.asarray(z, dtype=np.float64) - self.mean) @ self._inverse.T

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "transform": self.transform.tolist()}


def fit_skill_prior(skills: np.ndarray, floor: float = 1e-4) -> SkillPrior:
    """A :class:`SkillPrior` of encoded skills ``(N, z_dim)`` (one row per skill, not per step)."""
    skills = np.asarray(skills, dtype=np.float64)
    if skills.ndim != 2 or len(skills) <= skills.shape[1]:
        raise ValueError(f"skills of shape {skills.shape}; need (N > z_dim, z_dim) to fit a skill prior")
    values, vectors = np.linalg.eigh(np.cov(skills, rowvar=False))
    return SkillPrior(skills.mean(0), vectors * np.sqrt(np.maximum(values, floor)))


class SkillModel:
    """A robot's frozen skill space: ``encode`` trajectories into skills, ``act`` to execute one.

    ``segmenter`` (the joint stage's termination network) may be ``None`` for a pre-training-only model;
    :meth:`encode` then cuts trajectories into fixed ``skill_length`` segments.

    A skill is executed by ``policy`` (``config.policy_type == "lstm"``: TVI's closed-loop LSTM) or by
    ``decoder`` (``"reference"``: a :class:`ReferenceDecoder` plans the skill's servo targets from its
    start state); :meth:`act` hides which.
    """

    def __init__(self, config: SkillModelConfig, normaliser: Normaliser, mapping: ActionMapping | None = None,
                 *, encoder: SegmentEncoder | None = None, policy: LowLevelPolicy | None = None,
                 segmenter: VariationalSegmenter | None = None, decoder: ReferenceDecoder | None = None,
                 prior: SkillPrior | None = None, provenance: dict | None = None):
        c = config
        if c.segmentation not in ("learned", "fixed"):
            raise SkillModelError(f"segmentation {c.segmentation!r}; expected 'learned' or 'fixed'")
        if c.policy_type not in ("lstm", "reference"):
            raise SkillModelError(f"policy_type {c.policy_type!r}; expected 'lstm' or 'reference'")
        self.config = config
        self.normaliser = normaliser
        self.mapping = mapping or ActionMapping()
        if c.encoder_type not in ("lstm", "flat"):
            raise SkillModelError(f"encoder_type {c.encoder_type!r}; expected 'lstm' or 'flat'")
        self.encoder = encoder or make_encoder(c)
        self.policy: LowLevelPolicy | None = None
        self.decoder: ReferenceDecoder | None = None
        if c.policy_type == "lstm":
            self.policy = policy or LowLevelPolicy(c.state_dim, c.z_dim, c.hidden, c.policy_layers)
        else:
            if normaliser.reference_scale is None:
                raise SkillModelError("a reference-decoder skill model needs normaliser.reference_scale")
            self.decoder = decoder or ReferenceDecoder(c.state_dim, c.z_dim, c.decoder_hidden, c.decoder_layers,
                                                       c.max_skill_length)
        self.segmenter = segmenter
        self.prior = prior
        """The corpus's skill distribution (``None`` for models trained before it was stored)."""
        self.provenance = dict(provenance or {})
        self.file_sha256: str | None = None
        """sha256 of the file :meth:`load` read this model from (``None`` for a model built in memory)."""
        for module in self.modules():
            module.eval()
        self._fast_policy = self._make_fast_policy()

    def _make_fast_policy(self) -> FastPolicyStep | FastReferenceDecoder:
        """The numpy policy step with the normaliser folded in: raw ``[state, prev_delta, z]`` in, raw
        skill-state change out (or the numpy reference decoder)."""
        if self.decoder is not None:
            return FastReferenceDecoder(self.decoder)
        norm, z_dim = self.normaliser, self.config.z_dim
        scale = np.concatenate([1.0 / norm.span, 1.0 / (norm.span * norm.action_scale), np.ones(z_dim)])
        shift = np.concatenate([norm.state_min, np.zeros(len(norm.span)), np.zeros(z_dim)])
        return FastPolicyStep(self.policy, scale, shift, norm.action_scale * norm.span)

    # ------------------------------------------------------------------------------ properties
    @property
    def robot(self) -> str:
        return self.config.robot

    @property
    def z_dim(self) -> int:
        return self.config.z_dim

    @property
    def skill_length(self) -> int:
        return self.config.skill_length

    def modules(self) -> list[torch.nn.Module]:
        return [m for m in (self.encoder, self.policy, self.decoder, self.segmenter) if m is not None]

    # -------------------------------------------------------------------------------- encoding
    @torch.no_grad()
    def encode(self, skill_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Skills of one trajectory (``(T, state_dim)`` raw skill states, ``T - 1`` actions).

        The segmenter's termination logits cut the trajectory into skills (``b_t = logit > 0`` under the
        forced 12-16 step lengths; fixed ``skill_length`` segments for a pre-training-only model), and the
        segment encoder's mean gives each skill's ``z``. Returns ``z`` ``(T - 1, z_dim)``, the skill
        active at each step, and ``starts``, the step indices where a new skill begins
        (``starts[0] == 0``). The distinct skills are ``z[starts]``.
        """
        return self.encode_many([skill_states])[0]

    @torch.no_grad()
    def encode_many(self, trajectories: list[np.ndarray], batch_size: int = 64) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`encode` of many trajectories, batched (same results as one by one)."""
        prepared = [self._normalised(s) for s in trajectories]
        out: list[tuple[np.ndarray, np.ndarray]] = []
        for first in range(0, len(prepared), batch_size):
            chunk = prepared[first:first + batch_size]
            starts = self._boundaries(chunk)
            rows, begins, ends = [], [], []
            for i, (st, (states, _)) in enumerate(zip(starts, chunk)):
                bounds = np.append(st, len(states))
                rows += [i] * len(st)
                begins += bounds[:-1].tolist()
                ends += bounds[1:].tolist()
            width = max(e - b for b, e in zip(begins, ends))
            index = np.minimum(np.asarray(begins)[:, None] + np.arange(width)[None], [[len(chunk[r][0]) - 1] for r in rows])
            seg_mask = (np.arange(width)[None] < (np.asarray(ends) - np.asarray(begins))[:, None]).astype(np.float32)
            seg_states = np.stack([chunk[r][0][index[k]] for k, r in enumerate(rows)])
            seg_actions = np.stack([chunk[r][1][index[k]] for k, r in enumerate(rows)])
            mean, _ = self.encoder(torch.from_numpy(seg_states), torch.from_numpy(seg_actions), torch.from_numpy(seg_mask))
            mean = mean.numpy()
            k = 0
            for st, (states, _) in zip(starts, chunk):
                bounds = np.append(st, len(states))
                z = np.repeat(mean[k:k + len(st)], np.diff(bounds), axis=0)
                out.append((z, st))
                k += len(st)
        return out

    def _normalised(self, skill_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        states = np.asarray(skill_states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != self.config.state_dim or len(states) < 2:
            raise ValueError(
                f"skill_states of shape {states.shape}; expected (T >= 2, {self.config.state_dim}) for {self.robot}"
            )
        if not np.all(np.isfinite(states)):
            raise ValueError("skill_states contain NaN or inf values")
        norm = self.normaliser.state(states)[:-1].astype(np.float32)
        return norm, self.normaliser.action(np.diff(states, axis=0)).astype(np.float32)

    @property
    def uses_learned_segmentation(self) -> bool:
        return self.segmenter is not None and self.config.segmentation == "learned"

    def _boundaries(self, chunk: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        lengths = [len(states) for states, _ in chunk]
        if not self.uses_learned_segmentation:
            return [np.arange(0, n, self.skill_length) for n in lengths]
        width = max(lengths)
        dim = chunk[0][0].shape[1]
        states = np.zeros((len(chunk), width, dim), np.float32)
        actions = np.zeros_like(states)
        mask = np.zeros((len(chunk), width), np.float32)
        for i, (s, a) in enumerate(chunk):
            states[i, : len(s)], actions[i, : len(a)], mask[i, : len(s)] = s, a, 1.0
        logits = self.segmenter(torch.from_numpy(states), torch.from_numpy(actions), torch.from_numpy(mask)).numpy()
        cfg = self.config
        return [np.flatnonzero(greedy_boundaries(logits[i, :n] > 0.0, cfg.min_skill_length, cfg.max_skill_length))
                for i, n in enumerate(lengths)]

    @torch.no_grad()
    def encode_segments(self, segments: list[np.ndarray], batch_size: int = 1024) -> np.ndarray:
        """:meth:`encode_segment` of many segments (each ``(L + 1, state_dim)``, ``L >= 1``; lengths may differ),
        batched under the encoder's padding mask. Returns ``(len(segments), z_dim)``."""
        if not len(segments):
            return np.zeros((0, self.z_dim), dtype=np.float32)
        prepared = [self._normalised(s) for s in segments]
        out = []
        for first in range(0, len(prepared), batch_size):
            chunk = prepared[first:first + batch_size]
            width = max(len(a) for _, a in chunk)
            states = np.zeros((len(chunk), width, self.config.state_dim), dtype=np.float32)
            actions = np.zeros_like(states)
            mask = np.zeros((len(chunk), width), dtype=np.float32)
            for i, (st, act) in enumerate(chunk):
                states[i, :len(st)], actions[i, :len(act)], mask[i, :len(act)] = st, act, 1.0  # encoder pads
            mean, _ = self.encoder(torch.from_numpy(states), torch.from_numpy(actions), torch.from_numpy(mask))
            out.append(mean.numpy())
        return np.concatenate(out)

    def encode_segment(self, skill_states: np.ndarray) -> np.ndarray:
        """One skill ``z`` (z_dim,) for a whole segment of raw skill states (segment encoder, mean)."""
        return self.encode_segments([skill_states])[0]

    # -------------------------------------------------------------------------------- acting
    def act(self, state: np.ndarray, prev_action: np.ndarray, z: np.ndarray, hidden=None):
        """One step of skill ``z``: the raw skill-state change to make from ``state``.

        ``state`` and ``prev_action`` (the previous raw change; zeros at a skill's start) are
        ``(state_dim,)`` or batched ``(B, state_dim)``; ``z`` ``(z_dim,)`` or ``(B, z_dim)``. ``hidden`` is
        ``None`` at a skill's first step, then what the previous call returned. Returns ``(delta, hidden)``
        with the policy's mean action (computed in numpy: see :class:`FastPolicyStep`).
        """
        state = np.asarray(state, dtype=np.float64)
        single = state.ndim == 1
        z = np.asarray(z, dtype=np.float64)
        if z.shape[-1] != self.z_dim:
            raise ValueError(f"z has shape {z.shape}; expected (..., {self.z_dim}) for the {self.robot} skill model")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"z contains NaN or inf values: {z}")
        if self.decoder is not None:
            delta, hidden = self._reference_step(np.atleast_2d(state), np.atleast_2d(z), hidden)
            return (delta[0] if single else delta), hidden
        if single:
            x = np.concatenate([state, prev_action, z])[None]
        else:
            x = np.concatenate([np.atleast_2d(state), np.atleast_2d(prev_action), np.atleast_2d(z)], axis=1)
        delta, hidden = self._fast_policy(x, hidden)
        return (delta[0] if single else delta), hidden

    def plan(self, start_state: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A reference-decoder model's plan of skill ``z`` from ``start_state`` (``(B, state_dim)``,
        ``(B, z_dim)``): absolute joint servo targets ``(B, horizon, 7)`` and gripper commands
        ``(B, horizon)`` (> 0 closes)."""
        if self.decoder is None:
            raise SkillModelError(f"the {self.robot} skill model executes skills with an LSTM policy; it has no plan")
        norm = self.normaliser
        x = np.concatenate([norm.state(start_state), z], axis=1)
        out = self._fast_policy(x) * norm.reference_scale
        joints = start_state[:, None, :7] + out[..., :7] * norm.span[:7]
        return joints, out[..., 7]

    def _reference_step(self, state: np.ndarray, z: np.ndarray, hidden):
        """One step of a planned skill. ``hidden`` carries ``(targets, gripper, step)``; the change returned
        is what the servos make in one step toward the target (``joint_gain`` of the way), so that
        :meth:`ActionMapping.env_action` commands exactly the target; its gripper entry is minus the
        planned command (a change far beyond ``gripper_threshold``)."""
        if hidden is None:
            targets, gripper = self.plan(state, z)
            hidden = (targets, gripper, 0)
        targets, gripper, step = hidden
        step_now = min(step, targets.shape[1] - 1)
        delta = np.empty_like(state)
        delta[:, :7] = self.mapping.joint_gain * (targets[:, step_now] - state[:, :7])
        delta[:, 7] = -gripper[:, step_now]
        return delta, (targets, gripper, step + 1)

    # ------------------------------------------------------------------------------ save / load
    def state_dict(self) -> dict:
        """Everything :meth:`load` needs; weights in float16 (half the file; see :meth:`save`)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "config": asdict(self.config),
            "normaliser": self.normaliser.to_dict(),
            "mapping": self.mapping.to_dict(),
            "provenance": self.provenance,
            "encoder": _as_float16(self.encoder.state_dict()),
            "policy": None if self.policy is None else _as_float16(self.policy.state_dict()),
            "decoder": None if self.decoder is None else _as_float16(self.decoder.state_dict()),
            "segmenter": None if self.segmenter is None else _as_float16(self.segmenter.state_dict()),
            "skill_prior": None if self.prior is None else self.prior.to_dict(),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write weights, config, normalisation and action mapping to one file (atomically).

        Weights are stored as float16; this model's own weights are rounded to float16 precision first,
        so it acts exactly as the loaded file does.
        """
        with torch.no_grad():
            for module in self.modules():
                for tensor in module.state_dict().values():
                    if tensor.is_floating_point():
                        tensor.copy_(tensor.half().float())
        self._fast_policy = self._make_fast_policy()
        path = Path(path)
        with atomic_path(path) as tmp:
            torch.save(self.state_dict(), tmp)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, robot: str | None = None) -> SkillModel:
        """Read a file written by :meth:`save`; ``robot`` checks it is that robot's model.

        The file is read with ``torch.load(weights_only=True)``: only tensors and plain containers,
        strings and numbers are unpickled, so a crafted file cannot run code. Any file that is not a
        well-formed skill model (missing keys, unknown config fields, wrong tensor shapes) raises
        :class:`SkillModelError` naming the problem.
        """
        path = Path(path)
        if not path.is_file():
            raise SkillModelError(f"skill model file {path} does not exist")
        try:
            raw = path.read_bytes()
            blob = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for corrupt files and for disallowed pickles
            detail = str(exc)
            if "Weights only load failed" in detail:
                found = [line.strip() for line in detail.splitlines() if "GLOBAL" in line or "Unsupported" in line]
                raise SkillModelError(
                    f"skill model file {path} holds Python objects a weights-only load refuses "
                    f"({'; '.join(found) or 'objects other than tensors and plain data'}), so it was not "
                    f"unpickled: skill model files hold only tensors and plain data, and this one was not written "
                    f"by SkillModel.save; use a model file from a trusted source (re-save it with SkillModel.save)"
                ) from exc
            raise SkillModelError(f"skill model file {path} is unreadable ({exc}); corrupt or truncated?") from exc
        if not isinstance(blob, dict) or blob.get("format") != FORMAT:
            raise SkillModelError(f"{path} is not a skill_envs skill model (no format {FORMAT!r})")
        if blob.get("version") != VERSION:
            raise SkillModelError(
                f"skill model file {path} has format version {blob.get('version')}; this skill_envs reads "
                f"version {VERSION}: retrain it with `skill-bench train-skills`"
            )
        fix = "the file is damaged or was not written by SkillModel.save: re-save or retrain it"
        missing = [k for k in ("config", "normaliser", "mapping", "encoder", "policy") if k not in blob]
        if missing:
            raise SkillModelError(f"skill model file {path} lacks the entries {missing}; {fix}")

        def parts(key: str, kind, shapes: dict[str, tuple[int, ...]]) -> object:
            entry = blob[key]
            if not isinstance(entry, dict):
                raise SkillModelError(
                    f"skill model file {path}: {key!r} is a {type(entry).__name__}, expected a dict; {fix}")
            known = [f.name for f in fields(kind)]
            unknown, absent = sorted(set(entry) - set(known)), [f.name for f in fields(kind) if f.name not in entry
                                                                and f.default is MISSING and f.default_factory is MISSING]
            if unknown or absent:
                problems = ([f"has unknown fields {unknown}"] if unknown else []) + (
                    [f"lacks the required fields {absent}"] if absent else [])
                raise SkillModelError(f"skill model file {path}: {key!r} {' and '.join(problems)}; "
                                      f"{kind.__name__} takes {known}; {fix}")
            for name, want in shapes.items():
                if name in entry and np.shape(entry[name]) != want:
                    raise SkillModelError(
                        f"skill model file {path}: {key}.{name} has shape {np.shape(entry[name])}, expected {want}; {fix}")
            try:
                return kind(**entry)
            except (TypeError, ValueError) as exc:  # values of the wrong type
                raise SkillModelError(f"skill model file {path}: {key!r} has invalid values ({exc}); {fix}") from exc

        config = parts("config", SkillModelConfig, {})
        if robot is not None and config.robot != robot:
            raise SkillModelError(f"skill model file {path} is for robot {config.robot!r}, not {robot!r}")
        c = config
        width = (c.state_dim,)
        normaliser = parts("normaliser", Normaliser, {"state_min": width, "state_max": width, "action_scale": width})
        mapping = parts("mapping", ActionMapping, {"joint_gain": (7,)})

        def weights(key: str, module: torch.nn.Module) -> torch.nn.Module:
            state = blob.get(key)
            if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
                raise SkillModelError(
                    f"skill model file {path}: {key!r} is not a state dict of tensors; {fix}")
            try:
                module.load_state_dict(_as_float32(state))
            except RuntimeError as exc:  # missing / unexpected keys, shape mismatches
                problem = " ".join(line.strip() for line in str(exc).splitlines())
                raise SkillModelError(
                    f"skill model file {path}: the {key} weights do not fit the architecture of its config "
                    f"(hidden {c.hidden}, z_dim {c.z_dim}, state_dim {c.state_dim}): {problem}; {fix}") from exc
            return module

        if c.encoder_type not in ("lstm", "flat"):
            raise SkillModelError(f"skill model file {path}: encoder_type {c.encoder_type!r}; expected 'lstm' or "
                                  f"'flat'; {fix}")
        encoder = weights("encoder", make_encoder(c))
        policy = decoder = None
        if c.policy_type == "reference":
            if normaliser.reference_scale is None or np.shape(normaliser.reference_scale) != width:
                raise SkillModelError(f"skill model file {path}: a reference-decoder model needs "
                                      f"normaliser.reference_scale of shape {width}; {fix}")
            decoder = weights("decoder", ReferenceDecoder(c.state_dim, c.z_dim, c.decoder_hidden, c.decoder_layers,
                                                          c.max_skill_length))
        else:
            policy = weights("policy", LowLevelPolicy(c.state_dim, c.z_dim, c.hidden, c.policy_layers))
        segmenter = None
        if blob.get("segmenter") is not None:
            segmenter = weights("segmenter", VariationalSegmenter(c.state_dim, c.segmenter_hidden, c.segmenter_layers))
        prior = None
        if blob.get("skill_prior") is not None:
            prior = parts("skill_prior", SkillPrior, {"mean": (c.z_dim,), "transform": (c.z_dim, c.z_dim)})
        provenance = blob.get("provenance")
        if provenance is not None and not isinstance(provenance, dict):
            raise SkillModelError(
                f"skill model file {path}: 'provenance' is a {type(provenance).__name__}, expected a dict; {fix}")
        model = cls(config, normaliser, mapping, encoder=encoder, policy=policy, segmenter=segmenter,
                    decoder=decoder, prior=prior, provenance=provenance)
        model.file_sha256 = hashlib.sha256(raw).hexdigest()  # of the bytes loaded, not a second read
        return model


def make_encoder(config: SkillModelConfig) -> SegmentEncoder | FlatSegmentEncoder:
    """The segment encoder a config names (``encoder_type``)."""
    c = config
    if c.encoder_type == "flat":
        return FlatSegmentEncoder(c.state_dim, c.z_dim, c.skill_length, c.decoder_hidden)
    return SegmentEncoder(c.state_dim, c.z_dim, c.hidden, c.encoder_layers)


def _as_float16(state: dict) -> dict:
    return {k: v.half() if v.is_floating_point() else v for k, v in state.items()}


def _as_float32(state: dict) -> dict:
    return {k: v.float() if v.is_floating_point() else v for k, v in state.items()}


def greedy_boundaries(wants_switch: np.ndarray, min_length: int, max_length: int) -> np.ndarray:
    """``b`` (0/1 per step) from the wanted switches, with ``b_0 = 1`` and the forced skill lengths."""
    b = np.zeros(len(wants_switch), dtype=np.int64)
    since = 0
    for t, wants in enumerate(wants_switch):
        if t == 0 or since >= max_length or (wants and since >= min_length):
            b[t], since = 1, 0
        since += 1
    return b


def shipped_model_path(robot: str) -> Path:
    """Path of the skill model shipped with the package for ``robot``."""
    if robot not in ROBOTS:
        raise SkillModelError(f"no shipped skill model for robot {robot!r}; shipped: {list(ROBOTS)}")
    return SHIPPED_DIR / f"{robot}.pt"


def load_skill_model(robot_or_path: str | os.PathLike, robot: str | None = None) -> SkillModel:
    """The shipped model of a robot (``"Sawyer"``) or a model file path; ``robot`` checks the file's robot."""
    if isinstance(robot_or_path, str) and robot_or_path in ROBOTS:
        return SkillModel.load(shipped_model_path(robot_or_path), robot or robot_or_path)
    return SkillModel.load(robot_or_path, robot)


def load_model_companion(path: str | os.PathLike, model: SkillModel, *, file_format: str, kind: str,
                         error: type[Exception], missing: str, retrain: str, mismatch: str, build):
    """Reads a file fitted to one skill model (a state prior, an effect chart) for ``model``: weights only
    (``torch.load(weights_only=True)``: no code runs from the file), its format, ``build(blob)`` (the file's
    object, built inside the check so that a malformed file is reported as one), its robot and the sha256 of
    the skill model it records. Every refusal is ``error`` naming the file and the fix: ``missing`` (no file),
    ``retrain`` (an unreadable one), ``mismatch`` (fitted to another model file). Returns ``(blob, built,
    sha256 of the file)``."""
    path = Path(path)
    if not path.is_file():
        raise error(f"no {kind} file at {path}: {missing}")
    raw = path.read_bytes()
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != file_format:
            raise error(f"{path} is not a {kind} file (format {blob.get('format')!r}; expected {file_format!r})"
                        if isinstance(blob, dict) else f"{path} holds no dict")
        built = build(blob)
    except error:
        raise
    except Exception as exc:  # a truncated / foreign / edited file: say which and how to mend it
        raise error(f"{kind} file {path} is unreadable ({type(exc).__name__}: {exc}); {retrain}") from exc
    if blob["robot"] != model.robot:
        raise error(f"{kind} {path} is for robot {blob['robot']!r}, the skill model for {model.robot!r}")
    if model.file_sha256 is not None and blob["model_sha256"] != model.file_sha256:
        raise error(f"{kind} {path} was fitted to skill model sha256 {blob['model_sha256'][:10]}, but this model is "
                    f"{model.file_sha256[:10]}: {mismatch}")
    return blob, built, hashlib.sha256(raw).hexdigest()
