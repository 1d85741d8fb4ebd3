"""Temporal Variational Inference (Shankar & Gupta 2020): train one robot's skill model on its corpus.

Two stages, as in the paper (Shankar & Gupta 2020, section 3 and appendix):

1. **Pre-training** on random 12-16 step segments: the bidirectional :class:`SegmentEncoder` emits one
   ``z`` per segment, the :class:`LowLevelPolicy` reconstructs the segment's actions from
   ``[s_t, a_{t-1}, z]``. Loss: action NLL + ``kl_weight * KL(q(z) || N(0, I))``.
2. **Joint stage** on whole trajectories: the :class:`VariationalSegmenter` emits per-step termination
   logits ``b_t``; ``b_0 = 1``, ``b_t`` is forced to 0 within ``min_skill_length`` steps of the last
   switch and to 1 at ``max_skill_length``. Each segment it cuts is encoded by the pre-trained segment
   encoder (reparameterised Gaussian ``z``, fine-tuned here, KL as above), and the (frozen by default)
   policy, its hidden state reset per segment, scores the actions. The discrete ``b`` is trained by
   REINFORCE (reward: minus the trajectory's per-step NLL) with a moving-average baseline and
   epsilon-greedy exploration decaying from 0.3 to 0.1.

   Deviation from the paper, on purpose: TVI's joint-stage network emits ``z_t`` itself. Trained from
   scratch against the frozen policy it started (our first Sawyer run) at a per-step NLL of ~3,500, still
   there after 100 iterations, where the pre-trained encoder's is about -4; taking each segment's ``z``
   from the pre-trained encoder keeps the skill space the policy was trained in, and leaves the joint
   stage to learn where skills start.

Every iteration's randomness derives from ``(seed, stage, iteration)``, and a checkpoint (written
atomically every ``checkpoint_every`` iterations) holds the networks and optimisers, so a killed run
resumes where it stopped and ends with the same model as an uninterrupted one.

Entry point: :func:`train` with a :class:`~agents.tvi.config.TVIConfig`; CLI ``skill-bench train-skills``.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from agents.tvi.data import (
    Prepared,
    fit_action_mapping,
    fit_normaliser,
    length_batches,
    pad_trajectories,
    prepare,
    segment_batch,
)
from agents.tvi.config import RECIPES, TVIConfig, TVIRun, recipe_config
from agents.tvi.outputs import save_checkpoint, skill_bound, training_provenance, write_provenance
from agents.tvi.reference import train_reference
from skill_envs.data import read_corpus
from skill_envs.skills.model import SkillArchitecture, SkillModel, SkillModelConfig
from skill_envs.skills.networks import (
    LowLevelPolicy,
    SegmentEncoder,
    VariationalSegmenter,
    gaussian_nll,
    kl_to_standard_normal,
)


def _generator(seed: int, stage: int, iteration: int) -> tuple[np.random.Generator, torch.Generator]:
    rng = np.random.default_rng([seed, stage, iteration])
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    return rng, gen


# ------------------------------------------------------------------------------------------ losses
def corrective_inputs(states: torch.Tensor, actions: torch.Tensor, prev: torch.Tensor, noise: float,
                      action_scale: torch.Tensor, gen: torch.Generator):
    """Policy inputs and targets with the states moved off the demo (see ``TVIConfig.corrective_noise``).

    In normalised units a state moves by ``action * action_scale`` per step. With a random walk ``e_t``
    (action units): ``s'_t = s_t + e_t * action_scale``, target ``a'_t = a_t - e_t`` (reach ``s_{t+1}``
    from ``s'_t``), previous action ``a_{t-1} + e_t - e_{t-1}`` (what the perturbed robot last did)."""
    walk = torch.cumsum(noise * torch.randn(states.shape, generator=gen), dim=1)
    before = torch.cat([torch.zeros_like(walk[:, :1]), walk[:, :-1]], dim=1)
    moved_prev = prev + walk - before
    moved_prev[:, 0] = prev[:, 0]  # the first step has no previous action
    return states + walk * action_scale, actions - walk, moved_prev


def pretrain_loss(encoder, policy, batch, kl_weight: float, gen: torch.Generator, noise: float = 0.0,
                  action_scale: torch.Tensor | None = None):
    """Segment NLL + KL; returns (loss, per-step NLL, KL) with the last two detached for logging. With
    ``noise``, the policy term is on corrective inputs and targets (:func:`corrective_inputs`)."""
    states, actions, prev, mask = batch
    mean, log_std = encoder(states, actions, mask)
    z = mean + log_std.exp() * torch.randn(mean.shape, generator=gen)
    steps = states.shape[1]
    if noise > 0:
        states, actions, prev = corrective_inputs(states, actions, prev, noise, action_scale, gen)
    a_mean, a_log_std, _ = policy(states, prev, z.unsqueeze(1).expand(-1, steps, -1))
    nll = (gaussian_nll(a_mean, a_log_std, actions) * mask).sum(1)
    kl = kl_to_standard_normal(mean, log_std)
    loss = (nll + kl_weight * kl).mean()
    return loss, float(nll.detach().sum() / mask.sum()), float(kl.detach().mean())


def sample_boundaries(probs: np.ndarray, lengths: np.ndarray, cfg: TVIConfig, epsilon: float,
                      rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``b`` (B, T) under the forced lengths; ``free`` marks the steps whose choice was sampled."""
    batch, steps = probs.shape
    draws, explore, coin = rng.random((batch, steps)), rng.random((batch, steps)) < epsilon, rng.random((batch, steps)) < 0.5
    b = np.zeros((batch, steps), np.float32)
    free = np.zeros((batch, steps), np.float32)
    for row in range(batch):
        since = 0
        for t in range(int(lengths[row])):
            if t == 0 or since >= cfg.max_skill_length:
                b[row, t] = 1.0
            elif since >= cfg.min_skill_length:
                free[row, t] = 1.0
                b[row, t] = float(coin[row, t] if explore[row, t] else draws[row, t] < probs[row, t])
            since = 1 if b[row, t] else since + 1
    return b, free


def _segments(b: np.ndarray, lengths: np.ndarray) -> list[tuple[int, int, int]]:
    out = []
    for row in range(b.shape[0]):
        starts = list(np.flatnonzero(b[row, : int(lengths[row])])) + [int(lengths[row])]
        out.extend((row, int(s), int(e)) for s, e in zip(starts[:-1], starts[1:]))
    return out


def joint_loss(segmenter, encoder, policy, batch, cfg: TVIConfig, epsilon: float, baseline: float,
               rng: np.random.Generator, gen: torch.Generator):
    """Joint-stage loss (reparameterised segment z + REINFORCE on b). Returns (loss, stats, mean reward)."""
    states, actions, mask = batch
    logits = segmenter(states, actions, mask)
    lengths = mask.sum(1).numpy().astype(int)
    b, free = sample_boundaries(torch.sigmoid(logits).detach().numpy(), lengths, cfg, epsilon, rng)
    b_t, free_t = torch.from_numpy(b), torch.from_numpy(free)
    log_p_b = ((b_t * torch.nn.functional.logsigmoid(logits) + (1 - b_t) * torch.nn.functional.logsigmoid(-logits))
               * free_t).sum(1)

    segs = _segments(b, lengths)
    rows = torch.tensor([s[0] for s in segs])
    starts = torch.tensor([s[1] for s in segs])
    ends = torch.tensor([s[2] for s in segs])
    width = cfg.max_skill_length
    times = starts.unsqueeze(1) + torch.arange(width).unsqueeze(0)
    seg_mask = (times < ends.unsqueeze(1)).float()
    times = times.clamp_max(states.shape[1] - 1)
    seg_states = states[rows.unsqueeze(1), times]
    seg_actions = actions[rows.unsqueeze(1), times] * seg_mask.unsqueeze(-1)
    seg_prev = torch.zeros_like(seg_actions)
    seg_prev[:, 1:] = seg_actions[:, :-1]
    mean, log_std = encoder(seg_states, seg_actions, seg_mask)
    z = mean + log_std.exp() * torch.randn(mean.shape, generator=gen)
    a_mean, a_log_std, _ = policy(seg_states, seg_prev, z.unsqueeze(1).expand(-1, width, -1))
    seg_nll = (gaussian_nll(a_mean, a_log_std, seg_actions) * seg_mask).sum(1)
    seg_kl = kl_to_standard_normal(mean, log_std)
    n_rows = states.shape[0]
    nll_row = torch.zeros(n_rows).index_add(0, rows, seg_nll)
    kl_row = torch.zeros(n_rows).index_add(0, rows, seg_kl)
    steps = torch.from_numpy(lengths).float()
    reward = -(nll_row / steps).detach()
    reinforce = -((reward - baseline) * log_p_b).mean()
    loss = (nll_row.sum() + cfg.kl_weight * kl_row.sum()) / steps.sum() + reinforce
    stats = {"nll": float(nll_row.detach().sum() / steps.sum()), "kl_per_skill": float(seg_kl.detach().mean()),
             "skill_length": float(steps.sum() / len(segs)), "switch_prob": float((torch.sigmoid(logits.detach()) * free_t).sum() / free_t.sum().clamp_min(1))}
    return loss, stats, float(reward.mean())


# ------------------------------------------------------------------------------------------ training
def corpus_split(corpus) -> tuple[str, list, list]:
    """(robot, train, valid) trajectories of a one-robot corpus: ``valid`` is its ``mask/valid`` split (empty if it
    has none), ``train`` the rest (all of them when nothing else is left)."""
    trajectories = read_corpus(corpus).trajectories
    if not trajectories:
        raise ValueError(f"corpus {corpus} holds no demonstrations")
    robots = {t.robot for t in trajectories}
    if len(robots) != 1:
        raise ValueError(f"corpus {corpus} mixes robots {sorted(robots)}; train one skill model per robot")
    try:
        valid_names = {t.meta["demo"] for t in read_corpus(corpus, split="valid").trajectories}
    except ValueError:
        valid_names = set()
    train = [t for t in trajectories if t.meta.get("demo") not in valid_names] or trajectories
    valid = [t for t in trajectories if t.meta.get("demo") in valid_names]
    return robots.pop(), train, valid


def _model_config(cfg: TVIConfig, robot: str, state_dim: int) -> SkillModelConfig:
    architecture = {f.name: getattr(cfg, f.name) for f in fields(SkillArchitecture)}
    return SkillModelConfig(robot=robot, state_dim=state_dim, **architecture)


@torch.no_grad()
def validation_nll(encoder, policy, data: list[Prepared], cfg: TVIConfig, batches: int = 8) -> float:
    """Per-step action NLL of held-out segments with z = the encoder's mean (fixed seeded segments)."""
    total, steps = 0.0, 0.0
    for i in range(batches):
        rng = np.random.default_rng([cfg.seed, 99, i])
        states, actions, prev, mask = segment_batch(data, cfg.batch_size, rng)
        mean, _ = encoder(states, actions, mask)
        a_mean, a_log_std, _ = policy(states, prev, mean.unsqueeze(1).expand(-1, states.shape[1], -1))
        total += float((gaussian_nll(a_mean, a_log_std, actions) * mask).sum())
        steps += float(mask.sum())
    return total / steps


def train(cfg: TVIConfig, command: str = "", progress: bool = True, segmentation: str = "learned") -> Path:
    """Train (or resume) a skill model; returns the path of the written model file.

    ``segmentation`` (``"learned"`` or ``"fixed"``) is how the written model's ``encode`` cuts skills; it is
    not part of the training config, so re-running a finished run with another value only rewrites the
    model file.
    """
    if cfg.policy_type not in ("lstm", "reference"):
        raise ValueError(f"policy_type {cfg.policy_type!r}; expected 'lstm' or 'reference'")
    if cfg.encoder_type not in ("lstm", "flat") or (cfg.encoder_type == "flat" and cfg.policy_type != "reference"):
        raise ValueError(f"encoder_type {cfg.encoder_type!r} with policy_type {cfg.policy_type!r}; 'flat' needs "
                         "--policy-type reference (fixed-length skills), else use 'lstm'")
    torch.set_num_threads(max(1, cfg.threads))
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    robot, train_trajs, valid_trajs = corpus_split(cfg.corpus)
    if cfg.policy_type == "reference":
        model_cfg = _model_config(cfg, robot, train_trajs[0].skill_states.shape[1])
        return train_reference(cfg, robot, train_trajs, valid_trajs, model_cfg, command, progress)
    normaliser = fit_normaliser(train_trajs)
    action_scale = torch.as_tensor(normaliser.action_scale, dtype=torch.float32)
    mapping = fit_action_mapping(train_trajs)
    train_data = prepare(train_trajs, normaliser)
    valid_data = prepare(valid_trajs, normaliser) or train_data
    state_dim = train_data[0].states.shape[1]
    model_cfg = _model_config(cfg, robot, state_dim)
    model_cfg.segmentation = segmentation

    torch.manual_seed(cfg.seed)
    encoder = SegmentEncoder(state_dim, cfg.z_dim, cfg.hidden, cfg.encoder_layers)
    policy = LowLevelPolicy(state_dim, cfg.z_dim, cfg.hidden, cfg.policy_layers)
    segmenter = VariationalSegmenter(state_dim, cfg.segmenter_hidden, cfg.segmenter_layers)
    pre_opt = torch.optim.Adam([*encoder.parameters(), *policy.parameters()], lr=cfg.lr)
    joint_params = [*segmenter.parameters(), *encoder.parameters(),
                    *(policy.parameters() if cfg.train_policy_in_joint else [])]
    joint_opt = torch.optim.Adam(joint_params, lr=cfg.joint_lr)
    state = {"iteration": 0, "baseline": 0.0, "elapsed": 0.0, "history": [], "best": None}

    checkpoint = run_dir / "checkpoint.pt"
    config_dict = asdict(cfg)
    if checkpoint.exists():
        try:  # weights_only: a checkpoint holds tensors and plain data, so unpickling runs no code
            blob = torch.load(checkpoint, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise ValueError(f"{checkpoint} is not a readable TVI checkpoint ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0]}); use another --run-dir or delete the checkpoint") from exc
        if not isinstance(blob, dict) or not isinstance(blob.get("config"), dict):
            raise ValueError(f"{checkpoint} is not a TVI checkpoint (no config dict); use another --run-dir "
                             f"or delete the checkpoint")
        if blob["config"] != config_dict:
            changed = sorted(k for k in config_dict if blob["config"].get(k) != config_dict[k])
            raise ValueError(f"{checkpoint} was written by a run with a different config (fields {changed}); "
                             f"use another --run-dir or delete the checkpoint")
        for module, key in ((encoder, "encoder"), (policy, "policy"), (segmenter, "segmenter"),
                            (pre_opt, "pre_opt"), (joint_opt, "joint_opt")):
            module.load_state_dict(blob[key])
        state = blob["state"]

    def checkpoint_now():
        save_checkpoint({"config": config_dict, "encoder": encoder.state_dict(), "policy": policy.state_dict(),
                            "segmenter": segmenter.state_dict(), "pre_opt": pre_opt.state_dict(),
                            "joint_opt": joint_opt.state_dict(), "state": state}, checkpoint)

    # here, not at the top: tensorboard's import adds ~1.6 s, and only a training run writes scalars
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run_dir / "tb"))
    total = cfg.pretrain_iterations + cfg.joint_iterations
    batches_per_epoch = math.ceil(len(train_data) / cfg.batch_size)
    decay = max(1, min(cfg.epsilon_epochs * batches_per_epoch, cfg.joint_iterations))
    bar = tqdm(total=total, initial=state["iteration"], desc=f"TVI {robot}", disable=not progress, unit="it")
    started = time.perf_counter() - state["elapsed"]
    while state["iteration"] < total:
        it = state["iteration"]
        if it < cfg.pretrain_iterations:
            rng, gen = _generator(cfg.seed, 1, it)
            encoder.train(), policy.train()
            loss, nll, kl = pretrain_loss(encoder, policy, segment_batch(train_data, cfg.batch_size, rng),
                                          cfg.kl_weight, gen, cfg.corrective_noise, action_scale)
            pre_opt.zero_grad()
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_([*encoder.parameters(), *policy.parameters()], cfg.grad_clip)
            pre_opt.step()
            stats = {"pretrain/nll": nll, "pretrain/kl": kl}
        else:
            j = it - cfg.pretrain_iterations
            epoch, position = divmod(j, batches_per_epoch)
            index = length_batches(train_data, cfg.batch_size, np.random.default_rng([cfg.seed, 2, epoch]))[position]
            rng, gen = _generator(cfg.seed, 3, j)
            epsilon = cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * min(1.0, j / decay)
            segmenter.train(), encoder.train(), policy.train(cfg.train_policy_in_joint)
            loss, joint_stats, reward = joint_loss(segmenter, encoder, policy, pad_trajectories(train_data, index), cfg,
                                                   epsilon, state["baseline"], rng, gen)
            joint_opt.zero_grad()
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(joint_params, cfg.grad_clip)
            joint_opt.step()
            state["baseline"] = (cfg.baseline_beta * state["baseline"] + (1 - cfg.baseline_beta) * reward
                                 if j else reward)
            stats = {f"joint/{k}": v for k, v in joint_stats.items()} | {"joint/epsilon": epsilon}
        state["iteration"] = it = it + 1
        bar.update(1)
        if it % cfg.log_every == 0:
            for key, value in stats.items():
                writer.add_scalar(key, value, it)
            bar.set_postfix({k.split("/")[1]: f"{v:.3g}" for k, v in stats.items() if "nll" in k})
        if it % cfg.valid_every == 0 or it == cfg.pretrain_iterations:
            encoder.eval(), policy.eval()
            valid = validation_nll(encoder, policy, valid_data, cfg)
            writer.add_scalar("valid/segment_nll", valid, it)
            state["history"].append({"iteration": it, "valid_segment_nll": valid, **stats})
            if it <= cfg.pretrain_iterations and (state["best"] is None or valid < state["best"]["valid"]):
                state["best"] = {"valid": valid, "iteration": it, "encoder": copy.deepcopy(encoder.state_dict()),
                                 "policy": copy.deepcopy(policy.state_dict())}
            if it == cfg.pretrain_iterations and state["best"] is not None:
                # the joint stage starts from the pre-training weights of lowest held-out NLL
                encoder.load_state_dict(state["best"]["encoder"])
                policy.load_state_dict(state["best"]["policy"])
        if it % cfg.checkpoint_every == 0 or it == total:
            state["elapsed"] = time.perf_counter() - started
            checkpoint_now()
    bar.close()
    writer.close()
    provenance = training_provenance(cfg, command, len(train_data), len(valid_trajs), state)
    provenance["pretrain_best"] = None if state["best"] is None else {k: state["best"][k] for k in ("valid", "iteration")}
    model = SkillModel(model_cfg, normaliser, mapping, encoder=encoder, policy=policy,
                       segmenter=segmenter if cfg.joint_iterations > 0 else None, provenance=provenance)
    model.config.z_bound = skill_bound(model, train_trajs)
    path = model.save(cfg.out)
    write_provenance(run_dir, provenance, state["history"])
    return path


__all__ = ["RECIPES", "TVIConfig", "TVIRun", "corrective_inputs", "joint_loss", "pretrain_loss", "recipe_config",
           "sample_boundaries", "skill_bound", "train", "training_provenance", "validation_nll"]
