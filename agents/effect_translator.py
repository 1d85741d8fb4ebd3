"""Effect-matching skill translation: a source skill becomes the target skill that does the same to the task.

The translators of :mod:`skill_envs.translators` map a skill alone, ``z_T = T(z_S)``. A joint-space skill's
effect on the table depends on where the arm is, so a map of skills alone carries their kind (reach, push)
but not their geometry, and a source strategy run zero-shot on another robot misses the block. This
translator is conditioned on the states::

    T(z_S | o_S, o_T) = g_T(o_T, e),   e = f_S(o_S, z_S)

* ``f_S``, the source's **forward model**: from the source-frame task observation ``o_S`` (the target's,
  mapped by :mod:`skill_envs.frames`) and a source skill to its **effect** ``e``: the end effector's
  displacement over the skill and the gripper opening's change (4 values; an MLP fitted by squared error);
* ``g_T``, the target's **inverse model**: from the target's own observation and an effect (mapped back into
  the target's frame) to the target skill that has it (a :class:`~agents.skill_clone.MixtureClone` with the
  effect as one more input; its deterministic action).

Both are fitted on each robot's own expert data (:class:`~agents.expert_skills.ExpertSkills`: closed-loop
skill steps, whose effect is the executed skill's, and window pairs, whose effect is the expert's next ``H``
steps that the skill encodes); no paired data across robots.

:class:`EffectTranslatedSkillWrapper` makes the target env look like the source's: observations in the source
frame (task part and goals), actions in the source's skill space.

Measured (issue 17; the paper suite's ``effect-transfer`` stage, the leaderboard's ``table2`` section: fit seeds
0-2; the source strategy a mixture clone of the source expert on task observations, 400 closed-loop + 1000 window
episodes, 10,000 steps, then up to 3 rounds of self-imitation on its own robot; 100 evaluation seeds; 2-core AMD
EPYC): zero-shot Reach 100% on every pair; Push BaxterLeft -> Sawyer 57% (75% of the source's own 76%),
BaxterRight -> BaxterLeft 85% (116% of 73%), BaxterRight -> Sawyer 60% (82% of 73%); Slide 21% / 61% / 24% (of 39%
/ 53% / 53%). The best baseline translator on the same strategy (the shipped density translator on source-frame
observations) keeps at most 60% on Push and 28% on Slide; domain-adversarial and CycleGAN trained on the cell's
expert skills 0-2%. An earlier run (fit seeds 0-1, no self-imitation) fitted ``g_T`` on the target's Slide data (it
never saw a Push demonstration): Push kept 58% / 75% / 45%. Through the effect on the same robot (Sawyer ->
Sawyer, a diagnostic script of this design) 74% against the clone's own 72%. Those source strategies kept the
weights of their fit's lowest held-out NLL (step 1000-2000); with the last of 30,000 steps (the paper stage of
session 19, ``runs/paper19``, fit seeds 0-2: the leaderboard's ``table2``) the sources are at 85-86% on Push and
66-75% on Slide, and zero-shot Push 69 / 88 / 70%, Slide 34 / 75 / 40% (BaxterLeft -> Sawyer, BaxterRight ->
BaxterLeft, BaxterRight -> Sawyer): every row higher, Slide BaxterLeft -> Sawyer still under 60% of its source (46%).

Where it loses (Slide into Sawyer keeps a third of the source; diagnostics of fit seed 0 on 50 validation seeds
7000000+ unless said, not benchmark rows): on its own robot the translation costs nothing (Slide BaxterLeft -> BaxterLeft 54%
against the strategy's own 42%, Sawyer -> Sawyer 70% against 68%), but a Baxter strategy on Sawyer meets table
layouts it never saw: Baxter's Slide draws put the blocks along x (within 60 degrees), Sawyer's mostly along y,
and 93 of the 100 evaluation seeds' layouts lie outside Baxter's placements under the shift frame (of the 7
inside, the cells' zero-shot solved 4 and 2). Turning the frame per episode so that every layout becomes one the source draws made it worse
(BaxterLeft -> Sawyer 10% -> 6%, BaxterRight -> Sawyer 22% -> 10%), and so does a turn on the source's own robot: a
180-degree turn about the centre of BaxterLeft's range, which maps its placements and the gripper's home onto
themselves, takes BaxterLeft -> BaxterLeft from 54% to 28%. There ``g_T`` misses the effects it is asked for by
twice as much (0.032 against 0.015 m summed over x, y, z per skill, effects of 0.07 m) while its skills move away
from the source's (|z_T - z_S| 5.3 against 1.3): on its own robot's layouts it mostly echoes the source skill, and
an effect it has to synthesise comes out imprecise. A richer effect did not help (the block's displacement added:
52% / 28%; the end effector at half the skill too, fitted on window pairs: 46% / 14%). Those were the NLL-kept
sources. With the last-weights source (fit seed 0, 80% on its own layouts, zero-shot 37%) the loss is the source's,
not the translator's: Sawyer's evaluation layouts placed on BaxterLeft's table in the shift frame (``reset(options=
{"object_xy": ...})``; 27 of 100 do not fit on it) are solved by BaxterLeft's own expert in 77% of the 73 that fit,
by the source strategy on its own robot in 41%, and by the effect zero-shot on Sawyer in 42% (x-directed 69 / 56%,
y-directed 33 / 39%): on the layouts it can be given, the translation keeps what the source can do. Fitting the
source also on its expert's successful episodes on Sawyer's layouts (``skill-bench effect-transfer --source-layouts
both``, fit seeds 0-2; the expert solves 67% of them closed loop against 92% on its own) takes the source to 58% on
Sawyer's layouts (72% on its own) and zero-shot to 51% (54 / 55 / 45%) against 34%: 71% of the source.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from agents.demo_sac import WINDOW_SEED_BASE
from agents.expert_skills import ExpertSkills
from agents.skill_clone import MixtureClone, MixtureCloneConfig, MixtureCloneReport, fit_mixture_clone, read_payload
from skill_envs.common import atomic_path
from skill_envs.frames import (
    WorkspaceMap,
    map_task_observation,
    robot_of,
    task_layout,
    task_observations,
    task_space,
    workspace_map,
)

FORMAT = "skill_envs.effect_translator/1"
EFFECT_DIM = 4
"""End-effector displacement (x, y, z) over the skill, then the change of the gripper opening."""
EFFECT_KEY = "effect"


def skill_effects(data: ExpertSkills, skill_length: int, window_seed_base: int = WINDOW_SEED_BASE) -> np.ndarray:
    """``(N, 4)`` effect of each pair's skill, NaN where the episode ends before it is seen: a closed-loop
    pair (one per skill step) against the next pair's observation, a window pair (one per low-level step,
    episodes seeded from ``window_seed_base``) against the observation ``skill_length`` steps on."""
    obs = np.asarray(data.observations["observation"], dtype=np.float64)
    effects = np.full((len(obs), EFFECT_DIM), np.nan, dtype=np.float32)
    for e in np.unique(data.episode):
        rows = np.flatnonzero(data.episode == e)
        lag = skill_length if data.seeds[e] >= window_seed_base else 1
        now, later = rows[:-lag], rows[lag:]
        effects[now] = obs[later, :EFFECT_DIM] - obs[now, :EFFECT_DIM]  # eef_pos (3), gripper_opening (1)
    return effects


class ForwardModel(nn.Module):
    """MLP from (task Dict in sorted keys, skill) to the skill's effect, inputs normalised by fixed statistics."""

    def __init__(self, in_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.register_buffer("shift", torch.zeros(in_dim))
        self.register_buffer("scale", torch.ones(in_dim))
        layers: list[nn.Module] = []
        for a, b in zip((in_dim, *hidden[:-1]), hidden):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.net = nn.Sequential(*layers, nn.Linear(hidden[-1], EFFECT_DIM))

    @staticmethod
    def inputs(task: dict, z) -> torch.Tensor:
        z = torch.as_tensor(np.asarray(z), dtype=torch.float32).reshape(-1, np.shape(z)[-1])
        parts = [torch.as_tensor(np.asarray(task[k]), dtype=torch.float32).reshape(len(z), -1) for k in sorted(task)]
        return torch.cat([*parts, z], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net((x - self.shift) * self.scale)


@dataclass(frozen=True)
class EffectTranslatorConfig:
    hidden: tuple[int, ...] = (512, 512)
    components: int = 5
    steps: int = 10_000
    batch_size: int = 256
    lr: float = 1e-3
    kind: str | None = None
    """The workspace map (:func:`skill_envs.frames.workspace_map`; None: mirror between one robot's arms)."""
    std_floor: float = 1e-2
    """Both models scale their inputs by ``1 / (max(std, std_floor) + 1e-6)`` of their data. They act on another
    robot's states (mapped) and on the other model's outputs, so a feature constant in the data (Reach's
    gripper opening and gripper effect) must not turn a change of 1e-4 into hundreds of standard units: with
    no floor the forward model predicted effects of 190 m and zero-shot Reach (BaxterLeft -> Sawyer, fit seed
    0) was 0%; 100% with a floor."""

    def __post_init__(self):
        if (self.steps < 1 or self.batch_size < 1 or not self.hidden or min(self.hidden) < 1 or self.components < 1
                or not self.std_floor >= 0):
            raise ValueError(f"{self}: pass steps, batch_size, components >= 1, hidden widths >= 1 and "
                             "std_floor >= 0")


class EffectTranslator(nn.Module):
    """``translate(z_S, o_S, o_T)``: see the module docstring. Built for one (source, target) pair and task:
    the source env's task Dict space, the target env's Dict space, both action boxes."""

    def __init__(self, source_robot: str, target_robot: str, task_dim: int, source_action: spaces.Box,
                 target_space: spaces.Dict, target_action: spaces.Box, config: EffectTranslatorConfig | None = None):
        super().__init__()
        self.config = config or EffectTranslatorConfig()
        self.source_robot, self.target_robot, self.task_dim = source_robot, target_robot, int(task_dim)
        self.mapping: WorkspaceMap = workspace_map(source_robot, target_robot, self.config.kind)
        self.source_action, self.target_action = source_action, target_action
        z_dim = int(np.prod(source_action.shape))
        in_dim = self.task_dim + 2 * 3 + z_dim
        self.forward_model = ForwardModel(in_dim, self.config.hidden)
        inverse_space = spaces.Dict({**target_space.spaces,
                                     EFFECT_KEY: spaces.Box(-np.inf, np.inf, (EFFECT_DIM,), np.float32)})
        self.inverse = MixtureClone(inverse_space, target_action,
                                    MixtureCloneConfig(self.config.components, tuple(self.config.hidden),
                                                       std_floor=self.config.std_floor))

    def effect(self, source_obs: dict, z_source) -> np.ndarray:
        """``f_S``: the effects ``(B, 4)`` (source frame) of source skills at source-frame task observations."""
        with torch.no_grad():
            return self.forward_model(ForwardModel.inputs(source_obs, z_source)).numpy()

    def translate(self, z_source, source_obs: dict, target_obs: dict) -> np.ndarray:
        """Target skills (float32, the target's action box) for source skills ``(..., z_S)`` at the source-frame
        task observation and the target's own observation (one or a batch)."""
        z = np.asarray(z_source, dtype=np.float32)
        if z.shape[-1:] != self.source_action.shape or not np.isfinite(z).all():
            raise ValueError(f"source skill of shape {z.shape} (finite: {bool(np.isfinite(z).all())}); the "
                             f"{self.source_robot} skill space is {self.source_action.shape}, finite values")
        single = z.ndim == 1
        effect = self.effect(source_obs, z)
        effect[:, :3] = self.mapping.vector_back(effect[:, :3])
        batch = {k: np.asarray(v).reshape(len(effect), -1) for k, v in target_obs.items() if k in self.inverse.keys}
        action, _ = self.inverse.predict({**batch, EFFECT_KEY: effect.astype(np.float32)})
        action = np.asarray(action, dtype=np.float32).reshape(len(effect), -1)
        return action[0] if single else action

    def save(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {"format": FORMAT, "source_robot": self.source_robot, "target_robot": self.target_robot,
                   "task_dim": self.task_dim, "config": asdict(self.config), "state": self.state_dict(),
                   "source_action": [self.source_action.low.tolist(), self.source_action.high.tolist()],
                   "inverse_shapes": self.inverse.shapes}
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)
        return path


def load_effect_translator(path: str | os.PathLike, target_env: gym.Env) -> EffectTranslator:
    """A translator :meth:`EffectTranslator.save` wrote, for ``target_env`` (``ValueError`` naming the fix when
    the file is not one, or was fitted for another robot or other spaces)."""
    path = Path(path)
    payload = read_payload(path, FORMAT, "effect translator", "fit one with fit_effect_translator and save it")
    target = robot_of(target_env)
    if payload["target_robot"] != target:
        raise ValueError(f"{path} translates {payload['source_robot']} -> {payload['target_robot']}; this env's "
                         f"robot is {target}: fit a {payload['source_robot']} -> {target} translator")
    config = payload["config"]
    config = EffectTranslatorConfig(**{"std_floor": 0.0, **config,  # files from before it had no floor
                                       "hidden": tuple(config["hidden"])})
    low, high = (np.asarray(v, dtype=np.float32) for v in payload["source_action"])
    translator = EffectTranslator(payload["source_robot"], target, payload["task_dim"], spaces.Box(low, high),
                                  target_env.observation_space, target_env.action_space, config)
    try:
        translator.load_state_dict(payload["state"])
    except RuntimeError as exc:
        raise ValueError(f"{path} holds weights of other shapes than this env's translator ({exc}); it was "
                         f"fitted on observations {payload['inverse_shapes']}") from exc
    return translator


@dataclass
class EffectTranslatorReport:
    """What :func:`fit_effect_translator` did: the forward model's mean absolute error per effect value on its
    training pairs (and the effects' mean size beside it), and the inverse model's fit report."""

    forward_pairs: int
    forward_abs_error: list[float]
    effect_abs_mean: list[float]
    inverse: dict


def fit_effect_translator(source_data: ExpertSkills, target_data: ExpertSkills, source_env: gym.Env,
                          target_env: gym.Env, config: EffectTranslatorConfig | None = None,
                          seed: int = 0) -> tuple[EffectTranslator, EffectTranslatorReport]:
    """Fits ``f_S`` on the source robot's expert data and ``g_T`` on the target's (each in its own frame), with
    seeded initialisation and minibatches. ``source_env`` / ``target_env``: the two robots' skill envs of one
    task (their spaces, skill lengths and observation layouts).

    The two fits are independent (:func:`fit_forward_model`, :func:`fit_inverse_model`; each reseeds torch), so
    ``f_S`` is the same for every target of a source and ``g_T`` for every source of a target: a harness may fit
    each once and assemble the translators of several pairs from them, bit for bit."""
    translator = new_effect_translator(source_env, target_env, config)
    forward = fit_forward_model(translator, source_data, source_env, seed)
    inverse = fit_inverse_model(translator, target_data, target_env, seed)
    return translator, EffectTranslatorReport(**forward, inverse=asdict(inverse))


def new_effect_translator(source_env: gym.Env, target_env: gym.Env,
                          config: EffectTranslatorConfig | None = None) -> EffectTranslator:
    """An unfitted translator between the two robots' skill envs of one task (``ValueError`` for envs of two
    tasks)."""
    config = config or EffectTranslatorConfig()
    source, target = robot_of(source_env), robot_of(target_env)
    task_dim, target_dim = task_layout(source_env)[0], task_layout(target_env)[0]
    if target_dim != task_dim:
        raise ValueError(f"{source} and {target} envs have task parts of {task_dim} and {target_dim} values: pass "
                         "the two robots' envs of one task")
    return EffectTranslator(source, target, task_dim, source_env.action_space, target_env.observation_space,
                            target_env.action_space, config)


def fit_forward_model(translator: EffectTranslator, source_data: ExpertSkills, source_env: gym.Env,
                      seed: int = 0) -> dict[str, Any]:
    """Fits ``translator.forward_model`` (``f_S``) on the source robot's expert data (weights from
    ``torch.manual_seed(seed)``, minibatches from a generator seeded with ``seed``); the report's forward fields
    (pairs, mean absolute error per effect value, the effects' mean size)."""
    config = translator.config
    if source_data.actions.shape[1:] != source_env.action_space.shape:
        raise ValueError(f"source data's actions {source_data.actions.shape[1:]} are not {translator.source_robot}'s "
                         f"skills {source_env.action_space.shape}; collect them in {translator.source_robot}'s skill env")
    torch.manual_seed(seed)
    for module in translator.forward_model.modules():
        if isinstance(module, nn.Linear):
            module.reset_parameters()
    effects = skill_effects(source_data, source_env.unwrapped.skill_length)
    keep = np.isfinite(effects).all(1)
    task = {k: v[keep] for k, v in task_observations(source_data.observations, translator.task_dim).items()}
    x = ForwardModel.inputs(task, source_data.actions[keep])
    y = torch.as_tensor(effects[keep])
    translator.forward_model.shift.copy_(x.mean(0))
    translator.forward_model.scale.copy_(1.0 / (x.std(0).clamp_min(config.std_floor) + 1e-6))
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.Adam(translator.forward_model.parameters(), lr=config.lr)
    for _ in range(config.steps):
        pick = torch.randint(len(x), (min(config.batch_size, len(x)),), generator=generator)
        loss = ((translator.forward_model(x[pick]) - y[pick]) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        error = (translator.forward_model(x) - y).abs().mean(0)
    return {"forward_pairs": int(keep.sum()), "forward_abs_error": error.tolist(),
            "effect_abs_mean": y.abs().mean(0).tolist()}


def fit_inverse_model(translator: EffectTranslator, target_data: ExpertSkills, target_env: gym.Env,
                      seed: int = 0) -> MixtureCloneReport:
    """Fits ``translator.inverse`` (``g_T``) on the target robot's expert data: its observations and each skill's
    effect, against the skill (:func:`agents.skill_clone.fit_mixture_clone` with ``seed``)."""
    config = translator.config
    target_effects = skill_effects(target_data, target_env.unwrapped.skill_length)
    keep_t = np.isfinite(target_effects).all(1)
    observations = {k: v[keep_t] for k, v in target_data.observations.items()} | {EFFECT_KEY: target_effects[keep_t]}
    inverse_data = ExpertSkills(target_data.env_id, target_data.skill_action, observations, target_data.actions[keep_t],
                                target_data.episode[keep_t], target_data.seeds, target_data.successes,
                                target_data.model_sha256)
    return fit_mixture_clone(translator.inverse, inverse_data, steps=config.steps, batch_size=config.batch_size,
                             lr=config.lr, seed=seed)


class EffectTranslatedSkillWrapper(gym.Wrapper):
    """The target robot's skill env as the source robot's: observations are the task part and goals in the
    source's frame (:func:`skill_envs.frames.map_task_observation`), actions are source skills, each run as
    ``translator.translate(z_S, o_S, o_T)`` (clipped to the target's box; ``info["translated_skill"]``)."""

    def __init__(self, env: gym.Env, translator: EffectTranslator):
        super().__init__(env)
        robot = robot_of(env)
        if robot != translator.target_robot:
            raise ValueError(f"translator targets {translator.target_robot}; this env's robot is {robot}: "
                             f"use a {translator.source_robot} -> {robot} translator")
        if env.action_space.shape != translator.target_action.shape:
            raise ValueError(f"the env's action space {env.action_space} is not the translator's target skill "
                             f"space {translator.target_action}")
        self.translator = translator
        self.task_dim, self.layout = task_layout(env)
        if self.task_dim != translator.task_dim:
            raise ValueError(f"the env's task part has {self.task_dim} values, the translator's {translator.task_dim}:"
                             " fit it on this task")
        self.action_space = translator.source_action
        self.observation_space = task_space(env.observation_space, self.task_dim)
        self._raw: dict | None = None
        self._mapped: dict | None = None

    def _view(self, raw: dict) -> dict:
        self._raw = raw
        self._mapped = map_task_observation(self.translator.mapping, raw, self.task_dim, self.layout)
        return self._mapped

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._view(obs), info

    def step(self, action):
        if self._raw is None:
            raise RuntimeError("EffectTranslatedSkillWrapper.step before reset: call reset() first")
        z = np.asarray(action, dtype=np.float32)
        if z.shape != self.action_space.shape:
            raise ValueError(f"action of shape {z.shape}; the source skill space is {self.action_space.shape}")
        z_target = np.clip(self.translator.translate(z, self._mapped, self._raw), self.env.action_space.low,
                           self.env.action_space.high)
        obs, reward, terminated, truncated, info = self.env.step(z_target)
        info = {**info, "translated_skill": z_target}
        return self._view(obs), reward, terminated, truncated, info


__all__ = ["EFFECT_DIM", "EffectTranslatedSkillWrapper", "EffectTranslator", "EffectTranslatorConfig",
           "EffectTranslatorReport", "ForwardModel", "fit_effect_translator", "fit_forward_model", "fit_inverse_model",
           "load_effect_translator", "new_effect_translator", "skill_effects"]
