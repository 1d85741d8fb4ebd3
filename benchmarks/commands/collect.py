"""Collect a robot's demonstration corpus with the scripted expert (robomimic-layout HDF5).

    skill-bench collect --robot Sawyer --demos 2000 --out data/sawyer.hdf5

Demo ``i`` runs task ``tasks[i % len(tasks)]`` with env seed ``seed + i``, so the corpus depends only on
the config, not on the number of workers. A task is Reach / Push / Slide (the scripted expert in its own
env) or a directed skill program of :data:`skill_envs.directed.ROBOT_TASKS` (default: all of the robot's).
Each demo stores per state its skill label and skill-instance (segment) index. Demos are committed in
chunks with an atomic rename; an interrupted collection resumes after the last committed chunk when run
again with the same config. A commit copies the file, so chunks grow with the corpus (at least a quarter
of what is committed): the copying stays proportional to the corpus size instead of its square.

A run holds an exclusive lock on ``<out>.lock`` (``fcntl.flock``, removed when the run ends), so a second
run on the same ``--out`` fails at once instead of appending the same demos again. Holding it, a run first
removes the temporary files (``.<name>.tmp-<pid>``) that killed runs' commits left beside the corpus. A run never shrinks a
corpus: ``--demos`` below the demos already committed is refused.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import re
import sys
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import h5py
import numpy as np
import torch
from tqdm import tqdm

from benchmarks.harness import options
from benchmarks.harness.locks import exclusive_lock
from benchmarks.harness.options import add_config_arguments
from benchmarks.harness.paths import check_output_path
from benchmarks.harness.runner import Stage, StageContext
from skill_envs.common import atomic_write_json
from skill_envs.data import CorpusDemo, CorpusWriter, DatasetError, Trajectory, corpus_info, existing_demo_count
from skill_envs.demos import SKILL_LABELS, Demo, record_demo, record_program_demo
from skill_envs.directed import DIRECTED_TASKS, MAX_PROGRAM_STEPS, ROBOT_TASKS
from skill_envs.registration import low_level_id
from skill_envs.robots import ROBOT_NAMES, get_robot_spec
from skill_envs.skills.model import shipped_model_path
from skill_envs.tasks import TASKS


@dataclass
class CollectConfig:
    """What to collect and where."""

    robot: str = "Sawyer"
    """Robot whose corpus this is (``Sawyer``, ``BaxterLeft``, ``BaxterRight``)."""
    demos: int = 2000
    """Number of demonstrations in the finished corpus."""
    out: str = "data/sawyer.hdf5"
    """Corpus file (robomimic-layout HDF5)."""
    seed: int = 0
    """Demo ``i`` is reset with seed ``seed + i``."""
    tasks: tuple[str, ...] | None = None
    """Tasks, cycled over the demos (None: Reach, Push, Slide and the robot's directed tasks)."""
    workers: int = 0
    """Worker processes (0: one per core)."""
    chunk: int = 50
    """Demos committed per atomic write (at least; later chunks grow to a quarter of the committed demos)."""
    valid_every: int = 10
    """Every ``valid_every``-th demo goes to the ``valid`` split, the others to ``train``."""
    vary: bool = True
    """Draw the expert's speeds, heights and arm posture per demo (seeded by the demo's seed)."""
    action_noise: float = 0.05
    """Gaussian noise added to the joint part of each expert action (seeded by the demo's seed)."""


def robot_tasks(robot: str) -> tuple[str, ...]:
    """Default task list of ``robot``: the three benchmark tasks, then its directed skill programs."""
    return (*TASKS, *ROBOT_TASKS[robot])


def demo_plan(config: CollectConfig, index: int) -> tuple[str, int]:
    """The task and env seed of demo ``index``."""
    return config.tasks[index % len(config.tasks)], config.seed + index


_ENVS: dict[tuple[str, int | None], gym.Env] = {}


def _env(env_id: str, max_episode_steps: int | None = None) -> gym.Env:
    """This worker process's env of ``env_id`` with that time limit (made once)."""
    key = (env_id, max_episode_steps)
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, max_episode_steps=max_episode_steps)
    return _ENVS[key]


