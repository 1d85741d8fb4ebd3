"""Adversarial baselines of the paper's Table 1: domain-adversarial and CycleGAN.

Both use the same data, skill spaces (tuples, or single skills with ``use_sequence=False``) and translator
network as the density-matching method, and alternate discriminator and generator phases of
``phase_iterations`` steps each.

* Domain-adversarial: a discriminator ``D_T`` on target-space skill tuples tells target tuples from
  translated source tuples; the translator is trained to fool it.
* CycleGAN: two translators (``S->T`` and ``T->S``, one two-way :class:`MLPTranslator`), a discriminator per
  domain, and a cycle-consistency term ``|F(G(z_S)) - z_S|^2 + |G(F(z_T)) - z_T|^2`` weighted by
  ``cycle_weight``.

``gan_loss="gan"`` is the non-saturating logistic GAN loss, ``"lsgan"`` the least-squares one. Neither
method has a label-free objective comparable across runs, so there are no restarts: the result holds one.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from agents.translators.common import RestartRecord, SkillSpace, TrainResult, check_pair, skill_space, translate_items
from agents.translators.tuples import SkillCorpus
from skill_envs.translators import MLPTranslator, gaussian_mlp


@dataclass(frozen=True)
class AdversarialConfig:
    """Domain-adversarial / CycleGAN training (same budget defaults as the density translator)."""

    iterations: int = 8000
    """Total steps (discriminator and generator phases together)."""
    batch_size: int = 32
    """Tuples per domain per step."""
    learning_rate: float = 1e-4
    """Adam learning rate of the translator(s)."""
    discriminator_learning_rate: float = 1e-4
    """Adam learning rate of the discriminator(s)."""
    phase_iterations: int = 1
    """Length of each alternating phase (discriminator first)."""
    gan_loss: Literal["gan", "lsgan"] = "gan"
    """Adversarial loss: non-saturating logistic (gan) or least squares (lsgan)."""
    use_sequence: bool = True
    """Discriminate skill tuples (True) or single skills (False)."""
    cycle_weight: float = 10.0
    """CycleGAN only: weight of the cycle-consistency term."""
    hidden: int = 48
    """Hidden units of translators and discriminators."""
    layers: int = 4
    """ReLU layers of translators; discriminators use the same."""
    output_std: float = 0.05
    """Translators' fixed output std."""
    seed: int = 0
    """Seed (network init, batches, noise)."""
    log_every: int = 100
    """Record losses every this many steps (0: never)."""

    def __post_init__(self) -> None:
        if self.gan_loss not in ("gan", "lsgan"):
            raise ValueError(f"AdversarialConfig: gan_loss must be gan or lsgan, got {self.gan_loss!r}")
        for name in ("iterations", "batch_size", "phase_iterations", "hidden", "layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"AdversarialConfig: {name} must be >= 1, got {getattr(self, name)}")


def _adversarial_loss(logits: torch.Tensor, real: bool, kind: str) -> torch.Tensor:
    if kind == "lsgan":
        return (logits - (1.0 if real else 0.0)).square().mean()
    target = torch.ones_like(logits) if real else torch.zeros_like(logits)
    return F.binary_cross_entropy_with_logits(logits, target)


def _batch(space: SkillSpace, size: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    index = torch.randint(len(space), (size,), generator=generator)
    return space.items[index], space.keep[index]


def _discriminator(space: SkillSpace, config: AdversarialConfig, seed: int) -> nn.Module:
    return gaussian_mlp(space.flat.shape[1], 1, config.hidden, config.layers, seed)


def _sampler(translator_fn, config: AdversarialConfig, generator: torch.Generator):
    def sample(z: torch.Tensor) -> torch.Tensor:
        mean = translator_fn(z)
        return mean + config.output_std * torch.randn(mean.shape, generator=generator)

    return sample


class _Run:
    """What both adversarial trainers set up and finish the same way: the skill spaces, the seeded batch
    generator, the translator with its Adam, the loss history and the clock."""

    def __init__(self, source: SkillCorpus, target: SkillCorpus, config: AdversarialConfig, two_way: bool):
        check_pair(source, target)
        self.config, self.start, self.history = config, time.perf_counter(), []
        self.src, self.tgt = skill_space(source, config.use_sequence), skill_space(target, config.use_sequence)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.translator = MLPTranslator(source.robot, target.robot, source.z_dim, config.hidden, config.layers,
                                        config.output_std, two_way=two_way, seed=config.seed)
        self.opt_g = torch.optim.Adam(self.translator.parameters(), lr=config.learning_rate, betas=(0.5, 0.999))

    def discriminator_optimiser(self, *discriminators: nn.Module) -> torch.optim.Adam:
        params = [p for disc in discriminators for p in disc.parameters()]
        return torch.optim.Adam(params, lr=self.config.discriminator_learning_rate, betas=(0.5, 0.999))

    def discriminator_phase(self, step: int) -> bool:
        """Phases alternate every ``phase_iterations`` steps, the discriminator's first."""
        return (step // self.config.phase_iterations) % 2 == 0

    def log(self, step: int, discriminator_phase: bool, loss: torch.Tensor) -> None:
        if self.config.log_every and step % self.config.log_every == 0:
            self.history.append({"iteration": step, "phase": "discriminator" if discriminator_phase else "generator",
                                 "loss": float(loss.detach())})

    def result(self, method: str) -> TrainResult:
        self.translator.eval()
        record = RestartRecord(self.config.seed, float("nan"), self.translator, {}, self.history,
                               time.perf_counter() - self.start)
        return TrainResult(method, self.translator, 0, [record], asdict(self.config))


def _update(optimiser: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    optimiser.step()


def train_domain_adversarial(
    source: SkillCorpus, target: SkillCorpus, config: AdversarialConfig = AdversarialConfig()
) -> TrainResult:
    """Trains a source->target translator against a target-space tuple discriminator (labels unused)."""
    run = _Run(source, target, config, two_way=False)
    src, tgt, generator = run.src, run.tgt, run.generator
    disc = _discriminator(tgt, config, config.seed + 1)
    opt_d = run.discriminator_optimiser(disc)
    sample = _sampler(run.translator, config, generator)
    kind = config.gan_loss
    for step in range(config.iterations):
        items, keep = _batch(src, config.batch_size, generator)
        real = tgt.flat[torch.randint(len(tgt), (config.batch_size,), generator=generator)]
        discriminator_phase = run.discriminator_phase(step)
        if discriminator_phase:
            with torch.no_grad():
                fake = translate_items(sample, items, keep)
            loss = _adversarial_loss(disc(real), True, kind) + _adversarial_loss(disc(fake), False, kind)
            _update(opt_d, loss)
        else:
            loss = _adversarial_loss(disc(translate_items(sample, items, keep)), True, kind)
            _update(run.opt_g, loss)
        run.log(step, discriminator_phase, loss)
    return run.result("domain-adversarial")


def train_cyclegan(
    source: SkillCorpus, target: SkillCorpus, config: AdversarialConfig = AdversarialConfig()
) -> TrainResult:
    """Trains a two-way translator (S->T, T->S) with adversarial + cycle-consistency terms (labels unused)."""
    run = _Run(source, target, config, two_way=True)
    src, tgt, generator = run.src, run.tgt, run.generator
    forward, backward = run.translator.net, run.translator.net_back
    disc_t = _discriminator(tgt, config, config.seed + 1)
    disc_s = _discriminator(src, config, config.seed + 2)
    opt_d = run.discriminator_optimiser(disc_t, disc_s)
    to_t, to_s = _sampler(forward, config, generator), _sampler(backward, config, generator)
    kind = config.gan_loss
    for step in range(config.iterations):
        s_items, s_keep = _batch(src, config.batch_size, generator)
        t_items, t_keep = _batch(tgt, config.batch_size, generator)
        s_flat, t_flat = s_items.reshape(len(s_items), -1), t_items.reshape(len(t_items), -1)
        discriminator_phase = run.discriminator_phase(step)
        if discriminator_phase:
            with torch.no_grad():
                fake_t, fake_s = translate_items(to_t, s_items, s_keep), translate_items(to_s, t_items, t_keep)
            loss = (_adversarial_loss(disc_t(t_flat), True, kind) + _adversarial_loss(disc_t(fake_t), False, kind)
                    + _adversarial_loss(disc_s(s_flat), True, kind) + _adversarial_loss(disc_s(fake_s), False, kind))
            _update(opt_d, loss)
        else:
            fake_t, fake_s = translate_items(to_t, s_items, s_keep), translate_items(to_s, t_items, t_keep)
            adversarial = _adversarial_loss(disc_t(fake_t), True, kind) + _adversarial_loss(disc_s(fake_s), True, kind)
            z_s, m_s = s_items.reshape(-1, s_items.shape[-1]), s_keep.reshape(-1)
            z_t, m_t = t_items.reshape(-1, t_items.shape[-1]), t_keep.reshape(-1)
            cycle = (((backward(forward(z_s)) - z_s).square().sum(1) * m_s).sum() / m_s.sum()
                     + ((forward(backward(z_t)) - z_t).square().sum(1) * m_t).sum() / m_t.sum())
            loss = adversarial + config.cycle_weight * cycle
            _update(run.opt_g, loss)
        run.log(step, discriminator_phase, loss)
    return run.result("cyclegan")
