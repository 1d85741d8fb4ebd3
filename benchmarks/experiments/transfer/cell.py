"""One Table 2 cell: its methods (Source, HRL, the opt-in SAC + HER baselines, Zero-shot closed and open loop,
Fine-tune), each skipped on a rerun when its stored fingerprint matches. What it reads is :class:`CellInputs`', the
shared policies are :class:`PolicyStore`'s, the shared baselines :class:`BaselineStore`'s, what it writes is
:class:`CellResults`'."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from agents import hrl  # called as hrl.train_hrl, so a test can count the training runs by patching it
from agents.transfer import open_loop_actor, task_skill_env, translated_task_env
from benchmarks.experiments.transfer.baselines import BaselineStore
from benchmarks.experiments.transfer.config import BASELINES, NEED_HRL, NEED_SOURCE, CellConfig
from benchmarks.experiments.transfer.figures import plot_curves
from benchmarks.experiments.transfer.inputs import CellInputs
from benchmarks.experiments.transfer.policy_store import PolicyStore
from benchmarks.experiments.transfer.results import CellResults
from benchmarks.reports.transfer_gif import write_transfer_gif
from skill_envs.rendering import NoRenderingBackendError, picture_skipped


class Cell:
    """Runs the methods of one cell, storing each in ``results.json`` as it finishes."""

    def __init__(self, config: CellConfig, command: str = "", machine: dict | None = None):
        c = self.config = config
        self.inputs = CellInputs(c)
        self.policies = PolicyStore(c, self.inputs)
        self.baselines = BaselineStore(c, self.inputs)
        self.dir = (Path(c.out_dir) / "cells" / f"{c.source}-to-{c.target}" / c.task / self.inputs.translator_label
                    / f"seed{c.seed}")
        """The cell's folder."""
        self.results = CellResults(self.dir / "results.json", c, self.inputs, self.policies.hrl_base, command,
                                   machine)
        self.skipped: list[str] = []
        """The methods this run found done."""
        self._source_model: tuple[str, Any] | None = None

    @property
    def results_path(self) -> Path:
        """The cell's ``results.json``."""
        return self.results.path

    def run(self) -> dict:
        """Runs (or skips) the wanted methods and the ones they need; returns the ``results.json`` content."""
        c = self.config
        wanted = set(c.methods)
        timings = self.results.data.setdefault("timings", {})
        source = self._source() if wanted & NEED_SOURCE else None
        if wanted & NEED_HRL:
            self._hrl()
        for name in BASELINES:
            if name in wanted:
                self._baseline(name)
        if "zero_shot" in wanted:
            self._zero_shot(source)
        if "zero_shot_open_loop" in wanted:
            self._open_loop(source)
        if "finetune" in wanted:
            self._finetune(source)
        reach = episodes_to_reach_hrl_final(self.results.methods, c)
        if reach is not None:
            self.results.data["episodes_to_reach_hrl_final"] = reach
        timings["last_run_skipped"] = self.skipped
        self.results.save()
        curves = plot_curves(self.results.methods, c, self.inputs.translator_label, self.dir / "curves.png")
        if curves is not None:
            self.results.set("curves_png", str(curves))
        if c.gif and source is not None:
            try:
                self._gif(source)
            except NoRenderingBackendError as error:
                picture_skipped(f"transfer: {self.dir / 'transfer.gif'}", error)
        return self.results.data

    def _method(self, name: str, fingerprint: dict, compute: Callable[[], dict[str, Any]]) -> dict:
        """The stored result of ``name`` if its fingerprint matches, else ``compute()`` timed and stored."""
        done = self.results.done(name, fingerprint)
        if done is not None:
            self.skipped.append(name)
            return done
        start = time.perf_counter()
        result = compute()
        result["wall_s"] = time.perf_counter() - start
        return self.results.record(name, fingerprint, result)

    def _trained(self, robot: str, episodes: int, *extra: str) -> dict:
        """The shared policy's summary as a method result (``extra``: more entries of the trained run)."""
        trained = self.policies.policy(robot, episodes)
        return {"policy": trained["path"], "trained_now": trained["trained_now"],
                "train_wall_s": trained["train_wall_s"], "train_episodes": trained["episodes"],
                "curve": trained["curve"], **{key: trained[key] for key in extra}, **trained["final"]}

    def _source(self) -> dict:
        c = self.config
        fp = self.policies.fingerprint(c.source, c.source_episodes)
        result = self._method("source", fp, lambda: self._trained(c.source, c.source_episodes))
        if not Path(result["policy"]).is_file():  # policy store deleted: retrain
            self.results.methods.pop("source")
            self.skipped.remove("source")
            result = self._method("source", fp, lambda: self._trained(c.source, c.source_episodes))
        return result

    def _hrl(self) -> dict:
        c = self.config
        return self._method("hrl", self.policies.fingerprint(c.target, c.hrl_episodes),
                            lambda: self._trained(c.target, c.hrl_episodes, "episode_returns", "episode_successes"))

    def _baseline(self, name: str) -> dict:
        return self._method(name, self.baselines.fingerprint(name), lambda: self.baselines.method_result(name))

    def _source_policy(self, source: dict):
        """The trained source policy, loaded once per cell (zero-shot, open loop and fine-tune all read it)
        without running code from its file (:func:`agents.hrl.load_policy`)."""
        if self._source_model is None or self._source_model[0] != source["policy"]:
            c = self.config
            env = task_skill_env(c.source, c.task, str(self.inputs.models[c.source]))
            model = hrl.load_policy(source["policy"], env.observation_space, env.action_space,
                                    self.policies.hrl_base, device="cpu")
            env.close()
            self._source_model = (source["policy"], model)
        return self._source_model[1]

    def _translated_fingerprint(self, source: dict, **extra) -> dict:
        return {"source": source["fingerprint"], "translator": self.inputs.translator_hash,
                "target_skill_model": self.inputs.model_hashes[self.config.target],
                "eval_seeds": self.config.eval_seeds, **extra}

    def _translated_env(self, source_policy):
        c = self.config
        return translated_task_env(c.target, c.task, self.inputs.translator, str(self.inputs.models[c.target]),
                                   source_action_space=source_policy.action_space)

    def _zero_shot(self, source: dict) -> dict:
        def compute():
            model = self._source_policy(source)
            return hrl.evaluate(self._translated_env(model), hrl.policy_actor(model), self.config.eval_seeds)

        return self._method("zero_shot", self._translated_fingerprint(source), compute)

    def _open_loop(self, source: dict) -> dict:
        def compute():
            model = self._source_policy(source)
            return hrl.evaluate(self._translated_env(model), open_loop_actor(source["skills"]), self.config.eval_seeds)

        return self._method("zero_shot_open_loop", self._translated_fingerprint(source), compute)

    def _finetune(self, source: dict) -> dict:
        c = self.config
        run_dir = self.dir / "finetune"
        config = replace(self.policies.hrl_config(c.finetune_episodes, run_dir),
                         value_warmup_episodes=c.finetune_value_warmup_episodes)
        points = c.curve_points(c.finetune_episodes, c.finetune_curve_every)
        fp = self._translated_fingerprint(source, config=config.learning_key(), curve=points, curve_seeds=c.curve_seeds)

        def compute():
            model = self._source_policy(source)
            env, eval_env = self._translated_env(model), self._translated_env(model)
            run = hrl.train_hrl(env, config, init=source["policy"], run_dir=run_dir,
                                identity={"translated": self._translated_fingerprint(source)},
                                eval_env=eval_env, eval_seeds=c.curve_seeds, evaluate_at=points,
                                run_name=f"{c.task}-{c.pair.replace('->', '-to-')}__finetune__{c.seed}")
            hrl.save_policy(run.model, run_dir / "policy.zip")
            final = hrl.evaluate(eval_env, hrl.policy_actor(run.model), c.eval_seeds)
            return {"policy": str(run_dir / "policy.zip"), "train_wall_s": run.wall_s, "train_episodes": run.episodes,
                    "resumed_from": run.resumed_from, "curve": run.curve, "episode_returns": run.episode_returns,
                    "episode_successes": run.episode_successes, **final}

        return self._method("finetune", fp, compute)

    def _gif(self, source: dict) -> Path:
        c = self.config
        path = write_transfer_gif(source["policy"], c.source, c.target, c.task, self.inputs.translator,
                                  self.dir / "transfer.gif", seed=c.eval_seeds[0],
                                  skill_models={r: str(p) for r, p in self.inputs.models.items()})
        self.results.set("gif", str(path))
        return path


def episodes_to_reach_hrl_final(methods: dict[str, dict], config: CellConfig) -> dict | None:
    """Target episodes until HRL's and Fine-tune's curves first reach the HRL baseline's final return (None
    without the HRL baseline). The threshold is the HRL curve's own last point, evaluated on the curve seeds
    like every point it is compared with (the same as the final return when the curve uses every seed)."""
    if "hrl" not in methods:
        return None
    last = [p for p in methods["hrl"].get("curve", []) if p["episodes"] == config.hrl_episodes]
    threshold = last[0]["mean_return"] if last else methods["hrl"]["mean_return"]
    reach = {"threshold_hrl_final_return": threshold, "hrl_budget": config.hrl_episodes,
             "finetune_budget": config.finetune_episodes}
    for name in ("hrl", "finetune"):
        if name in methods:
            reach[name] = hrl.episodes_to_reach(methods[name]["curve"], threshold)
    return reach


def run_cell(config: CellConfig, command: str = "", machine: dict | None = None) -> dict:
    """Runs (or resumes) one cell and returns its ``results.json`` content."""
    return Cell(config, command, machine).run()
