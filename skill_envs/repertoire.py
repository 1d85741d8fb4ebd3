"""Skill primitives: small closed-loop controllers over a low-level env, one per skill label.

Each :class:`Skill` reads the simulator (it is privileged, like :class:`~skill_envs.expert.ScriptedExpert`),
fixes its targets when it starts (:meth:`Skill.start`), then emits the env's 8-D action every step
(:meth:`Skill.act`) until its termination test holds (:meth:`Skill.done`) or ``max_steps`` pass. Its
``name`` is the ground-truth skill label of the steps it chose. Speeds and distances are chosen so that a
skill typically lasts 12-16 control steps at 20 Hz; longer motions are split into repeated skills, in the
program (two pushes) or by the skill itself: a skill whose motion is limited by a slow joint (a large
wrist turn, a long joint-space return) estimates after a few steps how long it will take
(:meth:`Skill.remaining_steps`, from its progress so far) and, when that is well over 16 steps, runs as
two or more *instances* of equal share (``Skill.instance`` counts them; each is a ground-truth segment).

Cartesian motion goes through :func:`skill_envs.ik.ik_delta` with the scripted expert's null-space
posture and body-clearance terms (the :class:`ScriptedExpert` instance is used as the motion backend):
``joint_gain`` times the IK displacement, divided by the env's action scale, scaled uniformly when any
joint command exceeds 1.

Example::

    env = gym.make("SkillEnvs/Reach-Sawyer-v0").unwrapped
    env.reset(seed=0)
    ctx = SkillContext(env)
    for skill in (Reach(0), Grasp(0), Lift()):
        skill.start(ctx)
        while not skill.finished(ctx):
            env.step(skill.step_action(ctx))  # ``skill.name`` labels this step

:class:`skill_envs.directed.ProgramRunner` does this for a directed task's skill program.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from skill_envs.expert import CLOSED, OPEN, ExpertConfig, ScriptedExpert
from skill_envs.ik import ik_delta

FINGERTIP_DROP = 0.0145
"""Fingertips hang this far below the grip site (m)."""
PUSH_HEIGHT = 0.03
"""Grip-site height above the table while pushing: the fingertips span the block's middle."""


