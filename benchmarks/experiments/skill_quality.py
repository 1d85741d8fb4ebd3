"""How good is a robot's learned skill space? Reconstruction in simulation, segmentation, label purity.

``skill-bench skill-quality --robot Sawyer --data data/sawyer.hdf5 [--model FILE]`` evaluates on the
corpus's ``valid`` split (demos the model never trained on):

* **reconstruction** — encode a held-out demo into its skill sequence with ``q``, reset the demo's env
  with the demo's seed, and run ``pi`` closed loop with that sequence (hidden state reset at each skill);
  report the mean absolute joint error against the demo (rad), the task success of the rollout (the
  env's ``is_success`` for Reach/Push/Slide, the directed task's own test otherwise), and, for scale,
  the error of holding the start pose;
* **segmentation** — boundary precision / recall / F1 (within +-2 steps) of the learned skill starts
  against the ground-truth skill boundaries, beside the same scores of fixed ``H``-step segments;
* **purity** — each learned skill takes its segment's majority ground-truth label; k-NN (k = 5) label
  accuracy of held-out skills among the training demos' skills, beside the majority-class rate.

Ground-truth labels are used here only. Results go to JSON (raw) and the ``skill_quality`` section of
``leaderboard.md``, with a PCA picture of the skill space coloured by label (``skill_space.png``) and, with
``--strip``, a strip of decoded held-out skills per robot (both drawn by
:mod:`benchmarks.experiments.skill_quality_figures`).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import shlex
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import h5py
import numpy as np
import torch

from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.harness.sections import commit_label, markdown_table, write_section
from skill_envs.common import atomic_write_json, machine_info
from skill_envs.data import read_corpus
from skill_envs.demos import SKILL_LABELS
from skill_envs.directed import DIRECTED_TASKS, Trace, observe
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.rendering import NoRenderingBackendError, picture_skipped
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import SkillModel, load_skill_model

BOUNDARY_TOLERANCE = 2


def demo_attrs(path: str, names: list[str]) -> dict[str, dict]:
    """The env id and seed of each named demo (``data/<name>`` attrs)."""
    with h5py.File(path, "r") as handle:
        return {n: {k: handle["data"][n].attrs[k] for k in ("env_id", "seed") if k in handle["data"][n].attrs}
                for n in names}


def true_starts(traj) -> np.ndarray:
    """Ground-truth skill starts per action step: the recorded skill instances where the corpus has them
    (two instances of one skill in a row are two skills), else the changes of label."""
    marks = traj.segments if getattr(traj, "segments", None) is not None else traj.labels
    marks = np.asarray(marks[: len(traj) - 1])
    return np.concatenate([[0], np.flatnonzero(np.diff(marks)) + 1])


def boundary_scores(predicted: np.ndarray, truth: np.ndarray, tolerance: int = BOUNDARY_TOLERANCE):
    """Precision, recall (as matched counts) of interior boundaries within ``tolerance`` steps."""
    predicted, truth = predicted[predicted > 0], truth[truth > 0]
    hit_p = sum(bool(truth.size and np.abs(truth - p).min() <= tolerance) for p in predicted)
    hit_t = sum(bool(predicted.size and np.abs(predicted - t).min() <= tolerance) for t in truth)
    return hit_p, len(predicted), hit_t, len(truth)


def _f1(hit_p, n_p, hit_t, n_t) -> dict:
    precision = hit_p / max(n_p, 1)
    recall = hit_t / max(n_t, 1)
    f1 = 2 * precision * recall / max(precision + recall, 1e-12)
    return {"precision": precision, "recall": recall, "f1": f1}


def reconstruct(model: SkillModel, traj, env_id: str, seed: int, z: np.ndarray, starts: np.ndarray) -> dict:
    """Roll ``pi`` out with the encoded skills from the demo's start state; joint error and success."""
    parts = env_id.split("/")[-1].split("-")
    env = ManipulationEnv(robot=parts[1], task=parts[0])
    obs, info = env.reset(seed=int(seed))
    states = [env.robot.skill_state(env.data)]
    traced = [observe(env)]
    success = bool(info["is_success"])
    gripper, hidden, prev = -1.0, None, np.zeros(model.config.state_dim)
    start_set = set(int(s) for s in starts)
    for t in range(len(z)):
        if t in start_set:
            hidden, prev = None, np.zeros(model.config.state_dim)
        delta, hidden = model.act(states[-1], prev, z[t], hidden)
        action, gripper = model.mapping.env_action(delta, gripper)
        obs, _, _, broken, info = env.step(action)
        states.append(env.robot.skill_state(env.data))
        traced.append(observe(env))
        prev = states[-1] - states[-2]
        success = success or bool(info["is_success"])
        if broken:
            break
    env.close()
    states = np.asarray(states)
    demo = traj.skill_states[: len(states)]
    error = float(np.abs(states[:, :7] - demo[:, :7]).mean())
    hold = float(np.abs(traj.skill_states[:, :7] - traj.skill_states[0, :7]).mean())
    if traj.task in DIRECTED_TASKS:
        eef, objects, yaw, gap = (np.asarray(c) for c in zip(*traced))
        success = bool(DIRECTED_TASKS[traj.task].success(Trace(eef, objects, yaw, gap)))
    return {"joint_error": error, "hold_error": hold, "success": success}


