"""Environment step-rate benchmark: our low-level envs against robosuite, FetchPush and bare ``mj_step``.

Everything is measured in **one process run**, interleaved round by round, so that the ratios compare
numbers taken under the same machine load:

* ``ours``       each selected ``SkillEnvs/<Task>-<Robot>-v0`` via ``gym.make``;
* ``bare``       ``mujoco.mj_step(model, data, nstep=skill_envs.scene.N_SUBSTEPS)`` on the compiled model
                 of those envs (one per distinct model), the arm driven by random servo targets as the env
                 drives it: the ceiling;
* ``robosuite``  robosuite's own ``Lift`` with ``Sawyer`` and ``TwoArmLift`` with ``Baxter`` (robosuite's
                 Baxter is a two-arm robot and only runs in its bimanual envs), JOINT_POSITION arm
                 controllers, 20 Hz control, no renderers, no camera observations;
* ``fetch``      Gymnasium-Robotics' ``FetchPush-v4``;
* ``single`` / ``async``  one env against ``gym.make_vec(..., num_envs=2, vectorization_mode="async")``,
                 counted in total env-steps per second;
* ``native`` / ``sync``  the native vector env (``vectorization_mode="vector_entry_point"``,
                 :mod:`skill_envs.envs.vector`) and ``SyncVectorEnv`` at N = 2, 8, 32 (``--native-envs``), same
                 env, against the same one env;
* ``skill_native`` / ``skill_seq``  skill-steps/s of the native vector skill env at N = 8 against a
                 ``SyncVectorEnv`` of 8 skill envs (stepped one after another), ``steps // 14`` skill-steps.

Actions are uniform random from a seeded action space (or a seeded ``numpy`` generator for robosuite),
drawn before the timer starts.
Envs are reset whenever they terminate or truncate; that reset time is inside the timed window, amortised
over the episode (50-150 steps for ours, 50 for FetchPush, 1000 for robosuite's default horizon).
Every measurement runs ``warmup`` untimed steps first. Each round measures every case once; a case's rate
is the median over rounds and a ratio is the median over rounds of the ratio of the two rates measured in
that round.

Modules: :mod:`.config` (:class:`SpeedConfig`, targets), :mod:`.steppers` (what is stepped), :mod:`.measurement`
(cases, rounds, ratios, :func:`run_benchmark`), :mod:`.report` (console table, leaderboard section),
:mod:`.command` (``skill-bench speed``; run ``skill-bench speed --help``).
"""

from __future__ import annotations

from benchmarks.speed.env_speed.command import add_arguments, config_from_args, run_and_report, run_from_args
from benchmarks.speed.env_speed.config import (
    DEFAULT_ASYNC_ENV,
    DEFAULT_NATIVE_NUM_ENVS,
    DEFAULT_SKILL_NATIVE_ENV,
    FETCH_ID,
    QUICK_SIZES,
    ROBOSUITE_REFS,
    SCHEMA_VERSION,
    SECTION,
    SKILL_STEP_LOW_LEVEL_STEPS,
    TARGET_TEXT,
    TARGETS,
    ConfigError,
    SpeedConfig,
)
from benchmarks.speed.env_speed.measurement import (
    Case,
    build_cases,
    compute_ratios,
    measure,
    run_benchmark,
    run_rounds,
    summarize,
)
from benchmarks.speed.env_speed.report import (
    NATIVE_NOTES,
    NOTES,
    render_markdown,
    render_table,
    write_leaderboard_from_json,
)
from benchmarks.speed.env_speed.steppers import (
    BareStepper,
    GymStepper,
    RobosuiteStepper,
    Stepper,
    VectorStepper,
    joint_position_controller_config,
    make_robosuite_env,
    robosuite_model_of,
    robot_of,
)

__all__ = [
    "DEFAULT_ASYNC_ENV", "DEFAULT_NATIVE_NUM_ENVS", "DEFAULT_SKILL_NATIVE_ENV", "FETCH_ID", "NATIVE_NOTES", "NOTES",
    "QUICK_SIZES", "ROBOSUITE_REFS", "SCHEMA_VERSION", "SECTION", "SKILL_STEP_LOW_LEVEL_STEPS", "TARGETS",
    "TARGET_TEXT", "BareStepper", "Case", "ConfigError", "GymStepper", "RobosuiteStepper", "SpeedConfig", "Stepper",
    "VectorStepper", "add_arguments", "build_cases", "compute_ratios", "config_from_args",
    "joint_position_controller_config", "make_robosuite_env", "measure", "render_markdown", "render_table",
    "robosuite_model_of", "robot_of", "run_and_report", "run_benchmark", "run_from_args", "run_rounds", "summarize",
    "write_leaderboard_from_json"
]
