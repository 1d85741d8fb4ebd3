"""The benchmark suites, as data: ``smoke``, ``quick`` and ``paper``, each a list of stages
(``skill-bench run --suite NAME``, :mod:`benchmarks.commands.run`).

A suite is data: a :class:`~benchmarks.harness.runner.Suite` of stage specs, each a frozen dataclass whose fields
are its config (see :data:`SUITES`). Stages, in order, each a cached, resumable step of
:mod:`benchmarks.harness.runner` (re-running skips what is done; a killed run resumes):

=============  ==================================================================================
collect        demo corpora per robot (:mod:`benchmarks.commands.collect`), or corpora already on disk (quick)
train-skills   a TVI skill model per robot (:mod:`benchmarks.commands.train_skills`), or the shipped models
skill-quality  reconstruction / segmentation / purity per robot (:mod:`benchmarks.experiments.skill_quality`)
table1         distribution matching per (pair, method, seed) (:mod:`benchmarks.experiments.table1`)
transfer       Table 2 per (pair, task, seed) (:mod:`benchmarks.experiments.transfer`), with table1's translators
effect-        Table 2 by success: source strategies that solve the task, zero-shot through the effect translator
 transfer      and every baseline translator, fine-tuning (:mod:`benchmarks.experiments.effect_transfer_stage`)
speed          env step rates, skill-env overhead, translator speed (:mod:`benchmarks.speed.stage`)
=============  ==================================================================================

Each stage lives with its experiment (its config, run, cells and leaderboard sections together);
:data:`STAGES` maps the stage names to their classes, which write the sections of a finished run.
"""

from __future__ import annotations

from benchmarks.commands.collect import SHIPPED_CORPUS, CollectStage
from benchmarks.commands.train_skills import TrainSkillsStage
from benchmarks.experiments.effect_transfer_stage import EffectTransferStage
from benchmarks.experiments.skill_quality import SkillQualityStage
from benchmarks.experiments.table1 import SHIPPED_TRANSLATOR_METHOD, Table1Settings, Table1Stage
from benchmarks.experiments.transfer import TransferStage
from benchmarks.harness.runner import Stage, Suite
from benchmarks.speed.env_speed import SpeedConfig
from benchmarks.speed.skill_env_speed import SkillSpeedConfig
from benchmarks.speed.stage import SpeedStage
from benchmarks.speed.translator_speed import TranslatorSpeedConfig

STAGES: dict[str, type[Stage]] = {cls.name: cls for cls in (CollectStage, TrainSkillsStage, SkillQualityStage,
                                                            Table1Stage, TransferStage, EffectTransferStage,
                                                            SpeedStage)}
"""Stage name -> class, in suite order (the leaderboard asks each finished stage's class for its sections)."""


PAPER_TABLE2_TRANSLATORS = (f"table1:{SHIPPED_TRANSLATOR_METHOD}", "table1:domain-adversarial", "table1:cyclegan",
                            "table1:state-imitation", "identity", "random", "label-oracle")
"""Table 2's translators in the paper suite: ours (the shipped method), the learned baselines, the lower bounds
(identity, random) and the label-oracle diagnostic (an upper bound that reads the true labels)."""


def smoke_suite() -> Suite:
    """Every stage with tiny sizes, on its own tiny corpora and models (CI; 2.5 minutes on 2 cores, alone)."""
    robots = ("BaxterRight", "Sawyer")
    return Suite("smoke", "every stage with tiny sizes, its own corpora and models", (
        CollectStage(robots=robots, demos=6, chunk=3, workers=1),
        TrainSkillsStage(robots=robots, pretrain_iterations=30, joint_iterations=6, batch_size=4,
                         checkpoint_every=6, valid_every=15, log_every=5),
        SkillQualityStage(robots=robots, demos=1, strip=False),
        Table1Stage(pairs=(robots,), seeds=(0,), methods=("density", SHIPPED_TRANSLATOR_METHOD, "domain-adversarial",
                                                          "cyclegan", "identity", "random"),
                    ablations=True,
                    settings=Table1Settings(iterations=20, restarts=2, n_kernels=50, imitation_skills=2)),
        TransferStage(pairs=(robots,), tasks=("Reach",), seeds=(0,), source_episodes=2, hrl_episodes=4,
                      finetune_episodes=2, eval_episodes=2, episodes_per_update=2, hrl_curve_every=2,
                      finetune_curve_every=2, translators=(f"table1:{SHIPPED_TRANSLATOR_METHOD}", "identity")),
        EffectTransferStage(tasks=("Reach",), pairs=(("BaxterRight", "Sawyer"),), seeds=(0,), inverse_tasks=("same",),
                            eval_episodes=2, fit_steps=10, source_fit_steps=10, expert_episodes=2, window_episodes=1,
                            finetune_episodes=2, baseline_iterations=20, source_rounds=1, source_round_episodes=2,
                            source_validation_episodes=2, hrl_seeds=(0,), hrl_episodes=2,
                            source_layouts=(("BaxterRight->Sawyer", "both"),), sac_seeds=(0,), sac_joint_seeds=(0,),
                            label_oracle=True),
        SpeedStage(env=SpeedConfig(env_ids=("SkillEnvs/Reach-Sawyer-v0",), steps=100, warmup=10, repeats=1,
                                   robosuite=False, fetch=False, async_env_id=None)),
    ))


