"""The suite runner: stages as cached, resumable steps in a run folder.

A :class:`Stage` is a frozen dataclass (its fields are its config) with a ``name``, the ``needs`` it reads
from (earlier stages' outputs) and a :meth:`Stage.run`. Its **cache key** hashes the stage's class and
config, the fingerprints of the outputs of the stages it needs, and the fingerprints of the files outside
the run folder it reads (:meth:`Stage.external_inputs`: shipped models, reused corpora). A stage works in
``<out>/<name>/<key[:12]>/`` and writes ``done.json`` there last (atomically), holding its outputs and
their fingerprint, so:

* re-running a suite skips every stage whose ``done.json`` has the same key and whose output files are
  unchanged;
* killing a run at any point and re-running it resumes: the stage modules commit their own work
  atomically (corpus chunks, TVI checkpoints, one JSON per Table 1 / Table 2 cell) inside the same keyed
  folder, and a stage is only "done" once its marker exists;
* a changed config (or a changed upstream output) gets a new key and so a fresh folder; the old one stays.

Files of a run folder: ``run.json`` (command, commit, date, machine of every invocation, written at
start), ``suite.json`` (each stage's key, folder and status, rewritten after every stage), ``run.log``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import logging
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Sequence

from tqdm import tqdm

from benchmarks.harness.executors import Executor
from benchmarks.harness.sections import figure_link, markdown_table
from skill_envs.common import atomic_write_json, machine_info

log = logging.getLogger("skill_bench")

RUNNER_VERSION = 1
"""Part of every cache key: bump when the stage layout changes incompatibly."""
HASH_WHOLE_FILE_BELOW = 32 << 20
"""Files smaller than this are fingerprinted by content (SHA-1); larger ones by size and mtime."""
FAIL_AFTER_ENV = "SKILL_BENCH_FAIL_AFTER"
"""Test hook: when set to a stage name, the run raises :class:`InjectedFailure` right after that stage."""


class InjectedFailure(RuntimeError):
    """Raised by the :data:`FAIL_AFTER_ENV` test hook."""


# ------------------------------------------------------------------------------------ fingerprints
def file_fingerprint(path: str | os.PathLike) -> str:
    """SHA-1 of a small file's bytes, or ``size:<bytes>:mtime:<ns>`` of a large one (corpora)."""
    path = Path(path)
    stat = path.stat()
    if stat.st_size >= HASH_WHOLE_FILE_BELOW:
        return f"size:{stat.st_size}:mtime:{stat.st_mtime_ns}"
    digest = hashlib.sha1()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return "sha1:" + digest.hexdigest()


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def config_dict(stage: "Stage") -> dict[str, Any]:
    """A stage's config as JSON-ready values."""
    return json.loads(json.dumps(dataclasses.asdict(stage), default=str))


# ------------------------------------------------------------------------------------------ stages
@dataclass
class StageContext:
    """What a running stage may use."""

    run_dir: Path
    """The run folder."""
    dir: Path
    """This stage's keyed working folder (``<run_dir>/<name>/<key[:12]>``)."""
    inputs: dict[str, dict[str, Any]]
    """Outputs of the stages it needs, by stage name."""
    executor: Executor
    """Runs the stage's independent cells."""
    command: str
    """The command line of this invocation (provenance)."""

    def ref(self, path: str | os.PathLike) -> str:
        """``path`` as stored in outputs: relative to the run folder when inside it, else absolute."""
        return to_ref(self.run_dir, path)

    def path(self, ref: str) -> Path:
        return from_ref(self.run_dir, ref)


def to_ref(run_dir: Path, path: str | os.PathLike) -> str:
    path = Path(path).resolve()
    try:
        return path.relative_to(Path(run_dir).resolve()).as_posix()
    except ValueError:
        return str(path)


def from_ref(run_dir: Path, ref: str) -> Path:
    path = Path(ref)
    return path if path.is_absolute() else Path(run_dir) / path


