"""Pictures of a skill translator: the skill-space correspondence it makes, and skills it translates, run.

``skill-bench translation-figures [--pairs BaxterRight-Sawyer] [--translator density]`` writes, per robot pair
S -> T (default the paper's three), into ``--out`` (default ``docs/figures/translation``):

* ``<S>-<T>_correspondence.png`` -- a 2-D PCA (numpy SVD) fitted on T's skills: T's skills (dots) and the
  translated S skills ``T(z)`` (crosses), each coloured by its own true label, and thin lines from a seeded
  sample of translated skills to their nearest T skill in the full skill space (``torch.cdist``): the
  correspondence that the label-accuracy metric scores (grey: same true label, red: a different one). The
  title gives :func:`benchmarks.experiments.translation_metrics.label_accuracy` over all skills; the points
  drawn are a seeded subsample.
* ``<S>-<T>_strip.png`` (unless ``--no-strip``) -- a few S skills (seeded, distinct true labels where
  possible), each as two rows of frames: the skill ``z`` run by S's frozen low-level policy from the state
  where it starts in its demo (the demo replayed exactly up to there), and ``T(z)`` run by T's policy. Each
  skill runs for its model's ``skill_length`` steps, as the skill envs of transfer execute skills. T starts
  from a comparable state: a demo of the same task from T's corpus replayed to the start of a skill with
  the same true label (a seeded pick; labels choose the picture only, the translator never sees them), or,
  if T's corpus has none, a reset of the same env with the S demo's seed. Frames are rendered offscreen
  (the backend :func:`skill_envs.rendering.select_gl_backend` picks: MUJOCO_GL, else EGL, OSMesa or GLFW)
  from the ``--camera`` (default ``agentview``); with no working backend the strip is skipped with a message
  and the rest is written.
* ``figures.json`` -- per pair the files, the translator's label (and, for a translator file, the method and
  seed its metadata names: the shipped "density" file may be a variant), the label accuracy with its
  per-label breakdown (:func:`benchmarks.experiments.translation_metrics.label_breakdown`) and its split into
  skills of tasks both corpora have and of the source's own tasks (the corpora's task mixes differ), the models
  (path, SHA-256), corpora and the command that made them (entries of other pairs already there are kept).

Every file is written atomically (:func:`skill_envs.common.atomic_path`: a temporary file in the same folder,
then ``os.replace``). Labels (true skill classes) are used for colours, the accuracy and picking skills only.

Modules: :mod:`~benchmarks.reports.translation_figures.correspondence` (the PCA plot and the figure writer),
:mod:`~benchmarks.reports.translation_figures.strip` (the skill strip) and
:mod:`~benchmarks.reports.translation_figures.command` (the command, ``figures.json``, the section).
"""

from __future__ import annotations

from benchmarks.reports.translation_figures.command import (
    COMMAND,
    SECTION,
    add_arguments,
    corpus_paths,
    pair_figures,
    run_from_args,
    section_body,
    shown_path,
    skill_tasks,
    task_split,
    translator_file,
    translator_provenance,
)
from benchmarks.reports.translation_figures.correspondence import (
    correspondence_plot,
    label_colour,
    nearest_index,
    pca_basis,
    save_figure,
)
from benchmarks.reports.translation_figures.strip import (
    CAMERAS,
    FRAME_SIZE,
    STRIP_DPI,
    SkillStart,
    demo_actions,
    matching_target_skill,
    pick_source_skills,
    run_skill_from,
    skill_start,
    translation_strip,
)

__all__ = [
                                                            "CAMERAS",
                                                            "COMMAND",
                                                            "FRAME_SIZE",
                                                            "SECTION",
                                                            "STRIP_DPI",
                                                            "SkillStart",
                                                            "add_arguments",
                                                            "corpus_paths",
                                                            "correspondence_plot",
                                                            "demo_actions",
                                                            "label_colour",
                                                            "matching_target_skill",
                                                            "nearest_index",
                                                            "pair_figures",
                                                            "pca_basis",
                                                            "pick_source_skills",
                                                            "run_from_args",
                                                            "run_skill_from",
                                                            "save_figure",
                                                            "section_body",
                                                            "shown_path",
                                                            "skill_start",
                                                            "skill_tasks",
                                                            "task_split",
                                                            "translation_strip",
                                                            "translator_file",
                                                            "translator_provenance",
]