def yaw_quat(yaw: float) -> np.ndarray:
    """Grip-site orientation pointing straight down with the finger axis (site x) at ``yaw`` (world)."""
    x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    return quat


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class SkillContext:
    """Per-episode state shared by the skills of one program: the env and its motion backend."""

    def __init__(self, env, config: ExpertConfig | None = None):
        self.env = env.unwrapped
        self.config = config or ExpertConfig()
        self.mover = ScriptedExpert(self.env, self.config)
        self.yaw = self.eef_yaw()  # commanded wrist yaw, kept between skills
        self.gripper = OPEN
        self.brake = 0.4  # commanded speed at most this fraction of the remaining distance ...
        self.min_speed = 0.004  # ... but at least this (m per step)
        self.push_across = False  # set by PushApproach: pushes turn the finger axis across the push

    # ------------------------------------------------------------------------------ sensing
    def eef(self) -> np.ndarray:
        return self.env.eef_pos().copy()

    def objects(self) -> np.ndarray:
        return self.env.object_positions().copy()

    def eef_yaw(self) -> float:
        x = self.env.data.site_xmat[self.env.robot.ee_site].reshape(3, 3)[:, 0]
        return math.atan2(x[1], x[0])

    def block_yaw(self, i: int) -> float:
        w, _, _, z = self.env.data.xquat[self.env.box_body_ids[i]]
        return 2.0 * math.atan2(z, w)

    def aligned_yaw(self, i: int) -> float:
        """Block ``i``'s face yaw (mod 90 degrees) nearest the commanded wrist yaw."""
        base = self.block_yaw(i)
        k = round((self.yaw - base) / (math.pi / 2))
        return base + k * math.pi / 2

    # ------------------------------------------------------------------------------ acting
    def move(self, target: np.ndarray, gripper: float, speed: float, yaw: float | None = None,
             yaw_rate: float = math.radians(8), brake: float | None = None) -> np.ndarray:
        """Action toward ``target`` (table frame), at most ``speed`` m this step, turning the wrist toward
        ``yaw`` (default: the commanded ``self.yaw``) by at most ``yaw_rate`` rad.

        As :meth:`ScriptedExpert._move` (IK step with its null-space posture and body clearance,
        ``joint_gain``, uniform scaling), except that the yaw is turned with the last (wrist-roll) joint,
        whose axis is the pointing-down gripper's: turning through IK drags the grip site off its path.
        """
        env, cfg = self.env, self.config
        eef = env.eef_pos()
        error = np.asarray(target, dtype=np.float64) - eef
        norm = np.linalg.norm(error)
        brake = self.brake if brake is None else brake
        speed = min(speed, max(self.min_speed, brake * norm))  # slow down near the target: the servos lag
        step = error if norm <= speed else error * (speed / norm)
        waypoint = eef + step + env.table_origin
        current = self.eef_yaw()
        q = env.robot.joint_positions(env.data)
        posture = q + cfg.posture_gain * (self.mover._posture - q) + self.mover._clearance_step()
        dq = ik_delta(env.model, env.data, env.robot, waypoint, yaw_quat(current), posture=posture,
                      posture_gain=1.0)
        _, jacr = env.robot.ee_jacobian(env.model, env.data)
        roll = jacr[2, -1]  # yaw rate per unit wrist-roll rate
        turn = float(np.clip(wrap((self.yaw if yaw is None else yaw) - current), -yaw_rate, yaw_rate))
        joints = cfg.joint_gain * dq / env.action_scale
        largest = np.abs(joints).max()
        if largest > 1.0:
            joints /= largest  # scale, don't clip: clipping joints one by one bends the Cartesian path
        if abs(roll) > 0.5:  # the roll leaves the grip site in place: added after the path's scaling
            joints[-1] = np.clip(joints[-1] + cfg.joint_gain * turn / roll / env.action_scale, -1.0, 1.0)
        return np.append(joints, gripper)


INSTANCE_STEPS = (12, 16)
"""Shortest and longest skill instance (steps) when a skill splits itself."""
ESTIMATE_AFTER = 5
"""Steps of an instance after which a skill estimates its remaining duration (the servos' lag is over)."""


class Skill:
    """Base class. Subclasses set ``name`` / ``max_steps`` and implement ``_start``, ``act`` and ``done``
    (and :meth:`remaining_steps` to split a long motion into instances)."""

    name: str = ""
    max_steps: int = 25
    min_steps: int = 1

    def start(self, ctx: SkillContext) -> None:
        self.steps = 0
        self.instance = 0
        self._instance_steps = 0
        self._instance_budget: int | None = None
        self._start(ctx)
        self._mark(ctx)

    def remaining_steps(self, ctx: SkillContext) -> float | None:
        """Expected steps until :meth:`done`, from the progress since :meth:`_mark` (None: unknown, the
        skill is not split)."""
        return None

    def _mark(self, ctx: SkillContext) -> None:
        """Record what :meth:`remaining_steps` measures progress from (at each instance's start)."""

    def _plan_split(self, ctx: SkillContext) -> None:
        """After ``ESTIMATE_AFTER`` steps of an instance: a step budget that splits the rest of the skill
        into instances of equal share, when it should last well over ``INSTANCE_STEPS[1]``."""
        remaining = self.remaining_steps(ctx)
        if remaining is None:
            return
        low, high = INSTANCE_STEPS
        total = self._instance_steps + min(remaining, self.max_steps - self.steps)
        if total > high + 2:
            self._instance_budget = int(np.clip(round(total / math.ceil(total / high)), low, high))

    def _start(self, ctx: SkillContext) -> None:
        pass

    def act(self, ctx: SkillContext) -> np.ndarray:
        raise NotImplementedError

    def done(self, ctx: SkillContext) -> bool:
        raise NotImplementedError

    def finished(self, ctx: SkillContext) -> bool:
        """Termination test or time-out (checked before each step)."""
        if self.steps >= self.max_steps:
            return True
        return self.steps >= self.min_steps and self.done(ctx)

    def step_action(self, ctx: SkillContext) -> np.ndarray:
        if self._instance_budget is not None and self._instance_steps >= self._instance_budget:
            remaining = self.remaining_steps(ctx)
            if remaining is not None and remaining <= INSTANCE_STEPS[0] / 2:
                self._instance_budget = self.max_steps  # nearly done: finish in this instance, no stub
            else:
                self.instance += 1  # the next instance re-measures its progress from here
                self._instance_steps, self._instance_budget = 0, None
                self._mark(ctx)
        elif self._instance_steps == ESTIMATE_AFTER and self._instance_budget is None:
            self._plan_split(ctx)
        self.steps += 1
        self._instance_steps += 1
        return self.act(ctx)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name})"


