"""``skill-bench translation-figures``: both pictures of every pair, ``figures.json`` and the leaderboard section."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.experiments.skill_spaces import DEFAULT_CACHE_DIR, EncodedCorpus, load_skill_space, resolve_model_path
from benchmarks.experiments.table1 import PAIRS, add_corpus_arguments, parse_pairs
from benchmarks.experiments.transfer import BUILTIN_UNTRAINED, resolve_translator, translator_fingerprint
from benchmarks.experiments.translation_metrics import label_breakdown, nearest_labels
from benchmarks.harness.options import robot_items
from benchmarks.harness.sections import atomic_write_json, commit_label, markdown_table, write_section
from benchmarks.reports.translation_figures.correspondence import correspondence_plot
from benchmarks.reports.translation_figures.strip import CAMERAS, translation_strip
from skill_envs.common import file_sha256, machine_info
from skill_envs.rendering import NoRenderingBackendError, picture_skipped
from skill_envs.skills.model import load_skill_model
from skill_envs.translators import read_translator_metadata, shipped_translator_path

COMMAND = "translation-figures"
"""The subcommand's name (the start of the command line recorded in ``figures.json``)."""
SECTION = "translation_figures"
"""Leaderboard section written from ``figures.json``."""


# ------------------------------------------------------------------------------------------ inputs
def shown_path(path: str | os.PathLike) -> str:
    """``path`` relative to the working directory when it lies inside it, else as given (provenance that
    travels)."""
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
    paths = robot_items(given, "--data", "data/{robot}.hdf5")
    for robot in robots:
        if not Path(paths[robot]).is_file():
            raise FileNotFoundError(
                f"no corpus for {robot} at {paths[robot]}: make one with `skill-bench collect --robot {robot} "
                f"--demos 2000 --out {paths[robot]}` or pass --data {robot}=PATH")
    return {r: paths[r] for r in robots}


def model_paths_of(robots: list[str], given: list[str] | None) -> dict[str, str]:
    """Skill model file of each robot (``--model ROBOT=PATH``, default the shipped one); missing ones raise."""
    paths = robot_items(given, "--model")
    models = {r: str(resolve_model_path(r, paths.get(r))) for r in robots}
    for robot, path in models.items():
        if not Path(path).is_file():
            raise FileNotFoundError(f"no skill model for {robot} at {path}: train one (skill-bench train-skills) "
                                    f"or pass --model {robot}=PATH")
    return models


# ------------------------------------------------------------------------------------------- a pair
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


def _strip_files(pair, spaces, corpora, model_paths, translator, title: str, args, out: Path,
                 files: dict[str, str], entry: dict[str, Any]) -> None:
    """The pair's strip into ``files`` / ``entry`` (skipped with a message when nothing can render)."""
    source_robot, target_robot = pair
    models = {r: load_skill_model(model_paths[r], r) for r in pair}
    strip_title = (f"{title}\nsource skill z run by {source_robot}'s policy (top), its translation T(z) by "
                   f"{target_robot}'s (bottom)")
    name = f"{source_robot}-{target_robot}"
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
        _strip_files(pair, spaces, corpora, model_paths, translator, title, args, out, files, entry)
    entry["files"] = files
    return entry


# ------------------------------------------------------------------------------------------ command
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


def _read_index(path: Path) -> dict[str, Any]:
    """``figures.json`` as it is (entries of other pairs are kept), or an empty one."""
    if path.is_file():
        try:
            index = json.loads(path.read_text())
            index.setdefault("pairs", {})
            return index
        except (OSError, ValueError):
            pass
    return {"pairs": {}}


def _provenance(command: str, started: float, machine: dict[str, Any]) -> dict[str, Any]:
    return {"command": command, "seconds": round(time.perf_counter() - started, 1),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "commit": commit_label(machine),
            "machine": f"{machine.get('cpu_model', '?')}, {machine.get('cpus_usable', '?')} usable CPUs"}


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Draws the figures of every pair, prints each file written, updates ``figures.json``."""
    torch.set_num_threads(args.threads)
    if args.skills < 1:
        raise ValueError(f"--skills {args.skills} must be >= 1")
    pairs = parse_pairs(args.pairs)
    if not pairs:
        raise ValueError("--pairs is empty; give e.g. BaxterRight-Sawyer")
    robots = sorted({r for p in pairs for r in p})
    corpora = corpus_paths(robots, args.data)
    model_paths = model_paths_of(robots, args.model)
    words = list(argv) if list(argv[:1]) == [COMMAND] else [COMMAND, *argv]
    command = shlex.join(["skill-bench", *words])
    spaces = {r: load_skill_space(corpora[r], r, model_paths[r], cache_dir=args.cache_dir or None) for r in robots}
    out = Path(args.out)
    index_path = out / "figures.json"
    index = _read_index(index_path)
    machine = machine_info()
    for pair in pairs:
        started = time.perf_counter()
        entry = pair_figures(pair, spaces, corpora, model_paths, args, out)
        index["pairs"][f"{pair[0]}-{pair[1]}"] = entry | _provenance(command, started, machine)
    atomic_write_json(index_path, index)
    print(f"wrote {index_path}")
    if args.leaderboard:
        print(f"section translation_figures -> {write_section(args.leaderboard, SECTION, section_body(index))}")
    return 0


# ------------------------------------------------------------------------------------------ section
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
