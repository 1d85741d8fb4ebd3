"""Directed tasks: skill programs over the repertoire (:mod:`skill_envs.repertoire`) in a low-level scene.

A :class:`DirectedTask` names a task, the scene env it runs in (``scene.format(robot=...)``), a function
that builds its skill sequence from the episode's start state, and its own success test over the
episode's :class:`Trace`. :class:`ProgramRunner` executes one program step by step (``act`` / ``skill``,
like :class:`~skill_envs.expert.ScriptedExpert`); :func:`skill_envs.demos.record_program_demo` records it.

``ROBOT_TASKS`` lists each robot's task repertoire; the lists intersect but differ, as the paper's
corpora (MIME for Baxter, Roboturk for Sawyer) do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from skill_envs.expert import OPEN, ExpertConfig
from skill_envs.repertoire import (
    Descend,
    Grasp,
    Lift,
    Place,
    Reach,
    Retreat,
    ReturnToRest,
    RotateWrist,
    Skill,
    SkillContext,
    Slide,
    push_approach,
    push_skills,
)

ONE_BLOCK = "SkillEnvs/Reach-{robot}-v0"
TWO_BLOCKS = "SkillEnvs/Push-{robot}-v0"
FAR_BLOCKS = "SkillEnvs/Slide-{robot}-v0"
MAX_PROGRAM_STEPS = 400
"""Time limit of the scene env a program runs in (its skills' ``max_steps`` bound it well below)."""


@dataclass
class Trace:
    """What a program's success test sees: per recorded state (``T + 1``), table frame."""

    eef: np.ndarray  # (T + 1, 3)
    objects: np.ndarray  # (T + 1, n_boxes, 3)
    yaw: np.ndarray  # (T + 1,) wrist yaw (rad, world)
    home_gap: np.ndarray  # (T + 1,) largest |joint - home| (rad)
    skills: list[str] = field(default_factory=list)  # skill name per step


@dataclass(frozen=True)
class DirectedTask:
    """A directed task: ``build(ctx, rng)`` returns its skill sequence (``rng`` is ``None`` unless the
    demo is varied), ``success(trace)`` its own success test, run in the scene ``env_id(robot)``."""

    name: str
    scene: str
    build: Callable[[SkillContext, np.random.Generator | None], list[Skill]]
    success: Callable[[Trace], bool]
    description: str = ""

    def env_id(self, robot: str) -> str:
        return self.scene.format(robot=robot)


class ProgramRunner:
    """Runs a directed task's skill program; ``skill`` is the name of the skill that chose the last action
    and ``segment`` the index of its skill instance (each skill of the program is one or more instances,
    :class:`~skill_envs.repertoire.Skill`)."""

    def __init__(self, task: DirectedTask, env, config: ExpertConfig | None = None, rng=None):
        self.task = task
        self.ctx = SkillContext(env, config)
        self.skills = list(task.build(self.ctx, rng))
        self._index = -1
        self.skill = self.skills[0].name
        self.segment = 0
        self._instance: tuple[int, int] | None = None  # (program position, instance) of the last step
        self._current: Skill | None = None

    def act(self, obs=None) -> np.ndarray | None:
        """The next action, or ``None`` once the last skill has finished."""
        while self._current is None or self._current.finished(self.ctx):
            self._index += 1
            if self._index >= len(self.skills):
                return None
            self._current = self.skills[self._index]
            self._current.start(self.ctx)
        action = self._current.step_action(self.ctx)
        instance = (self._index, self._current.instance)
        if self._instance is not None and instance != self._instance:
            self.segment += 1
        self.skill, self._instance = self._current.name, instance
        return action


def observe(env) -> tuple[np.ndarray, np.ndarray, float, float]:
    """One :class:`Trace` row: end-effector position, object positions, wrist yaw, largest joint gap to home."""
    env = env.unwrapped
    x = env.data.site_xmat[env.robot.ee_site].reshape(3, 3)[:, 0]
    gap = float(np.abs(env.robot.spec.home - env.robot.joint_positions(env.data)).max())
    return env.eef_pos().copy(), env.object_positions().copy(), math.atan2(x[1], x[0]), gap


# ------------------------------------------------------------------------------------------ tests
def _lifted(trace: Trace, block: int = 0, height: float = 0.05) -> bool:
    return bool((trace.objects[:, block, 2] - trace.objects[0, block, 2]).max() > height)


def _moved(trace: Trace, direction, distance: float = 0.04, block: int = 0) -> bool:
    d = (trace.objects[-1, block] - trace.objects[0, block])[:2]
    u = np.asarray(direction, dtype=np.float64)
    return bool(d @ u > distance and abs(d[0] * u[1] - d[1] * u[0]) < d @ u)


def _rested(trace: Trace) -> bool:
    return bool(trace.home_gap[-1] < 0.08)


def _reached(trace: Trace, block: int = 0, tol: float = 0.05) -> bool:
    return bool(np.linalg.norm(trace.eef - trace.objects[:, block], axis=1).min() < tol)


def _rotated(trace: Trace, angle: float = math.radians(20)) -> bool:
    turn = np.abs((trace.yaw - trace.yaw[0] + np.pi) % (2 * np.pi) - np.pi)
    return bool(turn.max() > angle)


def _near_green(trace: Trace, tol: float = 0.05, xy: bool = False) -> bool:
    diff = trace.objects[-1, 0] - trace.objects[-1, 1]
    return bool(np.linalg.norm(diff[:2] if xy else diff) < tol)


def _placed_beside(trace: Trace) -> bool:
    start = np.linalg.norm((trace.objects[0, 0] - trace.objects[0, 1])[:2])
    end = np.linalg.norm((trace.objects[-1, 0] - trace.objects[-1, 1])[:2])
    on_table = trace.objects[-1, 0, 2] < 0.03
    return bool(_lifted(trace) and on_table and end < 0.08 and end < start - 0.02)


def _stacked(trace: Trace) -> bool:
    red, green = trace.objects[-1, 0], trace.objects[-1, 1]
    return bool(np.linalg.norm((red - green)[:2]) < 0.025 and red[2] - green[2] > 0.03)


# --------------------------------------------------------------------------------------- programs
def _sign(rng) -> float:
    return 1.0 if rng is None else float(rng.choice((-1.0, 1.0)))


def _green(ctx: SkillContext) -> np.ndarray:
    return ctx.objects()[1]


def _next_to_green(ctx: SkillContext) -> np.ndarray:
    """6.5 cm from green's centre on the side of red's start (the blocks end side by side; their yaws
    differ, so closer in the held block's corner can land on green's)."""
    red, green = ctx.objects()[0][:2], ctx.objects()[1][:2]
    u = (red - green) / max(np.linalg.norm(red - green), 1e-9)
    return green + 0.065 * u


def _pick(block: int = 0) -> list[Skill]:
    return [Reach(block), Grasp(block), Lift()]


def _build_reach_and_return(ctx, rng):
    return [Reach(0, height=0.10, align=False), Descend(0.03, gripper=OPEN, block=0), ReturnToRest()]


def _build_lift_block(ctx, rng):
    start = ctx.objects()[0][:2].copy()
    return [*_pick(), Place(lambda c: start), Retreat(), ReturnToRest()]


def _build_pick_place(ctx, rng):
    return [*_pick(), Place(_next_to_green), Retreat(), ReturnToRest()]


def _build_stack(ctx, rng):
    return [*_pick(), Place(_green, height=0.075), Retreat(), ReturnToRest()]


def _inward(y: float) -> float:
    """+1 / -1: the sense along y toward the table's centre line (left of it from y = 0)."""
    return -1.0 if y > 0.02 else 1.0


def _build_relocate(ctx, rng):
    """Pick the block and put it down 8 cm toward the table's centre line (y = 0)."""
    start = ctx.objects()[0][:2].copy()
    goal = start + (0.0, 0.08 * _inward(start[1]))
    return [*_pick(), Place(lambda c: goal), Retreat(), ReturnToRest()]


def _push_program(name: str):
    def build(ctx, rng):
        return [*push_skills(name), Lift(height=0.10), ReturnToRest()]

    return build


def _twice(name: str):
    def build(ctx, rng):
        return [*push_skills(name, distance=0.05), *push_skills(name, distance=0.05), ReturnToRest()]

    return build


TURN_DEGREES = {"Sawyer": 30.0}
"""Wrist turn of the rotate_wrist programs per robot (default 40): the wrist-roll servo turns about 2
degrees per step, so Sawyer's turn fits one 12-16-step skill instance; Baxter's (slower) turns 40 degrees
in two."""


def _turn(ctx, rng) -> RotateWrist:
    return RotateWrist(_sign(rng) * math.radians(TURN_DEGREES.get(ctx.env.robot.name, 40.0)))


def _build_reach_and_twist(ctx, rng):
    return [Reach(0, height=0.08, align=False), _turn(ctx, rng), ReturnToRest()]


def _build_rotate_and_reach(ctx, rng):
    return [_turn(ctx, rng), Reach(0, height=0.05, align=False), ReturnToRest()]


def _build_rotate_and_lift(ctx, rng):
    start = ctx.objects()[0][:2].copy()
    return [*_pick(), _turn(ctx, rng), Place(lambda c: start), Retreat(), ReturnToRest()]


def _build_push_to_green(ctx, rng):
    red, green = ctx.objects()[0][:2], ctx.objects()[1][:2]
    return [
        *push_approach(green - red),
        Slide(_green),
        Slide(_green),
        Lift(height=0.10),
        ReturnToRest(),
    ]


def _build_slide_to_green(ctx, rng):
    red, green = ctx.objects()[0][:2], ctx.objects()[1][:2]
    return [
        *push_approach(green - red),
        Slide(_green),
        Slide(_green),
        Slide(_green),
        Lift(height=0.10),
        ReturnToRest(),
    ]


DIRECTED_TASKS: dict[str, DirectedTask] = {
    t.name: t
    for t in (
        DirectedTask("reach_and_return", ONE_BLOCK, _build_reach_and_return,
                     lambda tr: _reached(tr) and _rested(tr), "reach the block, then return to rest"),
        DirectedTask("lift_block", ONE_BLOCK, _build_lift_block, _lifted,
                     "pick the block up > 5 cm and put it back"),
        DirectedTask("relocate", ONE_BLOCK, _build_relocate,
                     lambda tr: _lifted(tr) and _moved(tr, (0.0, _inward(tr.objects[0, 0, 1])), 0.05),
                     "pick the block and put it down 8 cm toward the centre line"),
        DirectedTask("push_left", ONE_BLOCK, _push_program("push_left"), lambda tr: _moved(tr, (0, 1)),
                     "push the block > 4 cm left (+y)"),
        DirectedTask("push_right", ONE_BLOCK, _push_program("push_right"), lambda tr: _moved(tr, (0, -1)),
                     "push the block > 4 cm right (-y)"),
        DirectedTask("push_forward", ONE_BLOCK, _push_program("push_forward"), lambda tr: _moved(tr, (1, 0)),
                     "push the block > 4 cm forward (+x)"),
        DirectedTask("push_left_twice", ONE_BLOCK, _twice("push_left"),
                     lambda tr: _moved(tr, (0, 1), 0.08), "two left pushes, > 8 cm in all"),
        DirectedTask("push_right_twice", ONE_BLOCK, _twice("push_right"),
                     lambda tr: _moved(tr, (0, -1), 0.08), "two right pushes, > 8 cm in all"),
        DirectedTask("reach_and_twist", ONE_BLOCK, _build_reach_and_twist,
                     lambda tr: _reached(tr, tol=0.09) and _rotated(tr) and _rested(tr),
                     "reach above the block, yaw the wrist there, return to rest"),
        DirectedTask("rotate_and_reach", ONE_BLOCK, _build_rotate_and_reach,
                     lambda tr: _rotated(tr) and _reached(tr, tol=0.06), "yaw the wrist, reach the block, rest"),
        DirectedTask("rotate_and_lift", ONE_BLOCK, _build_rotate_and_lift,
                     lambda tr: _lifted(tr) and _rotated(tr), "pick the block, turn it, put it back"),
        DirectedTask("pick_place", TWO_BLOCKS, _build_pick_place, _placed_beside,
                     "put red down on the table next to green (centres within 8 cm, 2 cm closer than at the start)"),
        DirectedTask("stack", TWO_BLOCKS, _build_stack, _stacked, "put red onto green"),
        DirectedTask("push_to_green", TWO_BLOCKS, _build_push_to_green, lambda tr: _near_green(tr, 0.06),
                     "push red against green"),
        DirectedTask("slide_to_green", FAR_BLOCKS, _build_slide_to_green, lambda tr: _near_green(tr, 0.06),
                     "slide red over 22-30 cm to green"),
    )
}

ROBOT_TASKS: dict[str, list[str]] = {
    "Sawyer": [
        "reach_and_return", "lift_block", "pick_place", "stack", "push_left", "push_right", "push_forward",
        "rotate_and_reach", "rotate_and_lift",
    ],
    "BaxterLeft": [
        "reach_and_return", "reach_and_twist", "lift_block", "relocate", "pick_place", "stack", "push_left",
        "push_right", "push_forward", "push_left_twice", "rotate_and_reach", "rotate_and_lift",
    ],
    "BaxterRight": [
        "reach_and_return", "reach_and_twist", "lift_block", "relocate", "pick_place", "stack", "push_left",
        "push_right", "push_forward", "push_right_twice", "rotate_and_reach", "rotate_and_lift",
    ],
}
"""Each robot's directed tasks (``push_to_green`` and ``slide_to_green`` are registered but left out:
their long pushes toward a goal succeed too rarely yet)."""