class Stage:
    """Base of the stage specs (subclasses are frozen dataclasses: their fields are the config)."""

    name: ClassVar[str] = "stage"
    needs: ClassVar[tuple[str, ...]] = ()

    def external_inputs(self) -> list[Path]:
        """Files outside the run folder this stage reads; their fingerprints are part of the cache key."""
        return []

    def code_config(self) -> dict[str, Any]:
        """Config that lives in code rather than in the stage's fields (e.g. the overrides of named method
        variants); part of the cache key when non-empty, so changing it re-runs the stage."""
        return {}

    def run(self, ctx: StageContext) -> dict[str, Any]:
        """Do the work in ``ctx.dir``; return the outputs (JSON-able). ``outputs["files"]`` lists the refs
        of the files whose fingerprints guard the cache (missing or changed: the stage runs again)."""
        raise NotImplementedError

    def headline(self, outputs: dict[str, Any]) -> str:
        """One line of results for the end-of-run summary table."""
        return ""

    section_names: ClassVar[tuple[str, ...]] = ()
    """The leaderboard sections :meth:`sections` can write, in order."""

    @classmethod
    def sections(cls, done: "FinishedStage") -> dict[str, str]:
        """``{section name: Markdown}`` of this stage's finished results (from its raw files only)."""
        return {}

    @classmethod
    def headline_rows(cls, done: "FinishedStage") -> list[list[str]]:
        """Rows ``[result, ours, target / paper]`` of the end-of-run results table."""
        return []


@dataclass(frozen=True)
class FinishedStage:
    """A finished stage of a run folder, as its leaderboard sections and headline rows read it."""

    run_dir: Path
    """The run folder."""
    dir: Path
    """The stage's keyed folder."""
    outputs: dict[str, Any]
    """What :meth:`Stage.run` returned."""
    output: Path = Path("leaderboard.md")
    """The leaderboard file being written (images are linked relative to it)."""
    machine: dict[str, Any] = field(default_factory=dict)
    """The machine of the run's first invocation (``run.json``)."""

    def path(self, ref: str) -> Path:
        """A file ref of the outputs as a path."""
        return from_ref(self.run_dir, ref)

    def load(self, ref: str | os.PathLike) -> dict[str, Any]:
        """The JSON file at a ref (or path)."""
        return json.loads(self.path(str(ref)).read_text(encoding="utf-8"))

    def image(self, path: str | os.PathLike) -> str:
        """A link to ``path`` from the leaderboard (copied under ``docs/figures``; see :func:`figure_link`)."""
        return figure_link(Path(path), self.output, self.run_dir)


@dataclass(frozen=True)
class Suite:
    """A named list of stages, run in order."""

    name: str
    description: str
    stages: tuple[Stage, ...]

    def stage(self, name: str) -> Stage:
        for stage in self.stages:
            if stage.name == name:
                return stage
        raise KeyError(f"suite {self.name!r} has no stage {name!r}; stages: {[s.name for s in self.stages]}")


def cache_key(stage: Stage, upstream: dict[str, str]) -> str:
    """Key of ``stage`` given the output fingerprints of the stages it needs."""
    external = {str(p): file_fingerprint(p) for p in stage.external_inputs()}
    keyed = {"runner": RUNNER_VERSION, "stage": stage.name, "class": type(stage).__qualname__,
             "config": config_dict(stage), "inputs": {n: upstream[n] for n in stage.needs}, "external": external}
    code = stage.code_config()
    if code:  # only then, so stages without code config keep their keys
        keyed["code"] = code
    return _hash(keyed)


def outputs_fingerprint(run_dir: Path, outputs: dict[str, Any]) -> str:
    files = {ref: file_fingerprint(from_ref(run_dir, ref)) for ref in outputs.get("files", [])}
    return _hash({"outputs": outputs, "files": files})


@dataclass
class StageOutcome:
    """What happened to a stage in this invocation."""

    name: str
    key: str
    dir: str
    status: str
    """``ran``, ``cached`` or ``failed``."""
    seconds: float
    outputs: dict[str, Any] = field(default_factory=dict)
    fingerprint: str = ""
    headline: str = ""
    error: str = ""


def stage_dir(run_dir: Path, stage: Stage, key: str) -> Path:
    return Path(run_dir) / stage.name / key[:12]


