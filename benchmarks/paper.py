"""The paper's constants, written once: its robot pairs and its Table 1 / Table 2 numbers.

From "Translating Robot Skills: Learning Unsupervised Skill Correspondences Across Robots" (the paper this
project implements). Every table that prints the paper's numbers beside ours reads them from here.
"""

from __future__ import annotations

PAPER_PAIRS: tuple[tuple[str, str], ...] = (("BaxterRight", "BaxterLeft"), ("BaxterLeft", "Sawyer"),
                                            ("BaxterRight", "Sawyer"))
"""The paper's (source, target) robot pairs, in the order of its tables."""

# Paper Table 1: L_f, L_b, Chamfer, cycle error, label accuracy (%), supervised z error.
PAPER_TABLE1 = {
    ("BaxterRight", "BaxterLeft"): {
        "domain-adversarial": (38.1, 43.4, 20.1, 17.4, 10.3, 15.2), "cyclegan": (32.1, 39.8, 17.0, 9.2, 14.2, 14.9),
        "state-imitation": (45.3, 49.1, 31.0, 24.8, 32.8, 12.3), "density": (14.3, 20.1, 8.2, 10.2, 73.8, 8.1)},
    ("BaxterLeft", "Sawyer"): {
        "domain-adversarial": (50.9, 60.1, 24.2, 21.3, 9.8, 14.9), "cyclegan": (38.5, 53.7, 17.1, 8.8, 12.0, 15.4),
        "state-imitation": (66.5, 73.1, 38.9, 22.4, 19.3, 36.8), "density": (16.8, 33.9, 7.8, 9.0, 68.7, 9.0)},
    ("BaxterRight", "Sawyer"): {
        "domain-adversarial": (54.8, 80.2, 21.2, 24.8, 11.1, 19.1), "cyclegan": (47.3, 78.5, 16.7, 10.3, 16.8, 20.1),
        "state-imitation": (72.5, 85.4, 33.9, 27.7, 20.1, 23.0), "density": (15.4, 36.5, 7.2, 10.1, 64.6, 12.1)},
}
# The paper's Table 2 (average reward over 10 episodes): source, HRL (500 ep), zero-shot, fine-tune (50 ep).
PAPER_TABLE2: dict[tuple[str, str], dict[str, float]] = {
    ("BaxterRight->BaxterLeft", "Reach"): {"source": 16.4, "hrl": 12.2, "zero_shot": 19.2, "finetune": 20.1},
    ("BaxterRight->BaxterLeft", "Push"): {"source": 30.1, "hrl": 12.6, "zero_shot": 17.2, "finetune": 19.1},
    ("BaxterRight->BaxterLeft", "Slide"): {"source": 21.3, "hrl": 10.7, "zero_shot": 13.4, "finetune": 18.9},
    ("BaxterLeft->Sawyer", "Reach"): {"source": 14.6, "hrl": 13.2, "zero_shot": 18.6, "finetune": 19.1},
    ("BaxterLeft->Sawyer", "Push"): {"source": 33.4, "hrl": 11.3, "zero_shot": 34.5, "finetune": 37.1},
    ("BaxterLeft->Sawyer", "Slide"): {"source": 20.4, "hrl": 17.2, "zero_shot": 24.6, "finetune": 38.1},
    ("BaxterRight->Sawyer", "Reach"): {"source": 16.4, "hrl": 15.2, "zero_shot": 20.8, "finetune": 29.7},
    ("BaxterRight->Sawyer", "Push"): {"source": 30.1, "hrl": 12.6, "zero_shot": 28.5, "finetune": 32.5},
    ("BaxterRight->Sawyer", "Slide"): {"source": 21.3, "hrl": 10.7, "zero_shot": 29.1, "finetune": 30.5},
}

__all__ = ["PAPER_PAIRS", "PAPER_TABLE1", "PAPER_TABLE2"]
