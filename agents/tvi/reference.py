"""Skill models whose skills are servo-target references (``TVIConfig.policy_type == "reference"``).

TVI's low-level policy emits skill-state changes step by step; chained, their errors add up, and the
encoded expert demos replayed through a skill env with the first shipped models solved Push and Slide in
5-30% of episodes, where the expert solves 95-100% (issue 16). Tracking the demo's own states with the
servo-gain mapping did not fix it either (Sawyer, 20 held-out seeds: Push 80%, Slide 40% against the
expert's 95 / 100%): a state sequence does not say what the servos were told. This recipe learns what they
were told instead. Its skill is the segment's sequence of **commanded joint positions** (the demo's
``q_t + action_scale * a_t``) relative to the segment's start state, plus the gripper commands; a
:class:`~skill_envs.skills.networks.ReferenceDecoder` maps ``(s_0, z)`` to that reference and the servos
track it, so within a skill nothing drifts, and a skill started where the demo's started reproduces it.

The encoder is TVI's :class:`~skill_envs.skills.networks.SegmentEncoder` over skill states only (``encode``
still needs nothing but states, so MIME / Roboturk trajectories encode as before); the loss is the
reference's Gaussian NLL + ``kl_weight * KL(q(z) || N(0, I))`` over random segments of ``skill_length``
steps, the length a skill env runs each skill for. Skills are cut in fixed ``skill_length`` segments (no
joint stage). Every iteration's randomness derives from
``(seed, iteration)``, and the checkpoint makes a killed run resume to the same model.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from agents.tvi.config import TVIConfig
from agents.tvi.data import SEGMENT_LENGTHS, SEGMENT_PROBS, fit_action_mapping, fit_normaliser
from agents.tvi.outputs import save_checkpoint, skill_bound, training_provenance, write_provenance
from skill_envs.data import Trajectory
from skill_envs.skills.model import Normaliser, SkillModel, SkillModelConfig, fit_skill_prior, make_encoder
from skill_envs.skills.networks import ReferenceDecoder, gaussian_nll, kl_to_standard_normal


PRIOR_DEMOS = 1000
"""Training demos whose encoded skills fit the model's :class:`~skill_envs.skills.model.SkillPrior`."""


@dataclass
class ReferenceTrajectory:
    """One demo as the reference recipe sees it (all ``(T - 1, D)`` float32, normalised)."""

    states: np.ndarray
    """Normalised skill states ``s_0 .. s_{T-2}``."""
    actions: np.ndarray
    """Normalised state changes (the encoder's input, as TVI's)."""
    targets: np.ndarray
    """Per step: the 7 commanded joint positions (normalised like the states) and the gripper command."""

    def __len__(self) -> int:
        return len(self.states)


def prepare_references(trajectories: list[Trajectory], normaliser: Normaliser,
                       env_action_scale: float) -> list[ReferenceTrajectory]:
    """Demos that store the env's own 8-D actions (our simulator's corpora, ``source == "skill_envs"``), as
    :class:`ReferenceTrajectory`; others (MIME / Roboturk, whose actions are state differences) are skipped."""
    out = []
    for traj in trajectories:
        if traj.source != "skill_envs" or traj.actions.shape != (len(traj) - 1, 8) or len(traj) < 3:
            continue
        if np.array_equal(traj.actions, np.diff(traj.skill_states, axis=0)):
            continue  # no env actions stored: the Trajectory derived them from the states
        states = normaliser.state(traj.skill_states)
        commanded = traj.skill_states[:-1, :7] + env_action_scale * traj.actions[:, :7]
        joints = (commanded - normaliser.state_min[:7]) / normaliser.span[:7]
        targets = np.concatenate([joints, traj.actions[:, 7:8]], axis=1)
        actions = normaliser.action(np.diff(traj.skill_states, axis=0))
        out.append(ReferenceTrajectory(states[:-1].astype(np.float32), actions.astype(np.float32),
                                       targets.astype(np.float32)))
    return out