def _record(job: tuple[str, str, int, bool, float]) -> Demo:
    """Worker body: one demo of ``task`` (benchmark task or directed program)."""
    robot, task, seed, vary, action_noise = job
    if task in TASKS:
        env_id = low_level_id(task, robot)
        return record_demo(env_id, seed, _env(env_id), vary=vary, action_noise=action_noise)
    env = _env(DIRECTED_TASKS[task].env_id(robot), MAX_PROGRAM_STEPS)
    return record_program_demo(task, robot, seed, env, vary=vary, action_noise=action_noise)


def to_corpus_demo(demo: Demo, robot: str) -> CorpusDemo:
    """A recorded demo as a corpus entry: per-state labels and segment indices repeat the last action's at
    the end."""
    labels = np.append(demo.labels, demo.labels[-1])
    segments = None if demo.segments is None else np.append(demo.segments, demo.segments[-1])
    trajectory = Trajectory(
        skill_states=demo.skill_states,
        actions=demo.actions,
        labels=labels,
        segments=segments,
        task=demo.task,
        robot=robot,
        source="skill_envs",
    )
    return CorpusDemo(
        trajectory=trajectory,
        obs={"observation": demo.observations},
        rewards=demo.rewards,
        dones=demo.dones,
        attrs={"env_id": demo.env_id, "seed": demo.seed, "success": demo.success},
    )


