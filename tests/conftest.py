"""Shared test setup.

No rendering backend is forced here: the first render picks one (``skill_envs.rendering``): MUJOCO_GL if it
is set, else the first of EGL, OSMesa and GLFW that works on this machine.
"""
