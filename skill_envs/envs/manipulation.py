"""The low-level environments: one robot, one task, joint-space actions, Gymnasium-Robotics' GoalEnv contract."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium_robotics.core import GoalEnv

from skill_envs.frames import workspace_map
from skill_envs.rendering import make_renderer
from skill_envs.robots import ARM_DOF, ROBOTS, Robot, get_robot_spec
from skill_envs.scene import CONTROL_HZ, N_SUBSTEPS, TABLE_FULL_SIZE, build_model, table_top
from skill_envs.tasks import make_task

ACTION_DIM = ARM_DOF + 1
# Everything mj_step reads: time, qpos, qvel, act, warm start, controls, mocap, user data.
_PICKLED_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_BADQACC, _BADQPOS, _BADQVEL = (
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
)


class ManipulationEnv(GoalEnv):
    """Shared machinery of the Reach / Push / Slide environments; see their docstrings for the details.

    Args:
        robot: ``"Sawyer"``, ``"BaxterLeft"`` or ``"BaxterRight"``.
        task: ``"Reach"``, ``"Push"`` or ``"Slide"`` (fixed by the subclasses).
        reward_type: ``"dense"`` (default, the paper's) or ``"sparse"`` (success bonus only).
        reward_weights: Overrides of the task's reward-term weights, e.g. ``{"reward_success": 5.0}``.
        distance_threshold: Overrides the task's success distance (m).
        action_scale: Joint-position change (rad) commanded by an action of 1.
        init_qpos_noise: Half-width (rad) of the uniform noise added to the home pose at reset.
        render_mode: ``None`` or ``"rgb_array"``.
        width, height: Size of rendered frames (pixels).
        camera_name: robosuite scene camera to render from (``frontview``, ``agentview``, ``birdview``, ``sideview``).
        layouts_of: ``None`` (default): the boxes are placed in this robot's object range. A robot name: each
            episode's layout is the one that robot's env would draw (its object range), placed on this robot's
            table through :func:`skill_envs.frames.workspace_map` (``shift``, or ``mirror`` between the two arms
            of one robot), so a source robot practises the layouts a target robot will be asked to solve; a
            layout that lands off this table is replaced by this robot's own draw. Both draws come from
            ``np_random`` every episode, so the stream is the same whichever is used.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        robot: str = "Sawyer",
        task: str = "Reach",
        reward_type: str = "dense",
        reward_weights: dict[str, float] | None = None,
        distance_threshold: float | None = None,
        action_scale: float = 0.1,
        init_qpos_noise: float = 0.02,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        camera_name: str = "frontview",
        layouts_of: str | None = None,
    ):
        self._init_kwargs = {
            "robot": robot,
            "task": task,
            "reward_type": reward_type,
            "reward_weights": dict(reward_weights) if reward_weights else None,
            "distance_threshold": distance_threshold,
            "action_scale": action_scale,
            "init_qpos_noise": init_qpos_noise,
            "render_mode": render_mode,
            "width": width,
            "height": height,
            "camera_name": camera_name,
        }
        if layouts_of is not None:  # only when set: the kwargs (and all keyed on them) of other envs stay as they were
            self._init_kwargs["layouts_of"] = layouts_of
        self.robot_spec = get_robot_spec(robot)
        self.task = make_task(task, reward_type=reward_type)
        if reward_weights:
            if not isinstance(reward_weights, dict):
                raise ValueError(f"reward_weights={reward_weights!r}; expected a dict of term name -> weight, "
                                 f"e.g. {{'reward_success': 5.0}}")
            unknown = set(reward_weights) - set(self.task.reward_weights)
            if unknown:
                raise ValueError(
                    f"reward_weights has unknown terms {sorted(unknown)}; {task} has {sorted(self.task.reward_weights)}"
                )
            bad = {name: w for name, w in reward_weights.items() if not _is_finite_number(w)}
            if bad:
                raise ValueError(f"reward_weights {bad} are not finite numbers; pass a finite weight per term")
            self.task.reward_weights.update({name: float(w) for name, w in reward_weights.items()})
        if distance_threshold is not None:
            if not (_is_finite_number(distance_threshold) and distance_threshold > 0):
                raise ValueError(f"distance_threshold={distance_threshold!r}; expected a finite distance > 0 (m), "
                                 f"or None for the task's default ({self.task.distance_threshold} m)")
            self.task.distance_threshold = float(distance_threshold)
        for name, value in (("action_scale", action_scale), ("init_qpos_noise", init_qpos_noise)):
            if not (_is_finite_number(value) and value >= 0):
                raise ValueError(f"{name}={value!r}; expected a finite number >= 0 (rad)")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; expected None or 'rgb_array'")
        self.render_mode = render_mode
        self.width, self.height, self.camera_name = width, height, camera_name
        self.action_scale = float(action_scale)
        self.init_qpos_noise = float(init_qpos_noise)
        self.layouts_of = layouts_of
        self._layout_map = None
        if layouts_of is not None:
            if not isinstance(layouts_of, str) or layouts_of not in ROBOTS:
                raise ValueError(f"layouts_of={layouts_of!r}; expected None (this robot's own layouts) or the robot "
                                 f"whose layouts to place on this table, one of {sorted(ROBOTS)}")
            self._layout_spec = get_robot_spec(layouts_of)
            self._layout_map = workspace_map(robot, layouts_of)

        self.model = build_model(self.robot_spec, self.task.boxes)
        self.data = mujoco.MjData(self.model)
        self.robot = Robot(self.robot_spec, self.model)
        self.table_origin = table_top(self.model)
        self.box_qpos_idx = [self.model.joint(f"{b.name}_joint0").qposadr[0] for b in self.task.boxes]
        self.box_qvel_idx = [self.model.joint(f"{b.name}_joint0").dofadr[0] for b in self.task.boxes]
        self.box_body_ids = [self.model.body(f"{b.name}_main").id for b in self.task.boxes]
        self.box_half_z = [b.half_size[2] for b in self.task.boxes]
        self.observation_layout = self._make_layout()
        self.task_obs_dim = self.observation_layout["joint_pos"].start
        obs_dim = self._obs_dim = self.observation_layout["eef_quat"].stop
        self._boxes_end = 4 + 9 * len(self.task.boxes)
        self._box_vel_idx = np.concatenate([np.arange(dof, dof + 3) for dof in self.box_qvel_idx])

        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        goal_dim = 3
        self.observation_space = gym.spaces.Dict(
            {
                "observation": gym.spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float64),
                "achieved_goal": gym.spaces.Box(-np.inf, np.inf, shape=(goal_dim,), dtype=np.float64),
                "desired_goal": gym.spaces.Box(-np.inf, np.inf, shape=(goal_dim,), dtype=np.float64),
            }
        )
        self._renderer = None
        self._warning_count = 0
        self._last_obs: dict[str, np.ndarray] | None = None
        self._broken = False

    # ----------------------------------------------------------------------------------- layout
    def _make_layout(self) -> dict[str, slice]:
        sizes = [("eef_pos", 3), ("gripper_opening", 1)]
        for box in self.task.boxes:
            sizes += [(f"{box.name}_pos", 3), (f"{box.name}_rel_pos", 3), (f"{box.name}_vel", 3)]
        sizes += [("joint_pos", ARM_DOF), ("joint_vel", ARM_DOF), ("finger_pos", 2), ("eef_quat", 4)]
        layout, start = {}, 0
        for name, size in sizes:
            layout[name] = slice(start, start + size)
            start += size
        return layout

    # ----------------------------------------------------------------------------- observations
    def eef_pos(self) -> np.ndarray:
        """End-effector position in the table frame."""
        return self.robot.ee_pos(self.data) - self.table_origin

    def object_positions(self) -> np.ndarray:
        """Box centre positions in the table frame, shape ``(n_boxes, 3)``."""
        return self.data.xpos[self.box_body_ids] - self.table_origin

    def _get_obs(self) -> dict[str, np.ndarray]:
        # Filled slice by slice into one new array: this runs every step, next to mj_step.
        data, robot = self.data, self.robot
        eef = data.site_xpos[robot.ee_site] - self.table_origin
        objects = data.xpos[self.box_body_ids] - self.table_origin
        obs = np.empty(self._obs_dim)
        obs[0:3] = eef
        obs[3] = robot.gripper_opening(data)
        boxes = obs[4 : self._boxes_end].reshape(len(objects), 3, 3)
        boxes[:, 0] = objects
        boxes[:, 1] = objects - eef
        boxes[:, 2] = data.qvel[self._box_vel_idx].reshape(-1, 3)
        proprio = obs[self.task_obs_dim :]  # joint_pos 7, joint_vel 7, finger_pos 2, eef_quat 4
        proprio[0:7] = data.qpos[robot.qpos_idx]
        proprio[7:14] = data.qvel[robot.qvel_idx]
        proprio[14:16] = data.qpos[robot.finger_qpos_idx]
        mujoco.mju_mat2Quat(proprio[16:20], data.site_xmat[robot.ee_site])
        return {
            "observation": obs,
            "achieved_goal": self.task.achieved_goal(eef, objects),
            "desired_goal": self.task.desired_goal(eef, objects),
        }

    # ---------------------------------------------------------------------------------- rewards
    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """Sum of the task's weighted reward terms; batched over leading dimensions of the goals.

        ``info`` is one step's info dict, or a sequence of them (as stable-baselines3's HER passes),
        from which the end-effector position ``eef_pos`` is read. Reach's reward (and a Push / Slide
        reward whose ``reward_reach`` weight is 0, e.g. sparse) is a function of the goals alone, so
        empty infos do; Push / Slide's reach term needs ``eef_pos`` and raises ``ValueError`` without it.

        The goals must have the same shape, ``(3,)`` with one info dict or ``(batch, 3)`` with one info per
        row (or one dict for all rows); anything else raises ``ValueError`` (``TypeError`` for goals that are
        not real numbers or an info that is neither a dict nor a sequence of them) naming the shapes.
        """
        achieved_goal, desired_goal = _check_reward_inputs(achieved_goal, desired_goal, info)
        terms = self.task.reward_terms(achieved_goal, desired_goal, _eef_from_info(info, self.task))
        total = sum(terms.values())
        return float(total) if np.ndim(total) == 0 else total

    def compute_terminated(self, achieved_goal, desired_goal, info) -> bool:
        """Manipulation episodes never terminate; they are truncated by the time limit."""
        return False

    def compute_truncated(self, achieved_goal, desired_goal, info) -> bool:
        """Truncation by time is the ``TimeLimit`` wrapper's job; a physics error truncates too."""
        return "physics_error" in info

    def _info(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        eef = obs["observation"][self.observation_layout["eef_pos"]]
        terms = self.task.reward_terms(obs["achieved_goal"], obs["desired_goal"], eef)
        info = {name: float(value) for name, value in terms.items()}
        info["is_success"] = float(self.task.is_success(obs["achieved_goal"], obs["desired_goal"]))
        info["eef_pos"] = eef.copy()
        return info

    # ------------------------------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Home pose (plus ``init_qpos_noise``), boxes at positions drawn from ``np_random``.

        ``options={"object_xy": array (n_boxes, 2)}`` places the boxes explicitly (table frame): finite
        real numbers, each box wholly on the table top (``|x|, |y| <= 0.4 m`` less the box's half size) and
        no two boxes' footprints overlapping at any yaw (centres at least the sum of the footprints' radii
        apart). A refused ``object_xy`` raises ``ValueError`` (``TypeError`` for non-numbers) before the
        episode is reset.
        """
        placed = None
        if options is not None:
            if not isinstance(options, dict):
                raise ValueError(f"reset(options={options!r}): expected None or a dict; the one option is "
                                 f"{{'object_xy': array of shape ({len(self.task.boxes)}, 2)}}")
            unknown = sorted(set(options) - {"object_xy"}, key=str)
            if unknown:
                raise ValueError(f"reset(options=...) has unknown keys {unknown}; the one option is 'object_xy' "
                                 f"(box (x, y) positions, shape ({len(self.task.boxes)}, 2))")
            if "object_xy" in options:  # checked before anything is reset: a refused call changes nothing
                placed = self._check_object_xy(options["object_xy"])
        super().reset(seed=seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        home = self.robot_spec.home + self.np_random.uniform(-1, 1, ARM_DOF) * self.init_qpos_noise
        self.robot.set_home(data, home)
        xy = self.task.sample_object_xy(self.np_random, self.robot_spec)  # drawn either way: same rng stream
        if self._layout_map is not None:  # the other robot's draw, placed on this table where it fits
            other = self.task.sample_object_xy(self.np_random, self._layout_spec)
            mapped = self._layout_map.position(np.column_stack([other, np.zeros(len(other))]))[:, :2]
            try:
                xy = self._check_object_xy(mapped)
            except ValueError:
                pass  # off this table: this robot's own draw
        if placed is not None:
            xy = placed
        for (x, y), adr, half_z in zip(xy, self.box_qpos_idx, self.box_half_z):
            yaw = self.np_random.uniform(-np.pi / 4, np.pi / 4)
            data.qpos[adr : adr + 3] = self.table_origin + (x, y, half_z)
            data.qpos[adr + 3 : adr + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        mujoco.mj_forward(model, data)
        self._warning_count = self._physics_warnings()
        self._broken = False
        obs = self._get_obs()
        self._last_obs = _copy_obs(obs)  # private: the caller may modify what it is given
        return obs, self._info(obs)

    def step(self, action):
        if self._last_obs is None:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if self._broken:
            raise RuntimeError("the physics diverged in the previous step; call env.reset() before stepping again")
        action = self._check_action(action)
        data = self.data
        self.robot.command_joints(data, self.robot.joint_positions(data) + self.action_scale * action[:ARM_DOF])
        self.robot.command_gripper(data, action[ARM_DOF])
        mujoco.mj_step(self.model, data, nstep=N_SUBSTEPS)
        error = self._physics_error()
        if error is not None:
            self._broken = True
            info = self._info(self._last_obs)
            info.update({name: 0.0 for name in self.task.reward_weights})
            info["physics_error"] = error
            return _copy_obs(self._last_obs), 0.0, False, True, info
        mujoco.mj_kinematics(self.model, data)  # poses at the end of the step, not one substep before
        obs = self._get_obs()
        self._last_obs = _copy_obs(obs)  # private: the caller may modify what it is given
        info = self._info(obs)
        reward = sum(info[name] for name in self.task.reward_weights)
        return obs, reward, False, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = make_renderer(self.model, height=self.height, width=self.width)
            self._scene_option = mujoco.MjvOption()
            self._scene_option.geomgroup[0] = 0  # robosuite's collision geoms; its visual meshes are group 1
            self._scene_option.sitegroup[:] = 0
        self._renderer.update_scene(self.data, camera=self.camera_name, scene_option=self._scene_option)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --------------------------------------------------------------------------------- helpers
    def _expected_action(self) -> str:
        """What an action must be, for error messages (formatted only when one is raised: formatting the space
        on every step cost about 3% of a step, measured with cProfile on an 8-env native vector env)."""
        return (f"expected a float array of shape ({ACTION_DIM},) in the action space {self.action_space}: "
                "7 joint-position deltas + 1 gripper command")

    def _check_action(self, action) -> np.ndarray:
        if action is None or isinstance(action, (str, bytes, dict, set, frozenset)):
            raise TypeError(f"action is {_short_repr(action)} ({type(action).__name__}); {self._expected_action()}")
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError) as exc:  # ragged nested sequences
            raise ValueError(f"action {_short_repr(action)} is not an array of numbers ({exc}); "
                             f"{self._expected_action()}") from None
        if raw.dtype.kind not in "iuf":
            lost = "; its imaginary part would be dropped" if raw.dtype.kind == "c" else ""
            raise TypeError(f"action has dtype {raw.dtype} ({_short_repr(action)}){lost}; {self._expected_action()}")
        if raw.shape != (ACTION_DIM,):
            raise ValueError(f"action has shape {raw.shape}; {self._expected_action()}")
        action = raw.astype(np.float64, copy=False)
        if not np.isfinite(action).all():
            raise ValueError(f"action contains NaN or inf: {action.tolist()}; pass finite values in [-1, 1]")
        return np.minimum(np.maximum(action, -1.0), 1.0)

    def _check_object_xy(self, value) -> np.ndarray:
        """``reset(options={"object_xy": value})`` checked: real, finite, on the table, boxes apart."""
        boxes = self.task.boxes
        shape = f"({len(boxes)}, 2)"
        names = ", ".join(b.name for b in boxes)
        if isinstance(value, (str, bytes, dict, set, frozenset)) or value is None:
            raise TypeError(f"options['object_xy'] is {_short_repr(value)} ({type(value).__name__}); expected an "
                            f"array of shape {shape}: the (x, y) of each box ({names}) in the table frame (m)")
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"options['object_xy'] is not an array of numbers ({exc}); expected shape {shape}") from None
        if raw.dtype.kind not in "iuf":
            raise TypeError(f"options['object_xy'] has dtype {raw.dtype}; expected real numbers, shape {shape}: the "
                            f"(x, y) of each box ({names}) in the table frame (m)")
        xy = raw.astype(np.float64)
        if xy.shape != (len(boxes), 2) or not np.isfinite(xy).all():
            raise ValueError(
                f"options['object_xy'] has shape {xy.shape} or non-finite values; "
                f"expected finite (x, y) per box ({names}), shape {shape}"
            )
        table = np.array(TABLE_FULL_SIZE[:2]) / 2.0
        for box, (x, y) in zip(boxes, xy):
            limit = table - np.array(box.half_size[:2])
            if abs(x) > limit[0] or abs(y) > limit[1]:
                raise ValueError(
                    f"options['object_xy']: the {box.name} box at ({x:.3f}, {y:.3f}) m is off the table; the table "
                    f"top spans x, y in [-{table[0]:.2f}, {table[0]:.2f}] m around its centre, so a box centre must "
                    f"lie within |x| <= {limit[0]:.3f}, |y| <= {limit[1]:.3f} m (the robot's default range is x "
                    f"{self.robot_spec.object_x_range}, y {self.robot_spec.object_y_range})"
                )
        radii = [math.hypot(*box.half_size[:2]) for box in boxes]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                gap = float(np.linalg.norm(xy[i] - xy[j]))
                if gap < radii[i] + radii[j]:
                    raise ValueError(
                        f"options['object_xy']: the {boxes[i].name} and {boxes[j].name} boxes are {gap:.3f} m apart "
                        f"(centre to centre); they must be at least {radii[i] + radii[j]:.3f} m apart, or they "
                        "overlap at some yaw and the physics pushes them apart at the first step"
                    )
        return xy

    def _physics_warnings(self) -> int:
        warning = self.data.warning
        return warning[_BADQACC].number + warning[_BADQPOS].number + warning[_BADQVEL].number

    def _physics_error(self) -> str | None:
        count = self._physics_warnings()
        if count > self._warning_count:
            self._warning_count = count
            return "MuJoCo reported unstable simulation (bad qacc/qpos/qvel) and reset the state"
        if not math.isfinite(self.data.qpos.sum() + self.data.qvel.sum()):  # a NaN or inf anywhere
            return "the simulation state contains NaN or inf"
        return None

    def __getstate__(self):
        """Constructor arguments + the simulator's integration state: a few KiB, not the ~100 MB model.

        The model is rebuilt from the constructor arguments (cached per process) on unpickling.
        """
        physics = np.empty(mujoco.mj_stateSize(self.model, _PICKLED_STATE))
        mujoco.mj_getState(self.model, self.data, physics, _PICKLED_STATE)
        return {
            "init_kwargs": self._init_kwargs,
            "physics": physics,
            "np_random": self._np_random,
            "np_random_seed": self._np_random_seed,
            "last_obs": self._last_obs,
            "broken": self._broken,
        }

    def __setstate__(self, state):
        ManipulationEnv.__init__(self, **state["init_kwargs"])
        mujoco.mj_setState(self.model, self.data, state["physics"], _PICKLED_STATE)
        mujoco.mj_forward(self.model, self.data)
        self._np_random = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        self._last_obs = state["last_obs"]
        self._broken = state["broken"]
        self._warning_count = self._physics_warnings()


def _is_finite_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _copy_obs(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {key: value.copy() for key, value in obs.items()}


def _eef_from_info(info, task) -> np.ndarray | None:
    """The end-effector position(s) in ``info``; ``None`` if absent and the task's reward does not need it."""
    infos = [info] if isinstance(info, dict) else list(info)
    if all(isinstance(i, dict) and "eef_pos" in i for i in infos):
        eef = [np.asarray(i["eef_pos"]) for i in infos]
        return eef[0] if isinstance(info, dict) else np.stack(eef)
    needs = task.terms_needing_eef()
    if not needs:
        return None
    lacking = next(i for i in infos if not (isinstance(i, dict) and "eef_pos" in i))
    keys = sorted(lacking) if isinstance(lacking, dict) else type(lacking).__name__
    raise ValueError(
        f"compute_reward: info lacks 'eef_pos' (it has {keys}): the {task.name} reward's {' and '.join(needs)} "
        f"term is computed from the end-effector position, which (achieved_goal, desired_goal) alone do not "
        f"determine. Pass the info dicts step() returned; with stable-baselines3's HerReplayBuffer, pass "
        f"replay_buffer_kwargs=dict(copy_info_dict=True)"
    )


def _short_repr(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_reward_inputs(achieved_goal, desired_goal, info) -> tuple[np.ndarray, np.ndarray]:
    """The goals as float arrays, after checking they are real, of one shape ``(..., 3)``, and that a
    sequence of infos has one entry per row."""
    goals = []
    for name, value in (("achieved_goal", achieved_goal), ("desired_goal", desired_goal)):
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"compute_reward: {name} is not an array of numbers ({exc})") from None
        if raw.dtype.kind not in "iuf":
            raise TypeError(f"compute_reward: {name} has dtype {raw.dtype}; expected real (x, y, z) positions")
        if raw.ndim == 0 or raw.shape[-1] != 3:
            raise ValueError(f"compute_reward: {name} has shape {raw.shape}; expected (3,) or (batch, 3): one "
                             "(x, y, z) goal per row")
        goals.append(raw.astype(np.float64, copy=False))
    achieved, desired = goals
    if achieved.shape != desired.shape:
        raise ValueError(
            f"compute_reward: achieved_goal has shape {achieved.shape} but desired_goal {desired.shape}; expected "
            "the same shape, (3,) for one step or (batch, 3) for a batch (one row per relabelled transition)"
        )
    if isinstance(info, dict):
        return achieved, desired
    if not isinstance(info, (list, tuple, np.ndarray)):
        raise TypeError(f"compute_reward: info is a {type(info).__name__}; expected the step's info dict, or a "
                        "sequence of them (one per goal row)")
    rows = achieved.shape[0] if achieved.ndim == 2 else None
    if rows is None or len(info) != rows:
        raise ValueError(
            f"compute_reward: {len(info)} infos for goals of shape {achieved.shape}; expected one info dict per "
            "row of (batch, 3) goals (or a single dict)"
        )
    return achieved, desired
