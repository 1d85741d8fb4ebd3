"""The learners of skill_envs: skill learning, translator training, hierarchical RL (later issues)."""
