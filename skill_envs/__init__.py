"""skill_envs: Gymnasium environments and a benchmark for translating skills between robots.

``import skill_envs`` registers the environments::

    import gymnasium as gym
    import skill_envs

    env = gym.make("SkillEnvs/Push-Sawyer-v0")
"""

import os

# MuJoCo picks its OpenGL backend when it is first imported: on a machine without a display, offscreen
# rendering needs OSMesa (Debian's libosmesa6). A MUJOCO_GL the user set (egl, glfw) is kept.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "osmesa"

from skill_envs.registration import LOW_LEVEL_IDS, SKILL_IDS, register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()

__all__ = ["LOW_LEVEL_IDS", "SKILL_IDS", "__version__", "register_envs"]
