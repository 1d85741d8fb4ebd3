"""The paper's density-matching translator (section 3.4, eq. 1-5, Algorithm 1).

Maximise ``L = L_f + L_b`` over a source->target :class:`~skill_envs.translators.MLPTranslator`:

* ``L_f = E[log p_T(x_{S->T})]``: translated source skill tuples under the *fixed* target GMM (one
  equal-weight isotropic kernel per sampled target tuple, at most ``n_kernels``).
* ``L_b = E[log p_{S->T}(x_T)]``: target tuples under the translated-source GMM, whose kernels are the
  ``n_kernels`` sampled source tuples translated *afresh every iteration*, so ``L_b`` is differentiable.

Epsilon noise (appendix A.1.5: "epsilon noise ... during sampling from the learnt networks", 0.3 -> 0.1 over
200 epochs): we read it as extra Gaussian noise of std ``epsilon`` added to the translated batch samples
``x_{S->T}`` (on top of the network's fixed ``output_std``), decaying linearly over the first
``epsilon_decay_iterations`` iterations: exploration in the target space while fitting ``L_f``. It is not
epsilon-greedy (the translator has no discrete choice) and not input noise; ``epsilon_on="input"`` adds it
to the source batch instead and ``"none"`` turns it off. The paper's "epochs" are iterations here (its 8,000
"epochs" are the 8,000 iterations of batch 32).

Restarts: ``n_restarts`` runs with seeds :func:`restart_seed` ``(seed, i)`` = ``seed * RESTART_STRIDE + i``
(seed 0: ``0, 1, 2, ...``; seed 1: ``1000, 1001, ...``), so the restarts of different seeds never share
an initialisation; the one with the highest unsupervised
objective (:func:`density_objective`, full data, no noise, no labels) is returned, and every restart's
objective is kept in the result.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Literal

import torch

from agents.translators.common import (
    RestartRecord,
    SkillSpace,
    Standardization,
    TrainResult,
    best_index,
    check_pair,
    choose,
    fold_standardization,
    linear_schedule,
    skill_space,
    translate_items,
)
from agents.translators.gmm import AUTHORS_KERNEL_STD, gmm_log_density
from agents.translators.tuples import SkillCorpus
from skill_envs.translators import MLPTranslator


RESTART_STRIDE = 1000
"""Seeds apart of the restarts of consecutive seeds (at most this many restarts)."""


def restart_seed(seed: int, restart: int) -> int:
    """Seed of restart ``restart`` of a run with ``seed``: distinct across seeds and restarts."""
    return seed * RESTART_STRIDE + restart


@dataclass(frozen=True)
class DensityConfig:
    """Density-matching translator training (defaults: the paper / the authors' code)."""

    iterations: int = 8000
    """Gradient steps (the paper's "8000 epochs")."""
    batch_size: int = 32
    """Source and target tuples per step."""
    learning_rate: float = 1e-4
    """Adam learning rate (paper 1e-4; on synthetic data 1e-3 converges within 2,000 steps)."""
    n_kernels: int = 500
    """Kernels per GMM (target and translated source), sampled once per restart from the tuples."""
    kernel_std: float = AUTHORS_KERNEL_STD
    """Kernel standard deviation: the authors' code uses 0.5; the paper's variance 0.5 is std ~0.707."""
    standardize: bool = False
    """Ours, not the paper's: train between per-dimension standardised skill spaces (unlabelled mean/std of
    each corpus), folded back into the raw spaces afterwards (:func:`fold_standardization`). The kernel scale
    is then relative to each space's spread; without it a fixed ``kernel_std`` can be as wide as the whole
    skill space of a model whose ``z`` is small (the selection objective is in the standardised spaces)."""
    kernel_std_start: float | None = None
    """Coarse-to-fine option (ours, not the paper's): start the training kernels at this std and shrink them
    geometrically to ``kernel_std`` over ``kernel_anneal_iterations`` (None: fixed ``kernel_std``). Wide
    kernels make every target mode pull on every translated point, so training is less stuck in the nearest
    kernel's basin; the selection objective always uses ``kernel_std``."""
    kernel_anneal_iterations: int = 4000
    """Iterations of the kernel-std annealing."""
    forward_entropy: bool = False
    """Ours, not the paper's: subtract from ``L_f`` the log-density of the translated batch under the
    translated-source GMM itself, making the forward term ``-KL(p_{S->T} || p_T)`` instead of
    ``-KL - H(p_{S->T})``: the paper's ``L_f`` alone rewards shrinking the translated distribution onto
    the target's densest region."""
    use_forward: bool = True
    """Include ``L_f`` (off: the "without L_f" ablation)."""
    use_backward: bool = True
    """Include ``L_b`` (off: the "without L_b" ablation)."""
    use_sequence: bool = True
    """Match skill-tuple GMMs (off: single-skill GMMs, the "without sequence information" ablation)."""
    epsilon_start: float = 0.3
    """Initial std of the epsilon noise added to the translated batch samples."""
    epsilon_end: float = 0.1
    """Final epsilon noise std."""
    epsilon_decay_iterations: int = 200
    """Iterations over which epsilon decays linearly (the paper's "200 epochs")."""
    epsilon_on: Literal["output", "input", "none"] = "output"
    """Where epsilon noise goes: translated samples (default), source inputs, or nowhere."""
    hidden: int = 48
    """Translator hidden units."""
    layers: int = 4
    """Translator ReLU layers."""
    output_std: float = 0.05
    """Translator's fixed output std (the authors' code)."""
    n_restarts: int = 1
    """Independent runs (seeds :func:`restart_seed`); the best by the unsupervised objective is kept."""
    seed: int = 0
    """Seed of restart 0."""
    eval_points: int = 2000
    """At most this many tuples per side (and kernels) for the selection objective."""
    log_every: int = 100
    """Record batch losses every this many iterations (0: never)."""

    def __post_init__(self) -> None:
        if not (self.use_forward or self.use_backward):
            raise ValueError("DensityConfig: at least one of use_forward / use_backward must be on")
        if self.epsilon_on not in ("output", "input", "none"):
            raise ValueError(f"DensityConfig: epsilon_on must be output, input or none, got {self.epsilon_on!r}")
        if self.n_restarts > RESTART_STRIDE:
            raise ValueError(f"DensityConfig: n_restarts must be <= {RESTART_STRIDE}, got {self.n_restarts}")
        for name in ("iterations", "batch_size", "n_kernels", "n_restarts", "hidden", "layers", "eval_points"):
            if getattr(self, name) < 1:
                raise ValueError(f"DensityConfig: {name} must be >= 1, got {getattr(self, name)}")
        if self.kernel_std_start is not None and self.kernel_std_start <= 0:
            raise ValueError(f"DensityConfig: kernel_std_start must be > 0, got {self.kernel_std_start}")
        if self.kernel_std <= 0 or self.learning_rate <= 0:
            raise ValueError(
                f"DensityConfig: kernel_std and learning_rate must be > 0, got {self.kernel_std}, {self.learning_rate}"
            )


def log_likelihood_forward(
    translator: MLPTranslator, source: SkillSpace, target_kernels: torch.Tensor, kernel_std: float
) -> torch.Tensor:
    """Mean log-density of the translated (mean) source items under the target GMM (``L_f``)."""
    return gmm_log_density(translate_items(translator, source.items, source.keep), target_kernels, kernel_std).mean()


def log_likelihood_backward(
    translator: MLPTranslator, source_kernels: SkillSpace, target_points: torch.Tensor, kernel_std: float
) -> torch.Tensor:
    """Mean log-density of target items under the GMM of translated source kernels (``L_b``)."""
    kernels = translate_items(translator, source_kernels.items, source_kernels.keep)
    return gmm_log_density(target_points, kernels, kernel_std).mean()


def density_objective(
    translator: MLPTranslator, source: SkillSpace, target: SkillSpace, config: DensityConfig
) -> dict[str, float]:
    """The unsupervised selection objective on (up to ``eval_points`` of) the full data, without noise.

    Subsets are drawn with the fixed seed ``config.seed`` so every restart is scored on the same points.
    """
    generator = torch.Generator().manual_seed(config.seed)
    src = _subset(source, choose(len(source), config.eval_points, generator))
    tgt = _subset(target, choose(len(target), config.eval_points, generator))
    with torch.no_grad():
        lf = float(log_likelihood_forward(translator, src, tgt.flat, config.kernel_std))
        lb = float(log_likelihood_backward(translator, src, tgt.flat, config.kernel_std))
    objective = (lf if config.use_forward else 0.0) + (lb if config.use_backward else 0.0)
    return {"objective": objective, "log_likelihood_forward": lf, "log_likelihood_backward": lb}


def _subset(space: SkillSpace, index: torch.Tensor) -> SkillSpace:
    return SkillSpace(space.items[index], space.keep[index])


def training_kernel_std(config: DensityConfig, iteration: int) -> float:
    """Kernel std at ``iteration``: ``kernel_std``, or annealed geometrically from ``kernel_std_start``."""
    if config.kernel_std_start is None:
        return config.kernel_std
    fraction = min(1.0, iteration / max(1, config.kernel_anneal_iterations))
    return float(config.kernel_std_start * (config.kernel_std / config.kernel_std_start) ** fraction)


def train_density_once(source: SkillSpace, target: SkillSpace, config: DensityConfig, seed: int,
                       source_robot: str, target_robot: str) -> RestartRecord:
    """One restart of Algorithm 1 with ``seed`` (network init, kernels, batches, noise)."""
    start = time.perf_counter()
    generator = torch.Generator().manual_seed(seed)
    z_dim = source.items.shape[-1]
    translator = MLPTranslator(
        source_robot, target_robot, z_dim, config.hidden, config.layers, config.output_std, seed=seed
    )
    optimizer = torch.optim.Adam(translator.parameters(), lr=config.learning_rate, fused=True)
    target_kernels = target.flat[choose(len(target), config.n_kernels, generator)]  # fixed p_T
    source_kernels = _subset(source, choose(len(source), config.n_kernels, generator))
    history: list[dict[str, float]] = []
    for iteration in range(config.iterations):
        epsilon = linear_schedule(config.epsilon_start, config.epsilon_end, config.epsilon_decay_iterations, iteration)
        kernel_std = training_kernel_std(config, iteration)
        lf, lb = density_step(translator, source, target, source_kernels, target_kernels, config, epsilon, generator,
                              kernel_std)
        loss = -(lf + lb)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if config.log_every and iteration % config.log_every == 0:
            history.append({
                "iteration": iteration,
                "epsilon": epsilon,
                "kernel_std": kernel_std,
                "log_likelihood_forward": float(lf.detach()),
                "log_likelihood_backward": float(lb.detach()),
            })
    translator.eval()
    scores = density_objective(translator, source, target, config)
    return RestartRecord(
        seed=seed,
        objective=scores.pop("objective"),
        translator=translator,
        terms=scores,
        history=history,
        seconds=time.perf_counter() - start,
    )


def density_step(
    translator: MLPTranslator,
    source: SkillSpace,
    target: SkillSpace,
    source_kernels: SkillSpace,
    target_kernels: torch.Tensor,
    config: DensityConfig,
    epsilon: float,
    generator: torch.Generator,
    kernel_std: float | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batch ``L_f`` and ``L_b`` of one iteration (a disabled term is a zero tensor).

    ``L_f``: sample ``x_{S->T} ~ T(.|x_S)`` for a source batch, plus epsilon noise, under the fixed ``p_T``.
    ``L_b``: a target batch under the GMM of the freshly translated source kernels. The batch and the
    kernels go through the network in one call.
    """
    kernel_std = config.kernel_std if kernel_std is None else kernel_std
    parts: list[tuple[torch.Tensor, torch.Tensor]] = []
    if config.forward_entropy and not (config.use_forward and config.use_backward):
        raise ValueError("forward_entropy needs both use_forward and use_backward (it uses the source kernels)")
    if config.use_forward:
        index = torch.randint(len(source), (config.batch_size,), generator=generator)
        items, keep = source.items[index], source.keep[index]
        if config.epsilon_on == "input":
            items = items + epsilon * torch.randn(items.shape, generator=generator) * keep
        parts.append((items, keep))
    if config.use_backward:
        parts.append((source_kernels.items, source_kernels.keep))
    items = torch.cat([p[0] for p in parts])
    keep = torch.cat([p[1] for p in parts])
    n, k, d = items.shape
    mean = translator(items.reshape(n * k, d)).reshape(n, k, d)
    lf = lb = torch.zeros(())
    if config.use_forward:
        b = config.batch_size
        sample = mean[:b] + config.output_std * torch.randn((b, k, d), generator=generator)
        if config.epsilon_on == "output":
            sample = sample + epsilon * torch.randn((b, k, d), generator=generator)
        translated = (sample * keep[:b]).reshape(b, k * d)
        lf = gmm_log_density(translated, target_kernels, kernel_std).mean()
        mean, keep = mean[b:], keep[b:]
    if config.use_backward:
        kernels = (mean * keep).reshape(len(mean), k * d)
        if config.use_forward and config.forward_entropy:
            lf = lf - gmm_log_density(translated, kernels, kernel_std).mean()
        points = target.flat[torch.randint(len(target), (config.batch_size,), generator=generator)]
        lb = gmm_log_density(points, kernels, kernel_std).mean()
    return lf, lb


def train_density(source: SkillCorpus, target: SkillCorpus, config: DensityConfig = DensityConfig()) -> TrainResult:
    """Trains ``source.robot -> target.robot`` by density matching; returns the best of ``n_restarts``.

    Reads only the corpora's robots and skill sequences (labels are for metrics).
    """
    check_pair(source, target)
    if config.standardize:
        s_stats, t_stats = Standardization.of(source), Standardization.of(target)
        source, target = s_stats.apply(source), t_stats.apply(target)
    src, tgt = skill_space(source, config.use_sequence), skill_space(target, config.use_sequence)
    restarts = [
        train_density_once(src, tgt, config, restart_seed(config.seed, i), source.robot, target.robot)
        for i in range(config.n_restarts)
    ]
    if config.standardize:
        for record in restarts:
            fold_standardization(record.translator, s_stats, t_stats)
    best = best_index([r.objective for r in restarts])
    return TrainResult("density", restarts[best].translator, best, restarts, asdict(config))