class MoveTo(Skill):
    """Move the grip site to a fixed point (table frame) at ``speed``; done within ``tolerance``."""

    def __init__(self, name: str, speed: float = 0.02, tolerance: float = 0.012, max_steps: int = 25,
                 settle: float = 0.004):
        self.name, self.speed, self.tolerance, self.max_steps = name, speed, tolerance, max_steps
        self.settle = settle  # largest end-effector motion (m per step) that counts as arrived

    def target(self, ctx: SkillContext) -> np.ndarray:
        raise NotImplementedError

    def _start(self, ctx):
        self._target = self.target(ctx)
        self._prev = ctx.eef()

    def act(self, ctx):
        self._prev = ctx.eef()  # done() compares with it: the motion of the step just taken
        return ctx.move(self._target, ctx.gripper, self.speed)

    def done(self, ctx):
        motion = np.linalg.norm(ctx.eef() - self._prev) if self.steps else np.inf
        return np.linalg.norm(ctx.eef() - self._target) < self.tolerance and motion < self.settle

    def _mark(self, ctx):
        self._mark_gap = float(np.linalg.norm(ctx.eef() - self._target))

    def remaining_steps(self, ctx):
        """The rest of the way at the rate so far, plus settling."""
        gap = float(np.linalg.norm(ctx.eef() - self._target))
        rate = (self._mark_gap - gap) / self._instance_steps
        return max(gap - self.tolerance, 0.0) / max(rate, 0.1 * self.speed) + 3.0


class Reach(MoveTo):
    """``reach``: above block ``block`` (``height`` over its centre, ``offset`` in xy), gripper open.

    With ``align`` the wrist turns (at most ``yaw_rate`` rad per step) to the block face nearest its
    commanded yaw, so that the fingers close on two faces; with ``yaw`` it turns by up to ``max_turn``
    toward that finger-axis direction (mod 180 degrees). Done within ``tolerance``, at rest, yaw within
    6 degrees (or after ``max_steps``, 28: the wrist turns only ~1.5-3 degrees per step)."""

    def __init__(self, block: int = 0, height: float = 0.08, offset=(0.0, 0.0), align: bool = True,
                 yaw_rate: float = math.radians(7), gripper: float | None = OPEN, yaw: float | None = None, **kw):
        super().__init__("reach", **kw)
        self.yaw, self.max_turn = yaw, math.radians(40)
        self.max_steps = max(self.max_steps, 28)
        self.block, self.height, self.offset, self.align = block, height, np.asarray(offset, float), align
        self.yaw_rate, self.gripper = yaw_rate, gripper

    def target(self, ctx):
        if self.gripper is not None:
            ctx.gripper = self.gripper
        return ctx.objects()[self.block] + np.append(self.offset, self.height)

    def _start(self, ctx):
        super()._start(ctx)
        if self.yaw is not None:  # toward a finger-axis direction (mod 180 degrees), turning <= max_turn
            k = round((ctx.yaw - self.yaw) / math.pi)
            turn = float(np.clip(self.yaw + k * math.pi - ctx.yaw, -self.max_turn, self.max_turn))
            self._yaw_target = ctx.yaw + turn
        else:
            self._yaw_target = ctx.aligned_yaw(self.block) if self.align else ctx.yaw

    def act(self, ctx):
        ctx.yaw = self._yaw_target
        self._prev = ctx.eef()
        return ctx.move(self._target, ctx.gripper, self.speed, yaw_rate=self.yaw_rate)

    def done(self, ctx):
        yaw_ok = abs(wrap(ctx.eef_yaw() - self._yaw_target)) < math.radians(6)
        return super().done(ctx) and yaw_ok

    def _mark(self, ctx):
        super()._mark(ctx)
        self._mark_yaw = abs(wrap(ctx.eef_yaw() - self._yaw_target))

    def remaining_steps(self, ctx):
        """The longer of the way and the wrist's turn, each at its rate so far (the turn limits a reach
        that turns far)."""
        left = abs(wrap(ctx.eef_yaw() - self._yaw_target)) - math.radians(6)
        rate = (self._mark_yaw - abs(wrap(ctx.eef_yaw() - self._yaw_target))) / self._instance_steps
        turn = max(left, 0.0) / max(rate, math.radians(0.5)) + 3.0  # + settling at the target
        return max(turn, super().remaining_steps(ctx))