def chunk_size(chunk: int, committed: int) -> int:
    """Demos in the next commit: ``chunk``, or a quarter of the ``committed`` ones when that is more
    (each commit copies the file, so fixed chunks would copy a quadratic amount)."""
    return max(chunk, committed // 4)


def _scene_id(task: str, robot: str) -> str:
    return low_level_id(task, robot) if task in TASKS else DIRECTED_TASKS[task].env_id(robot)


def _recipe(config: CollectConfig) -> dict:
    """What, besides the seed, decides the demos: a resumed collection must use the same."""
    return {"tasks": list(config.tasks), "vary": config.vary, "action_noise": config.action_noise}


def lock_path(out: str | os.PathLike) -> str:
    """The lock file beside corpus ``out`` that a collection run holds."""
    return f"{os.fspath(out)}.lock"


@contextlib.contextmanager
def corpus_lock(out: str | os.PathLike) -> Iterator[str]:
    """Hold the exclusive, non-blocking ``flock`` of ``<out>.lock`` for a run; removed on exit.

    Raises :class:`DatasetError` at once, naming the holder (pid, host, start time), when another run holds it.
    """
    def busy(holder: str, path: str) -> DatasetError:
        return DatasetError(
            f"{out} is being written by another collect run ({holder}), which holds the lock {path}: "
            f"wait for it to finish (a later run with the same config resumes after it), or pass another --out"
        )

    with exclusive_lock(lock_path(out), busy) as path:
        yield path


_CORPUS_TEMP = re.compile(r"^\.(?P<name>.+)\.tmp-(?P<pid>\d+)$")
"""The temporary file of a corpus commit (``skill_envs.data.robomimic``): ``.<corpus name>.tmp-<pid>``."""


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_leftover_temp_files(out: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that killed commits of corpus ``out`` left beside it
    (``.<name>.tmp-<pid>`` whose process is gone); returns them. Call it holding :func:`corpus_lock`."""
    out = Path(out)
    removed = []
    if not out.parent.is_dir():
        return removed
    for candidate in out.parent.iterdir():
        match = _CORPUS_TEMP.match(candidate.name)
        if not match or match["name"] != out.name or not candidate.is_file() or _pid_alive(int(match["pid"])):
            continue
        with contextlib.suppress(FileNotFoundError):
            candidate.unlink()
            removed.append(candidate)
    return removed


def check_config(config: CollectConfig) -> None:
    """Refuse a config that would fail (or collect something else) later: checked before the lock, the workers
    or any file. Fills in the default task list. Raises ``ValueError`` naming the option, value and range."""
    get_robot_spec(config.robot)  # a clear error for an unknown robot
    for name, value, low in (("demos", config.demos, 1), ("chunk", config.chunk, 1), ("workers", config.workers, 0),
                             ("seed", config.seed, 0), ("valid_every", config.valid_every, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            what = " (0: one per core)" if name == "workers" else ""
            raise ValueError(f"--{name.replace('_', '-')} {value!r}: expected an integer >= {low}{what}")
    noise = config.action_noise
    if isinstance(noise, bool) or not isinstance(noise, (int, float, np.number)) or not np.isfinite(noise) \
            or noise < 0:
        raise ValueError(f"--action-noise {noise!r}: expected a finite number >= 0 (the std of the noise on the "
                         f"expert's joint actions; default {CollectConfig.action_noise})")
    if isinstance(config.tasks, str):  # a bare name would be cycled over letter by letter
        raise ValueError(f"--tasks {config.tasks!r}: expected a list of tasks, e.g. ({config.tasks!r},)")
    config.tasks = tuple(config.tasks or robot_tasks(config.robot))
    unknown = [t for t in config.tasks if t not in TASKS and t not in DIRECTED_TASKS]
    if unknown:
        raise ValueError(f"unknown tasks {unknown}; known: {sorted(TASKS) + sorted(DIRECTED_TASKS)}")
    out = check_output_path(config.out, "--out", name=f"{config.robot.lower()}.hdf5")
    check_output_path(lock_path(out), "--out (its lock file)")


def collect(config: CollectConfig) -> dict:
    """Collect (or finish collecting) the corpus; returns a summary with the success rate per task.

    Holds :func:`corpus_lock` on ``config.out`` throughout; refuses ``config.demos`` below the corpus's
    committed demos (the splits would leave the others out).
    """
    check_config(config)
    folder = os.path.dirname(os.path.abspath(config.out))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:  # e.g. a read-only file system, where the permission bits said yes
        raise ValueError(f"--out {config.out}: cannot create its folder {folder} ({exc.strerror or exc})") from exc
    with corpus_lock(config.out):
        return _collect_locked(config)


def _collect_locked(config: CollectConfig) -> dict:
    removed = remove_leftover_temp_files(config.out)
    if removed:
        tqdm.write(f"collect: removed {len(removed)} temporary file(s) of killed commits: "
                   f"{', '.join(p.name for p in removed)}", file=sys.stderr)
    done = existing_demo_count(config.out)
    if done > config.demos:
        raise DatasetError(
            f"{config.out} already holds {done} demos, more than --demos {config.demos}; a collection never "
            f"shrinks a corpus (its train/valid splits would leave demos {config.demos}-{done - 1} out): pass "
            f"--demos {done} (or more, to extend it), or a new --out"
        )
    if done:
        info = corpus_info(config.out)
        wanted = _recipe(config)
        stored = {key: info.env_args.get(key) for key in wanted}
        if info.seed != config.seed or stored != wanted:
            raise DatasetError(
                f"{config.out} was collected with seed {info.seed} and {stored}; this run asks for seed "
                f"{config.seed} and {wanted}: pass the same config to resume, or a new --out"
            )
    writer = CorpusWriter(
        config.out,
        robot=config.robot,
        env_args={"env_ids": [_scene_id(t, config.robot) for t in config.tasks], **_recipe(config)},
        label_names=SKILL_LABELS,
        seed=config.seed,
        attrs={"collect_config": str(asdict(config))},
    )
    jobs = [(config.robot, *demo_plan(config, i), config.vary, config.action_noise) for i in range(done, config.demos)]
    workers = config.workers or os.cpu_count() or 1
    with multiprocessing.get_context("spawn").Pool(workers) as pool, tqdm(
        total=config.demos, initial=done, desc=f"collect {config.robot}", unit="demo"
    ) as bar:
        chunk: list[CorpusDemo] = []
        committed = done
        for demo in pool.imap(_record, jobs, chunksize=4):
            chunk.append(to_corpus_demo(demo, config.robot))
            bar.update(1)
            if len(chunk) >= chunk_size(config.chunk, committed):
                committed = writer.append(chunk)
                chunk = []
        if chunk:
            writer.append(chunk)
    names = [f"demo_{i}" for i in range(config.demos)]
    writer.set_masks({
        "train": [n for i, n in enumerate(names) if i % config.valid_every],
        "valid": [n for i, n in enumerate(names) if i % config.valid_every == 0],
    })
    return summarize(config.out)


def summarize(path: str) -> dict:
    """Success rate per task and demo counts, read back from the corpus file."""
    per_task: dict[str, list[bool]] = {}
    with h5py.File(path, "r") as handle:
        for group in handle["data"].values():
            per_task.setdefault(str(group.attrs["task"]), []).append(bool(group.attrs["success"]))
    return {
        "path": path,
        "demos": sum(len(v) for v in per_task.values()),
        "success_rate": {task: float(np.mean(v)) for task, v in per_task.items()},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``skill-bench collect``: the fields of :class:`CollectConfig`."""
    add_config_arguments(parser, CollectConfig, exclude=("valid_every",), overrides={
        "out": {"default": None, "help": "corpus file (default: data/<robot>.hdf5)"},
        "tasks": {"choices": [*TASKS, *DIRECTED_TASKS]}})


def config_from_args(args: argparse.Namespace) -> CollectConfig:
    return options.config_from_args(CollectConfig, args, exclude=("valid_every",),
                                    out=args.out or f"data/{args.robot.lower()}.hdf5")


SHIPPED_CORPUS = "shipped-model-corpus"
"""A :attr:`CollectStage.reuse` entry: the corpus named in the shipped skill model's provenance."""


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """``skill-bench collect``: collect (or resume) the corpus and print its size and the expert's success."""
    summary = collect(config_from_args(args))
    rates = ", ".join(f"{task} {rate:.1%}" for task, rate in summary["success_rate"].items())
    print(f"{summary['path']}: {summary['demos']} demos; expert success {rates}")
    return 0


# -------------------------------------------------------------------------------------- suite stage
@dataclass(frozen=True)
class CollectStage(Stage):
    """Demo corpora of the robots (or existing corpora, when ``reuse`` finds one)."""

    name: ClassVar[str] = "collect"
    robots: tuple[str, ...] = ROBOT_NAMES
    """Robots to collect for."""
    demos: int = 2000
    """Demos per robot (when collecting)."""
    seed: int = 0
    """Demo ``i`` uses env seed ``seed + i``."""
    tasks: tuple[str, ...] | None = None
    """Tasks cycled over (None: Reach, Push, Slide and the robot's directed tasks)."""
    chunk: int = 50
    """Demos per atomic commit."""
    workers: int = 0
    """Collection worker processes (0: one per core)."""
    reuse: tuple[str, ...] = ()
    """Existing corpora to use instead of collecting, first found wins: path patterns with ``{robot}``, or
    ``shipped-model-corpus`` (the corpus the shipped skill model was trained on)."""

    def _reusable(self, robot: str) -> Path | None:
        for pattern in self.reuse:
            if pattern == SHIPPED_CORPUS:
                corpus = _shipped_model_corpus(robot)
                if corpus is not None and corpus.is_file():
                    return corpus.resolve()
            elif Path(pattern.format(robot=robot)).is_file():
                return Path(pattern.format(robot=robot)).resolve()
        return None

    def external_inputs(self) -> list[Path]:
        return [p for p in (self._reusable(r) for r in self.robots) if p is not None]

    def run(self, ctx: StageContext) -> dict[str, Any]:
        corpora = {}
        for robot in self.robots:
            existing = self._reusable(robot)
            if existing is not None:
                summary, collected = summarize(str(existing)), False
            else:
                config = CollectConfig(robot=robot, demos=self.demos, out=str(ctx.dir / f"{robot}.hdf5"),
                                       seed=self.seed, tasks=self.tasks, workers=self.workers, chunk=self.chunk)
                summary, collected = collect(config), True
            corpora[robot] = {"path": ctx.ref(summary["path"]), "demos": summary["demos"], "collected": collected,
                              "success_rate": summary["success_rate"]}
        atomic_write_json(ctx.dir / "corpora.json", corpora)
        return {"corpora": corpora, "files": [ctx.ref(ctx.dir / "corpora.json")]
                + [c["path"] for c in corpora.values() if c["collected"]]}

    def headline(self, outputs: dict[str, Any]) -> str:
        return "; ".join(f"{r}: {c['demos']} demos ({'collected' if c['collected'] else 'existing'}), expert "
                         f"{np.mean(list(c['success_rate'].values())):.0%}" for r, c in outputs["corpora"].items())


def _shipped_model_corpus(robot: str) -> Path | None:
    """The corpus path recorded in the shipped model's provenance (None when there is no model or record)."""
    path = shipped_model_path(robot)
    if not path.is_file():
        return None
    blob = torch.load(path, map_location="cpu", weights_only=True)  # tensors and plain data only: runs no code
    corpus = (blob.get("provenance") or {}).get("corpus") if isinstance(blob, dict) else None
    return Path(corpus) if corpus else None
