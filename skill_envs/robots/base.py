"""Robot specifications: which robosuite model, which arm is controlled, and its home pose.

A :class:`RobotSpec` is pure data. :mod:`skill_envs.scene` composes it with a table arena and box
objects into one MuJoCo model, and :class:`skill_envs.robots.Robot` binds a spec to a compiled model to
read and command the controlled arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_DOF = 7
SKILL_STATE_DIM = ARM_DOF + 1  # 7 arm joints + gripper opening


@dataclass(frozen=True)
class RobotSpec:
    """Everything a scene needs to know about one controllable robot arm.

    Attributes:
        name: Public name, used in env ids (``Sawyer``, ``BaxterLeft``, ``BaxterRight``).
        model_name: robosuite robot model class name (``Sawyer`` or ``Baxter``).
        arm: Controlled arm of the robosuite model (``right`` or ``left``).
        home_qpos: Home joint angles of the controlled arm (7,), gripper pointing down over the table.
        held_arms: ``(arm, qpos)`` pairs of the model's other arms, each welded at that pose.
        kp: Position-servo stiffness per arm joint (N m / rad).
        kv: Position-servo damping per arm joint (N m s / rad).
        object_x_range: Object initial x range in the table frame (m), per the robot's workspace.
        object_y_range: Object initial y range in the table frame (m).
        table_length: Table length along x (m); the robot base sits behind its edge.
    """

    name: str
    model_name: str
    arm: str
    home_qpos: tuple[float, ...]
    held_arms: tuple[tuple[str, tuple[float, ...]], ...] = ()
    kp: tuple[float, ...] = (200.0,) * ARM_DOF
    kv: tuple[float, ...] = (20.0,) * ARM_DOF
    object_x_range: tuple[float, float] = (-0.10, 0.10)
    object_y_range: tuple[float, float] = (-0.15, 0.15)
    table_length: float = 0.8

    def __post_init__(self):
        if len(self.home_qpos) != ARM_DOF:
            raise ValueError(
                f"RobotSpec {self.name!r}: home_qpos has {len(self.home_qpos)} values, expected {ARM_DOF}"
            )

    @property
    def home(self) -> np.ndarray:
        return np.asarray(self.home_qpos, dtype=np.float64)
