"""The harness of skill_envs: speed benchmarks, metrics, suites, the leaderboard writer and the CLI."""
