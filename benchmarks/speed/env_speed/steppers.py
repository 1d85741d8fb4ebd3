"""The simulations the env speed benchmark times: a :class:`Stepper` per kind of case (Gymnasium env, vector
env, bare ``mj_step``, robosuite), and the robosuite reference envs with JOINT_POSITION arm controllers."""

from __future__ import annotations

import logging
import os
import time
from functools import partial
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from skill_envs.scene import N_SUBSTEPS


class Stepper:
    """Advances a simulation by env-steps. :func:`measure` calls ``begin()`` once per measurement, then
    ``prepare(n)`` (untimed: e.g. draws the ``n`` random actions) before each ``run(n)`` (timed)."""

    def begin(self) -> None:
        """Called once at the start of every measurement (before the warm-up)."""

    def prepare(self, n: int) -> None:
        """Untimed work for the next ``run(n)``."""

    def run(self, n: int) -> tuple[int, int]:
        """Advance ``n`` env-steps; return ``(env_steps_done, resets)``."""
        raise NotImplementedError

    def cpu_seconds(self) -> float:
        """CPU time used so far by the processes doing the work (here: this one)."""
        return time.process_time()

    def close(self) -> None:
        """Release the simulation."""


class GymStepper(Stepper):
    """A Gymnasium env driven by random actions from its seeded action space, reset when an episode ends."""

    def __init__(self, env, seed: int):
        self.env = env
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.actions: list = []

    def prepare(self, n: int) -> None:
        sample = self.env.action_space.sample
        self.actions = [sample() for _ in range(n)]

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions[:n]:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
                resets += 1
        return n, resets

    def close(self) -> None:
        self.env.close()