def read_done(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def cached_outcome(run_dir: Path, stage: Stage, key: str) -> StageOutcome | None:
    """The stored outcome of ``stage`` with ``key`` when its marker exists and its files are unchanged."""
    done = read_done(stage_dir(run_dir, stage, key) / "done.json")
    if done is None or done.get("key") != key:
        return None
    try:
        if outputs_fingerprint(run_dir, done["outputs"]) != done["fingerprint"]:
            log.info("%s: outputs changed since done.json was written; running again", stage.name)
            return None
    except OSError:
        log.info("%s: an output file is missing; running again", stage.name)
        return None
    return StageOutcome(stage.name, key, to_ref(run_dir, stage_dir(run_dir, stage, key)), "cached",
                        done.get("seconds", 0.0), done["outputs"], done["fingerprint"])


# ---------------------------------------------------------------------------------------- the run
def invocation_info(suite: Suite, command: str, executor: Executor) -> dict[str, Any]:
    """Provenance of one invocation: command, commit, date, machine."""
    machine = machine_info()
    return {"command": command, "suite": suite.name, "executor": executor.describe(),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "git_commit": machine.get("git_commit"), "git_dirty": machine.get("git_dirty"),
            "host": platform.node(), "machine": machine}


def write_run_json(run_dir: Path, info: dict[str, Any]) -> dict[str, Any]:
    """Adds this invocation to ``run.json`` (the first one's fields stay at the top)."""
    path = Path(run_dir) / "run.json"
    existing = read_done(path)
    if existing is None:
        record = {**info, "invocations": [info]}
    else:
        record = {**existing, "invocations": [*existing.get("invocations", []), info]}
    atomic_write_json(path, record)
    return record


def _log_file(run_dir: Path) -> logging.Handler:
    handler = logging.FileHandler(Path(run_dir) / "run.log", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    return handler


def _write_suite_json(run_dir: Path, suite: Suite, outcomes: list[StageOutcome]) -> None:
    atomic_write_json(Path(run_dir) / "suite.json", {
        "suite": suite.name, "description": suite.description, "order": [s.name for s in suite.stages],
        "stages": {o.name: {"key": o.key, "dir": o.dir, "status": o.status, "seconds": round(o.seconds, 2),
                            "headline": o.headline, **({"error": o.error} if o.error else {})} for o in outcomes},
    })


def run_suite(suite: Suite, run_dir: str | os.PathLike, executor: Executor, command: str = "",
              only: Sequence[str] | None = None) -> list[StageOutcome]:
    """Runs (or resumes) ``suite`` in ``run_dir``; returns one outcome per stage. ``only``: these stages and
    the stages they need (transitively), in the suite's order; the others do not run."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    handler = _log_file(run_dir)
    outcomes: list[StageOutcome] = []
    try:
        info = write_run_json(run_dir, invocation_info(suite, command, executor))
        log.info("suite %s in %s: %s (executor %s, commit %s)", suite.name, run_dir, command, executor.describe(),
                 (info["invocations"][-1].get("git_commit") or "unknown")[:10])
        stages = _with_needs(list(suite.stages), only) if only else list(suite.stages)
        upstream: dict[str, str] = {}
        outputs: dict[str, dict[str, Any]] = {}
        fail_after = os.environ.get(FAIL_AFTER_ENV)
        for stage in tqdm(stages, desc=f"suite {suite.name}", unit="stage"):
            missing = [n for n in stage.needs if n not in outputs]
            if missing:
                raise ValueError(f"stage {stage.name!r} needs {missing}, which come later or not at all in "
                                 f"suite {suite.name!r}")
            outcome = _run_stage(stage, run_dir, upstream, outputs, executor, command)
            outcomes.append(outcome)
            _write_suite_json(run_dir, suite, outcomes)
            if outcome.status == "failed":
                raise RuntimeError(f"stage {stage.name!r} failed: {outcome.error} (see {run_dir / 'run.log'}); "
                                   "re-run the same command to resume")
            upstream[stage.name], outputs[stage.name] = outcome.fingerprint, outcome.outputs
            if fail_after == stage.name:
                raise InjectedFailure(f"{FAIL_AFTER_ENV}={fail_after}: stopping after stage {stage.name!r}")
        return outcomes
    finally:
        log.removeHandler(handler)
        handler.close()


def _with_needs(stages: list[Stage], only: Sequence[str]) -> list[Stage]:
    """The stages named in ``only`` and everything they need, transitively, in suite order."""
    by_name = {s.name: s for s in stages}
    wanted, todo = set(), [n for n in only if n in by_name]
    while todo:
        name = todo.pop()
        if name not in wanted:
            wanted.add(name)
            todo.extend(n for n in by_name[name].needs if n in by_name)
    return [s for s in stages if s.name in wanted]


def _run_stage(stage: Stage, run_dir: Path, upstream: dict[str, str], outputs: dict[str, dict],
               executor: Executor, command: str) -> StageOutcome:
    key = cache_key(stage, upstream)
    cached = cached_outcome(run_dir, stage, key)
    if cached is not None:
        cached.headline = stage.headline(cached.outputs)
        log.info("%s: cached (key %s)", stage.name, key[:12])
        tqdm.write(f"[{stage.name}] cached ({cached.dir})", file=sys.stderr)
        return cached
    work = stage_dir(run_dir, stage, key)
    work.mkdir(parents=True, exist_ok=True)
    atomic_write_json(work / "config.json", {"stage": stage.name, "key": key, "config": config_dict(stage),
                                             "inputs": {n: upstream[n] for n in stage.needs}})
    ctx = StageContext(run_dir, work, {n: outputs[n] for n in stage.needs}, executor, command)
    log.info("%s: running in %s (key %s)", stage.name, work, key[:12])
    tqdm.write(f"[{stage.name}] running in {work}", file=sys.stderr)
    started = time.perf_counter()
    try:
        result = stage.run(ctx)
    except Exception as err:  # recorded, then re-raised by run_suite as a failed stage
        log.exception("%s failed", stage.name)
        return StageOutcome(stage.name, key, to_ref(run_dir, work), "failed", time.perf_counter() - started,
                            error=f"{type(err).__name__}: {err}")
    seconds = time.perf_counter() - started
    result = json.loads(json.dumps(result, default=str))
    fingerprint = outputs_fingerprint(run_dir, result)
    atomic_write_json(work / "done.json", {
        "stage": stage.name, "key": key, "config": config_dict(stage), "outputs": result, "fingerprint": fingerprint,
        "seconds": round(seconds, 2), "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    })
    log.info("%s: done in %.1f s", stage.name, seconds)
    return StageOutcome(stage.name, key, to_ref(run_dir, work), "ran", seconds, result, fingerprint,
                        stage.headline(result))


def summary_table(outcomes: Sequence[StageOutcome]) -> str:
    """The end-of-run table: stage, status, seconds, folder, headline results."""
    rows = [[o.name, o.status, f"{o.seconds:.1f}", o.dir, o.headline or o.error] for o in outcomes]
    return markdown_table(["stage", "status", "seconds", "folder", "results"], rows, "llrll")


def load_stage_outputs(run_dir: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """``{stage: {"dir": Path, "outputs": ..., "config": ...}}`` of every finished stage of a run folder,
    from ``suite.json`` and the stages' ``done.json`` files."""
    run_dir = Path(run_dir)
    suite = read_done(run_dir / "suite.json")
    if suite is None:
        raise FileNotFoundError(f"{run_dir} has no suite.json: it is not a run folder of `skill-bench run --suite`")
    found = {}
    for name in suite["order"]:
        entry = suite["stages"].get(name)
        if entry is None:
            continue
        done = read_done(from_ref(run_dir, entry["dir"]) / "done.json")
        if done is not None:
            found[name] = {"dir": from_ref(run_dir, entry["dir"]), "outputs": done["outputs"],
                           "config": done["config"], "seconds": done.get("seconds")}
    return found


__all__ = ["FAIL_AFTER_ENV", "FinishedStage", "InjectedFailure", "Stage", "StageContext", "StageOutcome", "Suite", "cache_key",
           "file_fingerprint", "from_ref", "load_stage_outputs", "run_suite", "summary_table", "to_ref"]