class Descend(MoveTo):
    """``descend``: straight down to ``height`` above the table (push height), gripper closed."""

    def __init__(self, height: float = PUSH_HEIGHT, gripper: float = CLOSED, block: int | None = None, **kw):
        kw.setdefault("speed", 0.015)
        super().__init__("descend", **kw)
        self.height, self.gripper, self.block = height, gripper, block

    def target(self, ctx):
        """Down to ``height`` above the table, or above block ``block``'s centre when it is given."""
        ctx.gripper = self.gripper
        if self.block is not None:
            return ctx.objects()[self.block] + (0.0, 0.0, self.height)
        return ctx.eef() * (1, 1, 0) + (0.0, 0.0, self.height)


class Grasp(Skill):
    """``grasp``: descend onto block ``block`` (where it was when the skill started; fingertips near its
    bottom) and close the gripper."""

    name = "grasp"
    max_steps = 24

    def __init__(self, block: int = 0, depth: float = 0.004, close_steps: int = 5, speed: float = 0.016):
        self.block, self.depth, self.close_steps, self.speed = block, depth, close_steps, speed

    def _start(self, ctx):
        ctx.gripper = OPEN
        self._closing = 0
        centre = ctx.objects()[self.block]
        self._target = np.array([centre[0], centre[1], self.depth + FINGERTIP_DROP])

    def act(self, ctx):
        err = ctx.eef() - self._target
        if self._closing or (abs(err[2]) < 0.006 and np.linalg.norm(err[:2]) < 0.01):
            self._closing += 1
            ctx.gripper = CLOSED
        return ctx.move(self._target, ctx.gripper, self.speed)

    def done(self, ctx):
        return self._closing >= self.close_steps


class Lift(MoveTo):
    """``lift``: straight up to ``height`` above the table, gripper as it is."""

    def __init__(self, height: float = 0.12, **kw):
        kw.setdefault("speed", 0.014)
        super().__init__("lift", **kw)
        self.height = height

    def target(self, ctx):
        return ctx.eef() * (1, 1, 0) + (0.0, 0.0, self.height)


