"""The SAC + HER baselines on a cell's target robot (opt-in methods ``sac_her`` and ``sac_her_joint``), trained
and evaluated by the learnability benchmark's own code (:func:`benchmarks.experiments.learnability.cells.train_sac`,
with the strongest measured agent settings, :data:`STRONGEST_SAC`):

* ``sac_her`` -- SB3 SAC + ``HerReplayBuffer`` in the target's skill space (the registered ``-Skill-v0`` env with
  the cell's skill model; it observes the task part and the robot's proprioception), ``hrl_episodes`` episodes;
* ``sac_her_joint`` -- the same agent on the target's low-level (joint-space) env for as many low-level steps as
  the HRL baseline's ``hrl_episodes`` episodes (every episode runs to the task's time limit).

Both are scored on the cell's fixed evaluation seeds (:data:`~benchmarks.experiments.transfer.config.EVAL_SEED_BASE`
on; final-step ``is_success``, :func:`agents.hrl.evaluate`), like every other method. They depend on neither the
source robot nor the translator, so cells share them: each is stored once under
``<out_dir>/baselines/<Robot>/<Task>/<agent>/ep<N>-seed<k>/result.json`` (trained under a file lock, read back by
every cell whose key matches). No policy file is kept (``train_sac`` returns results, not the model)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.experiments.learnability import cells as learnability  # called as learnability.train_sac (patchable)
from benchmarks.experiments.learnability.config import AGENT_LABEL, OBSERVATION, LearnabilityConfig, check_config
from benchmarks.experiments.transfer.config import BASELINES, CellConfig
from benchmarks.experiments.transfer.inputs import CellInputs
from benchmarks.harness.locks import computed_once
from skill_envs.common import atomic_write_json
from skill_envs.registration import skill_id


@dataclass
class _OnCellSeeds(LearnabilityConfig):
    """A learnability config evaluated on a Table 2 cell's evaluation seeds instead of the learnability ones."""

    cell_eval_seeds: tuple[int, ...] = ()
    """The cell's evaluation seeds (``CellConfig.eval_seeds``)."""

    def eval_seeds(self) -> list[int]:
        return list(self.cell_eval_seeds)


STRONGEST_SAC = {"sac_her": {"skill_action": "whitened", "sac_learning_starts": None, "sac_gradient_steps": 14},
                 "sac_her_joint": {"sac_learning_starts": None, "sac_gradient_steps": 1}}
"""The strongest SAC + HER settings the learnability benchmark measured, per baseline (Reach-Sawyer, 500 episodes,
100 evaluation seeds). Skill space: whitened actions with 14 gradient steps per skill step reached 37% / 51%
success (seeds 0 / 1), against 4-10% with SB3's defaults on raw actions, 41% with 28 gradient steps, 24% in the
state prior's coordinates (seed 0) and 23% on task-only observations (issue 16 notes). Joint space: SB3's
defaults (one gradient step per low-level step), 70%."""


def learnability_settings() -> dict[str, Any]:
    """The agent settings of the baselines that are not a budget, an evaluation or a file (:data:`STRONGEST_SAC`):
    part of the transfer stage's cache key when it runs a baseline."""
    return json.loads(json.dumps(STRONGEST_SAC))


class BaselineStore:
    """Train-or-load of the SAC + HER baselines of the cell's target robot, task, seed and budgets."""

    def __init__(self, config: CellConfig, inputs: CellInputs):
        self.config = config
        self.inputs = inputs
        self.root = Path(config.out_dir) / "baselines"
        """Where the baselines of every cell under ``out_dir`` are stored."""

    def learnability_config(self, agent: str) -> LearnabilityConfig:
        """The learnability config of baseline ``agent``: the HRL budget, the cell's seeds and skill model, and the
        agent's :data:`STRONGEST_SAC` settings (raw actions for a skill model without a skill prior to whiten with;
        the cell key, stored with the result, records which)."""
        c = self.config
        return _OnCellSeeds(envs=(skill_id(c.task, c.target),), agents=BASELINES, episodes=c.hrl_episodes,
                            seeds=(c.seed,), eval_episodes=c.eval_episodes, curve_every=c.hrl_curve_every,
                            curve_episodes=len(c.curve_seeds), skill_models={c.target: str(self.inputs.models[c.target])},
                            out=str(self.root), cell_eval_seeds=tuple(c.eval_seeds), **self._settings(agent))

    def _settings(self, agent: str) -> dict[str, Any]:
        settings = dict(STRONGEST_SAC[agent])
        if settings.get("skill_action") == "whitened" and not self.inputs.target_has_prior:
            settings["skill_action"] = "raw"
        return settings

    def fingerprint(self, agent: str) -> dict:
        """What a stored baseline depends on: the learnability cell key (env, budget, settings, skill model's
        hash, curve) with the cell's evaluation seeds."""
        c = self.config
        key = learnability.cell_key(self.learnability_config(agent), c.task, c.target, agent, c.seed)
        return {**key, "eval_seeds": c.eval_seeds}

    def path(self, agent: str) -> Path:
        c = self.config
        return self.root / c.target / c.task / agent / f"ep{c.hrl_episodes}-seed{c.seed}" / "result.json"

    def baseline(self, agent: str) -> dict:
        """The trained (or stored) baseline ``agent``, with ``trained_now``: shared between cells (under a file
        lock, so cells run in parallel train it once)."""
        if agent not in BASELINES:
            raise ValueError(f"unknown baseline {agent!r}; expected one of {list(BASELINES)}")
        key = json.loads(json.dumps(self.fingerprint(agent)))
        done = self.path(agent)

        def read() -> dict | None:
            if done.is_file():
                saved = json.loads(done.read_text())
                if saved.get("key") == key:
                    return {**saved, "trained_now": False}
            return None

        def train() -> dict:
            config = self.learnability_config(agent)
            check_config(config)
            start = time.perf_counter()
            trained = learnability.train_sac(config, self.config.task, self.config.target, agent, self.config.seed,
                                             key)
            saved = {"key": key, **trained, "wall_s_this_run": time.perf_counter() - start}
            atomic_write_json(done, saved)
            return {**saved, "trained_now": True}

        # parallel cells sharing this baseline: one trains, the rest wait and read it back
        return computed_once(done.parent, ".lock", read, train)[0]

    def method_result(self, agent: str) -> dict:
        """The baseline as a cell's method result: its final evaluation (the cell's seeds), its training budget
        (episodes, low-level steps, agent steps), curve and training episodes."""
        trained = self.baseline(agent)
        final = trained["final"]
        return {"agent": AGENT_LABEL[agent], "env": trained["key"]["env"], "observation": OBSERVATION[agent],
                "settings": trained["key"]["settings"], "baseline_file": str(self.path(agent)),
                "trained_now": trained["trained_now"], "train_wall_s": trained["wall_s"]["train_incl_curve"],
                "train_episodes": trained["train_episodes"], "low_level_steps": trained["low_level_steps"],
                "agent_steps": trained["agent_steps"], "curve": trained["curve"],
                "episode_returns": trained["training_returns"], "episode_successes": trained["training_successes"],
                **final}
