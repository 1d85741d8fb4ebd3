"""The skill-quality figure: one legend naming every robot's labels."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from benchmarks.experiments.skill_quality_figures import plot_skill_space, skill_space_figure
from skill_envs.demos import SKILL_LABELS


def test_skill_space_legend_covers_every_robots_labels(tmp_path):
    rng = np.random.default_rng(0)
    results = [{"robot": "Sawyer", "skills": (rng.normal(size=(20, 16)), np.array([0, 3] * 10))},
               {"robot": "BaxterLeft", "skills": (rng.normal(size=(20, 16)), np.array([1, 3] * 10))}]
    fig = skill_space_figure(results)
    legend = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    plt.close(fig)
    assert legend == [SKILL_LABELS[0], SKILL_LABELS[1], SKILL_LABELS[3]]  # label 0 is only on the first robot
    assert plot_skill_space(results, tmp_path / "f.png").stat().st_size > 0
