"""Speed of density-translator training: iterations per second against a bare MLP anchor, in one run.

Target (DESIGN.md): 8,000 iterations (batch 32, 500 kernels) <= 60 s per pair on 2 cores. The anchor is the
same number of Adam steps on the translator MLP alone (forward + backward of a batch of the size the
density step pushes through the network: ``batch`` + ``n_kernels`` tuples, i.e. 2 * (32 + 500) skills), so
the ratio ``density / anchor`` says what the GMM terms cost on top of the network. No timed asserts: this
script reports numbers; the 60 s target is judged from its output.

    python -m benchmarks.speed.translator_speed --iterations 8000 --out runs/translator_speed.json
"""

from __future__ import annotations

import argparse
import json
import shlex
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from agents.translators.density import DensityConfig, train_density
from agents.translators.synthetic import synthetic_pair
from skill_envs.translators import MLPTranslator


def anchor_seconds(iterations: int, rows: int, z_dim: int = 16, seed: int = 0) -> float:
    """Wall time of ``iterations`` Adam steps of the bare MLP on ``rows`` inputs (a squared-output loss)."""
    net = MLPTranslator("a", "b", z_dim, seed=seed)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-4, fused=True)
    x = torch.randn(rows, z_dim, generator=torch.Generator().manual_seed(seed))
    start = time.perf_counter()
    for _ in range(iterations):
        loss = net(x).square().mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return time.perf_counter() - start


def measure(iterations: int = 8000, batch_size: int = 32, n_kernels: int = 500, trajectories: int = 300,
            threads: int = 1) -> dict[str, Any]:
    """Times density training and the anchor in the same process; returns raw numbers."""
    torch.set_num_threads(threads)
    pair = synthetic_pair(n_trajectories=trajectories, seed=0)
    config = DensityConfig(iterations=iterations, batch_size=batch_size, n_kernels=n_kernels, log_every=0)
    anchor = anchor_seconds(iterations, 2 * (batch_size + n_kernels))
    start = time.perf_counter()
    result = train_density(pair.source.without_labels(), pair.target.without_labels(), config)
    density = time.perf_counter() - start
    anchor_after = anchor_seconds(iterations, 2 * (batch_size + n_kernels))  # load drift check
    anchor_mean = 0.5 * (anchor + anchor_after)
    return {
        "config": asdict(config),
        "threads": threads,
        "density_seconds": density,
        "density_iterations_per_second": iterations / density,
        "anchor_seconds": [anchor, anchor_after],
        "anchor_iterations_per_second": iterations / anchor_mean,
        "ratio_density_over_anchor": density / anchor_mean,
        "seconds_per_8000_iterations": density * 8000 / iterations,
        "target_seconds_per_8000": 60.0,
        "objective": result.restarts[0].objective,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the translator speed benchmark."""
    parser.add_argument("--iterations", type=int, default=8000, help="training iterations to time")
    parser.add_argument("--batch-size", type=int, default=32, help="batch size")
    parser.add_argument("--n-kernels", type=int, default=500, help="kernels per GMM")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, default=None, help="raw JSON results file")


def run_from_args(args: argparse.Namespace, argv: list[str]) -> int:
    """Runs :func:`measure`, prints a summary, writes ``--out``."""
    report = measure(args.iterations, args.batch_size, args.n_kernels, threads=args.threads)
    report["command"] = shlex.join(argv)
    print(
        f"density: {report['density_iterations_per_second']:.0f} it/s ({report['density_seconds']:.1f} s for "
        f"{args.iterations}; {report['seconds_per_8000_iterations']:.1f} s per 8000, target <= 60 s); "
        f"bare MLP anchor {report['anchor_iterations_per_second']:.0f} it/s; "
        f"ratio {report['ratio_density_over_anchor']:.2f}x"
    )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2))
    return 0

