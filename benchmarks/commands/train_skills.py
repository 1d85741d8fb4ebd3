"""``skill-bench train-skills``: train one robot's TVI skill model on its corpus (resumable).

Every field of :class:`agents.tvi.TVIConfig` is an option (``--pretrain-iterations``, ``--kl-weight``, ...);
``--robot`` checks the corpus holds that robot. Re-running the same command resumes from the run folder's
checkpoint. Shipping a model into the package::

    skill-bench train-skills --robot Sawyer --data data/sawyer.hdf5 --out skill_envs/skills/models/Sawyer.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from agents.tvi.train import RECIPES, TVIConfig, recipe_config, train
from benchmarks.harness.options import add_config_arguments
from benchmarks.harness.paths import check_output_path
from benchmarks.harness.runner import Stage, StageContext
from benchmarks.harness.sections import atomic_write_text, markdown_table
from skill_envs.common import file_sha256
from skill_envs.data import corpus_info
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.model import ROBOTS, SHIPPED_DIR, SkillModel, shipped_model_path

_RENAMED = {"corpus": "data"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench train-skills``: ``--robot``, ``--segmentation`` and the fields of ``TVIConfig``."""
    parser.add_argument("--robot", required=True, help="robot whose corpus --data is")
    parser.add_argument("--segmentation", choices=["learned", "fixed"], default="learned",
                        help="how the written model cuts skills: the joint stage's termination network, or fixed "
                             "--skill-length segments (re-running a finished run with another value only "
                             "rewrites the model file)")
    required = {f.name: {"required": True} for f in dataclasses.fields(TVIConfig)
                if f.default is dataclasses.MISSING and f.name != "out"}
    add_config_arguments(parser, TVIConfig, rename=_RENAMED, overrides={
        **required, "out": {"help": "model file (default: runs/tvi/<robot>/<robot>.pt)"}})


_AT_LEAST_ONE = ("z_dim", "hidden", "encoder_layers", "policy_layers", "min_skill_length", "max_skill_length",
                 "skill_length", "segmenter_hidden", "segmenter_layers", "batch_size", "decoder_hidden",
                 "decoder_layers", "threads", "checkpoint_every", "log_every", "valid_every")
"""Integer options that must be >= 1 (sizes, lengths, periods; 0 would divide by zero or build nothing)."""
_UNIT_INTERVAL = ("epsilon_start", "epsilon_end", "baseline_beta")
_POSITIVE = ("lr", "joint_lr")
_POLICY_TYPES = ("lstm", "reference")


def check_values(values: dict) -> None:
    """Refuse TVI option values that would fail mid-run (``--batch-size 0`` divided by zero) or train nonsense.

    Integers: the :data:`_AT_LEAST_ONE` ones >= 1, the others (seed, iteration counts, epsilon epochs) >= 0;
    floats finite, learning rates > 0, probabilities / the baseline factor in [0, 1], the rest >= 0;
    ``min_skill_length <= max_skill_length``; ``policy_type`` one of :data:`_POLICY_TYPES`. Raises ``ValueError``
    naming the option, the value and the allowed range, before any file is read.
    """
    for field in dataclasses.fields(TVIConfig):
        flag = "--" + _RENAMED.get(field.name, field.name).replace("_", "-")
        value = values[field.name]
        kind = str(field.type)
        if kind == "int":
            low = 1 if field.name in _AT_LEAST_ONE else 0
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{flag} {value!r}: expected an integer >= {low}")
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{flag} {value!r}: expected a finite number")
            if field.name in _UNIT_INTERVAL and not 0.0 <= value <= 1.0:
                raise ValueError(f"{flag} {value!r}: expected a number in [0, 1]")
            if field.name in _POSITIVE and value <= 0:
                raise ValueError(f"{flag} {value!r}: expected a learning rate > 0")
            if value < 0:
                raise ValueError(f"{flag} {value!r}: expected a number >= 0")
    if values["min_skill_length"] > values["max_skill_length"]:
        raise ValueError(f"--min-skill-length {values['min_skill_length']} > --max-skill-length "
                         f"{values['max_skill_length']}: expected min <= max")
    if values["policy_type"] not in _POLICY_TYPES:
        raise ValueError(f"--policy-type {values['policy_type']!r}: expected one of {list(_POLICY_TYPES)}")