def quick_suite() -> Suite:
    """The README's main job: shipped skill models and corpora already on disk (or a small collection),
    Table 1 on the three pairs with one seed, Table 2's 9 cells with reduced budgets (one seed), the reduced
    env speed benchmark."""
    return Suite("quick", "shipped skill models, Table 1 on 3 pairs (1 seed), reduced Table 2, env speed", (
        CollectStage(demos=100, reuse=(SHIPPED_CORPUS, "data/{robot}.hdf5", "data/v0_{robot}.hdf5")),
        TrainSkillsStage(shipped=True),
        SkillQualityStage(demos=10),
        Table1Stage(seeds=(0,), methods=("density", "density-entropy", "density-backward", "domain-adversarial",
                                          "cyclegan", "identity", "random"),
                    ablations=False, settings=Table1Settings(iterations=2000, restarts=2, max_trajectories=600)),
        TransferStage(seeds=(0,), source_episodes=50, hrl_episodes=50, finetune_episodes=20,
                      eval_episodes=5, hrl_curve_every=10, finetune_curve_every=10),
        EffectTransferStage(tasks=("Reach",), seeds=(0,), inverse_tasks=("same",), eval_episodes=10, fit_steps=1000,
                            source_fit_steps=1000, expert_episodes=40, window_episodes=80, finetune_episodes=10,
                            baseline_iterations=500,
                            source_rounds=1, source_round_episodes=10, source_validation_episodes=10,
                            hrl_seeds=(0,), hrl_episodes=50),
        SpeedStage(env=SpeedConfig.quick(), skill=SkillSpeedConfig(rounds=3, skills=20)),
    ))


PAPER_SOURCE_LAYOUTS = (("BaxterLeft->Sawyer", "both"),)
"""The paper suite's ``--source-layouts``: BaxterLeft's source strategy for Sawyer is fitted on its own layouts and
Sawyer's placed on its table. Measured (100 evaluation seeds, 2-core AMD EPYC, against the own-layout cells of the
same fit seeds): Slide BaxterLeft->Sawyer zero-shot 34% -> 51% (fit seeds 0-2; retention 46% -> 71%), Push 71% ->
72% (seed 0). Not for BaxterRight->Sawyer: Slide zero-shot 40% -> 34% (seeds 0-2; retention 61% -> 54%), the
translation there keeping 57% of the source's success on Sawyer's layouts against BaxterLeft's 88%."""


def paper_suite() -> Suite:
    """The full protocol: 2,000 demos per robot, full TVI, all Table 1 methods + ablations and Table 2, 3 seeds."""
    return Suite("paper", "the paper's full protocol, 3 seeds", (
        CollectStage(demos=2000),
        TrainSkillsStage(),
        SkillQualityStage(demos=30),
        Table1Stage(),
        TransferStage(translators=PAPER_TABLE2_TRANSLATORS),
        EffectTransferStage(source_layouts=PAPER_SOURCE_LAYOUTS, sac_seeds=(0, 1, 2), sac_joint_seeds=(0,),
                            label_oracle=True),
        SpeedStage(skill=SkillSpeedConfig(), translator=TranslatorSpeedConfig(iterations=8000)),
    ))


SUITES = {"smoke": smoke_suite, "quick": quick_suite, "paper": paper_suite}
"""Suite name -> builder (a builder, so the defaults are read when the suite is made)."""


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; expected one of {list(SUITES)}")
    return SUITES[name]()


__all__ = ["PAPER_TABLE2_TRANSLATORS", "STAGES", "SUITES", "get_suite", "paper_suite", "quick_suite", "smoke_suite"]
