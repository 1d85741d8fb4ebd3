"""Shared test setup: headless rendering before MuJoCo (or robosuite) is first imported."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
