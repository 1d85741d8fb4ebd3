"""Pictures of a skill space: the PCA of held-out skills by true label, and decoded skills beside the demo.

:func:`plot_skill_space` draws ``skill_space.png`` of ``skill-bench skill-quality``; :func:`decoded_skill_strip`
its ``<robot>_skills.png``: held-out skills, the demo above and the policy ``pi`` decoding the skill's ``z`` below.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after the backend is chosen
import numpy as np

from benchmarks.experiments.skill_quality import demo_attrs, skill_frames
from benchmarks.harness.sections import save_png
from skill_envs.data import read_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.skills.model import SkillModel


def _save(fig, out: Path, **savefig) -> Path:
    """Write ``fig`` to ``out`` atomically (see :func:`skill_envs.common.atomic_path`) and close it."""
    try:
        save_png(fig, out, **savefig)
    finally:
        plt.close(fig)
    return out


def plot_skill_space(results: list[dict], out: Path) -> Path:
    """PCA of each robot's held-out skills, coloured by true label, written to ``out``."""
    return _save(skill_space_figure(results), out, dpi=110)


def skill_space_figure(results: list[dict]):
    """The figure of :func:`plot_skill_space`; one legend with every label of every robot."""
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4.5), squeeze=False)
    cmap = plt.get_cmap("tab20")
    handles = {}  # label -> a scatter of it: the legend covers every robot's labels, not the last one's
    for ax, res in zip(axes[0], results):
        z, y = res["skills"]
        centred = z - z.mean(0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        xy = centred @ vt[:2].T
        for label in np.unique(y):
            pick = y == label
            handles[int(label)] = ax.scatter(xy[pick, 0], xy[pick, 1], s=6, color=cmap(label % 20),
                                             label=SKILL_LABELS[label])
        ax.set_title(f"{res['robot']} skill space (PCA of held-out skills)")
        ax.set_xlabel("PC 1")
        ax.set_ylabel("PC 2")
    ordered = [handles[k] for k in sorted(handles)]
    axes[0][-1].legend(ordered, [SKILL_LABELS[k] for k in sorted(handles)], fontsize=7, markerscale=2,
                       loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return fig


def decoded_skill_strip(model: SkillModel, corpus: str, out: Path, n_skills: int = 4, frames: int = 4,
                        seed: int = 0) -> Path:
    """PNG: ``n_skills`` held-out skills (labelled by their true label) decoded by ``pi`` from the demo's
    state where the skill starts, ``frames`` snapshots each (the first row is the demo, the second pi)."""
    valid = [t for t in read_corpus(corpus, split="valid").trajectories if t.labels is not None]
    rng = np.random.default_rng(seed)
    picks = [valid[i] for i in rng.choice(len(valid), min(n_skills, len(valid)), replace=False)]
    attrs = demo_attrs(corpus, [t.meta["demo"] for t in picks])
    fig, axes = plt.subplots(2 * len(picks), frames, figsize=(2.2 * frames, 2.0 * 2 * len(picks)), squeeze=False)
    for k, traj in enumerate(picks):
        a = attrs[traj.meta["demo"]]
        z, starts = model.encode(traj.skill_states)
        which = int(rng.integers(len(starts)))
        begin = int(starts[which])
        end = int(starts[which + 1]) if which + 1 < len(starts) else len(z)
        label = SKILL_LABELS[int(np.bincount(traj.labels[begin:end]).argmax())]
        parts = str(a["env_id"]).split("/")[-1].split("-")
        for row, decoded in ((2 * k, False), (2 * k + 1, True)):
            env = ManipulationEnv(robot=parts[1], task=parts[0], render_mode="rgb_array", width=200, height=150)
            env.reset(seed=int(a["seed"]))
            gripper = -1.0
            for action in traj.actions[:begin]:  # exact replay of the demo up to the skill's start
                env.step(action)
                gripper = float(action[7])
            images = skill_frames(env, model, z[begin], end - begin, frames, gripper,
                                  actions=None if decoded else traj.actions[begin:end])
            for ax, image in zip(axes[row], images):
                ax.imshow(image)
                ax.set_xticks([]), ax.set_yticks([])
            env.close()
            axes[row][0].set_ylabel(f"{'pi(z)' if decoded else 'demo'}\n{label}", fontsize=8)
    fig.suptitle(f"{model.robot}: held-out skills, demo (top) vs decoded by pi (bottom)", fontsize=9)
    fig.tight_layout()
    return _save(fig, out, dpi=90)


__all__ = ["decoded_skill_strip", "plot_skill_space", "skill_space_figure"]
