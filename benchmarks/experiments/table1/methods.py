"""Table 1's methods, our density variants, the appendix A.3 ablations and the settings every cell shares."""

from __future__ import annotations

from dataclasses import dataclass

from benchmarks.paper import PAPER_PAIRS

PAIRS = PAPER_PAIRS
"""The paper's robot pairs (source, target)."""
MAIN_METHODS = ("density", "density-entropy", "density-backward", "domain-adversarial", "cyclegan", "state-imitation",
                "identity", "random")
"""Every Table 1 method, in table order."""
VARIANTS = {"density-entropy": {"forward_entropy": True},
            "density-backward": {"use_forward": False, "learning_rate": 1e-3, "n_kernels": 2000}}
"""Our variants of the density method (not the paper's), trained with the same restarts."""
SHIPPED_TRANSLATOR_METHOD = "density-backward"
"""The method of the translators shipped in ``skill_envs/translators_data`` (the best Table 1 method on our
corpora); the suites' Table 2 uses the same one."""
ABLATIONS = {
    "density-no-forward": {"use_forward": False},
    "density-no-backward": {"use_backward": False},
    "density-no-sequence": {"use_sequence": False},
}
"""The appendix A.3 ablations: each one's overrides of the density config."""
METHOD_NAMES = {"density": "Ours (density)", "density-entropy": "Ours (density) + entropy term, not in the paper",
                "density-backward": "Ours (density), L_b only, lr 1e-3, 2000 kernels, not in the paper",
                "domain-adversarial": "DomAd", "cyclegan": "CycleGAN",
                "state-imitation": "State Im", "identity": "identity", "random": "random",
                "density-no-forward": "without L_f", "density-no-backward": "without L_b",
                "density-no-sequence": "without sequence (single skills)"}
"""A method's name in the leaderboard tables."""
TARGET_ACCURACY, TARGET_MARGIN = 0.80, 0.40
"""Our target: density label accuracy on each pair, and its margin over the better adversarial baseline."""


@dataclass(frozen=True)
class Table1Settings:
    """Training and metric settings shared by every cell (defaults: the paper's)."""

    iterations: int = 8000
    """Training iterations (density, domain-adversarial and CycleGAN)."""
    restarts: int = 3
    """Density restarts (chosen by its unsupervised objective)."""
    ablation_restarts: int = 1
    """Restarts of each ablation."""
    learning_rate: float = 1e-4
    """Adam learning rate (density and the adversarial translators)."""
    kernel_std: float = 0.5
    """GMM kernel std of training and the L_f / L_b metrics (authors' code 0.5; the paper's variance 0.5 is std
    0.707)."""
    n_kernels: int = 500
    """Kernels per GMM."""
    imitation_skills: int = 300
    """Skills imitated by state-imitation (source skills decoded, then imitated)."""
    n_labelled: int = 50
    """Labelled skills per robot for the few-label accuracy."""
    split: str | None = None
    """Corpus split to encode (default: all demos)."""
    max_trajectories: int | None = None
    """First N demos of each corpus (tests, quick runs)."""


def is_density(method: str) -> bool:
    """Whether ``method`` is the density translator, one of our variants or an ablation."""
    return method == "density" or method in ABLATIONS or method in VARIANTS


def with_ablations(methods: list[str] | tuple[str, ...], ablations: bool) -> list[str]:
    """``methods`` plus, with ``ablations``, the ablation variants and identity (their reference), as Table 1
    runs them."""
    methods = list(methods) + [m for m in ABLATIONS if ablations and m not in methods]
    if ablations and "identity" not in methods:
        methods.append("identity")
    return methods


def known_methods() -> list[str]:
    """Every method a Table 1 cell can run (for error messages)."""
    return [*MAIN_METHODS, *ABLATIONS]
