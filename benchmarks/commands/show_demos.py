"""Look at demonstrations: a PNG contact sheet of replayed frames and a plot of skill-label timelines.

    skill-bench show-demos --robot Sawyer --data data/sawyer.hdf5 --out runs/demos/sawyer

Demos are replayed from the corpus (env id, seed and the stored actions) with offscreen rendering; the
replayed skill states must match the stored ones exactly, which checks that collection is reproducible.
Without ``--data`` a few demos are recorded afresh with the scripted expert.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

import gymnasium as gym
import h5py
import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure  # the object API: no pyplot backend, safe headless
from matplotlib.patches import Rectangle

from benchmarks.harness import options
from benchmarks.harness.sections import save_png
from skill_envs.demos import SKILL_LABELS, record_demo
from skill_envs.registration import low_level_id
from skill_envs.rendering import NoRenderingBackendError, picture_skipped
from skill_envs.tasks import TASKS


@dataclass
class ShowConfig:
    """Which demos to show and how."""

    robot: str = "Sawyer"
    """Robot whose demos these are (``Sawyer``, ``BaxterLeft``, ``BaxterRight``)."""
    data: str | None = None
    """Corpus to replay demos from (none: record ``demos`` new ones, one per task in turn)."""
    out: str = "runs/demos/sawyer"
    """Output folder for ``contact_sheet.png`` and ``label_timelines.png``."""
    demos: int = 3
    """Demos shown: the corpus's first ones, or as many recorded afresh."""
    frames: int = 5
    """Frames per demo, evenly spaced over the episode."""
    width: int = 240
    """Width of each rendered frame (pixels)."""
    height: int = 180
    """Height of each rendered frame (pixels)."""
    camera: str = "frontview"
    """MuJoCo camera the frames are rendered from."""


@dataclass
class ShownDemo:
    """One demo to show: what replays it, and its ground-truth skill labels."""

    env_id: str
    """The low-level env the demo ran on."""
    seed: int
    """The env seed the demo was reset with."""
    actions: np.ndarray
    """The demo's actions, replayed step by step."""
    labels: np.ndarray
    """Ground-truth skill label per step."""
    states: np.ndarray | None
    """Stored skill states to check the replay against (None: freshly recorded)."""
    task: str = ""
    """Task name from the corpus (empty: read from ``env_id``)."""
    segments: np.ndarray | None = None
    """Skill-instance index per step (None: a corpus without them)."""

    @property
    def title(self) -> str:
        return f"{self.task or self.env_id.split('/')[-1]} seed {self.seed}"


def load_demos(config: ShowConfig) -> list[ShownDemo]:
    """The first ``config.demos`` demos of the corpus, or freshly recorded ones."""
    if config.data is None:
        shown = []
        for i in range(config.demos):
            demo = record_demo(low_level_id(list(TASKS)[i % len(TASKS)], config.robot), seed=i)  # Reach/Push/Slide
            shown.append(ShownDemo(demo.env_id, demo.seed, demo.actions, demo.labels, demo.skill_states,
                                   segments=demo.segments))
        return shown
    if not os.path.exists(config.data):
        raise FileNotFoundError(f"corpus {config.data} not found; collect it with `skill-bench collect`")
    with h5py.File(config.data, "r") as handle:
        robot = str(handle.attrs.get("robot", ""))
        if robot != config.robot:
            raise ValueError(f"{config.data} holds {robot!r} demos, not {config.robot!r}; pass --robot {robot}")
        total = int(handle["data"].attrs["total"])
        shown = []
        for i in range(min(config.demos, total)):
            group = handle[f"data/demo_{i}"]
            segments = group["segments"][()] if "segments" in group else None
            shown.append(ShownDemo(str(group.attrs["env_id"]), int(group.attrs["seed"]), group["actions"][()],
                                   group["labels"][()], group["states"][()], str(group.attrs["task"]), segments))
        return shown


def replay(demo: ShownDemo, config: ShowConfig) -> tuple[list[np.ndarray], list[int]]:
    """Frames at evenly spaced steps (with the step indices); checks the replay against the stored states."""
    env = gym.make(demo.env_id, render_mode="rgb_array", width=config.width, height=config.height,
                   camera_name=config.camera, max_episode_steps=len(demo.actions) + 1)
    unwrapped = env.unwrapped
    env.reset(seed=demo.seed)
    steps = len(demo.actions)
    wanted = set(np.linspace(0, steps, config.frames).round().astype(int).tolist())
    frames, at = [], []
    states = [unwrapped.robot.skill_state(unwrapped.data)]
    for t in range(steps + 1):
        if t in wanted:
            frames.append(env.render())
            at.append(t)
        if t < steps:
            env.step(demo.actions[t])
            states.append(unwrapped.robot.skill_state(unwrapped.data))
    env.close()
    if demo.states is not None and not np.array_equal(np.asarray(states), demo.states[: len(states)]):
        raise RuntimeError(f"replaying {demo.env_id} seed {demo.seed} did not reproduce the stored skill states")
    return frames, at