def knn_accuracy(train_z, train_y, query_z, query_y, k: int = 5) -> float:
    distances = torch.cdist(torch.as_tensor(query_z, dtype=torch.float32), torch.as_tensor(train_z, dtype=torch.float32))
    nearest = distances.topk(min(k, len(train_z)), largest=False).indices.numpy()
    votes = np.asarray(train_y)[nearest]
    predicted = np.array([np.bincount(row, minlength=len(SKILL_LABELS)).argmax() for row in votes])
    return float((predicted == np.asarray(query_y)).mean())


def skills_of(model: SkillModel, trajectories) -> tuple[np.ndarray, np.ndarray, list]:
    """Distinct skills (one per learned segment), their majority true label, and per-trajectory encodings."""
    zs, labels = [], []
    encoded = model.encode_many([t.skill_states for t in trajectories])
    for traj, (z, starts) in zip(trajectories, encoded):
        if traj.labels is None:
            continue
        bounds = list(starts) + [len(z)]
        for s, e in zip(bounds[:-1], bounds[1:]):
            zs.append(z[s])
            labels.append(int(np.bincount(traj.labels[s:e]).argmax()))
    return np.asarray(zs), np.asarray(labels), encoded


def evaluate(model: SkillModel, corpus: str, demos: int = 30, seed: int = 0) -> dict:
    train = read_corpus(corpus, split="train").trajectories
    valid = read_corpus(corpus, split="valid").trajectories
    rng = np.random.default_rng(seed)
    chosen = [valid[i] for i in sorted(rng.choice(len(valid), min(demos, len(valid)), replace=False))]
    attrs = demo_attrs(corpus, [t.meta["demo"] for t in chosen])

    train_z, train_y, _ = skills_of(model, train)
    valid_z, valid_y, valid_enc = skills_of(model, valid)
    counts = np.bincount(train_y, minlength=len(SKILL_LABELS))
    purity = {"knn5_label_accuracy": knn_accuracy(train_z, train_y, valid_z, valid_y),
              "majority_rate": float((valid_y == counts.argmax()).mean()), "valid_skills": int(len(valid_z))}

    learned, fixed = np.zeros(4), np.zeros(4)
    lengths = []
    for traj, (z, starts) in zip(valid, valid_enc):
        if traj.labels is None:
            continue
        truth = true_starts(traj)
        learned += boundary_scores(starts, truth)
        fixed += boundary_scores(np.arange(0, len(z), model.skill_length), truth)
        lengths.extend(np.diff(list(starts) + [len(z)]).tolist())
    segmentation = {"learned": _f1(*learned), "fixed_length": _f1(*fixed),
                    "mean_skill_length": float(np.mean(lengths)), "tolerance_steps": BOUNDARY_TOLERANCE}

    rows = []
    for traj in chosen:
        a = attrs[traj.meta["demo"]]
        z, starts = model.encode(traj.skill_states)
        rows.append({"demo": traj.meta["demo"], "task": traj.task,
                     **reconstruct(model, traj, str(a["env_id"]), int(a["seed"]), z, starts)})
    reconstruction = {
        "joint_error_rad": float(np.mean([r["joint_error"] for r in rows])),
        "hold_error_rad": float(np.mean([r["hold_error"] for r in rows])),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "demos": rows,
    }
    return {"robot": model.robot, "segmenter": model.uses_learned_segmentation, "reconstruction": reconstruction,
            "segmentation": segmentation, "purity": purity, "skills": (valid_z, valid_y)}


