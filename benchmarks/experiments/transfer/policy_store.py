"""The HRL policies cells share, under ``<out_dir>/policies/<Robot>/<Task>/ep<N>-seed<k>/``: the Source of one
cell is the HRL baseline of another, so each is trained once (under a file lock, so cells run in parallel
wait for the one training it) and read back by every cell whose key matches."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

from agents import hrl  # called as hrl.train_hrl, so a test can count the training runs by patching it
from agents.transfer import task_skill_env
from benchmarks.experiments.transfer.config import CellConfig
from benchmarks.experiments.transfer.inputs import CellInputs
from benchmarks.harness.locks import computed_once
from skill_envs.common import atomic_write_json


class PolicyStore:
    """Train-or-load of the HRL policy of a robot on the cell's task, seed and budgets."""

    def __init__(self, config: CellConfig, inputs: CellInputs):
        self.config = config
        self.inputs = inputs
        self.root = Path(config.out_dir) / "policies"
        """Where the policies of every cell under ``out_dir`` are stored."""
        self.hrl_base = hrl.HRLConfig(seed=config.seed, episodes_per_update=config.episodes_per_update)
        """The PPO settings of every policy of the cell (budgets and logs set per run)."""

    def hrl_config(self, episodes: int, tb_root: Path) -> hrl.HRLConfig:
        """:attr:`hrl_base` for a run of ``episodes``, logging TensorBoard under ``tb_root/tb``."""
        return replace(self.hrl_base, episodes=episodes, tensorboard_log=str(tb_root / "tb"))

    def fingerprint(self, robot: str, episodes: int) -> dict:
        """What the stored Source / HRL result of a cell depends on."""
        c = self.config
        return {"robot": robot, "skill_model": self.inputs.model_hashes[robot], "episodes": episodes,
                "config": self.hrl_config(episodes, Path(".")).learning_key(), "eval_seeds": c.eval_seeds,
                "curve": c.curve_points(episodes, c.hrl_curve_every), "curve_seeds": c.curve_seeds}

    def policy(self, robot: str, episodes: int) -> dict:
        """Trains (or loads) the HRL policy of ``robot`` on the task: shared between cells (under a file lock,
        so cells run in parallel train it once)."""
        c = self.config
        store = self.root / robot / c.task / f"ep{episodes}-seed{c.seed}"
        points = c.curve_points(episodes, c.hrl_curve_every)
        config = self.hrl_config(episodes, store)
        key = json.loads(json.dumps({
            "robot": robot, "task": c.task, "skill_model": self.inputs.model_hashes[robot],
            "config": config.learning_key(), "eval_seeds": c.eval_seeds, "curve": points,
            "curve_seeds": c.curve_seeds}))
        done_file = store / "result.json"

        def read() -> dict | None:
            if done_file.is_file() and (store / "policy.zip").is_file():
                saved = json.loads(done_file.read_text())
                if saved.get("key") == key:
                    return {**saved, "path": str(store / "policy.zip"), "trained_now": False}
            return None

        # parallel cells sharing this policy: one trains, the rest wait and read it back
        return computed_once(store, ".lock", read, lambda: self._train(robot, store, key, config, points))[0]

    def _train(self, robot: str, store: Path, key: dict, config: hrl.HRLConfig, points: list[int]) -> dict:
        """Trains the policy of :meth:`policy` (its lock held) and stores it under ``store``."""
        c = self.config
        done_file = store / "result.json"
        model_path = str(self.inputs.models[robot])
        env, eval_env = task_skill_env(robot, c.task, model_path), task_skill_env(robot, c.task, model_path)
        start = time.perf_counter()
        run = hrl.train_hrl(env, config, run_dir=store, identity={"skill_model": self.inputs.model_hashes[robot]},
                            eval_env=eval_env, eval_seeds=c.curve_seeds, evaluate_at=points,
                            run_name=f"{c.task}-{robot}__hrl__{c.seed}")
        hrl.save_policy(run.model, store / "policy.zip")
        final = hrl.evaluate(eval_env, hrl.policy_actor(run.model), c.eval_seeds)
        saved = {"key": key, "episodes": run.episodes, "final": final, "curve": run.curve,
                 "episode_returns": run.episode_returns, "episode_successes": run.episode_successes,
                 "train_wall_s": run.wall_s, "wall_s_this_run": time.perf_counter() - start,
                 "resumed_from": run.resumed_from, "skill_steps": int(run.model.num_timesteps)}
        atomic_write_json(done_file, saved)
        env.close()
        eval_env.close()
        return {**saved, "path": str(store / "policy.zip"), "trained_now": True}
