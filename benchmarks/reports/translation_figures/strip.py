"""The skill strip: source skills run by the source robot, and their translations run by the target robot.

Each picked source skill ``z`` runs from the state where it starts in its demo (the demo replayed exactly up
to there); ``T(z)`` runs on the target from a demo of the same task replayed to a skill of the same true
label (labels choose the picture only), or from a reset with the source demo's seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from matplotlib.figure import Figure

from benchmarks.experiments.skill_quality import demo_attrs, skill_frames
from benchmarks.experiments.skill_spaces import EncodedCorpus
from benchmarks.reports.translation_figures.correspondence import save_figure
from skill_envs.demos import SKILL_LABELS
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.skills.model import SkillModel
from skill_envs.tasks import TASKS

FRAME_SIZE = (320, 240)
"""Width, height of a rendered frame of the strip (saved at ``STRIP_DPI``: about 300 px a frame on the page)."""
STRIP_DPI = 150
"""Resolution of the strip PNG: 4 frames a row make it about 1260 px wide."""
CAMERAS = ("frontview", "agentview", "sideview", "birdview")
"""Scene cameras a strip can be rendered from."""


@dataclass(frozen=True)
class SkillStart:
    """Where a skill of an encoded corpus starts: the demo, its env, and the step."""

    demo: str
    """The demo's name in the corpus (``demo_<k>``)."""
    task: str
    """The demo's task (its ``task`` attribute, e.g. ``pick_place``)."""
    env_task: str
    """The env the demo ran in (``Reach`` / ``Push`` / ``Slide``)."""
    seed: int
    """The demo's reset seed."""
    step: int
    """The step of the demo where the skill starts."""
    label: int
    """The skill's true label (-1: the corpus has none)."""

    def as_dict(self) -> dict[str, Any]:
        return {"demo": self.demo, "task": self.task, "env_task": self.env_task, "seed": self.seed,
                "step": self.step, "label": SKILL_LABELS[self.label] if self.label < len(SKILL_LABELS) else self.label}


def skill_start(corpus_path: str, space: EncodedCorpus, i: int, k: int) -> SkillStart:
    """The :class:`SkillStart` of skill ``k`` of trajectory ``i`` (env and seed from the demo's attributes)."""
    attrs = demo_attrs(corpus_path, [space.demos[i]])[space.demos[i]]
    task = space.tasks[i]
    env_id = str(attrs.get("env_id", ""))
    env_task = env_id.split("/")[-1].split("-")[0] if env_id else (task if task in TASKS else "Reach")
    return SkillStart(space.demos[i], task, env_task, int(attrs.get("seed", 0)), int(space.starts[i][k]),
                      int(space.labels[i][k]) if space.labels is not None else -1)


def pick_source_skills(space: EncodedCorpus, n: int, seed: int) -> list[tuple[int, int]]:
    """``n`` skills ``(trajectory, skill)`` of ``space``, a seeded choice with distinct labels where possible."""
    skills = [(i, k) for i, z in enumerate(space.z) for k in range(len(z))]
    order = np.random.default_rng(seed).permutation(len(skills))
    chosen, labels = [], set()
    for j in order:  # first pass: one skill per label
        i, k = skills[j]
        label = int(space.labels[i][k]) if space.labels is not None else -1
        if label not in labels:
            chosen.append((i, k))
            labels.add(label)
        if len(chosen) == n:
            return chosen
    rest = [skills[j] for j in order if skills[j] not in chosen]
    return chosen + rest[: n - len(chosen)]


def matching_target_skill(space: EncodedCorpus, task: str, label: int, seed: int) -> tuple[int, int] | None:
    """A seeded skill of ``space`` from a demo of ``task`` with true label ``label``, or None."""
    if space.labels is None:
        return None
    found = [(i, k) for i, (t, y) in enumerate(zip(space.tasks, space.labels)) if t == task
             for k in np.flatnonzero(y == label)]
    if not found:
        return None
    return found[int(np.random.default_rng(seed).integers(len(found)))]


def demo_actions(corpus_path: str, demo: str, steps: int) -> np.ndarray:
    """The first ``steps`` actions of ``demo`` in the corpus."""
    with h5py.File(corpus_path, "r") as handle:
        return np.asarray(handle["data"][demo]["actions"][:steps])