class Place(Skill):
    """``place``: carry block ``block`` to above ``xy`` (``goal(ctx)`` when the skill starts), lower it to
    ``height`` (grip site above the table) and open the gripper (then :class:`Retreat`).

    The grip site is steered so that the held block, not the site, ends over ``xy`` (it may sit off-centre
    between the fingers). A carry of ``split_carry`` steps or more is one instance and the lowering and
    release a second (the whole place would last well over 16 steps)."""

    name = "place"
    max_steps = 34

    def __init__(self, goal, height: float = 0.035, carry: float = 0.10, speed: float = 0.022, open_steps: int = 4,
                 block: int = 0, split_carry: int = 8):
        self.goal, self.height, self.carry, self.speed, self.open_steps = goal, height, carry, speed, open_steps
        self.block, self.split_carry = block, split_carry

    def _start(self, ctx):
        self._xy = np.asarray(self.goal(ctx), dtype=np.float64)[:2]
        self._phase, self._opened = 0, 0
        self._carry = max(self.carry, ctx.eef()[2])
        self._offset = np.zeros(2)
        self._prev = ctx.eef()

    def act(self, ctx):
        eef = ctx.eef()
        motion, self._prev = np.linalg.norm(eef - self._prev), eef
        if self._phase < 2:  # block-to-grip-site offset while it is held
            self._offset = (ctx.objects()[self.block] - eef)[:2]
        xy = self._xy - np.clip(self._offset, -0.02, 0.02)
        on_spot = np.linalg.norm(eef[:2] - xy) < 0.01
        if self._phase == 0 and on_spot and motion < 0.008:  # lower only once the carry has come to rest
            self._phase = 1
            if self._instance_steps > self.split_carry:  # the carry was this instance: lower in the next
                self._instance_budget = self._instance_steps - 1
        if self._phase == 1 and eef[2] < self.height + 0.008 and on_spot:
            self._phase = 2
        if self._phase == 2:
            self._opened += 1
            ctx.gripper = OPEN
        z = (self._carry, self.height, self.height)[self._phase]
        speed = (self.speed, 0.018, 0.01)[self._phase]
        return ctx.move(np.append(xy, z), ctx.gripper, speed, brake=0.25 if self._phase == 0 else None)

    def done(self, ctx):
        return self._opened >= self.open_steps


class Retreat(MoveTo):
    """``retreat``: rise straight up ``rise`` m with the gripper open (off a released block)."""

    def __init__(self, rise: float = 0.06, **kw):
        kw.setdefault("speed", 0.015)
        kw.setdefault("max_steps", 16)
        kw.setdefault("tolerance", 0.02)
        super().__init__("retreat", **kw)
        self.rise = rise

    def target(self, ctx):
        ctx.gripper = OPEN
        return ctx.eef() + (0.0, 0.0, self.rise)


class Push(Skill):
    """A short straight push of block ``block`` along the table-frame direction ``direction`` by
    ``distance``, from behind the block, gripper closed, fingertips at mid-block height.

    Expects the gripper at push height behind the block (:func:`push_approach`). Done once the block
    has moved ``distance`` along the direction.
    """

    max_steps = 22

    def __init__(self, name: str, direction, block: int = 0, distance: float = 0.05, speed: float = 0.012,
                 contact: float = 0.03, goal=None):
        self.name, self.block, self.distance, self.speed, self.contact = name, block, distance, speed, contact
        self.direction = None if direction is None else np.asarray(direction, dtype=np.float64)
        self.goal = goal  # callable ctx -> xy: push toward it (direction recomputed each step)

    def _u(self, ctx):
        if self.goal is None:
            u = self.direction[:2]
        else:
            u = np.asarray(self.goal(ctx))[:2] - ctx.objects()[self.block][:2]
        return u / max(np.linalg.norm(u), 1e-9)

    def _start(self, ctx):
        ctx.gripper = CLOSED
        self._start_pos = ctx.objects()[self.block].copy()
        self.direction_at_start = self._u(ctx)

    def act(self, ctx):
        u = self._u(ctx)
        block = ctx.objects()[self.block]
        rel = (ctx.eef() - block)[:2]
        lateral = rel[0] * u[1] - rel[1] * u[0]  # signed sideways offset of the pusher from the push line
        perp = np.array([u[1], -u[0]])
        # aim a little ahead of the contact point, steering back onto the line through the block
        ahead = block[:2] + (3 * self.speed - self.contact) * u  # on the line through the block
        target = np.append(ahead - 0.5 * lateral * perp, PUSH_HEIGHT)
        # keep the finger axis across or along the push, whichever is nearer (as the approach set it),
        # or keep turning it across (ACROSS_PUSH_ROBOTS)
        along = math.atan2(u[1], u[0])
        if ctx.push_across:
            ctx.yaw = along + math.pi / 2 + round((ctx.yaw - along - math.pi / 2) / math.pi) * math.pi
        else:
            ctx.yaw = along + round((ctx.yaw - along) / (math.pi / 2)) * (math.pi / 2)
        return ctx.move(target, CLOSED, self.speed, yaw_rate=math.radians(4))

    def moved(self, ctx) -> float:
        return float((ctx.objects()[self.block] - self._start_pos)[:2] @ self.direction_at_start)

    def done(self, ctx):
        if self.goal is not None:
            return False
        return self.moved(ctx) >= self.distance


