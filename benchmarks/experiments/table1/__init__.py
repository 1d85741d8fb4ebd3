"""The paper's Table 1 on our skill spaces: skill-tuple distribution matching across robot pairs.

``skill-bench evaluate --table 1`` encodes each robot's corpus with its frozen skill model
(:mod:`benchmarks.experiments.skill_spaces`, cached), then for every domain pair, method and seed trains a translator on
the *unlabelled* skill spaces and computes every Table 1 metric with the ground-truth labels
(:func:`benchmarks.experiments.translation_metrics.evaluate_translator`):

* methods: ``density`` (ours; ``--restarts`` runs chosen by the unsupervised objective; each restart's
  objective and label accuracy are recorded so the choice's effect is visible), ``domain-adversarial``,
  ``cyclegan``, ``state-imitation`` (simulated decoding + IK, :mod:`agents.translators.state_imitation`),
  ``identity`` and ``random`` references;
* ablations (appendix A.3): ``density-no-forward`` (without ``L_f``), ``density-no-backward`` (without
  ``L_b``), ``density-no-sequence`` (single-skill GMMs); the identity translator stands for the
  "unfrozen skill spaces" ablation. Ablations run ``--ablation-restarts`` restarts (default 1) and are
  compared with the density method's restart 0 of the same seed (same initialisation).

Raw results: one JSON per (pair, method, seed) under ``--out``/cells, written atomically; a cell whose JSON
exists with the same settings is skipped, so an interrupted run resumes. Every trained translator is saved
beside its cell; the best density translator of each pair (highest unsupervised objective over seeds) is
copied to ``--out``/translators/<Source>-<Target>.pt, and ``--ship`` copies those into the package
(``skill_envs/translators_data``), where ``make_translator("density", ...)`` finds them. The ``table1`` and
``table1_ablations`` sections of the leaderboard are built from the cell files, with the paper's numbers.

Modules, by job: :mod:`~benchmarks.experiments.table1.methods` (methods, variants, ablations,
:class:`Table1Settings`), :mod:`~benchmarks.experiments.table1.cells` (training and caching one cell),
:mod:`~benchmarks.experiments.table1.report` (the leaderboard sections and plot),
:mod:`~benchmarks.experiments.table1.ship` (the best and shipped translators),
:mod:`~benchmarks.experiments.table1.inputs` (paths, pairs, seeds and settings options shared by the commands),
:mod:`~benchmarks.experiments.table1.stage` (the suites' stage) and
:mod:`~benchmarks.experiments.table1.command` (``skill-bench evaluate``).
"""

from __future__ import annotations

from benchmarks.experiments.table1.cells import (
    cell_path,
    chosen_objective,
    density_config,
    jsonable,
    pair_name,
    read_cells,
    run_cell,
    train_method,
    translator_path,
)
from benchmarks.experiments.table1.command import add_arguments, run_from_args
from benchmarks.experiments.table1.inputs import (
    add_common_arguments,
    add_corpus_arguments,
    load_spaces,
    parse_pairs,
    parse_seeds,
    settings_from_args,
)
from benchmarks.experiments.table1.methods import (
    ABLATIONS,
    MAIN_METHODS,
    METHOD_NAMES,
    PAIRS,
    SHIPPED_TRANSLATOR_METHOD,
    VARIANTS,
    Table1Settings,
    is_density,
)
from benchmarks.experiments.table1.report import ablation_body, label_accuracy_plot, table1_body
from benchmarks.experiments.table1.ship import save_best_density, write_translator_card
from benchmarks.experiments.table1.stage import Table1Stage
from benchmarks.paper import PAPER_TABLE1

__all__ = [
                                                 "ABLATIONS",
                                                 "MAIN_METHODS",
                                                 "METHOD_NAMES",
                                                 "PAIRS",
                                                 "PAPER_TABLE1",
                                                 "SHIPPED_TRANSLATOR_METHOD",
                                                 "VARIANTS",
                                                 "Table1Settings",
                                                 "Table1Stage",
                                                 "ablation_body",
                                                 "add_arguments",
                                                 "add_common_arguments",
                                                 "add_corpus_arguments",
                                                 "cell_path",
                                                 "chosen_objective",
                                                 "density_config",
                                                 "is_density",
                                                 "jsonable",
                                                 "label_accuracy_plot",
                                                 "load_spaces",
                                                 "pair_name",
                                                 "parse_pairs",
                                                 "parse_seeds",
                                                 "read_cells",
                                                 
                                                 "run_cell",
                                                 "run_from_args",
                                                 "save_best_density",
                                                 "settings_from_args",
                                                 "table1_body",
                                                 "train_method",
                                                 "translator_path",
                                                 "write_translator_card",
]
