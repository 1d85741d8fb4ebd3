"""skill_envs: Gymnasium environments and a benchmark for translating skills between robots.

``import skill_envs`` registers the environments::

    import gymnasium as gym
    import skill_envs

    env = gym.make("SkillEnvs/Push-Sawyer-v0")
"""

from skill_envs.registration import LOW_LEVEL_IDS, register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["LOW_LEVEL_IDS", "__version__", "register_envs"]
