"""Shared test setup.

No rendering backend is forced here: the first render picks one (``skill_envs.rendering``): MUJOCO_GL if it
is set, else the first of EGL, OSMesa and GLFW that works on this machine.

The suite runs on pytest-xdist's workers (``-n auto`` in pyproject's ``addopts``; ``-n 0`` runs it in one
process). Each worker gets its share of the CPUs for torch's intra-op threads: two workers with two threads
each on a 2-core machine wait on each other in every small product.
"""

import os

import torch

from skill_envs.envs.vector.pool import usable_cpus

_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
if _workers > 1:
    torch.set_num_threads(max(1, usable_cpus() // _workers))