class VectorStepper(GymStepper):
    """A Gymnasium vector env (it autoresets itself); ``run(n)`` does ``n // num_envs`` vector steps."""

    def __init__(self, vec_env, seed: int):
        super().__init__(vec_env, seed)
        self.num_envs = vec_env.num_envs

    def prepare(self, n: int) -> None:
        super().prepare(max(1, n // self.num_envs))

    def cpu_seconds(self) -> float:
        """This process's CPU time plus its worker processes' (read from ``/proc``; Linux only)."""
        return time.process_time() + sum(_proc_cpu_seconds(p.pid) for p in getattr(self.env, "processes", []))

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions:
            _, _, terminated, truncated, _ = env.step(action)
            resets += int(np.count_nonzero(terminated | truncated))
        return len(self.actions) * self.num_envs, resets


def _proc_cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` from ``/proc/<pid>/stat`` (0.0 where unavailable)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


class BareStepper(Stepper):
    """``mj_step(model, data, nstep=N_SUBSTEPS)`` on an env's own model, driving the arm like the env does.

    Each step writes the servo targets ``qpos + action_scale * action`` (seeded uniform actions, clipped to
    the joint limits) and calls ``mj_step`` once: the same physics as the env under random actions, with
    none of its observation, reward or checking work. The state is restored to the reset snapshot every
    ``episode_steps`` steps, as the env resets. This is the ceiling the env is compared with.
    """

    def __init__(self, env, seed: int = 0):
        unwrapped = env.unwrapped
        self.model = unwrapped.model
        self.data = mujoco.MjData(self.model)
        data = unwrapped.data
        self.snapshot = (data.qpos.copy(), data.qvel.copy(), data.ctrl.copy())
        robot = unwrapped.robot
        self.qpos_idx, self.act_idx = robot.qpos_idx, robot.arm_act_idx
        self.lower, self.upper = robot.joint_limits[:, 0].copy(), robot.joint_limits[:, 1].copy()
        self.scale = unwrapped.action_scale
        self.episode_steps = unwrapped.task.max_episode_steps
        self.rng = np.random.default_rng(seed)
        self.deltas = np.empty((0, len(self.qpos_idx)))

    def prepare(self, n: int) -> None:
        self.deltas = self.scale * self.rng.uniform(-1.0, 1.0, size=(n, len(self.qpos_idx)))

    def begin(self) -> None:
        data = self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = self.snapshot
        mujoco.mj_forward(self.model, data)

    def run(self, n: int) -> tuple[int, int]:
        return n, sum(self.step_at(k) for k in range(n))

    def step_at(self, k: int) -> int:
        """Step ``k`` of the prepared ones (restoring the reset state first at an episode's start); 1 if it
        reset."""
        reset = int(k > 0 and k % self.episode_steps == 0)
        if reset:
            self.begin()
        data = self.data
        data.ctrl[self.act_idx] = np.minimum(np.maximum(data.qpos[self.qpos_idx] + self.deltas[k], self.lower),
                                             self.upper)
        mujoco.mj_step(self.model, data, nstep=N_SUBSTEPS)
        return reset


class ThreadedBareStepper(Stepper):
    """``threads`` :class:`BareStepper` of one env's model, each on its own ``MjData`` and thread: the physics
    a vector env of ``threads`` sub-envs on a thread pool can at best run, with none of its Python.

    Free-running (``lockstep=False``), each thread runs its ``n // threads`` steps without waiting for the
    others: the machine's scaling of ``mj_step`` over threads. In lockstep, every step is one
    :class:`~skill_envs.envs.vector.pool.Pool` call that steps each ``MjData`` once and waits for all of them,
    as the native vector env's step does: that scaling less the cost of the per-step hand-off and of the
    threads waiting for the slowest.
    """

    def __init__(self, env, threads: int, seed: int = 0, lockstep: bool = False):
        from skill_envs.envs.vector.pool import Pool

        if threads < 1:
            raise ValueError(f"threads={threads!r}; expected an int >= 1")
        self.parts = [BareStepper(env, seed + i) for i in range(threads)]
        self.pool, self.lockstep, self.per_thread = Pool(threads, threads), lockstep, 0

    def begin(self) -> None:
        for part in self.parts:
            part.begin()

    def prepare(self, n: int) -> None:
        self.per_thread = max(1, n // len(self.parts))
        for part in self.parts:
            part.prepare(self.per_thread)

    def run(self, n: int) -> tuple[int, int]:
        parts, m, resets = self.parts, self.per_thread, [0] * len(self.parts)

        def whole(i: int) -> None:
            resets[i] = parts[i].run(m)[1]

        def one_step(k: int, i: int) -> None:
            resets[i] += parts[i].step_at(k)

        rows = range(len(parts))
        if self.lockstep:
            for k in range(m):
                self.pool.run(partial(one_step, k), rows)
        else:
            self.pool.run(whole, rows)
        return m * len(parts), sum(resets)

    def close(self) -> None:
        self.pool.close()


class RobosuiteStepper(Stepper):
    """A robosuite env driven by uniform random actions from a seeded generator, reset when done."""

    def __init__(self, env, seed: int):
        self.env = env
        self.low, self.high = env.action_spec
        self.rng = np.random.default_rng(seed)
        self.actions = np.empty((0, len(self.low)))
        self.env.reset()

    def prepare(self, n: int) -> None:
        self.actions = self.rng.uniform(self.low, self.high, size=(n, len(self.low)))

    def run(self, n: int) -> tuple[int, int]:
        env, resets = self.env, 0
        for action in self.actions[:n]:
            _, _, done, _ = env.step(action)
            if done:
                env.reset()
                resets += 1
        return n, resets

    def close(self) -> None:
        self.env.close()


def robot_of(env_id: str) -> str:
    """``"SkillEnvs/Push-BaxterLeft-v0"`` -> ``"BaxterLeft"``."""
    try:
        return env_id.split("/", 1)[1].rsplit("-v", 1)[0].split("-", 1)[1]
    except IndexError:
        raise ValueError(f"{env_id!r} is not a SkillEnvs/<Task>-<Robot>-v0 id") from None


def robosuite_model_of(robot: str) -> str:
    """The robosuite robot model behind one of our robots: ``BaxterLeft`` -> ``Baxter``."""
    return "Baxter" if robot.startswith("Baxter") else robot


def model_label(env) -> str:
    """A name for an env's compiled model: robot model name plus its boxes, e.g. ``Sawyer[red,green]``."""
    unwrapped = env.unwrapped
    boxes = ",".join(b.name for b in unwrapped.task.boxes)
    return f"mj_step:{unwrapped.robot_spec.name}[{boxes}]"


def _quiet_robosuite() -> None:
    """Only robosuite's errors on its log (not its start-up notices)."""
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)


def joint_position_controller_config() -> dict[str, Any]:
    """robosuite's BASIC composite controller with every arm part switched to JOINT_POSITION (grippers kept)."""
    _quiet_robosuite()
    # robosuite is imported here, not at the top: only the robosuite reference rows need it, and `import
    # robosuite` takes 0.4-0.6 s on top of skill_envs (measured here, 2 shared cores).
    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    config = load_composite_controller_config(controller="BASIC")
    for part in ("right", "left"):
        arm = load_part_controller_config(default_controller="JOINT_POSITION")
        arm["gripper"] = config["body_parts"].get(part, {}).get("gripper", {"type": "GRIP"})
        config["body_parts"][part] = arm
    return config


def make_robosuite_env(env_name: str, robots: str, seed: int):
    """robosuite's own ``env_name`` with JOINT_POSITION arms at 20 Hz, no rendering, no cameras."""
    _quiet_robosuite()
    import robosuite  # here, not at the top: 0.4-0.6 s, only the robosuite rows need it (see above)

    env = robosuite.make(
        env_name,
        robots=robots,
        controller_configs=joint_position_controller_config(),
        control_freq=20,
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        seed=seed,
    )
    _quiet_robosuite()
    return env
