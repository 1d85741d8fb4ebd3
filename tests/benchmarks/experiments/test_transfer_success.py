"""The success table of Table 2 from raw cell results: rates, intervals, retention and the target counts."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.experiments.transfer import METHODS, table2_section
from benchmarks.experiments.transfer.report import finetune_beats_both, retention


def _cell(root: Path, pair: str, task: str, translator: str, seed: int, rates: dict[str, float], n: int = 10,
          methods_run: tuple[str, ...] = METHODS):
    source, target = pair.split("->")
    methods = {}
    for method in methods_run:
        k = round(rates.get(method, 0.0) * n)
        successes = [1.0] * k + [0.0] * (n - k)
        methods[method] = {"successes": successes, "returns": [float(s) for s in successes],
                           "mean_return": k / n, "std_return": 0.0, "success_rate": k / n, "curve": []}
    results = {"cell": {"pair": pair, "source": source, "target": target, "task": task, "seed": seed,
                        "translator": translator},
               "config": {"source_episodes": 500, "hrl_episodes": 500, "finetune_episodes": 50,
                          "finetune_value_warmup": 0, "episodes_per_update": 10, "eval_episodes": n},
               "machine": {"git_commit": "abc", "git_dirty": False}, "methods": methods}
    path = root / "cells" / f"{source}-to-{target}" / task / translator / f"seed{seed}" / "results.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results))


def test_success_rows_retention_and_counts(tmp_path):
    pair = "BaxterRight->BaxterLeft"
    ours = {"source": 1.0, "hrl": 0.2, "zero_shot": 0.9, "zero_shot_open_loop": 0.5, "finetune": 1.0}
    for seed in (0, 1, 2):
        _cell(tmp_path, pair, "Reach", "density", seed, ours)
        _cell(tmp_path, pair, "Reach", "cyclegan", seed, {**ours, "zero_shot": 0.3})
        _cell(tmp_path, pair, "Push", "density", seed, {"source": 0.5, "zero_shot": 0.2})  # below the target
        _cell(tmp_path, pair, "Slide", "density", seed, {})  # nothing solved: checks not counted
    body = table2_section(tmp_path)
    assert body.index("### Success") < body.index("### Returns")
    assert f"| {pair} | Reach | density | 3 × 10 | 100% [100%, 100%] | 20% [20%, 20%] | 90% [90%, 90%] |" in body
    assert "| 90% ✓ |" in body and "| 40% ✗ |" in body  # Reach retention 0.9 >= 0.8, Push 0.2 / 0.5 < 0.8
    density = next(line for line in body.splitlines() if line.startswith("- `density`: retention"))
    assert "retention ≥ target (80% BaxterRight→BaxterLeft, 60% the Sawyer pairs) in 1 of 2 rows" in density
    assert "zero-shot ≥ HRL in 2 of 2" in density  # Reach 90 >= 20, Push 20 >= 0; Slide 0 = 0 not counted
    assert "fine-tune ≥ HRL in 1 of 1" in density  # Push and Slide: fine-tune and HRL both 0%, not counted
    assert "retention ≥ 2 × the best baseline translator's in 1 of 1" in density  # 0.9 >= 2 x 0.3
    cyclegan = next(line for line in body.splitlines() if line.startswith("- `cyclegan`: retention"))
    assert "2 × the best baseline" not in cyclegan


def test_retention_needs_a_source_that_succeeds():
    assert retention({"source": {"mean": 0.0}, "zero_shot": {"mean": 0.5}}) is None
    assert retention({"source": {"mean": 0.5}, "zero_shot": None}) is None
    assert retention({"source": {"mean": 0.5}, "zero_shot": {"mean": 0.25}}) == 0.5


def test_intervals_widen_with_disagreeing_seeds(tmp_path):
    for seed, rate in enumerate((0.0, 0.5, 1.0)):
        _cell(tmp_path, "BaxterLeft->Sawyer", "Push", "density", seed, {"source": rate})
    body = table2_section(tmp_path)
    row = next(line for line in body.splitlines() if line.startswith("| BaxterLeft->Sawyer | Push | density | 3 × 10"))
    source = row.split(" | ")[4]
    assert source.startswith("50% [") and source != "50% [50%, 50%]"


def test_curves_evaluate_on_the_first_seeds_and_finals_on_all():
    import pytest

    from benchmarks.experiments.transfer import CellConfig
    from benchmarks.experiments.transfer.cell import episodes_to_reach_hrl_final

    config = CellConfig(source="BaxterRight", target="Sawyer", task="Reach", eval_episodes=100, curve_eval_episodes=20)
    assert config.curve_seeds == config.eval_seeds[:20] and len(config.eval_seeds) == 100
    assert CellConfig(source="BaxterRight", target="Sawyer", task="Reach", eval_episodes=5).curve_seeds == \
        CellConfig(source="BaxterRight", target="Sawyer", task="Reach", eval_episodes=5).eval_seeds
    with pytest.raises(ValueError, match="--curve-eval-episodes 0 must be >= 1"):
        CellConfig(source="BaxterRight", target="Sawyer", task="Reach", curve_eval_episodes=0)
    # the threshold is the HRL curve's last point (same seeds as every point), not the 100-seed final return
    curve = [{"episodes": 0, "mean_return": 1.0}, {"episodes": 250, "mean_return": 3.0},
             {"episodes": 500, "mean_return": 4.0}]
    methods = {"hrl": {"mean_return": 3.5, "curve": curve},
               "finetune": {"curve": [{"episodes": 0, "mean_return": 2.0}, {"episodes": 50, "mean_return": 4.5}]}}
    reach = episodes_to_reach_hrl_final(methods, config)
    assert reach["threshold_hrl_final_return"] == 4.0 and reach["hrl"] == 500 and reach["finetune"] == 50


def test_finetune_against_both_baselines_counts_and_can_fail(tmp_path):
    with_sac = (*METHODS, "sac_her", "sac_her_joint")
    rows = {"Reach": {"hrl": 0.2, "sac_her": 0.6, "sac_her_joint": 0.9, "finetune": 0.7},  # ≥ both: passes
            "Push": {"hrl": 0.1, "sac_her": 0.5, "finetune": 0.3},  # ≥ HRL but below SAC + HER: fails
            "Slide": {"sac_her_joint": 0.4}}  # HRL, SAC + HER and fine-tune all at 0%: not counted
    for task, rates in rows.items():
        for seed in (0, 1):
            _cell(tmp_path, "BaxterLeft->Sawyer", task, "density", seed, rates, methods_run=with_sac)
    body = table2_section(tmp_path)
    assert "| HRL | SAC+HER | SAC+HER (joint space) | Zero-shot |" in body and "| FT ≥ HRL & SAC+HER |" in body
    reach = next(line for line in body.splitlines() if line.startswith("| BaxterLeft->Sawyer | Reach | density"))
    assert "| 20% [20%, 20%] | 60% [60%, 60%] | 90% [90%, 90%] |" in reach and reach.endswith("| ✓ | ✓ |")
    push = next(line for line in body.splitlines() if line.startswith("| BaxterLeft->Sawyer | Push | density"))
    assert push.endswith("| ✓ | ✗ |")  # fine-tune ≥ HRL, not ≥ both
    slide = next(line for line in body.splitlines() if line.startswith("| BaxterLeft->Sawyer | Slide | density"))
    assert slide.endswith("| – | – |")
    summary = next(line for line in body.splitlines() if line.startswith("- `density`: retention"))
    assert "fine-tune ≥ HRL in 2 of 2" in summary
    assert "fine-tune ≥ both 500-episode baselines (SAC+HER and HRL) in 1 of 2 (target: 9 of 9)" in summary
    # a row without SAC + HER is not compared; cells without any baseline keep the table as it was
    assert finetune_beats_both({"finetune": {"mean": 0.5}, "hrl": {"mean": 0.1}, "sac_her": None}) is None
    assert finetune_beats_both({"finetune": {"mean": 0.0}, "hrl": {"mean": 0.0}, "sac_her": {"mean": 0.1}}) is False
    plain = tmp_path / "plain"
    _cell(plain, "BaxterLeft->Sawyer", "Reach", "density", 0, rows["Reach"])
    body = table2_section(plain)
    assert "SAC+HER" not in body and "fine-tune ≥ both" not in body
