"""Pictures of a skill translator: the skill-space correspondence it makes, and skills it translates, run.

``skill-bench translation-figures [--pairs BaxterRight-Sawyer] [--translator density]`` writes, per robot pair
S -> T (default the paper's three), into ``--out`` (default ``docs/figures/translation``):

* ``<S>-<T>_correspondence.png`` -- a 2-D PCA (numpy SVD) fitted on T's skills: T's skills (dots) and the
  translated S skills ``T(z)`` (crosses), each coloured by its own true label, and thin lines from a seeded
  sample of translated skills to their nearest T skill in the full skill space (``torch.cdist``): the
  correspondence that the label-accuracy metric scores (grey: same true label, red: a different one). The
  title gives :func:`benchmarks.experiments.translation_metrics.label_accuracy` over all skills; the points drawn are a
  seeded subsample.
* ``<S>-<T>_strip.png`` (unless ``--no-strip``) -- a few S skills (seeded, distinct true labels where
  possible), each as two rows of frames: the skill ``z`` run by S's frozen low-level policy from the state
  where it starts in its demo (the demo replayed exactly up to there), and ``T(z)`` run by T's policy. Each
  skill runs for its model's ``skill_length`` steps, as the skill envs of transfer execute skills. T starts
  from a comparable state: a demo of the same task from T's corpus replayed to the start of a skill with
  the same true label (a seeded pick; labels choose the picture only, the translator never sees them), or,
  if T's corpus has none, a reset of the same env with the S demo's seed. Frames are rendered offscreen
  (the backend :func:`skill_envs.rendering.select_gl_backend` picks: MUJOCO_GL, else EGL, OSMesa or GLFW)
  from the ``--camera`` (default ``agentview``); with no working backend the strip is skipped with a message
  and the rest is written.
* ``figures.json`` -- per pair the files, the translator's label (and, for a translator file, the method and
  seed its metadata names: the shipped "density" file may be a variant), the label accuracy with its
  per-label breakdown (:func:`benchmarks.experiments.translation_metrics.label_breakdown`) and its split into skills of
  tasks both corpora have and of the source's own tasks (the corpora's task mixes differ), the models
  (path, SHA-256), corpora and the command that made them (entries of other pairs already there are kept).

Every file is written atomically (a temporary file in the same folder, then ``os.replace``). Labels (true
skill classes) are used for colours, the accuracy and picking skills only.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import torch

from agents.translators.tuples import SkillCorpus
from benchmarks.harness.sections import atomic_write_json, write_section
from benchmarks.experiments.skill_quality import demo_attrs, skill_frames
from benchmarks.experiments.skill_spaces import (DEFAULT_CACHE_DIR, EncodedCorpus, file_sha256, load_skill_space,
                                     resolve_model_path)
from benchmarks.experiments.table1 import PAIRS, _parse_pairs, _robot_paths, add_corpus_arguments
from benchmarks.experiments.transfer import BUILTIN_UNTRAINED, resolve_translator, translator_fingerprint
from benchmarks.experiments.translation_metrics import label_breakdown, nearest_labels
from skill_envs.demos import SKILL_LABELS
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.rendering import NoRenderingBackendError, picture_skipped
from skill_envs.skills.model import SkillModel, load_skill_model
from skill_envs.tasks import TASKS
from skill_envs.translators import read_translator_metadata, shipped_translator_path

COMMAND = "translation-figures"
FRAME_SIZE = (320, 240)
"""Width, height of a rendered frame of the strip (saved at ``STRIP_DPI``: about 300 px a frame on the page)."""
STRIP_DPI = 150
"""Resolution of the strip PNG: 4 frames a row make it about 1260 px wide."""
CAMERAS = ("frontview", "agentview", "sideview", "birdview")
"""Scene cameras a strip can be rendered from."""


# ------------------------------------------------------------------------------------------ files
def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Saves a matplotlib figure as PNG atomically (temporary file in the same folder, then ``os.replace``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would stick to a figure meant for docs/
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def shown_path(path: str | os.PathLike) -> str:
    """``path`` relative to the working directory when it lies inside it (provenance that travels)."""
    resolved = Path(path).resolve()
    try:
        return resolved.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(path)


def translator_file(spec: str, source: str, target: str, translator_dir: str | os.PathLike) -> Path | None:
    """The file :func:`benchmarks.experiments.transfer.resolve_translator` loads for ``spec`` (None: built, no file)."""
    path = Path(spec)
    if path.suffix == ".pt" or path.is_file():
        return path
    if spec in BUILTIN_UNTRAINED:
        return None
    candidate = Path(translator_dir) / spec / f"{source}_to_{target}.pt"
    if candidate.is_file():
        return candidate
    shipped = shipped_translator_path(source, target)
    return shipped if spec == "density" and shipped.is_file() else None


def translator_provenance(translator, spec: str, source: str, target: str,
                          translator_dir: str | os.PathLike) -> dict[str, Any]:
    """File, training method and seed (from the file's metadata) and weight fingerprint of a translator."""
    info: dict[str, Any] = {"spec": spec, "fingerprint": translator_fingerprint(translator)}
    path = translator_file(spec, source, target, translator_dir)
    if path is not None:
        meta = read_translator_metadata(path)
        info.update({"file": shown_path(path), "method": meta.get("method"), "seed": meta.get("seed"),
                     "objective": meta.get("objective")})
    return info


def corpus_paths(robots: list[str], given: list[str] | None) -> dict[str, str]:
    """Corpus file of each robot (``--data ROBOT=PATH``, default ``data/<Robot>.hdf5``); missing ones raise."""
    paths = _robot_paths(given, "data/{robot}.hdf5", "data")
    for robot in robots:
        if not Path(paths[robot]).is_file():
            raise FileNotFoundError(
                f"no corpus for {robot} at {paths[robot]}: make one with `skill-bench collect --robot {robot} "
                f"--demos 2000 --out {paths[robot]}` or pass --data {robot}=PATH")
    return {r: paths[r] for r in robots}


# ------------------------------------------------------------------------------ correspondence plot
def pca_basis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``(D,)`` and the first two principal axes ``(2, D)`` of ``points`` (numpy SVD)."""
    mean = points.mean(0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    return mean, vt[:2]


def nearest_index(query: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Index of each query row's nearest reference row (Euclidean, ``torch.cdist``)."""
    q = torch.as_tensor(query, dtype=torch.float32)
    r = torch.as_tensor(reference, dtype=torch.float32)
    return torch.cdist(q, r).argmin(1).numpy()


def label_colour(label: int):
    """The colour of a true label (``tab20``, as in the skill-quality plot)."""
    import matplotlib.pyplot as plt

    return plt.get_cmap("tab20")(int(label) % 20)


def correspondence_plot(source: SkillCorpus, target: SkillCorpus, translated: np.ndarray, accuracy: float,
                        title: str, out: Path, seed: int = 0, points: int = 1500, lines: int = 60) -> Path:
    """Writes the skill-space correspondence PNG (see the module docstring) and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    z_t, y_t = target.skills(), target.skill_labels()
    y_s = source.skill_labels()
    names = list(target.label_names or source.label_names or SKILL_LABELS)
    rng = np.random.default_rng(seed)
    show_t = rng.choice(len(z_t), min(points, len(z_t)), replace=False)
    show_s = rng.choice(len(translated), min(points, len(translated)), replace=False)
    linked = show_s[rng.choice(len(show_s), min(lines, len(show_s)), replace=False)]
    nearest = nearest_index(translated[linked], z_t)  # in the full skill space, like label_accuracy
    mean, axes2 = pca_basis(z_t)
    xy_t, xy_s = (z_t - mean) @ axes2.T, (translated - mean) @ axes2.T

    fig, ax = plt.subplots(figsize=(9.0, 6.2))
    for i, j in zip(linked, nearest):
        same = y_s[i] == y_t[j]
        ax.plot([xy_s[i, 0], xy_t[j, 0]], [xy_s[i, 1], xy_t[j, 1]], lw=0.8, zorder=4,
                color="0.35" if same else "tab:red", alpha=0.8)
    ax.scatter(xy_t[show_t, 0], xy_t[show_t, 1], s=5, c=[label_colour(y) for y in y_t[show_t]], alpha=0.6,
               linewidths=0, zorder=2)
    ax.scatter(xy_s[show_s, 0], xy_s[show_s, 1], s=14, marker="x", c=[label_colour(y) for y in y_s[show_s]],
               linewidths=0.7, alpha=0.85, zorder=3)
    present = sorted(set(np.unique(y_t[show_t])) | set(np.unique(y_s[show_s])))
    label_handles = [Line2D([], [], ls="", marker="s", ms=6, color=label_colour(k),
                            label=names[k] if k < len(names) else str(k)) for k in present]
    kind_handles = [
        Line2D([], [], ls="", marker="o", ms=3, color="0.3", label=f"{target.robot} skill"),
        Line2D([], [], ls="", marker="x", ms=5, color="0.3", label=f"translated {source.robot} skill"),
        Line2D([], [], color="0.35", lw=0.8, label="nearest: same label"),
        Line2D([], [], color="tab:red", lw=0.8, label="nearest: other label"),
    ]
    first = ax.legend(handles=label_handles, title="true label", fontsize=7, title_fontsize=8,
                      loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(first)
    ax.legend(handles=kind_handles, fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0))
    ax.set_title(f"{title}\nlabel accuracy {accuracy:.3f} (all {len(translated)} translated skills); "
                 f"{len(show_t)} + {len(show_s)} points, {len(linked)} links shown", fontsize=9)
    ax.set_xlabel(f"PC 1 of {target.robot} skills")
    ax.set_ylabel(f"PC 2 of {target.robot} skills")
    fig.tight_layout()
    save_figure(fig, out)
    plt.close(fig)
    return out


# ------------------------------------------------------------------------------------------- strip
@dataclass(frozen=True)
class SkillStart:
    """Where a skill of an encoded corpus starts: the demo, its env, and the step."""

    demo: str
    task: str
    """The demo's task (its ``task`` attribute, e.g. ``pick_place``)."""
    env_task: str
    """The env the demo ran in (``Reach`` / ``Push`` / ``Slide``)."""
    seed: int
    step: int
    label: int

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


def translation_strip(source: EncodedCorpus, target: EncodedCorpus, corpora: dict[str, str],
                      models: dict[str, SkillModel], translator, title: str, out: Path, n_skills: int = 3,
                      frames: int = 4, seed: int = 0, camera: str = "agentview") -> tuple[Path, list[dict[str, Any]]]:
    """Writes the strip PNG (see the module docstring); returns its path and what each skill row shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = pick_source_skills(source, n_skills, seed)
    fig, axes = plt.subplots(2 * len(picks), frames, figsize=(2.1 * frames, 1.75 * 2 * len(picks)), squeeze=False)
    shown = []
    for row, (i, k) in enumerate(picks):
        z = source.z[i][k]
        start = skill_start(corpora[source.robot], source, i, k)
        translated = np.asarray(translator.translate(z[None].astype(np.float32)))[0]
        match = matching_target_skill(target, start.task, start.label, seed + row)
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
        label = start.as_dict()["label"]
        for r, images, text in ((2 * row, s_frames, f"{source.robot}: z\n{label}"),
                                (2 * row + 1, t_frames, f"{target.robot}: T(z)\n{label}")):
            for col, image in enumerate(images):
                ax = axes[r][col]
                ax.imshow(image)
                ax.set_xticks([]), ax.set_yticks([])
                for spine in ax.spines.values():
                    spine.set_color("tab:blue" if r % 2 == 0 else "tab:orange")
                    spine.set_linewidth(1.5)
            axes[r][0].set_ylabel(text, fontsize=8)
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
    plt.close(fig)
    return out, shown


# ------------------------------------------------------------------------------------------ driver
def skill_tasks(space: EncodedCorpus) -> np.ndarray:
    """The task of every skill of ``space.skill_corpus()`` (trajectories without skills dropped, as there)."""
    per = [np.full(len(z), task, dtype=object) for z, task in zip(space.z, space.tasks) if len(z)]
    return np.concatenate(per) if per else np.array([], dtype=object)


def task_split(correct: np.ndarray, source: EncodedCorpus, target: EncodedCorpus) -> dict[str, Any]:
    """Label accuracy over the source skills of tasks that the target's corpus also has, and over those of the
    source's own tasks (the corpora have different task mixes, as the paper's MIME and RoboTurk do)."""
    tasks = skill_tasks(source)
    shared = np.isin(tasks, sorted(set(target.tasks)))
    only = sorted(set(source.tasks) - set(target.tasks))

    def accuracy(mask: np.ndarray) -> float | None:
        return float(np.mean(correct[mask])) if mask.any() else None

    return {"shared_tasks": sorted(set(source.tasks) & set(target.tasks)), "source_only_tasks": only,
            "shared_share": float(shared.mean()), "shared_accuracy": accuracy(shared),
            "source_only_accuracy": accuracy(~shared),
            "per_task": {t: accuracy(tasks == t) for t in sorted(set(tasks))}}


def pair_figures(pair: tuple[str, str], spaces: dict[str, EncodedCorpus], corpora: dict[str, str],
                 model_paths: dict[str, str], args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """Both figures of one pair; the pair's ``figures.json`` entry."""
    source_robot, target_robot = pair
    name = f"{source_robot}-{target_robot}"
    src, tgt = spaces[source_robot].skill_corpus(True), spaces[target_robot].skill_corpus(True)
    if src.labels is None or tgt.labels is None:
        raise ValueError(f"{name}: both corpora need ground-truth labels for the figures' colours and accuracy")
    translator, label = resolve_translator(args.translator, source_robot, target_robot, src.z_dim,
                                           args.translator_dir)
    translated = np.asarray(translator.translate(src.skills().astype(np.float32)), dtype=np.float32)
    predicted = nearest_labels(translated, tgt.skills(), tgt.skill_labels())  # what label_accuracy scores
    correct = predicted == src.skill_labels()
    accuracy = float(np.mean(correct))
    breakdown = label_breakdown(predicted, src.skill_labels(), src.label_names)
    provenance = translator_provenance(translator, args.translator, source_robot, target_robot, args.translator_dir)
    files = {}
    method = provenance.get("method")
    trained = f" (trained as {method})" if method and method != label else ""
    title = f"{source_robot} -> {target_robot}, translator {label}{trained}"
    files["correspondence"] = str(correspondence_plot(src, tgt, translated, accuracy, title,
                                                      out / f"{name}_correspondence.png", seed=args.seed))
    print(f"wrote {files['correspondence']} (label accuracy {accuracy:.3f})", flush=True)
    entry: dict[str, Any] = {"source": source_robot, "target": target_robot, "translator": label,
                             "translator_info": provenance, "label_accuracy": accuracy,
                             "labels": breakdown, "tasks": task_split(correct, spaces[source_robot],
                                                                      spaces[target_robot]),
                             "skills": {source_robot: int(len(translated)), target_robot: int(len(tgt.skills()))},
                             "models": {r: {"path": shown_path(model_paths[r]),
                                            "sha256": file_sha256(model_paths[r])[:16]} for r in pair},
                             "corpora": {r: shown_path(corpora[r]) for r in pair}, "seed": args.seed}
    if args.strip:
        models = {r: load_skill_model(model_paths[r], r) for r in pair}
        strip_title = (f"{title}\nsource skill z run by {source_robot}'s policy (top), its translation T(z) by "
                       f"{target_robot}'s (bottom)")
        try:
            path, shown = translation_strip(spaces[source_robot], spaces[target_robot], corpora, models,
                                            translator, strip_title, out / f"{name}_strip.png", n_skills=args.skills,
                                            seed=args.seed, camera=args.camera)
        except NoRenderingBackendError as error:
            picture_skipped(f"translation-figures: {out / f'{name}_strip.png'}", error)
        else:
            files["strip"] = str(path)
            entry["strip_skills"] = shown
            print(f"wrote {path}", flush=True)
    entry["files"] = files
    return entry


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench translation-figures``."""
    parser.add_argument("--out", default="docs/figures/translation", help="folder for the PNGs and figures.json")
    parser.add_argument("--pairs", default=",".join(f"{s}-{t}" for s, t in PAIRS),
                        help="comma-separated Source-Target pairs")
    parser.add_argument("--translator", default="density",
                        help="identity, random, a name under --translator-dir, or a translator file "
                             "(default: the shipped density translator)")
    parser.add_argument("--translator-dir", default="runs/translators",
                        help="where named trained translators are looked up")
    add_corpus_arguments(parser)
    parser.add_argument("--leaderboard", default="leaderboard.md",
                        help="write the translation_figures section here ('' to skip)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the subsamples and the skills shown")
    parser.add_argument("--skills", type=int, default=3, help="source skills in each strip")
    parser.add_argument("--camera", default="agentview", choices=CAMERAS,
                        help="scene camera of the strip (agentview: close on the gripper and the boxes)")
    parser.add_argument("--no-strip", dest="strip", action="store_false", help="only the correspondence plot")
    parser.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR), help="encoded skill-space cache ('' off)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Draws the figures of every pair, prints each file written, updates ``figures.json``."""
    torch.set_num_threads(args.threads)
    if args.skills < 1:
        raise ValueError(f"--skills {args.skills} must be >= 1")
    pairs = _parse_pairs(args.pairs)
    if not pairs:
        raise ValueError("--pairs is empty; give e.g. BaxterRight-Sawyer")
    robots = sorted({r for p in pairs for r in p})
    corpora = corpus_paths(robots, args.data)
    given = _robot_paths(args.model, None, "model")
    model_paths = {r: str(resolve_model_path(r, given.get(r))) for r in robots}
    for robot, path in model_paths.items():
        if not Path(path).is_file():
            raise FileNotFoundError(f"no skill model for {robot} at {path}: train one (skill-bench train-skills) "
                                    f"or pass --model {robot}=PATH")
    words = list(argv) if list(argv[:1]) == [COMMAND] else [COMMAND, *argv]
    command = shlex.join(["skill-bench", *words])
    spaces = {r: load_skill_space(corpora[r], r, model_paths[r], cache_dir=args.cache_dir or None) for r in robots}
    out = Path(args.out)
    index_path = out / "figures.json"
    index: dict[str, Any] = {"pairs": {}}
    if index_path.is_file():
        try:
            index = json.loads(index_path.read_text())
            index.setdefault("pairs", {})
        except (OSError, ValueError):
            index = {"pairs": {}}
    from skill_envs.common import machine_info

    machine = machine_info()
    for pair in pairs:
        started = time.perf_counter()
        entry = pair_figures(pair, spaces, corpora, model_paths, args, out)
        entry["command"] = command
        entry["seconds"] = round(time.perf_counter() - started, 1)
        entry["date"] = time.strftime("%Y-%m-%d %H:%M:%S")
        dirty = " (dirty)" if machine.get("git_dirty") else ""
        entry["commit"] = (machine.get("git_commit") or "unknown")[:10] + dirty
        entry["machine"] = f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs"
        index["pairs"][f"{pair[0]}-{pair[1]}"] = entry
    atomic_write_json(index_path, index)
    print(f"wrote {index_path}")
    if args.leaderboard:
        print(f"section translation_figures -> {write_section(args.leaderboard, SECTION, section_body(index))}")
    return 0


