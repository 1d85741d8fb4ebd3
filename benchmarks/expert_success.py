"""Scripted-expert success rate on every low-level env (target: >= 95% over 100 seeded episodes each).

    python -m benchmarks.expert_success --episodes 100 --out runs/expert/expert_success.json
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import skill_envs
from benchmarks.leaderboard_sections import atomic_write_json
from skill_envs.expert import ScriptedExpert


@dataclass
class ExpertBenchmarkConfig:
    """What to evaluate and where to write the raw results."""

    episodes: int = 100
    """Seeded episodes per env (seeds 0 .. episodes-1)."""
    env_ids: list[str] = field(default_factory=lambda: list(skill_envs.LOW_LEVEL_IDS))
    """Env ids to evaluate."""
    out: str = "runs/expert/expert_success.json"
    """Raw per-episode results (JSON, written atomically)."""


def run_episode(env: gym.Env, seed: int) -> dict:
    """One expert episode; success is ``info["is_success"]`` at the last step."""
    obs, info = env.reset(seed=seed)
    expert = ScriptedExpert(env)
    total, steps, first_success = 0.0, 0, None
    while True:
        obs, reward, terminated, truncated, info = env.step(expert.act(obs))
        total += reward
        steps += 1
        if info["is_success"] and first_success is None:
            first_success = steps
        if terminated or truncated:
            break
    return {
        "seed": seed,
        "success": bool(info["is_success"]),
        "return": total,
        "steps": steps,
        "first_success_step": first_success,
        "final_skill": expert.skill,
    }


def evaluate(config: ExpertBenchmarkConfig) -> dict:
    """Per-env raw episode results and success rates."""
    results = {}
    for env_id in config.env_ids:
        env = gym.make(env_id)
        episodes = [run_episode(env, seed) for seed in tqdm(range(config.episodes), desc=env_id, leave=False)]
        env.close()
        results[env_id] = {
            "success_rate": float(np.mean([e["success"] for e in episodes])),
            "episodes": episodes,
        }
    return {"config": asdict(config), "results": results}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``skill-bench expert`` / ``python -m benchmarks.expert_success``."""
    parser.add_argument("--episodes", type=int, default=ExpertBenchmarkConfig.episodes, help="seeded episodes per env")
    parser.add_argument("--env-ids", nargs="*", default=None, help="env ids (default: all nine)")
    parser.add_argument("--out", default=ExpertBenchmarkConfig.out, help="raw results JSON")


def run(args: argparse.Namespace) -> dict:
    """Evaluate, write the raw JSON atomically and print one line per env."""
    if args.episodes < 1:
        raise ValueError(f"--episodes={args.episodes}; pass at least 1")
    config = ExpertBenchmarkConfig(episodes=args.episodes, out=args.out)
    if args.env_ids:
        config.env_ids = args.env_ids
    payload = evaluate(config)
    atomic_write_json(config.out, payload)
    for env_id, result in payload["results"].items():
        print(f"{env_id:34s} success {result['success_rate']:.1%} over {config.episodes} episodes")
    return payload


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    main()