def config_from_args(args: argparse.Namespace) -> TVIConfig:
    values = {f.name: getattr(args, _RENAMED.get(f.name, f.name)) for f in dataclasses.fields(TVIConfig)}
    check_values(values)
    if args.robot not in ROBOTS:
        raise ValueError(f"--robot {args.robot!r}: expected one of {list(ROBOTS)}")
    info = corpus_info(values["corpus"])
    if info.robot != args.robot:
        raise ValueError(f"corpus {values['corpus']} holds robot {info.robot!r}, not --robot {args.robot!r}")
    if values["run_dir"] == "runs/tvi":
        values["run_dir"] = f"runs/tvi/{args.robot}"
    if values["out"] is None:
        values["out"] = f"{values['run_dir']}/{args.robot}.pt"
    check_output_path(values["run_dir"], "--run-dir", folder=True)
    check_output_path(values["out"], "--out", name=f"{args.robot}.pt")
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
        "`benchmarks.commands.train_skills.write_model_card` when a model is trained into this folder.\n\n"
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


# -------------------------------------------------------------------------------------- suite stage
@dataclass(frozen=True)
class TrainSkillsStage(Stage):
    """A TVI skill model per robot (``shipped=True``: the package's shipped models, nothing trained)."""

    name: ClassVar[str] = "train-skills"
    needs: ClassVar[tuple[str, ...]] = ("collect",)
    robots: tuple[str, ...] = ROBOT_NAMES
    shipped: bool = False
    """Use the shipped models instead of training."""
    recipe: str = "shipped"
    """``agents.tvi.train.RECIPES`` entry to train with: ``shipped`` (how the package's models were made) or
    ``paper``; the fields below that are not ``None`` override it."""
    seed: int = 0
    pretrain_iterations: int | None = None
    joint_iterations: int | None = None
    batch_size: int | None = None
    checkpoint_every: int | None = None
    valid_every: int | None = None
    log_every: int | None = None

    def external_inputs(self) -> list[Path]:
        if not self.shipped:
            return []
        paths = [shipped_model_path(r) for r in self.robots]
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise FileNotFoundError(f"the suite uses the shipped skill models, but {missing} are missing: train "
                                    "them (skill-bench train-skills ... --out <that path>) or run --suite smoke, "
                                    "which trains its own")
        return paths

    def code_config(self) -> dict[str, Any]:
        return {} if self.shipped else {"recipe": RECIPES[self.recipe]}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        if self.shipped:
            models = {r: str(p) for r, p in zip(self.robots, self.external_inputs())}
        else:
            corpora = ctx.inputs["collect"]["corpora"]
            sizes = {k: getattr(self, k) for k in ("pretrain_iterations", "joint_iterations", "batch_size",
                                                    "checkpoint_every", "valid_every", "log_every")
                     if getattr(self, k) is not None}
            jobs = [{"corpus": str(ctx.path(corpora[r]["path"])), "out": str(ctx.dir / r / f"{r}.pt"),
                     "run_dir": str(ctx.dir / r), "seed": self.seed, **sizes, "command": ctx.command,
                     "recipe": self.recipe}
                    for r in self.robots]
            paths = ctx.executor.map(_train_skills_cell, jobs, desc="train-skills", labels=list(self.robots))
            models = dict(zip(self.robots, paths))
        out = {r: {"path": ctx.ref(p), "sha256": file_sha256(p)[:16], "shipped": self.shipped} for r, p in models.items()}
        return {"models": out, "files": [m["path"] for m in out.values()]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return ", ".join(f"{r}: {'shipped' if m['shipped'] else 'trained'} {m['sha256'][:8]}"
                         for r, m in outputs["models"].items())


def _train_skills_cell(job: dict[str, Any]) -> str:
    job = dict(job)
    command, recipe = job.pop("command"), job.pop("recipe")
    config, segmentation = recipe_config(recipe, **job)
    return str(train(config, command=command, segmentation=segmentation))