class Slide(Push):
    """``slide``: a longer push of block ``block`` toward ``goal(ctx)`` until it travelled ``distance``
    or is within ``reach`` of the goal."""

    max_steps = 18

    def __init__(self, goal, block: int = 0, distance: float = 0.10, speed: float = 0.011, reach: float = 0.045):
        super().__init__("slide", None, block=block, distance=distance, speed=speed, goal=goal)
        self.reach = reach

    def done(self, ctx):
        gap = np.linalg.norm(np.asarray(self.goal(ctx))[:2] - ctx.objects()[self.block][:2])
        return gap < self.reach or self.moved(ctx) >= self.distance


class RotateWrist(Skill):
    """``rotate_wrist``: yaw the gripper by ``angle`` (rad) in place, ``rate`` rad per step."""

    name = "rotate_wrist"
    max_steps = 30

    def __init__(self, angle: float = math.radians(40), rate: float = math.radians(4)):
        self.angle, self.rate = angle, rate

    def _start(self, ctx):
        self._hold = ctx.eef()
        self._goal = ctx.eef_yaw() + self.angle
        self._cmd = ctx.eef_yaw()
        self._start_yaw = ctx.eef_yaw()

    def act(self, ctx):
        remaining = wrap(self._goal - self._cmd)
        self._cmd += float(np.clip(remaining, -self.rate, self.rate))
        ctx.yaw = self._cmd
        return ctx.move(self._hold, ctx.gripper, 0.02, yaw_rate=2 * self.rate)

    def rotated(self, ctx) -> float:
        return wrap(ctx.eef_yaw() - self._start_yaw)

    def done(self, ctx):
        return abs(wrap(self._goal - ctx.eef_yaw())) < math.radians(5)

    def _mark(self, ctx):
        self._mark_yaw = abs(wrap(self._goal - ctx.eef_yaw()))

    def remaining_steps(self, ctx):
        """The rest of the turn at the rate so far (the wrist-roll servo limits it)."""
        left = abs(wrap(self._goal - ctx.eef_yaw())) - math.radians(5)
        rate = (self._mark_yaw - abs(wrap(self._goal - ctx.eef_yaw()))) / self._instance_steps
        return max(left, 0.0) / max(rate, math.radians(0.5)) + 1.0


class ReturnToRest(Skill):
    """``return_to_rest``: joint-space move back to the robot's home pose, gripper open."""

    name = "return_to_rest"
    max_steps = 45  # a long return (after a far wrist turn) runs as up to three instances

    def __init__(self, rate: float = 0.08, tolerance: float = 0.05):
        self.rate, self.tolerance = rate, tolerance

    def _start(self, ctx):
        ctx.gripper = OPEN

    def act(self, ctx):
        env = ctx.env
        gap = env.robot.spec.home - env.robot.joint_positions(env.data)
        largest = np.abs(gap).max()
        step = gap if largest <= self.rate else gap * (self.rate / largest)
        joints = ctx.config.joint_gain * step / env.action_scale
        largest = np.abs(joints).max()
        if largest > 1.0:
            joints /= largest
        return np.append(joints, OPEN)

    def done(self, ctx):
        return self._gap(ctx) < self.tolerance

    def _gap(self, ctx) -> float:
        env = ctx.env
        return float(np.abs(env.robot.spec.home - env.robot.joint_positions(env.data)).max())

    def _mark(self, ctx):
        self._mark_gap = self._gap(ctx)

    def remaining_steps(self, ctx):
        """The largest joint gap to home at the rate so far."""
        rate = (self._mark_gap - self._gap(ctx)) / self._instance_steps
        return max(self._gap(ctx) - self.tolerance, 0.0) / max(rate, 0.1 * self.rate) + 1.0


