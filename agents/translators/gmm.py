"""Equal-weight isotropic Gaussian mixtures with one kernel per point (paper eq. 1 and 3).

``log p(x) = logsumexp_i(-|x - mu_i|^2 / (2 s^2)) - log K - (d / 2) log(2 pi s^2)``, the same density as
``MixtureSameFamily(Categorical(uniform), Independent(Normal(means, s), 1))`` (the authors' construction,
:func:`gmm_distribution`), computed with one matrix product so it is fast and differentiable in both ``x``
and the kernel means.

Kernel scale: the paper (appendix A.1.5) gives a kernel *variance* ``sigma^2 = 0.5``; the authors' code
passes 0.5 as the *standard deviation*. Everything here takes ``kernel_std``; the default elsewhere is the
code's 0.5 (:data:`AUTHORS_KERNEL_STD`), and the paper's value is :data:`PAPER_KERNEL_STD` = sqrt(0.5).
"""

from __future__ import annotations

import math

import torch
from torch import distributions as D

AUTHORS_KERNEL_STD = 0.5
PAPER_KERNEL_STD = math.sqrt(0.5)
LOG_FLOOR = -80.0


def squared_distances(x: torch.Tensor, means: torch.Tensor) -> torch.Tensor:
    """``(B, K)`` squared Euclidean distances between rows of ``x`` (B, d) and ``means`` (K, d)."""
    cross = x @ means.T
    return ((x * x).sum(1, keepdim=True) + (means * means).sum(1)[None, :] - 2.0 * cross).clamp_min(0.0)


def gmm_log_density(x: torch.Tensor, means: torch.Tensor, kernel_std: float) -> torch.Tensor:
    """``(B,)`` log-density of ``x`` under the equal-weight GMM with kernels ``N(means_i, kernel_std^2 I)``."""
    if kernel_std <= 0:
        raise ValueError(f"kernel_std must be > 0, got {kernel_std}")
    k, d = means.shape
    log_kernel = -0.5 * squared_distances(x, means) / kernel_std**2
    norm = math.log(k) + 0.5 * d * math.log(2.0 * math.pi * kernel_std**2)
    # logsumexp with the terms more than LOG_FLOOR below the row maximum floored: their weight is < e^-80
    # each, and exp() of float32 values below -87 yields denormals, which are ~100x slower on CPU.
    peak = log_kernel.detach().amax(dim=1, keepdim=True)
    shifted = (log_kernel - peak).clamp_min(LOG_FLOOR)
    return (peak.squeeze(1) + shifted.exp().sum(dim=1).log()) - norm


def gmm_distribution(means: torch.Tensor, kernel_std: float) -> D.MixtureSameFamily:
    """The same GMM as a ``torch.distributions`` object (the authors' construction; slower)."""
    k = means.shape[0]
    mixture = D.Categorical(logits=torch.zeros(k, dtype=means.dtype))
    return D.MixtureSameFamily(mixture, D.Independent(D.Normal(means, kernel_std), 1))