def contact_sheet(demos: list[ShownDemo], config: ShowConfig, path: str) -> None:
    """Rows: demos; columns: frames; the active skill label in each frame's corner."""
    fig = Figure(figsize=(2.4 * config.frames, 1.9 * len(demos)))
    axes = fig.subplots(len(demos), config.frames, squeeze=False)
    for row, demo in enumerate(demos):
        frames, at = replay(demo, config)
        for col, ax in enumerate(axes[row]):
            ax.axis("off")
            if col >= len(frames):
                continue
            ax.imshow(frames[col])
            label = SKILL_LABELS[int(demo.labels[min(at[col], len(demo.labels) - 1)])]
            ax.text(4, 14, f"t={at[col]} {label}", color="white", fontsize=8,
                    bbox={"facecolor": "black", "alpha": 0.6, "pad": 1})
            if col == 0:
                ax.set_title(demo.title, fontsize=8, loc="left")
    fig.tight_layout()
    save_png(fig, path, dpi=100)


def label_timelines(demos: list[ShownDemo], path: str) -> None:
    """One horizontal bar per demo, coloured by the ground-truth skill label at each step, with a white
    tick at each skill-instance (segment) boundary."""
    cmap = ListedColormap(matplotlib.colormaps["tab20"].colors[: len(SKILL_LABELS)])
    width = max(len(d.labels) for d in demos)
    grid = np.full((len(demos), width), np.nan)
    for row, demo in enumerate(demos):
        grid[row, : len(demo.labels)] = demo.labels
    fig = Figure(figsize=(8, 1.0 + 0.4 * len(demos)))
    ax = fig.subplots()
    ax.imshow(grid, aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(SKILL_LABELS) - 0.5, interpolation="nearest")
    for row, demo in enumerate(demos):
        if demo.segments is not None:
            for cut in np.flatnonzero(np.diff(demo.segments)) + 1:
                ax.plot([cut - 0.5, cut - 0.5], [row - 0.4, row + 0.4], color="white", linewidth=1.2)
    ax.set_yticks(range(len(demos)), [d.title for d in demos], fontsize=7)
    ax.set_xlabel("control step (20 Hz)")
    handles = [Rectangle((0, 0), 1, 1, color=cmap(i)) for i in range(len(SKILL_LABELS))]
    ax.legend(handles, SKILL_LABELS, ncol=min(len(SKILL_LABELS), 7), fontsize=7, loc="upper center",
              bbox_to_anchor=(0.5, -0.25), bbox_transform=ax.transAxes)
    save_png(fig, path, dpi=100, bbox_inches="tight")  # keeps the legend below the axes in the picture


def show(config: ShowConfig) -> dict[str, str]:
    """Write both pictures; returns their paths (without the contact sheet when nothing can render)."""
    demos = load_demos(config)
    os.makedirs(config.out, exist_ok=True)
    paths = {"contact_sheet": os.path.join(config.out, "contact_sheet.png"),
             "label_timelines": os.path.join(config.out, "label_timelines.png")}
    try:
        contact_sheet(demos, config, paths["contact_sheet"])
    except NoRenderingBackendError as error:
        picture_skipped(f"show-demos: {paths.pop('contact_sheet')} (and its replay check)", error)
    label_timelines(demos, paths["label_timelines"])
    return paths


_NOT_OPTIONS = ("camera",)
"""Fields the command keeps at their defaults."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench show-demos``: the fields of :class:`ShowConfig`."""
    options.add_config_arguments(parser, ShowConfig, exclude=_NOT_OPTIONS, overrides={
        "out": {"default": None, "help": "output folder (default: runs/demos/<robot>)"}})


def config_from_args(args: argparse.Namespace) -> ShowConfig:
    return options.config_from_args(ShowConfig, args, exclude=_NOT_OPTIONS,
                                    out=args.out or f"runs/demos/{args.robot.lower()}")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """``skill-bench show-demos``: write the contact sheet and the label timelines, print their paths."""
    for name, path in show(config_from_args(args)).items():
        print(f"{name}: {path}")
    return 0