def reference_batch(data: list[ReferenceTrajectory], batch_size: int, rng: np.random.Generator,
                    scale: np.ndarray | None = None, start_noise: np.ndarray | None = None,
                    lengths: tuple[tuple[int, ...], tuple[float, ...]] = (SEGMENT_LENGTHS, SEGMENT_PROBS)):
    """Random segments (``lengths``: the lengths and their probabilities, TVI's 12-16 by default, padded to
    the longest): ``states, actions, start, reference`` and ``mask`` tensors; the reference
    is the targets minus the start state (joints), divided by ``scale``. ``start_noise`` (per joint std,
    normalised units) moves the decoder's start state off the demo while the targets stay the demo's, so
    the decoder learns to steer a skill started off its demo back onto it (the encoder sees the clean
    segment)."""
    width = max(lengths[0])
    dim = data[0].states.shape[1]
    states = np.zeros((batch_size, width, dim), np.float32)
    actions = np.zeros_like(states)
    reference = np.zeros_like(states)
    mask = np.zeros((batch_size, width), np.float32)
    for row in range(batch_size):
        traj = data[rng.integers(len(data))]
        length = min(int(rng.choice(lengths[0], p=lengths[1])), len(traj))
        first = int(rng.integers(len(traj) - length + 1))
        cut = slice(first, first + length)
        states[row, :length], actions[row, :length] = traj.states[cut], traj.actions[cut]
        reference[row, :length] = traj.targets[cut]
        reference[row, :length, :7] -= traj.states[first, :7]
        mask[row, :length] = 1.0
    start = states[:, 0].copy()
    if start_noise is not None:
        shift = (rng.standard_normal((batch_size, 7)) * start_noise).astype(np.float32)
        start[:, :7] += shift
        reference[:, :, :7] -= shift[:, None, :] * mask[:, :, None]
    if scale is not None:
        reference /= scale.astype(np.float32)
    return tuple(torch.from_numpy(a) for a in (states, actions, start, reference, mask))


def fit_reference_scale(data: list[ReferenceTrajectory], seed: int, lengths, batches: int = 40) -> np.ndarray:
    """Per-dimension std of the (unscaled) reference over random segments; 1 for the gripper command."""
    rng = np.random.default_rng([seed, 7])
    parts = []
    for _ in range(batches):
        _, _, _, reference, mask = reference_batch(data, 64, rng, lengths=lengths)
        parts.append(reference.numpy()[mask.numpy() > 0])
    scale = np.maximum(np.concatenate(parts).std(0), 1e-3)
    scale[7] = 1.0
    return scale


def reference_loss(encoder, decoder, batch, kl_weight: float, gen: torch.Generator):
    """Reference NLL + KL; returns ``(loss, per-step NLL, per-step squared error, KL)``."""
    states, actions, start, reference, mask = batch
    mean, log_std = encoder(states, actions, mask)
    z = mean + log_std.exp() * torch.randn(mean.shape, generator=gen)
    r_mean, r_log_std = decoder(start, z)
    r_mean, r_log_std = r_mean[:, :reference.shape[1]], r_log_std[:, :reference.shape[1]]  # horizon >= segments
    nll = (gaussian_nll(r_mean, r_log_std, reference) * mask).sum(1)
    kl = kl_to_standard_normal(mean, log_std)
    loss = (nll + kl_weight * kl).mean()
    steps = mask.sum()
    squared = float((((r_mean.detach() - reference) ** 2).sum(-1) * mask).sum() / steps)
    return loss, float(nll.detach().sum() / steps), squared, float(kl.detach().mean())


@torch.no_grad()
def validation_error(encoder, decoder, data: list[ReferenceTrajectory], scale: np.ndarray, seed: int,
                     batch_size: int, lengths, batches: int = 8) -> float:
    """Per-step squared error of held-out references (scaled units), z = the encoder's mean."""
    total, steps = 0.0, 0.0
    for i in range(batches):
        states, actions, start, reference, mask = reference_batch(data, batch_size, np.random.default_rng([seed, 99, i]),
                                                                  scale, lengths=lengths)
        mean, _ = encoder(states, actions, mask)
        r_mean = decoder(start, mean)[0][:, :reference.shape[1]]
        total += float((((r_mean - reference) ** 2).sum(-1) * mask).sum())
        steps += float(mask.sum())
    return total / steps