def skill_frames(env: ManipulationEnv, model: SkillModel, z: np.ndarray, steps: int, frames: int,
                 gripper: float = -1.0, actions: np.ndarray | None = None) -> list[np.ndarray]:
    """``frames`` renders of ``env``, evenly spaced over ``steps`` steps from its current state (the first
    before any step, the last after the final one), while ``model``'s policy runs skill ``z`` from a fresh
    hidden state (gripper command held from ``gripper``), or, with ``actions``, while those are replayed.
    If the physics diverges the run stops there and the remaining frames repeat the last one."""
    shots = np.linspace(0, steps, frames).round().astype(int)
    images: dict[int, np.ndarray] = {}
    hidden, prev, state = None, np.zeros(model.config.state_dim), env.robot.skill_state(env.data)
    for t in range(steps + 1):
        if t in shots:
            images[t] = np.asarray(env.render()).copy()
        if t == steps:
            break
        if actions is None:
            delta, hidden = model.act(state, prev, z, hidden)
            action, gripper = model.mapping.env_action(delta, gripper)
        else:
            action = actions[t]
        _, _, _, broken, _ = env.step(action)
        new = env.robot.skill_state(env.data)
        prev, state = new - state, new
        if broken:
            last = np.asarray(env.render()).copy()
            images.update({int(s): last for s in shots if s > t})
            break
    return [images[int(s)] for s in shots]


QUALITY_HEADER = ["robot", "joint err (rad)", "hold err (rad)", "recon. success", "boundary F1 (fixed-H)",
                  "mean skill len", "kNN-5 label acc. (majority)"]
"""Columns of the skill-quality table (:func:`quality_row`)."""


def quality_row(name: str, res: dict) -> list[str]:
    """One row of the skill-quality table from a robot's raw result (``evaluate``'s JSON)."""
    r, s, p = res["reconstruction"], res["segmentation"], res["purity"]
    return [name, f"{r['joint_error_rad']:.3f}", f"{r['hold_error_rad']:.3f}", f"{r['success_rate']:.2f}",
            f"{s['learned']['f1']:.2f} ({s['fixed_length']['f1']:.2f})", f"{s['mean_skill_length']:.1f}",
            f"{p['knn5_label_accuracy']:.2f} ({p['majority_rate']:.2f})"]


