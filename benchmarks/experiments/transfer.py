"""Task-strategy transfer (the paper's Table 2): one cell = (domain pair, task, seed) per run.

``skill-bench transfer --pair BaxterRight->Sawyer --task Push --seed 0 [--translator density]`` runs, for the
source robot S, target robot T and task:

* **Source** -- a high-level PPO policy (:mod:`agents.hrl`) trained on S for ``--source-episodes`` episodes,
  evaluated on S (the task strategy; its skill sequences are recorded);
* **HRL** -- the same training on T from scratch for ``--hrl-episodes`` episodes (the baseline);
* **Zero-shot** -- the Source policy acting on T through the translator (closed loop, observing T's
  robot-agnostic task observation) and **open loop** (S's recorded skill sequences replayed through the
  translator on the same evaluation seeds);
* **Fine-tune** -- PPO from the Source policy's weights on T through the translator, ``--finetune-episodes``.

Every method is scored by :func:`agents.hrl.evaluate` on the same ``--eval-episodes`` fixed seeds
(``10_000 + i``; the deterministic mean action of the policy). Learning curves of HRL and Fine-tune (the
same evaluation at fixed episode counts) give the number of target episodes each needs to reach the HRL
baseline's final return.

Files (``--out-dir``, default ``runs/transfer``)::

    policies/<Robot>/<Task>/ep<N>-seed<k>/   a trained policy (policy.zip, result.json, checkpoint, tb/);
                                            shared: Source of one cell can be HRL of another
    cells/<S>-to-<T>/<Task>/<translator>/seed<k>/
        results.json    raw per-episode results of every method, curves, timings, provenance
        finetune/       the fine-tuning run (checkpoint, progress, policy.zip, tb/)
        curves.png      HRL vs Fine-tune learning curves
        transfer.gif    (--gif) Source on S beside Zero-shot on T

Reruns skip every method whose stored fingerprint (skill models, translator, budgets, PPO settings,
evaluation seeds) matches, and resume unfinished training from its last checkpoint. ``--leaderboard``
rebuilds the ``table2`` section from every ``results.json`` under ``--out-dir``; ``--table-only`` does only that.
"""

from __future__ import annotations

import argparse
import fcntl
import hashlib
import json
import os
import re
import shlex
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from benchmarks.experiments.table1 import SHIPPED_TRANSLATOR_METHOD, save_best_density
from benchmarks.harness.runner import FinishedStage, Stage, StageContext
from benchmarks.harness.sections import shown_path
from benchmarks.paper import PAPER_PAIRS, PAPER_TABLE2
from skill_envs.common import atomic_write_json, machine_info
from skill_envs.rendering import NoRenderingBackendError, picture_skipped
from skill_envs.robots import ROBOTS
from skill_envs.tasks import TASKS

PAIRS = tuple(f"{source}->{target}" for source, target in PAPER_PAIRS)
"""The paper's domain pairs (source->target)."""
METHODS = ("source", "hrl", "zero_shot", "zero_shot_open_loop", "finetune")
EVAL_SEED_BASE = 10_000
"""Evaluation episode ``i`` of every method and cell is ``reset(seed=EVAL_SEED_BASE + i)``."""
BUILTIN_UNTRAINED = ("identity", "random")
"""Translator names built on the fly (no file): references, not learned correspondences."""

# ------------------------------------------------------------------------------------------- config
@dataclass
class CellConfig:
    """One Table 2 cell and its budgets."""

    source: str
    """Source robot (the one the task strategy is learned on)."""
    target: str
    """Target robot."""
    task: str
    """Reach, Push or Slide."""
    seed: int = 0
    """Training seed of every policy of the cell (evaluation seeds are fixed, see EVAL_SEED_BASE)."""
    translator: str = "density"
    """Translator: identity, random, a name looked up as <translator_dir>/<name>/<S>_to_<T>.pt, or a file."""
    translator_dir: str = "runs/translators"
    """Where named trained translators are looked up."""
    skill_models: dict[str, str] = field(default_factory=dict)
    """Robot -> skill model file overriding the shipped one."""
    source_episodes: int = 500
    """Training episodes of the source strategy on the source robot."""
    hrl_episodes: int = 500
    """Training episodes of the HRL baseline on the target robot (paper: 500)."""
    finetune_episodes: int = 50
    """Fine-tuning episodes on the target robot (paper: 50)."""
    finetune_value_warmup: int = 0
    """Fine-tuning's first this many PPO rollouts train only the value net, the policy frozen (ours, not the
    paper's): the source's critic predicts another robot's returns. They count in ``finetune_episodes``. Off
    by default: over Table 2's 27 cells one warm-up rollout did not help (fine-tune - zero-shot +1.2 with it,
    +2.0 without; the session-4 note in issue 6 has the table)."""
    eval_episodes: int = 10
    """Evaluation episodes per method (paper: 10)."""
    episodes_per_update: int = 10
    """Whole episodes per PPO rollout."""
    hrl_curve_every: int = 50
    """HRL learning-curve evaluation every this many episodes (plus every finetune_curve_every up to the
    fine-tuning budget, so both curves share their first points)."""
    finetune_curve_every: int = 10
    """Fine-tuning learning-curve evaluation every this many episodes."""
    out_dir: str = "runs/transfer"
    """Root of policies/ and cells/."""
    methods: tuple[str, ...] = METHODS
    """Methods to run (the ones they need are run too)."""
    gif: bool = False
    """Write transfer.gif (Source on S beside Zero-shot on T, eval seed 0)."""

    def __post_init__(self) -> None:
        for name, robot in (("source", self.source), ("target", self.target)):
            if robot not in ROBOTS:
                raise ValueError(f"{name} robot {robot!r} is unknown; expected one of {list(ROBOTS)}")
        if self.task not in TASKS:
            raise ValueError(f"task {self.task!r} is unknown; expected one of {sorted(TASKS)}")
        for name in ("source_episodes", "hrl_episodes", "finetune_episodes"):
            value = getattr(self, name)
            if value < 0 or value % self.episodes_per_update:
                raise ValueError(f"--{name.replace('_', '-')} {value} must be >= 0 and a multiple of "
                                 f"--episodes-per-update {self.episodes_per_update}")
        warmup = self.finetune_value_warmup_episodes
        if self.finetune_value_warmup < 0 or (self.finetune_episodes and warmup >= self.finetune_episodes):
            raise ValueError(f"--finetune-value-warmup {self.finetune_value_warmup} rollouts ({warmup} episodes) must "
                             f"be >= 0 and leave at least one policy update in --finetune-episodes "
                             f"{self.finetune_episodes}")
        if self.eval_episodes < 1:
            raise ValueError(f"--eval-episodes {self.eval_episodes} must be >= 1")
        unknown = set(self.methods) - set(METHODS)
        if unknown:
            raise ValueError(f"unknown methods {sorted(unknown)}; expected some of {list(METHODS)}")

    @property
    def finetune_value_warmup_episodes(self) -> int:
        """The fine-tuning episodes whose rollouts train the value net only."""
        return self.finetune_value_warmup * self.episodes_per_update

    @property
    def pair(self) -> str:
        return f"{self.source}->{self.target}"

    @property
    def eval_seeds(self) -> list[int]:
        return [EVAL_SEED_BASE + i for i in range(self.eval_episodes)]


