"""Learnability: how fast do off-the-shelf agents learn the tasks in skill space? (``skill-bench learnability``)

One **cell** is (env, agent, training seed). Agents:

* ``sac_her`` -- stable-baselines3 SAC + HER (``n_sampled_goal=4``, ``"future"``, ``copy_info_dict=True``: a
  skill step's reward sums its 14 low-level rewards, so relabelling needs the step's info) on the skill env
  ``SkillEnvs/<Task>-<Robot>-Skill-v0``, observing the **full** ``Dict`` observation (task part +
  proprioception + goals);
* ``sac_her_task`` (opt-in) -- the same on the **task** part of the observation only (the ``Dict`` kept, its
  ``observation`` cut to the robot-agnostic prefix), to measure what proprioception adds;
* ``ppo`` -- the harness's high-level PPO (:mod:`agents.hrl`) on
  :class:`~skill_envs.wrappers_task.TaskObservationWrapper` of the skill env (**task** part + desired goal,
  flat), as the transfer harness trains it;
* ``sac_her_joint`` -- SAC + HER as ``sac_her`` on the low-level env ``SkillEnvs/<Task>-<Robot>-v0`` (8-D joint
  actions, **full** observation), for as many **low-level steps** as the skill-space runs use: ``episodes`` x
  the task's episode length (Reach 50, Push 120, Slide 200), i.e. the same number of episodes;
* the demo agents (opt-in; :data:`.config.DEMO_AGENTS`) start from the scripted expert's episodes, which are listed apart
  from the training budget: ``sac_her_demo`` (SAC + HER with a KL to a clone of the expert's skills), ``bc_demo``
  (that clone alone), ``bc_mixture`` (a Gaussian-mixture clone of the expert's skills, :mod:`agents.skill_clone`)
  and ``bc_mixture_joint`` (the same mixture clone of the expert's *joint* actions on the same expert episodes,
  acting on the low-level env: the joint-space twin of ``bc_mixture``, as ``sac_her_joint`` is of ``sac_her``);
  ``bc_mixture_sil`` / ``bc_mixture_joint_sil`` fit those clones, then train them for the cell's ``episodes`` by
  success-filtered self-imitation in their own env (:func:`agents.success_finetune.self_improve`; ``--sil-rounds``,
  ``--sil-validation-episodes`` (0: keep the last round), ``--sil-steps``, ``--sil-noise`` (explore around the
  deterministic action instead of drawing from the mixture), ``--sil-relabel`` (imitate the skills executed from
  every low-level step), ``--sil-accumulate`` (each round imitates every round's successes so far)): RL whose
  only signal is each episode's final-step success, in skill space and in joint space at equal low-level steps.

Every agent trains ``episodes`` episodes (default 500, the HRL budget) per training seed, and is scored by
:func:`agents.hrl.evaluate` (the harness's one evaluation) with deterministic actions on ``eval_episodes``
fixed evaluation seeds ``1_000_000 + i``: final-step ``info["is_success"]`` and the episode return. A learning
curve evaluates every ``curve_every`` episodes on the first ``curve_episodes`` of those seeds (the last point
is the final evaluation's first ``curve_episodes`` episodes: the same policy on the same seeds).

Files (``--out``, default ``runs/learnability``)::

    cells/<Task>-<Robot>/<agent>/seed<k>-<key hash>.json   one finished cell: key, results, curve, timings,
                                                           low-level steps, machine, command
    work/<Task>-<Robot>/ppo/seed<k>-<key hash>/            PPO checkpoint + progress (resumes mid-training)
    curves.png                                             success vs low-level steps, one panel per env

A cell's key holds the env, agent, seed, budgets, evaluation seeds, agent settings, ``skill_action`` and the
skill model file's sha256 (none for the joint-space agents, which use no skill model; the path is recorded beside
the key); a rerun skips every cell whose file holds the same key. A cell loads its skill model once and refuses
to run when the file's content is no longer the one its key names. The leaderboard's ``learnability`` section
(and ``curves.png``) is built only from the cell files under ``--out`` whose key matches the current settings, of
any env, agent or seed.

The package, by job: :mod:`.config` (the agents, targets and :class:`LearnabilityConfig`), :mod:`.cells` (keys,
environments, training and the cell files), :mod:`.report` (the section and the curves), :mod:`.command` (the
options and the run of ``skill-bench learnability``).
"""

from __future__ import annotations

from benchmarks.experiments.learnability.cells import (
                                                       agent_settings,
                                                       cell_key,
                                                       cell_path,
                                                       episode_length,
                                                       key_hash,
                                                       load_cell,
                                                       load_cell_model,
                                                       make_env,
                                                       matching_cells,
                                                       run,
                                                       run_cell,
                                                       train_ppo,
                                                       train_sac,
)
from benchmarks.experiments.learnability.command import add_arguments, config_from_args, run_from_args
from benchmarks.experiments.learnability.config import (
                                                       AGENT_LABEL,
                                                       AGENTS,
                                                       AHEAD_PAIRS,
                                                       AHEAD_TASKS,
                                                       DEFAULT_AGENTS,
                                                       EVAL_SEED_BASE,
                                                       JOINT_AGENTS,
                                                       KEY_VERSION,
                                                       OBSERVATION,
                                                       SECTION,
                                                       SIL_AGENTS,
                                                       SKILL_ACTIONS,
                                                       SKILL_AGENTS,
                                                       TARGETS,
                                                       LearnabilityConfig,
                                                       check_config,
                                                       parse_env,
)
from benchmarks.experiments.learnability.report import (
                                                       aggregate,
                                                       learnability_section,
                                                       plot_curves,
                                                       target_checks,
                                                       write_report,
)
from benchmarks.harness.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, bootstrap_interval

__all__ = [
    "AGENTS",
    "AGENT_LABEL",
    "AHEAD_PAIRS",
    "AHEAD_TASKS",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "DEFAULT_AGENTS",
    "EVAL_SEED_BASE",
    "JOINT_AGENTS",
    "KEY_VERSION",
    "OBSERVATION",
    "SECTION",
    "SIL_AGENTS",
    "SKILL_ACTIONS",
    "SKILL_AGENTS",
    "TARGETS",
    "LearnabilityConfig",
    "add_arguments",
    "agent_settings",
    "aggregate",
    "bootstrap_interval",
    "cell_key",
    "cell_path",
    "check_config",
    "config_from_args",
    "episode_length",
    "key_hash",
    "learnability_section",
    "load_cell",
    "load_cell_model",
    "make_env",
    "matching_cells",
    "parse_env",
    "plot_curves",
    "run",
    "run_cell",
    "run_from_args",
    "target_checks",
    "train_ppo",
    "train_sac",
    "write_report",
]