# Skill names (labels) the repertoire uses, in a fixed order.
SKILL_NAMES: tuple[str, ...] = (
    "reach", "descend", "lift", "grasp", "place", "retreat", "push_left", "push_right", "push_forward", "slide",
    "rotate_wrist", "return_to_rest",
)

# Table-frame push directions: +y is the robot's left, +x away from the robot.
PUSH_DIRECTIONS = {"push_left": (0.0, 1.0), "push_right": (0.0, -1.0), "push_forward": (1.0, 0.0)}


ACROSS_PUSH_ROBOTS = frozenset({"Sawyer"})
"""Robots whose pushes always turn the finger axis across the push (Sawyer's wrist turns fast enough, and
its along-the-push blade drifts off the block's centre); the others take the nearer of across / along."""


class PushApproach(Reach):
    """``reach`` above the point behind block ``block`` from which it is pushed along ``u``.

    The wrist turns to the nearer of finger axis across ``u`` or along ``u`` (at most 45 degrees: a
    slanted pusher face lets the block slide off sideways); along ``u`` the gripper is longer, so the
    standoff is larger (closer in, the fingers come down on the block's edge and press it into the table).
    On :data:`ACROSS_PUSH_ROBOTS` it turns toward across by up to 40 degrees and the push turns the rest.
    """

    def __init__(self, u, block: int = 0, standoff_across: float = 0.05, standoff_along: float = 0.07, **kw):
        u = np.asarray(u, dtype=np.float64)[:2]
        self.u = u / np.linalg.norm(u)
        self.standoff_across, self.standoff_along = standoff_across, standoff_along
        super().__init__(block, height=0.08, align=False, **kw)

    def _start(self, ctx):
        along = math.atan2(self.u[1], self.u[0])
        ctx.push_across = ctx.env.robot.name in ACROSS_PUSH_ROBOTS
        if ctx.push_across:  # toward across, up to 40 degrees now; the push turns the rest
            k = round((ctx.yaw - along - math.pi / 2) / math.pi)
            self.yaw, self.max_turn = along + math.pi / 2 + k * math.pi, math.radians(40)
            standoff = 0.5 * (self.standoff_across + self.standoff_along)
        else:
            k = round((ctx.yaw - along) / (math.pi / 2))
            self.yaw, self.max_turn = along + k * math.pi / 2, math.pi / 2
            standoff = self.standoff_along if k % 2 == 0 else self.standoff_across
        self.offset = -standoff * self.u
        super()._start(ctx)


def push_approach(u, block: int = 0) -> list[Skill]:
    """:class:`PushApproach` behind block ``block`` for a push along ``u``, then ``descend`` to push height
    with the gripper closed."""
    return [PushApproach(u, block), Descend()]


def push_skills(name: str, block: int = 0, distance: float = 0.05) -> list[Skill]:
    """``reach`` behind block ``block`` (opposite the push direction), ``descend``, then the push ``name``."""
    u = np.asarray(PUSH_DIRECTIONS[name])
    return [*push_approach(u, block), Push(name, u, block=block, distance=distance)]


__all__ = [
    "SkillContext", "Skill", "MoveTo", "Reach", "Descend", "Grasp", "Lift", "Place", "Retreat", "Push", "Slide",
    "RotateWrist", "ReturnToRest", "PushApproach", "push_skills", "push_approach", "SKILL_NAMES", "PUSH_DIRECTIONS",
    "ACROSS_PUSH_ROBOTS", "yaw_quat",
]