def parse_pair(text: str) -> tuple[str, str]:
    """``"BaxterRight->Sawyer"`` -> ``("BaxterRight", "Sawyer")``."""
    parts = text.split("->")
    if len(parts) != 2 or not all(parts):
        raise ValueError(f"--pair {text!r} must look like SOURCE->TARGET, e.g. {PAIRS[2]}")
    return parts[0], parts[1]


# ---------------------------------------------------------------------------------- fingerprints
def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


def translator_fingerprint(translator) -> str:
    """Hash of a translator's class, config and weights."""
    digest = hashlib.sha256(type(translator).__qualname__.encode())
    digest.update(json.dumps(translator.config(), sort_keys=True, default=str).encode())
    for key, value in sorted(translator.state_dict().items()):
        digest.update(key.encode())
        digest.update(value.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def skill_model_path(robot: str, overrides: dict[str, str]) -> Path:
    from skill_envs.skills.model import shipped_model_path

    path = Path(overrides[robot]) if robot in overrides else shipped_model_path(robot)
    if not path.is_file():
        raise FileNotFoundError(
            f"no skill model for {robot} at {path}: train one (skill-bench train-skills) or pass "
            f"--skill-model {robot}=PATH"
        )
    return path


def resolve_translator(spec: str, source: str, target: str, z_dim: int, translator_dir: str | Path):
    """``(translator, label)`` for a ``--translator`` value (see :class:`CellConfig.translator`)."""
    from skill_envs.translators import available_translators, load_translator, make_translator

    path = Path(spec)
    if path.suffix == ".pt" or path.is_file():
        translator = load_translator(path, source_robot=source, target_robot=target, z_dim=z_dim)
        return translator, _safe_label(path.stem)
    if spec in BUILTIN_UNTRAINED:
        return make_translator(spec, source_robot=source, target_robot=target, z_dim=z_dim), spec
    candidate = Path(translator_dir) / spec / f"{source}_to_{target}.pt"
    if candidate.is_file():
        return load_translator(candidate, source_robot=source, target_robot=target, z_dim=z_dim), _safe_label(spec)
    if spec == "density" or spec in available_translators():
        # the shipped density translator, or any registered (plugin) translator built by name
        return make_translator(spec, source_robot=source, target_robot=target, z_dim=z_dim), _safe_label(spec)
    raise FileNotFoundError(
        f"--translator {spec!r}: no file {candidate} for {source}->{target}. Pass a translator file path, "
        f"put the trained file there (or set --translator-dir), or use one of {list(BUILTIN_UNTRAINED)} "
        f"(registered translator classes: {available_translators()})"
    )


def _safe_label(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text) or "translator"


# ------------------------------------------------------------------------------------------ a cell
class Cell:
    """Runs the methods of one cell, storing each in ``results.json`` as it finishes."""

    def __init__(self, config: CellConfig, command: str = "", machine: dict | None = None):
        from agents.hrl import HRLConfig
        from agents.transfer import task_skill_env

        self.config = c = config
        self.out = Path(c.out_dir)
        self.models = {r: skill_model_path(r, c.skill_models) for r in {c.source, c.target}}
        self.model_hashes = {r: file_sha256(p) for r, p in self.models.items()}
        probe = task_skill_env(c.target, c.task, str(self.models[c.target]))
        self.z_dim = int(probe.unwrapped.skill_model.z_dim)
        probe.close()
        self.translator, self.translator_label = resolve_translator(
            c.translator, c.source, c.target, self.z_dim, c.translator_dir)
        self.translator_hash = translator_fingerprint(self.translator)
        self.dir = self.out / "cells" / f"{c.source}-to-{c.target}" / c.task / self.translator_label / f"seed{c.seed}"
        self.results_path = self.dir / "results.json"
        self.hrl_base = HRLConfig(seed=c.seed, episodes_per_update=c.episodes_per_update)
        self.results = self._load_results()
        self.results.update({
            "cell": {"pair": c.pair, "source": c.source, "target": c.target, "task": c.task, "seed": c.seed,
                     "translator": self.translator_label, "translator_spec": c.translator},
            "config": {**asdict(c), "methods": list(c.methods)},
            "hrl_config": self.hrl_base.to_dict(),
            "skill_models": {r: {"path": str(p), "sha256": self.model_hashes[r]} for r, p in self.models.items()},
            "translator": {"class": type(self.translator).__name__, "config": self.translator.config(),
                           "sha256": self.translator_hash},
            "eval_seeds": c.eval_seeds,
            "command": command,
            "machine": machine or {},
        })
        self.results.setdefault("methods", {})
        self.skipped: list[str] = []

    # --------------------------------------------------------------------------------- bookkeeping
    def _load_results(self) -> dict[str, Any]:
        if self.results_path.is_file():
            return json.loads(self.results_path.read_text())
        return {}

    def _save(self) -> None:
        from benchmarks.harness.sections import atomic_write_json

        atomic_write_json(self.results_path, self.results)

    def _done(self, method: str, fingerprint: dict) -> dict | None:
        stored = self.results["methods"].get(method)
        if stored is not None and stored.get("fingerprint") == json.loads(json.dumps(fingerprint)):
            return stored
        return None

    def _record(self, method: str, fingerprint: dict, result: dict) -> dict:
        entry = {"fingerprint": fingerprint, **result}
        self.results["methods"][method] = json.loads(json.dumps(entry))
        self._save()
        return self.results["methods"][method]

    def curve_points(self, episodes: int, every: int) -> list[int]:
        c = self.config
        points = {0, episodes}
        points |= set(range(0, min(episodes, c.finetune_episodes) + 1, c.finetune_curve_every or episodes or 1))
        points |= set(range(0, episodes + 1, every or episodes or 1))
        return sorted(p for p in points if p <= episodes)

    # ------------------------------------------------------------------------------------ policies
    def policy(self, robot: str, episodes: int) -> dict:
        """Trains (or loads) the HRL policy of ``robot`` on the task: shared between cells (under a file lock,
        so cells run in parallel train it once)."""
        c = self.config
        store = self.out / "policies" / robot / c.task / f"ep{episodes}-seed{c.seed}"
        points = self.curve_points(episodes, c.hrl_curve_every)
        config = self._hrl_config(episodes, store)
        key = {"robot": robot, "task": c.task, "skill_model": self.model_hashes[robot],
               "config": config.learning_key(), "eval_seeds": c.eval_seeds, "curve": points}
        key = json.loads(json.dumps(key))
        store.mkdir(parents=True, exist_ok=True)
        with open(store / ".lock", "w") as lock:  # parallel cells sharing this policy: one trains, the rest wait
            fcntl.flock(lock, fcntl.LOCK_EX)
            return self._policy_locked(robot, store, key, config, points)

    def _policy_locked(self, robot: str, store: Path, key: dict, config, points: list[int]) -> dict:
        """:meth:`policy` with the lock held: reads it back when its key matches, else trains it."""
        from agents.hrl import evaluate, policy_actor, save_policy, train_hrl
        from agents.transfer import task_skill_env
        from benchmarks.harness.sections import atomic_write_json

        c = self.config
        done_file = store / "result.json"
        if done_file.is_file() and (store / "policy.zip").is_file():
            saved = json.loads(done_file.read_text())
            if saved.get("key") == key:
                return {**saved, "path": str(store / "policy.zip"), "trained_now": False}
        model_path = str(self.models[robot])
        env, eval_env = task_skill_env(robot, c.task, model_path), task_skill_env(robot, c.task, model_path)
        start = time.perf_counter()
        run = train_hrl(env, config, run_dir=store, identity={"skill_model": self.model_hashes[robot]},
                        eval_env=eval_env, eval_seeds=c.eval_seeds, evaluate_at=points,
                        run_name=f"{c.task}-{robot}__hrl__{c.seed}")
        save_policy(run.model, store / "policy.zip")
        final = evaluate(eval_env, policy_actor(run.model), c.eval_seeds)
        saved = {"key": key, "episodes": run.episodes, "final": final, "curve": run.curve,
                 "episode_returns": run.episode_returns, "episode_successes": run.episode_successes,
                 "train_wall_s": run.wall_s, "wall_s_this_run": time.perf_counter() - start,
                 "resumed_from": run.resumed_from, "skill_steps": int(run.model.num_timesteps)}
        atomic_write_json(done_file, saved)
        env.close()
        eval_env.close()
        return {**saved, "path": str(store / "policy.zip"), "trained_now": True}

    def _hrl_config(self, episodes: int, tb_root: Path):
        return replace(self.hrl_base, episodes=episodes, tensorboard_log=str(tb_root / "tb"))

    # ------------------------------------------------------------------------------------- methods
    def run(self) -> dict:
        c = self.config
        wanted = set(c.methods)
        need_source = wanted & {"source", "zero_shot", "zero_shot_open_loop", "finetune"}
        timings = self.results.setdefault("timings", {})
        source = self._source() if need_source else None
        if "hrl" in wanted or "finetune" in wanted:
            self._hrl()
        if "zero_shot" in wanted:
            self._zero_shot(source)
        if "zero_shot_open_loop" in wanted:
            self._open_loop(source)
        if "finetune" in wanted:
            self._finetune(source)
        self._episodes_to_reach()
        timings["last_run_skipped"] = self.skipped
        self._save()
        self._plot()
        if c.gif and source is not None:
            try:
                self._gif(source)
            except NoRenderingBackendError as error:
                picture_skipped(f"transfer: {self.dir / 'transfer.gif'}", error)
        return self.results

    def _method(self, name: str, fingerprint: dict, compute) -> dict:
        done = self._done(name, fingerprint)
        if done is not None:
            self.skipped.append(name)
            return done
        start = time.perf_counter()
        result = compute()
        result["wall_s"] = time.perf_counter() - start
        return self._record(name, fingerprint, result)

    def _policy_fingerprint(self, robot: str, episodes: int) -> dict:
        return {"robot": robot, "skill_model": self.model_hashes[robot], "episodes": episodes,
                "config": self._hrl_config(episodes, Path(".")).learning_key(), "eval_seeds": self.config.eval_seeds,
                "curve": self.curve_points(episodes, self.config.hrl_curve_every)}

    def _source(self) -> dict:
        c = self.config
        fp = self._policy_fingerprint(c.source, c.source_episodes)

        def compute():
            trained = self.policy(c.source, c.source_episodes)
            return {"policy": trained["path"], "trained_now": trained["trained_now"],
                    "train_wall_s": trained["train_wall_s"], "train_episodes": trained["episodes"],
                    "curve": trained["curve"], **trained["final"]}

        result = self._method("source", fp, compute)
        if not Path(result["policy"]).is_file():  # policy store deleted: retrain
            self.results["methods"].pop("source")
            self.skipped.remove("source")
            result = self._method("source", fp, compute)
        return result

    def _hrl(self) -> dict:
        c = self.config
        fp = self._policy_fingerprint(c.target, c.hrl_episodes)

        def compute():
            trained = self.policy(c.target, c.hrl_episodes)
            return {"policy": trained["path"], "trained_now": trained["trained_now"],
                    "train_wall_s": trained["train_wall_s"], "train_episodes": trained["episodes"],
                    "curve": trained["curve"], "episode_returns": trained["episode_returns"],
                    "episode_successes": trained["episode_successes"], **trained["final"]}

        return self._method("hrl", fp, compute)

    def _translated_fingerprint(self, source: dict, **extra) -> dict:
        return {"source": source["fingerprint"], "translator": self.translator_hash,
                "target_skill_model": self.model_hashes[self.config.target], "eval_seeds": self.config.eval_seeds,
                **extra}

    def _translated_env(self, source_policy):
        from agents.transfer import translated_task_env

        c = self.config
        return translated_task_env(c.target, c.task, self.translator, str(self.models[c.target]),
                                   source_action_space=source_policy.action_space)

    def _zero_shot(self, source: dict) -> dict:
        from stable_baselines3 import PPO

        from agents.hrl import evaluate, policy_actor

        def compute():
            model = PPO.load(source["policy"], device="cpu")
            return evaluate(self._translated_env(model), policy_actor(model), self.config.eval_seeds)

        return self._method("zero_shot", self._translated_fingerprint(source), compute)

    def _open_loop(self, source: dict) -> dict:
        from stable_baselines3 import PPO

        from agents.hrl import evaluate
        from agents.transfer import open_loop_actor

        def compute():
            model = PPO.load(source["policy"], device="cpu")
            return evaluate(self._translated_env(model), open_loop_actor(source["skills"]), self.config.eval_seeds)

        return self._method("zero_shot_open_loop", self._translated_fingerprint(source), compute)

    def _finetune(self, source: dict) -> dict:
        from stable_baselines3 import PPO

        from agents.hrl import evaluate, policy_actor, save_policy, train_hrl

        c = self.config
        run_dir = self.dir / "finetune"
        config = replace(self._hrl_config(c.finetune_episodes, run_dir),
                         value_warmup_episodes=c.finetune_value_warmup_episodes)
        points = self.curve_points(c.finetune_episodes, c.finetune_curve_every)
        fp = self._translated_fingerprint(source, config=config.learning_key(), curve=points)

        def compute():
            model = PPO.load(source["policy"], device="cpu")
            env, eval_env = self._translated_env(model), self._translated_env(model)
            run = train_hrl(env, config, init=source["policy"], run_dir=run_dir,
                            identity={"translated": self._translated_fingerprint(source)},
                            eval_env=eval_env, eval_seeds=c.eval_seeds, evaluate_at=points,
                            run_name=f"{c.task}-{c.pair.replace('->', '-to-')}__finetune__{c.seed}")
            save_policy(run.model, run_dir / "policy.zip")
            final = evaluate(eval_env, policy_actor(run.model), c.eval_seeds)
            return {"policy": str(run_dir / "policy.zip"), "train_wall_s": run.wall_s, "train_episodes": run.episodes,
                    "resumed_from": run.resumed_from, "curve": run.curve, "episode_returns": run.episode_returns,
                    "episode_successes": run.episode_successes, **final}

        return self._method("finetune", fp, compute)

    def _episodes_to_reach(self) -> None:
        from agents.hrl import episodes_to_reach

        methods = self.results["methods"]
        if "hrl" not in methods:
            return
        threshold = methods["hrl"]["mean_return"]
        reach = {"threshold_hrl_final_return": threshold, "hrl_budget": self.config.hrl_episodes,
                 "finetune_budget": self.config.finetune_episodes}
        for name in ("hrl", "finetune"):
            if name in methods:
                reach[name] = episodes_to_reach(methods[name]["curve"], threshold)
        self.results["episodes_to_reach_hrl_final"] = reach

    # ------------------------------------------------------------------------------------ pictures
    def _plot(self) -> Path | None:
        methods = self.results["methods"]
        if "hrl" not in methods and "finetune" not in methods:
            return None
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        c = self.config
        fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
        for name, color, label in (("hrl", "tab:blue", "HRL (from scratch)"),
                                   ("finetune", "tab:red", "Fine-tune (from translated source)")):
            if name not in methods:
                continue
            curve = sorted(methods[name]["curve"], key=lambda p: p["episodes"])
            x = [p["episodes"] for p in curve]
            y = np.array([p["mean_return"] for p in curve])
            sd = np.array([p["std_return"] for p in curve])
            ax.plot(x, y, "o-", color=color, label=label, ms=3)
            ax.fill_between(x, y - sd, y + sd, color=color, alpha=0.15)
        if "zero_shot" in methods:
            ax.axhline(methods["zero_shot"]["mean_return"], color="tab:red", ls=":", lw=1, label="Zero-shot")
        if "source" in methods:
            ax.axhline(methods["source"]["mean_return"], color="gray", ls="--", lw=1, label=f"Source ({c.source})")
        ax.set_xlabel(f"target-robot ({c.target}) training episodes")
        ax.set_ylabel(f"mean return, {c.eval_episodes} eval episodes")
        ax.set_title(f"{c.task}, {c.pair}, seed {c.seed}, translator {self.translator_label}", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = self.dir / "curves.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(".curves.tmp.png")
        fig.savefig(tmp)
        plt.close(fig)
        tmp.replace(path)
        self.results["curves_png"] = str(path)
        self._save()
        return path

    def _gif(self, source: dict) -> Path:
        from benchmarks.reports.transfer_gif import write_transfer_gif

        c = self.config
        path = write_transfer_gif(source["policy"], c.source, c.target, c.task, self.translator,
                                  self.dir / "transfer.gif", seed=c.eval_seeds[0],
                                  skill_models={r: str(p) for r, p in self.models.items()})
        self.results["gif"] = str(path)
        self._save()
        return path


def run_cell(config: CellConfig, command: str = "", machine: dict | None = None) -> dict:
    """Runs (or resumes) one cell and returns its ``results.json`` content."""
    return Cell(config, command, machine).run()


# ------------------------------------------------------------------------------------------ table 2
def load_cells(out_dir: str | Path) -> list[dict]:
    """Every cell's ``results.json`` under ``out_dir/cells``."""
    return [json.loads(p.read_text()) for p in sorted(Path(out_dir).glob("cells/*/*/*/*/results.json"))]


def _mean_std(values: list[float]) -> str:
    if not values:
        return "–"
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}"


def copy_figures(groups: dict[tuple[str, str, str], list[dict]], figures: str | Path) -> list[str]:
    """Copies each (translator, pair, task)'s lowest-seed learning curves and GIF into ``figures`` (atomically,
    as ``<S>-to-<T>_<Task>[_<translator>]_curves.png`` / ``.gif``); Markdown link lines for the section."""
    import shutil

    lines = []
    figures = Path(figures)
    figures.mkdir(parents=True, exist_ok=True)
    for (tr, pair, task), runs in groups.items():
        first = min(runs, key=lambda r: r["cell"]["seed"])
        stem = f"{first['cell']['source']}-to-{first['cell']['target']}_{task}" + ("" if tr == "density" else f"_{tr}")
        links = []
        for key, suffix, what in (("curves_png", "_curves.png", "learning curves"),
                                  ("gif", ".gif", "GIF: source strategy beside its zero-shot translation")):
            src = first.get(key)
            if src and Path(src).is_file():
                dest = figures / f"{stem}{suffix}"
                temp = dest.with_name(f".{dest.name}.tmp")
                shutil.copyfile(src, temp)
                os.replace(temp, dest)
                links.append(f"[{what}]({dest.as_posix()})")
        if links:
            where = f"{pair.replace('->', '→')} {task} ({tr}, seed {first['cell']['seed']})"
            lines.append(f"- {where}: " + ", ".join(links))
    return lines


TABLE2_TITLE = "Task-strategy transfer (Table 2)"


@dataclass
class _Checks:
    """One translator's rows of Table 2: pass / fail of each summary check, and the zero-shot means."""

    zs: list[bool] = field(default_factory=list)
    ft: list[bool] = field(default_factory=list)
    same: list[bool] = field(default_factory=list)
    zs_same: list[bool] = field(default_factory=list)
    zero_shot: list[float] = field(default_factory=list)


def table2_section(out_dir: str | Path, translator: str | None = None, figures: str | Path | None = None,
                   title: str = TABLE2_TITLE) -> str:
    """The ``table2`` leaderboard section built from the raw JSONs (one row per translator, pair, task); with
    ``figures``, each row's curves and GIF are copied there and linked (:func:`copy_figures`). ``title`` heads
    it (another title for a second table, e.g. one with another source budget)."""
    from benchmarks.harness.sections import markdown_table

    cells = [r for r in load_cells(out_dir) if translator is None or r["cell"]["translator"] == translator]
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in cells:
        groups.setdefault((r["cell"]["translator"], r["cell"]["pair"], r["cell"]["task"]), []).append(r)
    pair_order = {p: i for i, p in enumerate(PAIRS)}
    task_order = {t: i for i, t in enumerate(("Reach", "Push", "Slide"))}
    rows, budgets, commits = [], set(), set()
    checks: dict[str, _Checks] = {}
    def order(key):
        return key[0], pair_order.get(key[1], 9), key[1], task_order.get(key[2], 9)

    for (tr, pair, task) in sorted(groups, key=order):
        runs = sorted(groups[(tr, pair, task)], key=lambda r: r["cell"]["seed"])
        values = {m: [r["methods"][m]["mean_return"] for r in runs if m in r["methods"]] for m in METHODS}
        success = {m: [r["methods"][m]["success_rate"] for r in runs if m in r["methods"]] for m in METHODS}
        reach = [r.get("episodes_to_reach_hrl_final", {}) for r in runs]
        for r in runs:
            cfg = r["config"]
            budgets.add((cfg["source_episodes"], cfg["hrl_episodes"], cfg["finetune_episodes"],
                         cfg.get("finetune_value_warmup", 0) and cfg["finetune_value_warmup"] * cfg["episodes_per_update"],
                         cfg["eval_episodes"]))
            commit = (r.get("machine", {}).get("git_commit") or "unknown")[:10]
            commits.add(commit + (" (dirty)" if r.get("machine", {}).get("git_dirty") else ""))
        means = {m: float(np.mean(v)) if v else None for m, v in values.items()}
        ok = checks.setdefault(tr, _Checks())
        if means["zero_shot"] is not None:
            ok.zero_shot.append(means["zero_shot"])
        hrl_same = [p["mean_return"] for r in runs if "hrl" in r["methods"]
                    for p in r["methods"]["hrl"].get("curve", []) if p["episodes"] == r["config"]["finetune_episodes"]]
        for method, passed in (("finetune", ok.same), ("zero_shot", ok.zs_same)):
            if hrl_same and means[method] is not None:  # a cell run without the method is not counted
                passed.append(means[method] >= float(np.mean(hrl_same)))
        check_zs = check_ft = "–"
        if means["zero_shot"] is not None and means["hrl"] is not None:
            ok.zs.append(means["zero_shot"] >= means["hrl"])
            check_zs = "✓" if ok.zs[-1] else "✗"
        if means["finetune"] is not None and means["zero_shot"] is not None:
            ok.ft.append(means["finetune"] >= means["zero_shot"])
            check_ft = "✓" if ok.ft[-1] else "✗"
        paper = PAPER_TABLE2.get((pair, task))
        paper_text = (" / ".join(f"{paper[m]:.1f}" for m in ("source", "hrl", "zero_shot", "finetune"))
                      if paper else "–")
        ft_reach = [x.get("finetune") for x in reach if "finetune" in x]
        hrl_reach = [x.get("hrl") for x in reach if "hrl" in x]
        rows.append([
            pair, task, tr, str(len(runs)),
            _mean_std(values["source"]), _mean_std(values["hrl"]), _mean_std(hrl_same), _mean_std(values["zero_shot"]),
            _mean_std(values["zero_shot_open_loop"]), _mean_std(values["finetune"]),
            " / ".join(f"{np.mean(success[m]):.0%}" if success[m] else "–" for m in ("hrl", "zero_shot", "finetune")),
            _reach_text(hrl_reach, runs[0]["config"]["hrl_episodes"]) + " / "
            + _reach_text(ft_reach, runs[0]["config"]["finetune_episodes"]),
            check_zs, check_ft, paper_text,
        ])
    header = ["pair", "task", "translator", "seeds", "Source", "HRL", "HRL at the fine-tune budget", "Zero-shot",
              "Zero-shot (open loop)",
              "Fine-tune", "success HRL / ZS / FT", "episodes to HRL final (HRL / FT)", "ZS ≥ HRL", "FT ≥ ZS",
              "paper S / HRL / ZS / FT"]
    budget_text = "; ".join(f"source {s}, HRL {h}, fine-tune {f} episodes"
                            + (f" (the first {w} train the value net only)" if w else "") + f", {e} eval episodes"
                            for s, h, f, w, e in sorted(budgets))
    lines = [
        f"## {title}",
        "",
        f"Generated from `{out_dir}/cells/*/*/*/*/results.json` by `skill-bench transfer --table-only` (or after a "
        f"cell); commits {', '.join(sorted(commits)) or '–'}. Budgets: {budget_text or '–'} "
        "(paper: 500 / 50 / 10). "
        "Mean ± std over seeds of each seed's mean return over the fixed evaluation seeds; success = final-step "
        "`is_success`. Our rewards are the shaped rewards of our Reach/Push/Slide tasks, so their scale is not the "
        "paper's (its numbers are beside ours for the pattern, not the value). 'episodes to HRL final' = target "
        "episodes until the learning curve first reaches the HRL baseline's final return (median over seeds; "
        "'>N' = never within the budget).",
        "",
        markdown_table(header, rows, "llllrrrrrrrrrrl") if rows else "(no cells yet)",
        "",
    ]
    if len(checks) <= 1:
        lines.append(_checks_text(next(iter(checks.values()), _Checks())))
    else:  # one line per translator; the mean zero-shot return is over that translator's rows
        lines += [f"- `{tr}`: " + _checks_text(ok) + (f" Mean zero-shot return over its rows: "
                                                      f"{np.mean(ok.zero_shot):.2f}." if ok.zero_shot else "")
                  for tr, ok in checks.items()]
    if figures is not None:
        links = copy_figures({k: groups[k] for k in sorted(groups, key=order)}, figures)
        if links:
            lines += ["", f"Figures (copied into `{Path(figures).as_posix()}` from each row's lowest-seed cell "
                          "folder):", "", *links]
    return "\n".join(lines) + "\n"


def _checks_text(ok: _Checks) -> str:
    """The summary sentence of one translator's rows of Table 2."""
    zs_ok, ft_ok, same_ok, zs_same_ok = ok.zs, ok.ft, ok.same, ok.zs_same
    return (f"Zero-shot ≥ HRL in {sum(zs_ok)} of {len(zs_ok)} cells (target: ≥ 7 of 9)"
            + (f"; fine-tune ≥ zero-shot in {sum(ft_ok)} of {len(ft_ok)} (target: 9 of 9)." if ft_ok else ".")
            + (f" At the same number of target episodes (the fine-tune budget), fine-tune ≥ HRL in {sum(same_ok)} "
               f"of {len(same_ok)}." if same_ok else "")
            + (f" With no target episodes, zero-shot ≥ HRL at the fine-tune budget in {sum(zs_same_ok)} of "
               f"{len(zs_same_ok)}." if zs_same_ok else ""))


def _reach_text(values: list, budget: int) -> str:
    """Median episodes over seeds; a seed that never reached counts as ``>budget``."""
    if not values:
        return "–"
    never = sum(v is None for v in values)
    if never * 2 >= len(values) + (len(values) % 2 == 0):  # the median is a 'never'
        return f">{budget}"
    known = sorted(v for v in values if v is not None) + [float("inf")] * never
    return str(int(known[(len(known) - 1) // 2]))


def write_table2(out_dir: str | Path, leaderboard: str | Path, translator: str | None = None,
                 figures: str | Path | None = None, section: str = "table2", title: str = TABLE2_TITLE) -> Path:
    """Writes :func:`table2_section` into the ``section`` markers of ``leaderboard``."""
    from benchmarks.harness.sections import write_section

    return write_section(leaderboard, section, table2_section(out_dir, translator, figures, title))


# ----------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pair", help=f"SOURCE->TARGET, e.g. {PAIRS[2]} (paper pairs: {', '.join(PAIRS)})")
    parser.add_argument("--task", choices=sorted(TASKS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--translator", default="density",
                        help="identity | random | density (the shipped translator, unless "
                             "TRANSLATOR_DIR/density/<S>_to_<T>.pt exists) | NAME (that file, or a registered "
                             "translator class) | a translator file")
    parser.add_argument("--translator-dir", default="runs/translators")
    parser.add_argument("--skill-model", action="append", default=[], metavar="ROBOT=PATH",
                        help="skill model file for a robot instead of the shipped one (repeatable)")
    parser.add_argument("--source-episodes", type=int, default=500)
    parser.add_argument("--hrl-episodes", type=int, default=500)
    parser.add_argument("--finetune-episodes", type=int, default=50)
    parser.add_argument("--finetune-value-warmup", type=int, default=0, metavar="ROLLOUTS",
                        help="first fine-tuning rollouts that train only the value net (0: none)")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--episodes-per-update", type=int, default=10, help="whole episodes per PPO rollout")
    parser.add_argument("--hrl-curve-every", type=int, default=50)
    parser.add_argument("--finetune-curve-every", type=int, default=10)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--out-dir", default="runs/transfer")
    parser.add_argument("--gif", action="store_true", help="write transfer.gif (Source on S beside Zero-shot on T)")
    parser.add_argument("--leaderboard", default="leaderboard.md", help="write the table2 section here ('' to skip)")
    parser.add_argument("--table-only", action="store_true", help="only rebuild the table2 section from the JSONs")
    parser.add_argument("--table-translator", default=None, help="only cells of this translator label in table2")
    parser.add_argument("--section", default="table2",
                        help="leaderboard section written (another name keeps the main table2, e.g. for a table "
                             "with another source budget)")
    parser.add_argument("--title", default=TABLE2_TITLE, help="heading of the written section")
    parser.add_argument("--figures", default=None,
                        help="copy each table row's curves / GIF here and link them in table2 "
                             "(e.g. docs/figures/transfer)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")


def config_from_args(args: argparse.Namespace) -> CellConfig:
    if not args.pair or not args.task:
        raise ValueError("--pair and --task are required (unless --table-only)")
    source, target = parse_pair(args.pair)
    overrides = {}
    for item in args.skill_model:
        robot, sep, path = item.partition("=")
        if not sep or robot not in ROBOTS:
            raise ValueError(f"--skill-model {item!r} must be ROBOT=PATH with ROBOT one of {list(ROBOTS)}")
        overrides[robot] = path
    return CellConfig(
        source=source, target=target, task=args.task, seed=args.seed, translator=args.translator,
        translator_dir=args.translator_dir, skill_models=overrides, source_episodes=args.source_episodes,
        hrl_episodes=args.hrl_episodes, finetune_episodes=args.finetune_episodes,
        finetune_value_warmup=args.finetune_value_warmup, eval_episodes=args.eval_episodes,
        episodes_per_update=args.episodes_per_update, hrl_curve_every=args.hrl_curve_every,
        finetune_curve_every=args.finetune_curve_every, out_dir=args.out_dir, methods=tuple(args.methods),
        gif=args.gif,
    )


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    import torch

    from skill_envs.common import machine_info

    torch.set_num_threads(max(1, args.threads))
    command = shlex.join(["skill-bench", *argv])
    if not args.table_only:
        config = config_from_args(args)
        start = time.perf_counter()
        results = run_cell(config, command=command, machine=machine_info())
        for name in METHODS:
            m = results["methods"].get(name)
            if m is not None:
                print(f"{name:>20}: return {m['mean_return']:8.2f} ± {m['std_return']:.2f}  "
                      f"success {m['success_rate']:.0%}  ({m.get('wall_s', 0):.1f} s)")
        reach = results.get("episodes_to_reach_hrl_final")
        if reach:
            print(f"episodes to reach HRL final return {reach['threshold_hrl_final_return']:.2f}: "
                  f"HRL {reach.get('hrl')}, fine-tune {reach.get('finetune')}")
        print(f"{results.get('curves_png', '')}  ({time.perf_counter() - start:.1f} s; skipped "
              f"{results['timings']['last_run_skipped']})")
    if args.leaderboard:
        path = write_table2(args.out_dir, args.leaderboard, args.table_translator, args.figures, args.section,
                            args.title)
        print(f"{args.section} -> {path}")
    return 0


# -------------------------------------------------------------------------------------- suite stage
@dataclass(frozen=True)
class TransferStage(Stage):
    """Table 2 cells through :mod:`benchmarks.experiments.transfer`.

    ``translator="table1:<method>"`` uses, per pair, the table1 stage's translator of that method with the
    best unsupervised objective over its seeds (as ``skill-bench evaluate --ship --ship-method <method>``
    picks the shipped one); plain ``"table1"`` is ``"table1:density"``. Any other value is a
    ``--translator`` value of ``skill-bench transfer``."""

    name: ClassVar[str] = "transfer"
    needs: ClassVar[tuple[str, ...]] = ("train-skills", "table1")
    pairs: tuple[tuple[str, str], ...] = PAPER_PAIRS
    tasks: tuple[str, ...] = ("Reach", "Push", "Slide")
    seeds: tuple[int, ...] = (0, 1, 2)
    translator: str = f"table1:{SHIPPED_TRANSLATOR_METHOD}"
    """Default: the method of the shipped translators, so the suite's Table 2 is the one they give."""
    source_episodes: int = 500
    hrl_episodes: int = 500
    finetune_episodes: int = 50
    finetune_value_warmup: int = 0
    eval_episodes: int = 10
    episodes_per_update: int = 10
    hrl_curve_every: int = 50
    finetune_curve_every: int = 10
    methods: tuple[str, ...] = ("source", "hrl", "zero_shot", "zero_shot_open_loop", "finetune")

    def cell_configs(self, ctx: StageContext) -> list[dict[str, Any]]:
        models = {r: str(ctx.path(m["path"])) for r, m in ctx.inputs["train-skills"]["models"].items()}
        translators = self.table1_translators(ctx)
        configs = []
        for source, target in self.pairs:
            translator = self.translator
            if self.table1_method() is not None:
                path = translators.get(f"{source}-{target}")
                if path is None:
                    raise ValueError(f"transfer needs the table1 stage's {self.table1_method()} translator for "
                                     f"{source}->{target}; add the pair and that method to the table1 stage, or "
                                     f"set TransferStage.translator (table1:<method>, identity, random, a file)")
                translator = str(path)
            for task in self.tasks:
                for seed in self.seeds:
                    configs.append(dict(
                        source=source, target=target, task=task, seed=seed, translator=translator,
                        skill_models={r: models[r] for r in (source, target)}, source_episodes=self.source_episodes,
                        hrl_episodes=self.hrl_episodes, finetune_episodes=self.finetune_episodes,
                        finetune_value_warmup=self.finetune_value_warmup, eval_episodes=self.eval_episodes,
                        episodes_per_update=self.episodes_per_update,
                        hrl_curve_every=self.hrl_curve_every, finetune_curve_every=self.finetune_curve_every,
                        out_dir=str(ctx.dir), methods=tuple(self.methods)))
        return configs

    def table1_method(self) -> str | None:
        """The table1 method whose translators the cells use (``None``: ``translator`` names one itself)."""
        if self.translator == "table1":
            return "density"
        return self.translator.split(":", 1)[1] if self.translator.startswith("table1:") else None

    def table1_translators(self, ctx: StageContext) -> dict[str, Path]:
        """``Source-Target`` -> the best translator of :meth:`table1_method` among the table1 stage's seeds,
        copied to ``translators/<Source-Target>/<method>.pt`` in this stage's folder (so Table 2 labels its
        rows by the method; the table1 stage's own files are left as they are)."""
        method = self.table1_method()
        if method is None:
            return {}
        cells = [ctx.path(ref) for ref in ctx.inputs["table1"].get("cells", [])]
        results = {}
        for path in cells:
            if path.parent.name == method:
                cell = json.loads(path.read_text())
                results[(tuple(cell["pair"]), method, cell["seed"])] = cell
        if not results:
            raise ValueError(f"TransferStage.translator={self.translator!r}: the table1 stage ran no {method!r} cells; "
                             f"add {method!r} to its methods or pick another translator")
        table1_dir = ctx.path(ctx.inputs["table1"]["summary"]).parent
        seeds = sorted({seed for (_, _, seed) in results})
        best = save_best_density(table1_dir, [tuple(p) for p in self.pairs], seeds, results, method=method,
                                        dest_dir=ctx.dir / "translators", dest_name=f"{{pair}}/{method}.pt")
        atomic_write_json(ctx.dir / "translators.json", best)
        return {name: Path(entry["file"]) for name, entry in best.items()}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        configs = self.cell_configs(ctx)
        # 1. the HRL policies cells share (Source of one cell is HRL of another), each trained once
        policies: dict[tuple, dict] = {}
        for c in configs:
            wanted = set(c["methods"])
            if wanted & {"source", "zero_shot", "zero_shot_open_loop", "finetune"}:
                key = (c["source"], c["task"], c["seed"], c["source_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["source"], c["source_episodes"]]})
            if wanted & {"hrl", "finetune"}:
                key = (c["target"], c["task"], c["seed"], c["hrl_episodes"])
                policies.setdefault(key, {"config": c, "policy": [c["target"], c["hrl_episodes"]]})
        jobs = [{**p, "command": ctx.command} for p in policies.values()]
        ctx.executor.map(_transfer_cell, jobs, desc="transfer policies",
                         labels=[f"{r} {t} seed {s} {e} ep" for r, t, s, e in policies])
        # 2. every cell (its policies are now loaded, not trained)
        jobs = [{"config": c, "command": ctx.command} for c in configs]
        done = ctx.executor.map(_transfer_cell, jobs, desc="transfer cells",
                                labels=[f"{c['source']}->{c['target']} {c['task']} seed {c['seed']}" for c in configs])
        refs = [ctx.ref(path) for path in done]
        return {"out_dir": ctx.ref(ctx.dir), "cells": refs, "files": refs}

    def headline(self, outputs: dict[str, Any]) -> str:
        return f"{len(outputs['cells'])} cells; see the table2 section"

    section_names: ClassVar[tuple[str, ...]] = ("table2",)

    @classmethod
    def sections(cls, done: FinishedStage) -> dict[str, str]:
        return {"table2": _suite_section(done)}

    @classmethod
    def headline_rows(cls, done: FinishedStage) -> list[list[str]]:
        ok = total = 0
        for ref in done.outputs["cells"]:
            methods = done.load(ref)["methods"]
            if "zero_shot" in methods and "hrl" in methods:
                total += 1
                ok += methods["zero_shot"]["mean_return"] >= methods["hrl"]["mean_return"]
        return [["Table 2 cells with zero-shot >= HRL", f"{ok} of {total}", ">= 7 of 9 (full table)"]] if total else []


def _transfer_cell(job: dict[str, Any]) -> str:
    cell = Cell(CellConfig(**job["config"]), job["command"], machine_info())
    if job.get("policy"):  # only train (or find) the shared policy; the cell itself runs in phase 2
        robot, episodes = job["policy"]
        cell.policy(robot, episodes)
        return ""
    cell.run()
    return str(cell.results_path)


def _suite_section(done: FinishedStage) -> str:
    """``table2`` of a suite run through :func:`table2_section`, plus each cell's learning curves."""
    out_dir = done.path(done.outputs["out_dir"])
    body = table2_section(shown_path(out_dir)).rstrip("\n")  # the writer globs this path and prints it
    images, gifs = [], []
    for ref in done.outputs["cells"]:
        cell = done.load(ref)
        c = cell["cell"]
        curves = cell.get("curves_png")
        if curves and Path(curves).is_file():
            images.append(f"![{c['pair']} {c['task']} seed {c['seed']}]({done.image(curves)})")
        gif = cell.get("gif")  # written by `skill-bench transfer ... --gif` on the suite's cell folder
        if gif and Path(gif).is_file():
            gifs.append(f"- {c['pair'].replace('->', '→')} {c['task']} (seed {c['seed']}): "
                        f"[source strategy beside its zero-shot translation]({done.image(gif)})")
    if images:
        body += "\n\nLearning curves (HRL vs fine-tune):\n\n" + " ".join(images)
    if gifs:
        body += "\n\nGIFs:\n\n" + "\n".join(gifs)
    return body + "\n"
