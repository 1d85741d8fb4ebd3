"""Task-strategy transfer (the paper's Table 2): one cell = (domain pair, task, seed) per run.

``skill-bench transfer --pair BaxterRight->Sawyer --task Push --seed 0 [--translator density]`` runs, for the
source robot S, target robot T and task:

* **Source** -- a high-level PPO policy (:mod:`agents.hrl`) trained on S for ``--source-episodes`` episodes,
  evaluated on S (the task strategy; its skill sequences are recorded);
* **HRL** -- the same training on T from scratch for ``--hrl-episodes`` episodes (the baseline);
* **Zero-shot** -- the Source policy acting on T through the translator (closed loop, observing T's
  robot-agnostic task observation) and **open loop** (S's recorded skill sequences replayed through the
  translator on the same evaluation seeds);
* **Fine-tune** -- PPO from the Source policy's weights on T through the translator, ``--finetune-episodes``;
* opt-in baselines on T (``--methods ... sac_her sac_her_joint``): the learnability benchmark's SB3 **SAC + HER**
  in T's skill space for ``--hrl-episodes`` episodes, and in T's joint space for the same low-level steps
  (:mod:`~.baselines`; shared by the cells of every pair with target T, like the policies).

Every method is scored by :func:`agents.hrl.evaluate` on the same ``--eval-episodes`` fixed seeds
(``10_000 + i``; the deterministic mean action of the policy). Learning curves of HRL and Fine-tune (the
same evaluation at fixed episode counts) give the number of target episodes each needs to reach the HRL
baseline's final return.

Files (``--out-dir``, default ``runs/transfer``)::

    policies/<Robot>/<Task>/ep<N>-seed<k>/   a trained policy (policy.zip, result.json, checkpoint, tb/);
                                            shared: Source of one cell can be HRL of another
    baselines/<Robot>/<Task>/<agent>/ep<N>-seed<k>/result.json   a SAC + HER baseline (shared)
    cells/<S>-to-<T>/<Task>/<translator>/seed<k>/
        results.json    raw per-episode results of every method, curves, timings, provenance
        finetune/       the fine-tuning run (checkpoint, progress, policy.zip, tb/)
        curves.png      HRL vs Fine-tune learning curves
        transfer.gif    (--gif) Source on S beside Zero-shot on T

Reruns skip every method whose stored fingerprint (skill models, translator, budgets, PPO settings,
evaluation seeds) matches, and resume unfinished training from its last checkpoint. ``--leaderboard``
rebuilds the ``table2_returns`` section from every ``results.json`` under ``--out-dir``; ``--table-only`` does only that.

Modules: :mod:`~.config` (CellConfig, its budgets, the constants), :mod:`~.inputs` (skill models, translator
resolution and fingerprints), :mod:`~.policy_store` (the shared HRL policies), :mod:`~.baselines` (the shared
SAC + HER baselines), :mod:`~.results`
(``results.json``), :mod:`~.cell` (the methods), :mod:`~.figures` (learning curves), :mod:`~.report` (the
``table2_returns`` section), :mod:`~.stage` (the suite stage) and :mod:`~.command` (``skill-bench transfer``).
"""

from benchmarks.experiments.transfer.baselines import BaselineStore
from benchmarks.experiments.transfer.cell import Cell, run_cell
from benchmarks.experiments.transfer.command import add_arguments, config_from_args, run_from_args
from benchmarks.experiments.transfer.config import (
    ALL_METHODS,
    BASELINES,
    BUILTIN_UNTRAINED,
    EVAL_SEED_BASE,
    METHODS,
    PAIRS,
    CellConfig,
    CellSpec,
    TransferBudgets,
    parse_pair,
)
from benchmarks.experiments.transfer.inputs import (
    CellInputs,
    resolve_translator,
    skill_model_path,
    translator_fingerprint,
)
from benchmarks.experiments.transfer.policy_store import PolicyStore
from benchmarks.experiments.transfer.report import TABLE2_TITLE, copy_figures, load_cells, table2_section, write_table2
from benchmarks.experiments.transfer.results import CellResults
from benchmarks.experiments.transfer.stage import TransferStage
from benchmarks.paper import PAPER_TABLE2

__all__ = [
    "ALL_METHODS", "BASELINES", "BUILTIN_UNTRAINED", "EVAL_SEED_BASE", "METHODS", "PAIRS", "PAPER_TABLE2",
    "TABLE2_TITLE", "BaselineStore", "Cell", "CellConfig",
    "CellInputs", "CellResults", "CellSpec", "PolicyStore", "TransferBudgets", "TransferStage", "add_arguments",
    "config_from_args", "copy_figures", "load_cells", "parse_pair", "resolve_translator", "run_cell",
    "run_from_args", "skill_model_path", "table2_section", "translator_fingerprint", "write_table2",
]
