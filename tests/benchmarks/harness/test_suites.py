"""``skill-bench run --suite``: the runner's caching and resume (toy stages, fast), cache keys, executors, and
the real smoke suite end to end, killed part-way and resumed (slow: 2-3 minutes per run on 2 cores)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pytest
import torch

from agents.tvi.train import RECIPES as TVI_RECIPES
from benchmarks import suites
from benchmarks.commands import run as run_command
from benchmarks.experiments import effect_transfer, table1
from benchmarks.harness import leaderboard, runner
from benchmarks.harness.executors import ExecutorError, LocalExecutor, make_executor
from benchmarks.harness.runner import FAIL_AFTER_ENV, InjectedFailure, Stage, Suite, cache_key, load_stage_outputs, run_suite

torch.set_num_threads(1)
REPO = Path(__file__).resolve().parents[3]


# ------------------------------------------------------------------------------------- toy stages
CALLS: list[str] = []


@dataclass(frozen=True)
class Numbers(Stage):
    name: ClassVar[str] = "numbers"
    count: int = 3

    def run(self, ctx):
        CALLS.append(self.name)
        path = ctx.dir / "numbers.json"
        path.write_text(json.dumps(list(range(self.count))))
        return {"numbers": ctx.ref(path), "files": [ctx.ref(path)]}

    def headline(self, outputs):
        return "numbers written"


@dataclass(frozen=True)
class Total(Stage):
    name: ClassVar[str] = "total"
    needs: ClassVar[tuple[str, ...]] = ("numbers",)
    scale: int = 1

    def run(self, ctx):
        CALLS.append(self.name)
        numbers = json.loads(ctx.path(ctx.inputs["numbers"]["numbers"]).read_text())
        return {"total": self.scale * sum(numbers)}


def toy_suite(count=3, scale=1) -> Suite:
    return Suite("toy", "two toy stages", (Numbers(count=count), Total(scale=scale)))


def test_stages_are_cached_and_rerun_when_config_or_outputs_change(tmp_path):
    CALLS.clear()
    executor = make_executor("local", 1)
    first = run_suite(toy_suite(), tmp_path, executor, command="toy")
    assert [o.status for o in first] == ["ran", "ran"] and first[1].outputs["total"] == 3
    assert [o.status for o in run_suite(toy_suite(), tmp_path, executor)] == ["cached", "cached"]
    assert CALLS == ["numbers", "total"]
    # a downstream config change reruns only that stage, in a new keyed folder
    changed = run_suite(toy_suite(scale=2), tmp_path, executor)
    assert [o.status for o in changed] == ["cached", "ran"] and changed[1].outputs["total"] == 6
    assert changed[1].dir != first[1].dir
    # an upstream change reruns it and everything downstream
    again = run_suite(toy_suite(count=4), tmp_path, executor)
    assert [o.status for o in again] == ["ran", "ran"] and again[1].outputs["total"] == 6
    # a modified output file invalidates the stage that wrote it
    (tmp_path / first[0].dir / "numbers.json").write_text("[5]")
    redo = run_suite(toy_suite(), tmp_path, executor)
    assert [o.status for o in redo] == ["ran", "cached"] and redo[1].outputs["total"] == 3
    # provenance and markers
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["command"] == "toy" and len(info["invocations"]) == 5
    assert {"git_commit", "date", "machine", "host"} <= set(info)
    assert (tmp_path / first[0].dir / "done.json").is_file()
    assert "numbers: running" in (tmp_path / "run.log").read_text()
    stages = load_stage_outputs(tmp_path)
    assert stages["total"]["outputs"]["total"] == 3
    table = runner.summary_table(redo)
    assert "| numbers | ran |" in table and "numbers written" in table


@dataclass(frozen=True)
class Other(Stage):
    name: ClassVar[str] = "other"

    def run(self, ctx):
        CALLS.append(self.name)
        return {}


def test_only_runs_the_named_stages_and_what_they_need(tmp_path):
    suite = Suite("toy", "three toy stages", (Numbers(), Other(), Total()))
    executor = make_executor("local", 1)
    CALLS.clear()
    assert [o.name for o in run_suite(suite, tmp_path, executor, only=["total"])] == ["numbers", "total"]
    assert CALLS == ["numbers", "total"]  # "other" comes between them in the suite and does not run
    CALLS.clear()
    assert [(o.name, o.status) for o in run_suite(suite, tmp_path, executor, only=["other"])] == [("other", "ran")]
    assert CALLS == ["other"]


def test_injected_failure_then_resume_finishes_the_rest(tmp_path, monkeypatch):
    CALLS.clear()
    executor = make_executor("local", 1)
    monkeypatch.setenv(FAIL_AFTER_ENV, "numbers")
    with pytest.raises(InjectedFailure):
        run_suite(toy_suite(), tmp_path, executor)
    assert json.loads((tmp_path / "suite.json").read_text())["stages"]["numbers"]["status"] == "ran"
    monkeypatch.delenv(FAIL_AFTER_ENV)
    outcomes = run_suite(toy_suite(), tmp_path, executor)
    assert [o.status for o in outcomes] == ["cached", "ran"] and CALLS == ["numbers", "total"]


def test_a_failing_stage_is_recorded_and_reraised(tmp_path):
    @dataclass(frozen=True)
    class Broken(Stage):
        name: ClassVar[str] = "broken"

        def run(self, ctx):
            raise ValueError("bad value 7")

    with pytest.raises(RuntimeError, match="broken.*bad value 7.*re-run"):
        run_suite(Suite("b", "", (Broken(),)), tmp_path, make_executor("local", 1))
    entry = json.loads((tmp_path / "suite.json").read_text())["stages"]["broken"]
    assert entry["status"] == "failed" and "bad value 7" in entry["error"]
    assert "bad value 7" in (tmp_path / "run.log").read_text()


def test_cache_keys_follow_config_inputs_and_external_files(tmp_path):
    base = suites.CollectStage(robots=("Sawyer",), demos=6)
    assert cache_key(base, {}) == cache_key(suites.CollectStage(robots=("Sawyer",), demos=6), {})
    assert cache_key(base, {}) != cache_key(suites.CollectStage(robots=("Sawyer",), demos=7), {})
    table = suites.Table1Stage(settings=table1.Table1Settings(iterations=20))
    assert cache_key(table, {"collect": "a", "train-skills": "b"}) != cache_key(
        table, {"collect": "a", "train-skills": "c"})
    assert cache_key(table, {"collect": "a", "train-skills": "b"}) != cache_key(
        suites.Table1Stage(settings=table1.Table1Settings(iterations=21)), {"collect": "a", "train-skills": "b"})
    # a density variant's overrides live in table1's code: changing them changes the key too
    before = cache_key(table, {"collect": "a", "train-skills": "b"})
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(table1.VARIANTS, "density-backward", {**table1.VARIANTS["density-backward"], "n_kernels": 9})
        assert cache_key(table, {"collect": "a", "train-skills": "b"}) != before
    assert cache_key(table, {"collect": "a", "train-skills": "b"}) == before
    # so do the TVI recipes, which live in agents.tvi.train
    train = suites.TrainSkillsStage(pretrain_iterations=30)
    before = cache_key(train, {"collect": "a"})
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(TVI_RECIPES, "shipped", {**TVI_RECIPES["shipped"], "segmentation": "learned"})
        assert cache_key(train, {"collect": "a"}) != before
    assert cache_key(train, {"collect": "a"}) == before
    # a reused corpus outside the run folder is fingerprinted: replacing it changes the key
    corpus = tmp_path / "Sawyer.hdf5"
    corpus.write_bytes(b"one")
    reuse = suites.CollectStage(robots=("Sawyer",), reuse=(str(tmp_path / "{robot}.hdf5"),))
    key = cache_key(reuse, {})
    corpus.write_bytes(b"two")
    assert cache_key(reuse, {}) != key


def test_every_suite_is_consistent():
    for name in suites.SUITES:
        suite = suites.get_suite(name)
        seen = set()
        for stage in suite.stages:
            assert set(stage.needs) <= seen, (name, stage.name)
            seen.add(stage.name)
        assert [s.name for s in suite.stages] == ["collect", "train-skills", "skill-quality", "table1", "transfer",
                                                  "effect-transfer", "speed"]
    with pytest.raises(ValueError, match="unknown suite 'huge'.*smoke"):
        suites.get_suite("huge")


def test_every_suites_table2_uses_the_shipped_translators_method():
    from benchmarks.experiments.table1 import SHIPPED_TRANSLATOR_METHOD
    from skill_envs.translators import SHIPPED_DIR, read_translator_metadata

    shipped = {read_translator_metadata(path)["method"] for path in SHIPPED_DIR.glob("*.pt")}
    assert shipped == {SHIPPED_TRANSLATOR_METHOD}
    for name in suites.SUITES:
        suite = suites.get_suite(name)
        assert suite.stage("transfer").table1_methods()[0] == SHIPPED_TRANSLATOR_METHOD, name
        assert SHIPPED_TRANSLATOR_METHOD in suite.stage("table1").methods, name
    assert suites.TransferStage(translators=("table1",)).table1_methods() == ["density"]
    assert suites.TransferStage(translators=("table1:cyclegan", "identity", "table1")).table1_methods() == [
        "cyclegan", "density"]
    assert suites.TransferStage(translators=("identity", "label-oracle")).table1_methods() == []


def test_local_executor_keeps_order_across_processes():
    assert LocalExecutor(2).map(math.sqrt, [16.0, 9.0, 4.0], desc="sqrt") == [4.0, 3.0, 2.0]
    assert LocalExecutor(1).map(math.sqrt, [1.0]) == [1.0]


@pytest.mark.skipif(__import__("importlib").util.find_spec("ray") is not None, reason="ray is installed")
def test_ray_executor_without_ray_says_how_to_install():
    with pytest.raises(ExecutorError, match=r'pip install -e "\.\[ray\]"'):
        make_executor("ray")
    with pytest.raises(ValueError, match="ray.*pip install"):
        run_command.run("smoke", executor="ray")


# ------------------------------------------------------------------------------ the smoke suite
def digest(run_dir: Path) -> dict[str, Any]:
    """The results of a run without timings and paths: equal for runs that computed the same (of the stages the
    run has; a run with ``only`` has fewer)."""
    stages = load_stage_outputs(run_dir)
    outputs = lambda name: stages[name]["outputs"] if name in stages else {}
    out: dict[str, Any] = {f"collect/{r}": (c["demos"], c["success_rate"])
                           for r, c in outputs("collect").get("corpora", {}).items()}
    for robot, entry in outputs("train-skills").get("models", {}).items():
        weights = torch.load(runner.from_ref(run_dir, entry["path"]), map_location="cpu", weights_only=True)
        out[f"model/{robot}"] = {k: v.tolist() for k, v in _tensors(weights).items()}
    for robot, refs in outputs("skill-quality").get("robots", {}).items():
        res = json.loads(runner.from_ref(run_dir, refs["json"]).read_text())
        out[f"quality/{robot}"] = {k: res[k] for k in ("reconstruction", "segmentation", "purity")}
    for ref in outputs("table1").get("cells", []):
        cell = json.loads(runner.from_ref(run_dir, ref).read_text())
        out[f"table1/{ref.split('/', 2)[2]}"] = (cell["metrics"], cell["training"].get("objectives"))
    for ref in outputs("transfer").get("cells", []):
        methods = json.loads(runner.from_ref(run_dir, ref).read_text())["methods"]
        out[f"transfer/{ref.split('/', 2)[2]}"] = {m: (v["returns"], v["successes"]) for m, v in methods.items()}
    effect = outputs("effect-transfer")
    for ref in effect.get("cells", []) + effect.get("finetune", []):
        cell = json.loads(runner.from_ref(run_dir, ref).read_text())
        out[f"effect-transfer/{ref.split('/', 2)[2]}"] = cell.get("results") or cell["finetune"]
    return out


def _tensors(blob: Any, prefix: str = "") -> dict[str, torch.Tensor]:
    """Every tensor of a saved model file, by its path in the file (the weights, whatever the file's layout)."""
    if isinstance(blob, torch.Tensor):
        return {prefix: blob}
    items = blob.items() if isinstance(blob, dict) else enumerate(blob) if isinstance(blob, (list, tuple)) else ()
    return {k: v for key, value in items for k, v in _tensors(value, f"{prefix}/{key}").items()}


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "run"
    started = time.perf_counter()
    status = run_command.run("smoke", out=str(out), command="skill-bench run --suite smoke")
    return out, status, time.perf_counter() - started


@pytest.mark.slow
def test_smoke_suite_end_to_end(smoke_run, capsys, tmp_path):
    out, status, seconds = smoke_run
    assert status == 0, (out / "run.log").read_text()[-3000:]
    suite = json.loads((out / "suite.json").read_text())
    assert [suite["stages"][s]["status"] for s in suite["order"]] == ["ran"] * 7
    stages = load_stage_outputs(out)
    assert set(stages) == {"collect", "train-skills", "skill-quality", "table1", "transfer", "effect-transfer", "speed"}
    assert all(c["demos"] == 6 for c in stages["collect"]["outputs"]["corpora"].values())
    models = stages["train-skills"]["outputs"]["models"]
    assert all(not m["shipped"] for m in models.values())
    tb = list((stages["train-skills"]["dir"]).glob("*/tb/events.out.tfevents.*"))
    assert len(tb) == 2  # tensorboard events of TVI, one per robot
    assert len(stages["transfer"]["outputs"]["cells"]) == 2  # one cell per translator: the shipped method, identity
    assert stages["table1"]["outputs"]["translators"]
    # Table 2 ran with the table1 stage's translator of the shipped method, copied into the transfer folder
    chosen = json.loads((stages["transfer"]["dir"] / "translators_density-backward.json").read_text())
    assert [entry["method"] for entry in chosen.values()] == ["density-backward"]
    cells = [json.loads(runner.from_ref(out, ref).read_text()) for ref in stages["transfer"]["outputs"]["cells"]]
    assert Path(cells[0]["config"]["translator"]).resolve() == Path(chosen["BaxterRight-Sawyer"]["file"]).resolve()
    assert cells[1]["cell"]["translator"] == "identity"
    # the two translators' cells share the source and HRL policies: trained once, the same numbers in both
    assert cells[0]["methods"]["source"]["returns"] == cells[1]["methods"]["source"]["returns"]
    assert cells[0]["methods"]["hrl"]["returns"] == cells[1]["methods"]["hrl"]["returns"]
    table2 = leaderboard.sections(out, suites.STAGES, tmp_path / "board.md")["table2_returns"]  # a line per translator
    assert "- `density-backward`: retention" in table2 and "- `identity`: retention" in table2
    # Table 2 by success: one effect-transfer cell (every translator) with its fine-tuning, and its section
    (ref,) = stages["effect-transfer"]["outputs"]["cells"]
    cell = json.loads(runner.from_ref(out, ref).read_text())
    assert (cell["key"]["task"], cell["key"]["source"], cell["key"]["target"]) == ("Reach", "BaxterRight", "Sawyer")
    assert set(cell["results"]) == {"source", *effect_transfer.METHODS, *effect_transfer.DIAGNOSTICS}
    assert len(stages["effect-transfer"]["outputs"]["finetune"]) == 1
    # the label-oracle diagnostic reads the collect stage's corpora (linked into the stage's folder)
    corpus = runner.from_ref(out, stages["collect"]["outputs"]["corpora"]["Sawyer"]["path"])
    assert set(cell["fits"]["label_oracle_frame"]["corpora"]) == {"BaxterRight", "Sawyer"}
    assert (stages["effect-transfer"]["dir"] / "corpora" / "Sawyer.hdf5").resolve() == corpus.resolve()
    section = leaderboard.sections(out, suites.STAGES, tmp_path / "board.md")["table2"]
    assert "label-oracle (frame, diagnostic) |" in section
    assert "**label-oracle (frame, diagnostic)**: not a method" in section
    assert "| Reach | BaxterRight->Sawyer | shift | same task | both | 1 |" in section
    assert "fine-tune (2 ep.)" in section
    # the stage's per-pair --source-layouts: the source fitted on its own layouts and Sawyer's on its table
    assert cell["key"]["source_strategy"]["layouts"]["data"]["layouts_of"] == "Sawyer"
    assert "source_on_target_layouts" in cell["diagnostics"]
    # the HRL baseline ran in the stage (PPO on the target's raw skills, the stage's evaluation seeds) and is read
    hrl_ref = stages["effect-transfer"]["outputs"]["hrl"][0]
    hrl = json.loads(runner.from_ref(out, hrl_ref).read_text())
    assert (hrl["key"]["agent"], hrl["key"]["robot"], hrl["key"]["episodes"]) == ("ppo", "Sawyer", 2)
    assert hrl["key"]["eval_seeds"] == cell["key"]["eval_seeds"]
    assert "HRL on the target (PPO, 2 ep.)" in section and "(1 seed) |" in section
    # beside it SAC + HER on the target, in skill and joint space (learnability cells in the same folder)
    agents = sorted(json.loads(runner.from_ref(out, r).read_text())["key"]["agent"]
                    for r in stages["effect-transfer"]["outputs"]["hrl"])
    assert agents == ["ppo", "sac_her", "sac_her_joint"]
    assert "SAC+HER on the target (skill, 2 ep.) | SAC+HER on the target (joint, same low-level steps) |" in section
    assert section.count("Generated by `skill-bench run --suite smoke` from the cell files") == 1
    # the success curves (HRL from scratch vs translated), copied beside the leaderboard
    assert "![Table 2 success curves](docs/figures/smoke/effect-transfer_curves.png)" in section
    assert (tmp_path / "docs" / "figures" / "smoke" / "effect-transfer_curves.png").read_bytes()[:4] == b"\x89PNG"
    # re-running skips every stage and prints the summary table
    assert run_command.run("smoke", out=str(out)) == 0
    printed = capsys.readouterr().out
    for stage in suite["order"]:
        assert f"| {stage} | cached |" in printed
    assert "| result | ours | target / paper |" in printed and "Table 1 BaxterRight→Sawyer density" in printed
    assert "| effect-transfer rows with zero-shot >= HRL | " in printed


@pytest.mark.slow
def test_killed_smoke_run_resumes_to_the_same_results(smoke_run, tmp_path):
    reference, status, _ = smoke_run
    assert status == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.cli", "run", "--suite", "smoke", "--out", str(out)],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob("train-skills/*/*/checkpoint.pt")):  # TVI's first checkpoint: kill it there
            assert proc.poll() is None, "the smoke run ended before TVI wrote a checkpoint"
            assert time.monotonic() < deadline, "TVI wrote no checkpoint in 300 s"
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the run and its pool workers (its own session)
        proc.wait()
    assert not list(out.glob("train-skills/*/done.json")), "train-skills finished before the run was killed"
    # The resumed run goes as far as the first stage that reads the models (the later stages only read what these
    # wrote, and test_smoke_suite_end_to_end / the ray test check that a whole run computes the same).
    assert run_command.run("smoke", out=str(out), only=["skill-quality"]) == 0
    statuses = json.loads((out / "suite.json").read_text())["stages"]
    assert {name: entry["status"] for name, entry in statuses.items()} == {
        "collect": "cached", "train-skills": "ran", "skill-quality": "ran"}
    resumed, whole = digest(out), digest(reference)
    assert {key.split("/")[0] for key in resumed} == {"collect", "model", "quality"}
    assert resumed == {key: value for key, value in whole.items() if key in resumed}


@pytest.mark.skipif(__import__("importlib").util.find_spec("ray") is None,
                    reason="ray is not installed (optional extra: pip install -e '.[ray]')")
@pytest.mark.slow
def test_smoke_suite_on_a_local_ray_instance(smoke_run, tmp_path):
    reference, status, _ = smoke_run
    out = tmp_path / "ray"
    assert run_command.run("smoke", out=str(out), executor="ray", workers=2) == 0
    assert digest(out) == digest(reference)
