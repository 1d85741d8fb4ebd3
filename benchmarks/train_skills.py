"""``skill-bench train-skills``: train one robot's TVI skill model on its corpus (resumable).

Every field of :class:`agents.tvi.TVIConfig` is an option (``--pretrain-iterations``, ``--kl-weight``, ...);
``--robot`` checks the corpus holds that robot. Re-running the same command resumes from the run folder's
checkpoint. Shipping a model into the package::

    skill-bench train-skills --robot Sawyer --data data/sawyer.hdf5 --out skill_envs/skills/models/Sawyer.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
from pathlib import Path

from agents.tvi.train import TVIConfig, train
from benchmarks.leaderboard_sections import atomic_write_text, markdown_table
from skill_envs.data import corpus_info
from skill_envs.skills.model import ROBOTS, SHIPPED_DIR, SkillModel

_RENAMED = {"corpus": "data"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", required=True, help="robot whose corpus --data is")
    parser.add_argument("--segmentation", choices=["learned", "fixed"], default="learned",
                        help="how the written model cuts skills: the joint stage's termination network, or fixed "
                             "--skill-length segments (re-running a finished run with another value only "
                             "rewrites the model file)")
    for field in dataclasses.fields(TVIConfig):
        name = _RENAMED.get(field.name, field.name)
        flag = "--" + name.replace("_", "-")
        if field.type in ("bool", bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=field.default, dest=name)
            continue
        kind = {"int": int, "float": float, "str": str}.get(str(field.type), str)
        required = field.default is dataclasses.MISSING and field.name != "out"
        default = None if field.default is dataclasses.MISSING else field.default
        parser.add_argument(flag, type=kind, default=default, required=required, dest=name,
                            help=(field.name == "out" and "model file (default: runs/tvi/<robot>/<robot>.pt)") or None)


def config_from_args(args: argparse.Namespace) -> TVIConfig:
    values = {f.name: getattr(args, _RENAMED.get(f.name, f.name)) for f in dataclasses.fields(TVIConfig)}
    info = corpus_info(values["corpus"])
    if info.robot != args.robot:
        raise ValueError(f"corpus {values['corpus']} holds robot {info.robot!r}, not --robot {args.robot!r}")
    if values["run_dir"] == "runs/tvi":
        values["run_dir"] = f"runs/tvi/{args.robot}"
    if values["out"] is None:
        values["out"] = f"{values['run_dir']}/{args.robot}.pt"
    return TVIConfig(**values)


def write_model_card(models_dir: Path = SHIPPED_DIR) -> Path:
    """``README.md`` beside the shipped models: each model's command, seed, commit, corpus and training time,
    read from the model files themselves."""
    rows = []
    for robot in ROBOTS:
        path = models_dir / f"{robot}.pt"
        if not path.exists():
            continue
        model = SkillModel.load(path, robot)
        p = model.provenance
        rows.append([robot, f"`{p.get('command', '?')}`", str(p.get("seed", "?")), str(p.get("commit", "?")),
                     f"{p.get('train_demos', '?')} train / {p.get('valid_demos', '?')} valid",
                     f"{p.get('train_seconds', 0) / 60:.1f} min", p.get("machine", "?"),
                     f"{path.stat().st_size / 1024:.0f} KiB"])
    text = (
        "# Shipped skill models\n\n"
        "One TVI skill model per robot (`skill_envs.skills.load_skill_model(robot)`), used by the\n"
        "`SkillEnvs/<Task>-<Robot>-Skill-v0` environments. Generated from each file's own provenance by\n"
        "`benchmarks.train_skills.write_model_card` when a model is trained into this folder.\n\n"
        + markdown_table(["robot", "command", "seed", "commit", "demos", "training time", "machine", "size"], rows)
        + "\n"
    )
    return atomic_write_text(models_dir / "README.md", text)


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    config = config_from_args(args)
    path = train(config, command=shlex.join(["skill-bench", *argv]), segmentation=args.segmentation)
    print(f"{args.robot} skill model: {path}")
    if Path(path).resolve().parent == SHIPPED_DIR:
        print(f"model card: {write_model_card()}")
    return 0