SECTION = "translation_figures"
"""Leaderboard section written from ``figures.json``."""


def section_body(index: dict[str, Any]) -> str:
    """The leaderboard section: per pair its correspondence plot and strip, with translator and provenance."""
    lines = ["## Translator pictures", "",
             "Written from `figures.json` by the command beside each pair. Crosses: translated source skills, "
             "dots: target skills, both coloured by true label; lines join a sample of translated skills to "
             "their nearest target skill (the label-accuracy correspondence). Strips: a source skill run by the "
             "source robot (top) and its translation run by the target robot (bottom).", ""]
    for name, entry in index.get("pairs", {}).items():
        info, files = entry.get("translator_info", {}), entry.get("files", {})
        how = f" (trained as `{info['method']}`, seed {info.get('seed')})" if info.get("method") else ""
        lines.append(f"### {entry['source']}→{entry['target']}: translator `{entry['translator']}`{how}, "
                     f"label accuracy {100 * entry['label_accuracy']:.1f}%")
        lines.append("")
        lines.append(f"By `{entry.get('command', '?')}` on {entry.get('date', '?')}; commit "
                     f"{entry.get('commit', '?')}; {entry.get('machine', '?')}.")
        lines.append("")
        lines += _breakdown_lines(entry)
        if files.get("correspondence"):
            lines.append(f"![{name} correspondence]({files['correspondence']})")
        if files.get("strip"):
            lines.append(f"[skill strip]({files['strip']})")
        lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def _breakdown_lines(entry: dict[str, Any]) -> list[str]:
    """Per-label accuracy and the shared / source-only task split of a ``figures.json`` entry (if it has them)."""
    from benchmarks.harness.sections import markdown_table

    lines = []
    split = entry.get("tasks")
    if split and split.get("shared_accuracy") is not None:
        only = split["source_only_accuracy"]
        lines += [f"Skills of the tasks both corpora have: {100 * split['shared_accuracy']:.1f}% "
                  f"({100 * split['shared_share']:.0f}% of the source skills); of the source's own tasks "
                  f"({', '.join(split['source_only_tasks']) or 'none'}): "
                  + (f"{100 * only:.1f}%." if only is not None else "–."), ""]
    rows = [[r["label"], str(r["count"]), f"{100 * r['share']:.1f}", f"{100 * r['accuracy']:.1f}",
             f"{r['most_often_instead']['label']} ({100 * r['most_often_instead']['share']:.0f}%)"
             if r.get("most_often_instead") else "–"] for r in entry.get("labels", [])]
    if rows:
        lines += [markdown_table(["source label", "skills", "% of skills", "label acc. %", "most often taken for"],
                                 rows, "lrrrl"), ""]
    return lines

