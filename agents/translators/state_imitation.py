"""State-based imitation baseline (paper Table 1, "State Im", after Liu et al. 2020).

For each of a bounded sample of source skills:

1. **decode** it with the source skill model in the source robot's simulator: the arm is put at the skill
   state where the skill starts in the corpus, and the source low-level policy runs the skill for ``H``
   steps (``SkillModel.skill_length``); the end-effector path (table frame, ``env.eef_pos()``), its
   orientation and the gripper commands are recorded;
2. **imitate** the path on the target robot: its arm starts at the IK solution of the path's first pose
   (:func:`skill_envs.ik.solve_ik`), then each step commands the damped-least-squares joint change toward
   the next waypoint (:func:`skill_envs.ik.ik_delta`, converted to env actions as the scripted expert does)
   with the source's gripper command; the target's skill states are recorded, and how far its end effector
   stayed from the source path (the infeasibility the paper mentions);
3. **encode** the target's skill states with the target model's segment encoder (``encode_segment``).

With ``frame`` (``shift`` / ``mirror``, :mod:`skill_envs.frames`) the path is carried from the source's
workspace onto the target's before it is imitated: ``p_T = c_T + L (p_S - c_S)`` (``c`` the centres of the
robots' object ranges, ``L = diag(1, -1, 1)`` for ``mirror``), and its orientations as turns from the source's
home orientation applied to the target's (under ``mirror`` the turn reflected, ``L R L``: :func:`carry_path`).
Without it (Table 1's protocol) the path keeps its table-frame coordinates, which may lie outside the target's
reach (between the two Baxter arms, every path).

This gives paired ``(z_S, z_T)`` skills; a :class:`~skill_envs.translators.MLPTranslator` is then fitted to
them by regression (mean squared error), so it translates any source skill. No labels are read.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
import torch

from agents.translators.common import RestartRecord, TrainResult
from skill_envs.envs.manipulation import ManipulationEnv
from skill_envs.frames import FRAME_KINDS, workspace_map
from skill_envs.ik import ik_delta, solve_ik
from skill_envs.skills.model import SkillModel
from skill_envs.translators import MLPTranslator


@dataclass(frozen=True)
class StateImitationConfig:
    """State-based imitation: how many skills to imitate and how the regression translator is fitted."""

    n_skills: int = 300
    """Source skills decoded and imitated (a seeded sample); bounds the simulation cost."""
    task: str = "Reach"
    """Low-level env task whose scene the skills run in (objects are not part of the skill state)."""
    joint_gain: float = 2.0
    """IK joint change -> env action gain (the scripted expert's)."""
    ik_damping: float = 0.05
    """Damping of the per-step damped-least-squares IK."""
    use_orientation: bool = True
    """Follow the source end effector's orientation too (else position only)."""
    iterations: int = 2000
    """Full-batch Adam steps of the regression."""
    learning_rate: float = 1e-3
    """Adam learning rate of the regression."""
    hidden: int = 48
    """Translator hidden units."""
    layers: int = 4
    """Translator ReLU layers."""
    output_std: float = 0.05
    """Translator's fixed output std."""
    seed: int = 0
    """Seed of the skill sample, env resets and the network."""
    frame: str | None = None
    """Workspace frame the path is carried through onto the target's table (``shift`` / ``mirror``); ``None``: the
    table frame unchanged (Table 1's)."""

    def __post_init__(self) -> None:
        for name in ("n_skills", "iterations", "hidden", "layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"StateImitationConfig: {name} must be >= 1, got {getattr(self, name)}")
        if self.frame is not None and self.frame not in FRAME_KINDS:
            raise ValueError(f"StateImitationConfig: frame={self.frame!r}; expected one of {', '.join(FRAME_KINDS)} "
                             "or None (the table frame unchanged)")


def _place_arm(env: ManipulationEnv, skill_state: np.ndarray) -> None:
    """Puts the arm (servos on target) at ``skill_state[:7]`` and the gripper near ``skill_state[7]``."""
    env.robot.set_home(env.data, np.asarray(skill_state[:7], dtype=np.float64))
    opening = float(np.clip(skill_state[7], 0.0, 1.0))
    env.robot.command_gripper(env.data, 1.0 - 2.0 * opening)
    mujoco.mj_forward(env.model, env.data)


def decode_skill(env: ManipulationEnv, model: SkillModel, z: np.ndarray, start_state: np.ndarray,
                 seed: int) -> dict[str, np.ndarray]:
    """Runs skill ``z`` of ``model`` from ``start_state`` for ``H`` steps; its end-effector path and gripper."""
    env.reset(seed=seed)
    _place_arm(env, start_state)
    state = env.robot.skill_state(env.data)
    gripper = 1.0 if start_state[7] < 0.5 else -1.0
    prev, hidden = np.zeros(model.config.state_dim), None
    positions, quats, grippers = [env.eef_pos().copy()], [env.robot.ee_quat(env.data)], []
    for _ in range(model.skill_length):
        delta, hidden = model.act(state, prev, z, hidden)
        action, gripper = model.mapping.env_action(delta, gripper)
        _, _, _, broken, _ = env.step(action)
        new = env.robot.skill_state(env.data)
        prev, state = new - state, new
        positions.append(env.eef_pos().copy())
        quats.append(env.robot.ee_quat(env.data))
        grippers.append(gripper)
        if broken:
            break
    return {"positions": np.asarray(positions), "quats": np.asarray(quats), "grippers": np.asarray(grippers)}


def home_quat(env: ManipulationEnv) -> np.ndarray:
    """The end effector's orientation (w, x, y, z), world frame, with ``env``'s arm at its home joints."""
    data = mujoco.MjData(env.model)
    env.robot.set_home(data, env.robot.spec.home)
    mujoco.mj_kinematics(env.model, data)
    return env.robot.ee_quat(data).copy()


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return out


def carry_path(path: dict[str, np.ndarray], source: str, target: str, kind: str, source_home: np.ndarray,
               target_home: np.ndarray) -> dict[str, np.ndarray]:
    """``path`` (of :func:`decode_skill`, on ``source``'s table) carried onto ``target``'s workspace through the
    ``kind`` frame: positions by the map; orientations as turns from the source's home orientation
    (``source_home``) applied to the target's (``target_home``), reflected under ``mirror``; gripper commands kept.

    The robots' grip sites differ by a half turn about the approach axis (BaxterLeft's home is Sawyer's and
    BaxterRight's turned 180 degrees), so carrying the orientation itself would ask the target's wrist for that
    half turn, which the IK may take either way (into a joint limit on one side; measured: mean path error 0.13 m
    against 0.007 m for the same 40 Push skills of BaxterRight followed by BaxterLeft).
    """
    # workspace_map(a, b) maps b's table frame onto a's, so (target, source) carries the source's onto the target's
    mapping = workspace_map(target, source, kind)
    home_inverse = np.empty(4)
    mujoco.mju_negQuat(home_inverse, np.asarray(source_home, dtype=np.float64))
    quats = []
    for quat in np.asarray(path["quats"], dtype=np.float64):
        turn = _quat_mul(quat, home_inverse)  # world-frame turn from the source's home orientation
        if kind == "mirror":  # R -> L R L with L = diag(1, -1, 1): the turn about y kept, about x and z reversed
            turn = turn * np.array([1.0, -1.0, 1.0, -1.0])
        quats.append(_quat_mul(turn, target_home))
    return {**path, "positions": mapping.position(path["positions"]), "quats": np.asarray(quats)}


def imitate_path(env: ManipulationEnv, path: dict[str, np.ndarray], config: StateImitationConfig,
                 seed: int) -> tuple[np.ndarray, float]:
    """Follows an end-effector path on ``env``'s robot with IK; its skill states and mean position error."""
    env.reset(seed=seed)
    origin = env.table_origin
    quat = path["quats"][0] if config.use_orientation else None
    start, _ = solve_ik(env.model, env.robot, path["positions"][0] + origin, quat)
    gripper0 = path["grippers"][0] if len(path["grippers"]) else -1.0
    _place_arm(env, np.append(start, 0.0 if gripper0 > 0 else 1.0))
    states, errors = [env.robot.skill_state(env.data)], [np.linalg.norm(env.eef_pos() - path["positions"][0])]
    for t in range(1, len(path["positions"])):
        target = path["positions"][t] + origin
        quat = path["quats"][t] if config.use_orientation else None
        dq = ik_delta(env.model, env.data, env.robot, target, quat, damping=config.ik_damping)
        joints = config.joint_gain * dq / env.action_scale
        largest = np.abs(joints).max()
        if largest > 1.0:
            joints /= largest
        _, _, _, broken, _ = env.step(np.append(joints, path["grippers"][t - 1]))
        states.append(env.robot.skill_state(env.data))
        errors.append(np.linalg.norm(env.eef_pos() - path["positions"][t]))
        if broken:
            break
    return np.asarray(states), float(np.mean(errors))


def imitation_pairs(source_model: SkillModel, target_model: SkillModel, source_skills: np.ndarray,
                    start_states: np.ndarray, config: StateImitationConfig = StateImitationConfig()) -> dict:
    """Decodes, imitates and encodes ``source_skills`` (N, z) starting at ``start_states`` (N, 8).

    Returns ``source_z`` (N, z), ``target_z`` (N, z), per-skill ``ik_error`` (m, mean end-effector distance
    from the source path) and ``seconds``.
    """
    source_skills = np.asarray(source_skills, dtype=np.float64)
    start_states = np.asarray(start_states, dtype=np.float64)
    if len(source_skills) != len(start_states):
        raise ValueError(f"{len(source_skills)} source skills but {len(start_states)} start states")
    started = time.perf_counter()
    source_env = ManipulationEnv(robot=source_model.robot, task=config.task)
    target_env = ManipulationEnv(robot=target_model.robot, task=config.task)
    homes = home_quat(source_env), home_quat(target_env)
    target_z, errors = [], []
    try:
        for i, (z, s0) in enumerate(zip(source_skills, start_states)):
            path = decode_skill(source_env, source_model, z, s0, config.seed + i)
            if config.frame is not None:
                path = carry_path(path, source_model.robot, target_model.robot, config.frame, *homes)
            states, error = imitate_path(target_env, path, config, config.seed + i)
            target_z.append(target_model.encode_segment(states))
            errors.append(error)
    finally:
        source_env.close()
        target_env.close()
    return {"source_z": source_skills.astype(np.float32), "target_z": np.asarray(target_z, dtype=np.float32),
            "ik_error": np.asarray(errors), "seconds": time.perf_counter() - started}


def fit_regression(source_z: np.ndarray, target_z: np.ndarray, source_robot: str, target_robot: str,
                   config: StateImitationConfig = StateImitationConfig()) -> tuple[MLPTranslator, float]:
    """An :class:`MLPTranslator` fitted to ``source_z -> target_z`` by full-batch MSE; and its final MSE."""
    x = torch.as_tensor(source_z, dtype=torch.float32)
    y = torch.as_tensor(target_z, dtype=torch.float32)
    translator = MLPTranslator(source_robot, target_robot, x.shape[1], config.hidden, config.layers,
                               config.output_std, seed=config.seed)
    optimizer = torch.optim.Adam(translator.parameters(), lr=config.learning_rate)
    loss = torch.zeros(())
    for _ in range(config.iterations):
        loss = (translator(x) - y).square().sum(1).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    translator.eval()
    return translator, float(loss.detach())


def train_state_imitation(source_model: SkillModel, target_model: SkillModel, source_skills: np.ndarray,
                          start_states: np.ndarray, config: StateImitationConfig = StateImitationConfig()
                          ) -> TrainResult:
    """The state-based imitation translator from (at most ``n_skills`` of) the given source skills.

    ``source_skills`` (N, z) and their corpus start states (N, 8); a seeded sample of ``n_skills`` is
    imitated. The result's single restart has ``objective`` NaN (no unsupervised selection) and terms
    ``ik_error`` (m) and ``regression_mse``.
    """
    if source_model.z_dim != target_model.z_dim:
        raise ValueError(f"source z dim {source_model.z_dim} != target z dim {target_model.z_dim}")
    started = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    pick = np.sort(rng.choice(len(source_skills), size=min(config.n_skills, len(source_skills)), replace=False))
    pairs = imitation_pairs(source_model, target_model, np.asarray(source_skills)[pick],
                            np.asarray(start_states)[pick], config)
    translator, mse = fit_regression(pairs["source_z"], pairs["target_z"], source_model.robot,
                                     target_model.robot, config)
    terms = {"ik_error": float(pairs["ik_error"].mean()), "ik_error_max": float(pairs["ik_error"].max()),
             "regression_mse": mse, "n_pairs": float(len(pick)), "simulation_seconds": pairs["seconds"]}
    record = RestartRecord(config.seed, float("nan"), translator, terms, [], time.perf_counter() - started)
    return TrainResult("state-imitation", translator, 0, [record], asdict(config))


__all__ = [
    "StateImitationConfig",
    "carry_path",
    "decode_skill",
    "fit_regression",
    "home_quat",
    "imitate_path",
    "imitation_pairs",
    "train_state_imitation",
]