def quality_rows(res: dict) -> list[list[str]]:
    """A robot's rows of the skill-quality table: the model with its own segmentation, then with the other one
    (shared by this command and ``skill-bench leaderboard``)."""
    own = "learned segments" if res["segmenter"] else "fixed H-step segments"
    rows = [quality_row(f"{res['robot']} ({own}, the model's setting)", res)]
    for key, name in (("fixed_segments", "fixed H-step segments"), ("learned_segments", "learned segments")):
        if key in res:
            rows.append(quality_row(f"{res['robot']} ({name})", res[key]))
    return rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", action="append", required=True, help="robot (repeat for several)")
    parser.add_argument("--data", action="append", required=True, help="its corpus (same order as --robot)")
    parser.add_argument("--model", action="append", help="model file (default: the shipped one)")
    parser.add_argument("--demos", type=int, default=30, help="held-out demos reconstructed in simulation")
    parser.add_argument("--out", default="runs/skill_quality", help="folder for the JSON results")
    parser.add_argument("--figures", default=None,
                        help="folder for the PNGs the leaderboard links (default: --out), e.g. docs/figures")
    parser.add_argument("--leaderboard", default="leaderboard.md", help="leaderboard file ('' to skip)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strip", action=argparse.BooleanOptionalAction, default=True,
                        help="also render a PNG strip of decoded held-out skills per robot")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    if len(args.data) != len(args.robot) or (args.model and len(args.model) != len(args.robot)):
        raise ValueError(f"give one --data (and --model) per --robot: {args.robot}, {args.data}, {args.model}")
    # here, not at the top: the figures module imports this one's demo_attrs and skill_frames (a cycle)
    from benchmarks.experiments.skill_quality_figures import decoded_skill_strip, plot_skill_space

    out = Path(args.out)
    figures = Path(args.figures) if args.figures else out
    results = []
    for i, robot in enumerate(args.robot):
        started = time.perf_counter()
        model = load_skill_model(args.model[i], robot) if args.model else load_skill_model(robot)
        res = evaluate(model, args.data[i], args.demos, args.seed)
        res["seconds"] = round(time.perf_counter() - started, 1)
        res["model"] = args.model[i] if args.model else f"shipped {robot}"
        results.append(res)
        if model.segmenter is not None:  # the same model with the other segmentation
            other = copy.copy(model)
            other.config = dataclasses.replace(model.config, segmentation="fixed" if model.uses_learned_segmentation
                                               else "learned")
            key = "fixed_segments" if model.uses_learned_segmentation else "learned_segments"
            res[key] = {k: v for k, v in evaluate(other, args.data[i], args.demos, args.seed).items() if k != "skills"}
        if args.strip:
            try:
                res["strip"] = str(decoded_skill_strip(model, args.data[i], figures / f"{robot}_skills.png",
                                                     seed=args.seed))
            except NoRenderingBackendError as error:
                picture_skipped(f"skill-quality: {robot}'s strip of decoded skills", error)
        raw = {k: v for k, v in res.items() if k != "skills"}
        atomic_write_json(out / f"{robot}.json", raw)
        r, s, p = res["reconstruction"], res["segmentation"], res["purity"]
        print(f"{robot}: joint error {r['joint_error_rad']:.3f} rad (hold {r['hold_error_rad']:.3f}), "
              f"success {r['success_rate']:.2f}; boundary F1 {s['learned']['f1']:.2f} "
              f"(fixed {s['fixed_length']['f1']:.2f}); kNN {p['knn5_label_accuracy']:.2f} "
              f"(majority {p['majority_rate']:.2f})")
    plot = plot_skill_space(results, figures / "skill_space.png")
    if args.leaderboard:
        rows = [row for res in results for row in quality_rows(res)]
        strips = [f"[{res['robot']}]({Path(res['strip']).as_posix()})" for res in results if res.get("strip")]
        machine = machine_info()
        commit = commit_label(machine)
        body = (
            "## Skill quality (TVI)\n\n"
            f"Generated by `{shlex.join(['skill-bench', *argv])}` on {machine.get('date', '?')}; commit {commit}; "
            f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs. Models: "
            + ", ".join(f"{r['robot']}: {r['model']}" for r in results)
            + f". Held-out (valid-split) demos: {args.demos} per robot reconstructed in simulation; all of them "
            f"for segmentation (boundaries within +-{BOUNDARY_TOLERANCE} steps) and label purity.\n\n"
            + markdown_table(QUALITY_HEADER, rows) + f"\n\n![skill spaces]({plot.as_posix()})\n"
            + (f"\nDecoded held-out skills (demo above, pi below): {', '.join(strips)}.\n" if strips else "")
        )
        write_section(args.leaderboard, "skill_quality", body)
    return 0


