"""skill_envs: Gymnasium environments and a benchmark for translating skills between robots.

``import skill_envs`` registers the environments::

    import gymnasium as gym
    import skill_envs

    env = gym.make("SkillEnvs/Push-Sawyer-v0")
"""

# Rendering picks MuJoCo's OpenGL backend at the first render (skill_envs.rendering): MUJOCO_GL if you
# set it, else the first of EGL, OSMesa and GLFW that works here. Noted before robosuite can set MUJOCO_GL.
from skill_envs.rendering import mark_at_import

mark_at_import()

from skill_envs.registration import LOW_LEVEL_IDS, SKILL_IDS, register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()

__all__ = ["LOW_LEVEL_IDS", "SKILL_IDS", "__version__", "register_envs"]