def run_skill_from(robot: str, model: SkillModel, z: np.ndarray, env_task: str, seed: int,
                   replay: np.ndarray | None, frames: int, camera: str = "agentview") -> list[np.ndarray]:
    """Frames of skill ``z`` run by ``model`` on ``robot`` after ``reset(seed)`` and replaying ``replay``."""
    width, height = FRAME_SIZE
    env = ManipulationEnv(robot=robot, task=env_task, render_mode="rgb_array", width=width, height=height,
                          camera_name=camera)
    try:
        env.reset(seed=seed)
        gripper = -1.0  # open after a reset
        for action in replay if replay is not None else ():
            env.step(action)
            gripper = float(action[7])
        return skill_frames(env, model, z, model.skill_length, frames, gripper)
    finally:
        env.close()


def _draw_row(axes, row: int, images: list[np.ndarray], text: str) -> None:
    """One strip row of frames, framed blue (source) or orange (target), its text on the left."""
    for col, image in enumerate(images):
        ax = axes[row][col]
        ax.imshow(image)
        ax.set_xticks([]), ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color("tab:blue" if row % 2 == 0 else "tab:orange")
            spine.set_linewidth(1.5)
    axes[row][0].set_ylabel(text, fontsize=8)


def _skill_pair(source: EncodedCorpus, target: EncodedCorpus, corpora: dict[str, str],
                models: dict[str, SkillModel], translator, i: int, k: int, seed: int, frames: int,
                camera: str) -> tuple[SkillStart, SkillStart | None, str, list[np.ndarray], list[np.ndarray]]:
    """Source skill ``(i, k)`` and its translation, run: (source start, target start or None, where the target
    starts in words, source frames, target frames)."""
    z = source.z[i][k]
    start = skill_start(corpora[source.robot], source, i, k)
    translated = np.asarray(translator.translate(z[None].astype(np.float32)))[0]
    match = matching_target_skill(target, start.task, start.label, seed)
    if match is not None:
        t_start = skill_start(corpora[target.robot], target, *match)
        t_replay = demo_actions(corpora[target.robot], t_start.demo, t_start.step)
        t_text = f"from {t_start.demo} step {t_start.step}"
    else:
        t_start, t_replay = None, None
        t_text = f"from reset, seed {start.seed}"
    s_frames = run_skill_from(source.robot, models[source.robot], z, start.env_task, start.seed,
                              demo_actions(corpora[source.robot], start.demo, start.step), frames, camera)
    t_frames = run_skill_from(target.robot, models[target.robot], translated,
                              t_start.env_task if t_start else start.env_task,
                              t_start.seed if t_start else start.seed, t_replay, frames, camera)
    return start, t_start, t_text, s_frames, t_frames


def translation_strip(source: EncodedCorpus, target: EncodedCorpus, corpora: dict[str, str],
                      models: dict[str, SkillModel], translator, title: str, out: Path, n_skills: int = 3,
                      frames: int = 4, seed: int = 0, camera: str = "agentview") -> tuple[Path, list[dict[str, Any]]]:
    """Writes the strip PNG (see :mod:`benchmarks.reports.translation_figures`); returns its path and what each
    skill row shows."""
    picks = pick_source_skills(source, n_skills, seed)
    fig = Figure(figsize=(2.1 * frames, 1.75 * 2 * len(picks)))
    axes = fig.subplots(2 * len(picks), frames, squeeze=False)
    shown = []
    for row, (i, k) in enumerate(picks):
        start, t_start, t_text, s_frames, t_frames = _skill_pair(source, target, corpora, models, translator, i, k,
                                                                 seed + row, frames, camera)
        label = start.as_dict()["label"]
        _draw_row(axes, 2 * row, s_frames, f"{source.robot}: z\n{label}")
        _draw_row(axes, 2 * row + 1, t_frames, f"{target.robot}: T(z)\n{label}")
        steps = models[source.robot].skill_length, models[target.robot].skill_length
        axes[2 * row][0].set_title(f"{start.task}: {start.demo} step {start.step}", fontsize=7, loc="left")
        axes[2 * row + 1][0].set_title(t_text, fontsize=7, loc="left")
        for col in range(frames):
            axes[2 * row + 1][col].set_xlabel(
                f"step {int(np.linspace(0, steps[1], frames).round()[col])}", fontsize=6, labelpad=1)
        shown.append({"source": start.as_dict(), "target_start": t_start.as_dict() if t_start else None,
                      "steps": list(steps)})
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, out, dpi=STRIP_DPI)
    return out, shown