# -------------------------------------------------------------------------------------- suite stage
@dataclass(frozen=True)
class SkillQualityStage(Stage):
    """:mod:`benchmarks.experiments.skill_quality` per robot on its corpus's held-out demos."""

    name: ClassVar[str] = "skill-quality"
    needs: ClassVar[tuple[str, ...]] = ("collect", "train-skills")
    robots: tuple[str, ...] = ROBOT_NAMES
    demos: int = 30
    """Held-out demos reconstructed in simulation per robot."""
    seed: int = 0
    strip: bool = True
    """Also render the PNG strip of decoded skills."""

    def run(self, ctx: StageContext) -> dict[str, Any]:
        corpora, models = ctx.inputs["collect"]["corpora"], ctx.inputs["train-skills"]["models"]
        jobs = [{"robot": r, "data": str(ctx.path(corpora[r]["path"])), "model": str(ctx.path(models[r]["path"])),
                 "demos": self.demos, "out": str(ctx.dir / r), "seed": self.seed, "strip": self.strip}
                for r in self.robots]
        ctx.executor.map(_skill_quality_cell, jobs, desc="skill-quality", labels=list(self.robots))
        results = {r: {"json": ctx.ref(ctx.dir / r / f"{r}.json"), "plot": ctx.ref(ctx.dir / r / "skill_space.png")}
                   for r in self.robots}
        return {"robots": results, "files": [v["json"] for v in results.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "see the skill_quality section"

    section_names: ClassVar[tuple[str, ...]] = ("skill_quality",)

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        """The ``skill_quality`` section from each robot's raw JSON (the table of ``skill-bench skill-quality``)."""
        rows, images, models, demos = [], [], [], set()
        for robot, refs in done.outputs["robots"].items():
            res = done.load(refs["json"])
            rows += quality_rows(res)
            models.append(f"{robot}: `{Path(res['model']).name}`")
            demos.add(len(res["reconstruction"]["demos"]))
            for key in ("plot", "strip"):
                path = done.path(refs[key]) if key == "plot" else (Path(res["strip"]) if res.get("strip") else None)
                if path is not None and path.is_file():
                    what = "skill space" if key == "plot" else "decoded skills"
                    images.append(f"![{robot} {what}]({done.image(path)})")
        body = ("## Skill quality (TVI)\n\n"
                f"From the suite run's skill-quality JSONs. Models: {', '.join(models)}. Held-out (valid-split) "
                f"demos: {', '.join(str(d) for d in sorted(demos))} per robot reconstructed in simulation; all of "
                f"them for segmentation (boundaries within +-{BOUNDARY_TOLERANCE} steps) and label purity.\n\n"
                + markdown_table(QUALITY_HEADER, rows) + "\n")
        if images:
            body += "\n" + " ".join(images) + "\n"
        return {"skill_quality": body}

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        rows = []
        for robot, refs in done.outputs["robots"].items():
            res = done.load(refs["json"])
            rows.append([f"{robot} skills: kNN-5 label acc. / boundary F1",
                         f"{res['purity']['knn5_label_accuracy']:.2f} / {res['segmentation']['learned']['f1']:.2f}",
                         f"majority {res['purity']['majority_rate']:.2f} / fixed-H "
                         f"{res['segmentation']['fixed_length']['f1']:.2f}"])
        return rows


def _skill_quality_cell(job: dict[str, Any]) -> str:
    argv = ["--robot", job["robot"], "--data", job["data"], "--model", job["model"], "--demos", str(job["demos"]),
            "--out", job["out"], "--leaderboard", "", "--seed", str(job["seed"]),
            "--strip" if job["strip"] else "--no-strip"]
    parser = argparse.ArgumentParser(prog="skill-bench skill-quality")
    add_arguments(parser)  # the command's own defaults for every option the stage leaves out
    run_from_args(parser.parse_args(argv), ["skill-quality", *argv])
    return str(Path(job["out"]) / f"{job['robot']}.json")