def train_reference(cfg: TVIConfig, robot: str, train_trajs: list[Trajectory], valid_trajs: list[Trajectory],
                    model_config: SkillModelConfig, command: str, progress: bool) -> Path:
    """The reference recipe's training loop; called by :func:`agents.tvi.train.train`."""
    run_dir = Path(cfg.run_dir)
    normaliser = fit_normaliser(train_trajs)
    mapping = fit_action_mapping(train_trajs)
    train_data = prepare_references(train_trajs, normaliser, mapping.env_action_scale)
    valid_data = prepare_references(valid_trajs, normaliser, mapping.env_action_scale) or train_data
    if not train_data:
        raise ValueError(f"corpus {cfg.corpus} has no demos with the env's 8-D actions, which the reference "
                         f"recipe learns from; use --policy-type lstm for state-only data")
    # the skill env runs every skill for skill_length steps: train on segments of exactly that length
    lengths = ((cfg.skill_length,), (1.0,))
    scale = fit_reference_scale(train_data, cfg.seed, lengths)
    normaliser.reference_scale = scale
    state_dim = train_data[0].states.shape[1]
    model_config.policy_type = "reference"
    model_config.segmentation = "fixed"

    torch.manual_seed(cfg.seed)
    encoder = make_encoder(model_config)
    decoder = ReferenceDecoder(state_dim, cfg.z_dim, cfg.decoder_hidden, cfg.decoder_layers, cfg.max_skill_length)
    params = [*encoder.parameters(), *decoder.parameters()]
    optimiser = torch.optim.Adam(params, lr=cfg.lr)
    total = cfg.pretrain_iterations
    schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda it: 0.5 * (1 + math.cos(math.pi * min(it, total) / total)))
    state = {"iteration": 0, "elapsed": 0.0, "history": []}
    checkpoint = run_dir / "checkpoint.pt"
    config_dict = asdict(cfg)
    if checkpoint.exists():
        blob = torch.load(checkpoint, map_location="cpu", weights_only=True)
        if blob["config"] != config_dict:
            changed = sorted(k for k in config_dict if blob["config"].get(k) != config_dict[k])
            raise ValueError(f"{checkpoint} was written by a run with a different config (fields {changed}); "
                             f"use another --run-dir or delete the checkpoint")
        for module, key in ((encoder, "encoder"), (decoder, "decoder"), (optimiser, "optimiser"), (schedule, "schedule")):
            module.load_state_dict(blob[key])
        state = blob["state"]

    # here, not at the top: tensorboard's import adds ~1.6 s, and only a training run writes scalars
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run_dir / "tb"))
    scale_t = scale.astype(np.float32)
    start_noise = (cfg.start_noise / normaliser.span[:7]) if cfg.start_noise > 0 else None
    bar = tqdm(total=total, initial=state["iteration"], desc=f"reference skills {robot}", disable=not progress, unit="it")
    started = time.perf_counter() - state["elapsed"]
    while state["iteration"] < total:
        it = state["iteration"]
        rng = np.random.default_rng([cfg.seed, 11, it])
        gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
        encoder.train(), decoder.train()
        batch = reference_batch(train_data, cfg.batch_size, rng, scale_t, start_noise, lengths)
        loss, nll, squared, kl = reference_loss(encoder, decoder, batch, cfg.kl_weight, gen)
        optimiser.zero_grad()
        loss.backward()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        optimiser.step()
        schedule.step()
        state["iteration"] = it = it + 1
        bar.update(1)
        if it % cfg.log_every == 0:
            for key, value in (("reference/nll", nll), ("reference/squared_error", squared), ("reference/kl", kl)):
                writer.add_scalar(key, value, it)
            bar.set_postfix({"nll": f"{nll:.3g}", "se": f"{squared:.3g}"})
        if it % cfg.valid_every == 0 or it == total:
            encoder.eval(), decoder.eval()
            valid = validation_error(encoder, decoder, valid_data, scale, cfg.seed, cfg.batch_size, lengths)
            writer.add_scalar("valid/reference_squared_error", valid, it)
            state["history"].append({"iteration": it, "valid_reference_squared_error": valid, "nll": nll, "kl": kl})
        if it % cfg.checkpoint_every == 0 or it == total:
            state["elapsed"] = time.perf_counter() - started
            save_checkpoint({"config": config_dict, "encoder": encoder.state_dict(), "decoder": decoder.state_dict(),
                  "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(), "state": state}, checkpoint)
    bar.close()
    writer.close()
    provenance = training_provenance(cfg, command, len(train_data), len(valid_trajs), state)
    model = SkillModel(model_config, normaliser, mapping, encoder=encoder, decoder=decoder, provenance=provenance)
    model.config.z_bound = skill_bound(model, train_trajs)
    model.prior = fit_skill_prior(np.concatenate([z[starts] for z, starts in model.encode_many(
        [t.skill_states for t in train_trajs[:PRIOR_DEMOS]])]))
    path = model.save(cfg.out)
    write_provenance(run_dir, provenance, state["history"])
    return path
