"""A mixture-density clone of the expert's skill choices: ``p(action | observation)`` as a Gaussian mixture.

The expert's skill at a state is not a function of the observation alone: the scripted expert carries its
phase, stall counter and step budgets from one plan to the next (an expert rebuilt at every skill step, the
same planner without that memory, solves 3% of Push-Sawyer where the carried one solves 96%). Where the
observation leaves the phase open, the data hold two or more kinds of skill, and a regression (or a single
Gaussian, as :func:`agents.demo_sac.fit_prior` fits) predicts their mean, a skill that does neither. The
mixture keeps them apart, and the deterministic action is the mean of the most probable component.

The clone also reads :func:`goal_frame_features` (the gap to the goal, the push direction, the end effector
along and across it): the quantities the expert decides by, which an MLP on table coordinates would have to
form as products of its inputs.

Measured (``skill-bench learnability --agents bc_mixture --demo-window-episodes 1000``: raw skills, 400
closed-loop expert episodes + 1000 expert window episodes per env, 10,000 fit steps, 100 evaluation seeds, fit
seeds 0-2, 2-core AMD EPYC): Push 83% / 82% / 81%, Slide 64% / 66% / 62% on Sawyer / BaxterLeft / BaxterRight.
Without the goal-frame features (fit seed 0, same data): Push 65% / 64% (Sawyer / BaxterLeft), Slide 52% / 40%
(Sawyer / BaxterRight); the single-Gaussian clone on the same Push-Sawyer data 31-48%. On the 400 closed-loop
episodes alone a mixture of the same size gave 31% on Push-Sawyer (one fit seed): it needs the windows' data.

Usage::

    clone = MixtureClone(env.observation_space, env.action_space)
    report = fit_mixture_clone(clone, expert_skills, steps=10_000, seed=0)
    action, _ = clone.predict(obs, deterministic=True)
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributions as D
from gymnasium import spaces
from torch import nn

from agents.expert_skills import ExpertSkills
from skill_envs.common import atomic_path

FORMAT = "skill_envs.mixture_clone/1"
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


EEF_XY = slice(0, 2)
"""Where the end effector's table-plane position lies in every env's flat ``observation`` (its layout's
``eef_pos`` comes first)."""
GOAL_FRAME_DIM = 8
GOAL_FRAME_KEYS = ("observation", "achieved_goal", "desired_goal")


def goal_frame_features(observation: torch.Tensor, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
    """``(N, 8)`` features of the task in the frame of the goal: ``desired - achieved`` (3), its norm in the
    table plane, the unit direction from achieved to desired in the plane (2; the push line of Push / Slide),
    and the end effector's offset from the achieved goal along and across that direction.

    These are the quantities the scripted expert decides by (distance left, lined up behind the block or
    not); an MLP on raw table coordinates has to learn them as products of its inputs."""
    gap = desired - achieved
    norm = gap[:, :2].norm(dim=1, keepdim=True)
    u = gap[:, :2] / norm.clamp_min(1e-6)
    rel = observation[:, EEF_XY] - achieved[:, :2]
    along = (rel * u).sum(1, keepdim=True)
    across = rel[:, :1] * u[:, 1:] - rel[:, 1:] * u[:, :1]
    return torch.cat([gap, norm, u, along, across], dim=1)


@dataclass(frozen=True)
class MixtureCloneConfig:
    components: int = 5
    hidden: tuple[int, ...] = (512, 512)
    goal_frame: bool = True
    """Append :func:`goal_frame_features` to the observation (the env's Dict needs ``observation``,
    ``achieved_goal`` and ``desired_goal``, 3-D goals). Measured: see the module's docstring."""
    std_floor: float = 0.0
    """Inputs are scaled by ``1 / (max(std, std_floor) + 1e-6)`` of the training data. A feature constant in the
    data (the gripper opening in Reach) is scaled by 1e6 with no floor: a change of 1e-4 where the clone acts
    becomes 100 standard units. A clone that acts on observations other than its data's (another robot's,
    mapped) needs a floor (``skill-bench effect-transfer``'s source strategy: 1e-3, under the velocities' spread,
    which a floor of 1e-2 flattened: Slide BaxterRight 40% -> 25% on its own robot, fit seed 0)."""

    def __post_init__(self):
        if self.components < 1 or not self.hidden or min(self.hidden) < 1 or not self.std_floor >= 0:
            raise ValueError(f"{self}: pass components >= 1, at least one hidden layer of width >= 1 and "
                             "std_floor >= 0")


class MixtureClone(nn.Module):
    """An MLP from the flattened, normalised Dict observation (keys in sorted order) to a mixture of
    ``components`` diagonal Gaussians over the action (the env's action coordinates)."""

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Box,
                 config: MixtureCloneConfig | None = None):
        super().__init__()
        if not isinstance(observation_space, spaces.Dict) or not isinstance(action_space, spaces.Box):
            raise TypeError(f"MixtureClone needs a Dict observation space and a Box action space; got "
                            f"{type(observation_space).__name__} and {type(action_space).__name__}")
        self.config = config or MixtureCloneConfig()
        self.keys = sorted(observation_space.spaces)
        self.shapes = {k: tuple(observation_space[k].shape) for k in self.keys}
        shapes = self.shapes
        if self.config.goal_frame and not (len(shapes.get("observation", ())) == 1
                                           and shapes.get("achieved_goal") == shapes.get("desired_goal") == (3,)):
            raise ValueError(f"goal-frame features need a flat 'observation' and 3-D 'achieved_goal' and "
                             f"'desired_goal'; this space has {shapes}: pass MixtureCloneConfig(goal_frame=False)")
        in_dim = sum(int(np.prod(s)) for s in self.shapes.values()) + GOAL_FRAME_DIM * self.config.goal_frame
        self.action_dim = int(np.prod(action_space.shape))
        self.register_buffer("low", torch.as_tensor(action_space.low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(action_space.high, dtype=torch.float32))
        self.register_buffer("shift", torch.zeros(in_dim))
        self.register_buffer("scale", torch.ones(in_dim))
        layers: list[nn.Module] = []
        for a, b in zip((in_dim, *self.config.hidden[:-1]), self.config.hidden):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.body = nn.Sequential(*layers)
        k, z = self.config.components, self.action_dim
        self.head = nn.Linear(self.config.hidden[-1], k * (1 + 2 * z))

    def flatten(self, observations: dict) -> torch.Tensor:
        """``(N, in_dim)`` float32 from a Dict of arrays or tensors (batched, or one observation): the keys in
        sorted order, then the goal-frame features where the config asks for them."""
        parts = {}
        for key in self.keys:
            if key not in observations:
                raise KeyError(f"observation lacks the key {key!r} the clone reads (it reads {self.keys})")
            value = torch.as_tensor(np.asarray(observations[key]), dtype=torch.float32)
            parts[key] = value.reshape(-1, int(np.prod(self.shapes[key])))
        extra = [goal_frame_features(*(parts[k] for k in GOAL_FRAME_KEYS))] if self.config.goal_frame else []
        return torch.cat([*parts.values(), *extra], dim=1)

    def set_statistics(self, observations: dict) -> None:
        x = self.flatten(observations)
        self.shift.copy_(x.mean(0))
        self.scale.copy_(1.0 / (x.std(0).clamp_min(self.config.std_floor) + 1e-6))

    def distribution(self, x: torch.Tensor) -> D.MixtureSameFamily:
        """The mixture at flattened observations ``x`` (``(N, in_dim)``)."""
        out = self.head(self.body((x - self.shift) * self.scale))
        k, z = self.config.components, self.action_dim
        logits, rest = out[:, :k], out[:, k:].view(-1, k, 2 * z)
        std = torch.exp(rest[..., z:].clamp(LOG_STD_MIN, LOG_STD_MAX))
        return D.MixtureSameFamily(D.Categorical(logits=logits), D.Independent(D.Normal(rest[..., :z], std), 1))

    @torch.no_grad()
    def act(self, x: torch.Tensor, deterministic: bool = True, generator: torch.Generator | None = None,
            noise: float | None = None):
        """Actions at ``x``, clipped to the action box: the most probable component's mean (``deterministic``);
        otherwise, with ``generator``, a draw from the mixture (``noise=None``: a component by its weight, then
        its Gaussian) or the most probable component's mean plus ``noise`` times its standard deviation of
        Gaussian noise (``noise=0``: the deterministic action)."""
        if noise is not None and not noise >= 0:
            raise ValueError(f"noise={noise}: pass a scale >= 0 of the component's standard deviation, or None to "
                             "draw from the mixture")
        dist = self.distribution(x)
        base, rows = dist.component_distribution.base_dist, torch.arange(len(x))
        if deterministic or noise is not None:
            pick = dist.mixture_distribution.logits.argmax(-1)
        else:
            pick = torch.multinomial(dist.mixture_distribution.probs, 1, generator=generator)[:, 0]
        action = base.loc[rows, pick]
        if not deterministic and noise != 0:
            scale = base.scale[rows, pick] * (1.0 if noise is None else noise)
            action = action + scale * torch.randn(action.shape, generator=generator)
        return torch.maximum(torch.minimum(action, self.high), self.low)

    def predict(self, observation: dict, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict``: one observation (or a batch) -> ``(action, None)`` as numpy float32."""
        single = all(np.asarray(observation[k]).shape == self.shapes[k] for k in self.keys)
        action = self.act(self.flatten(observation), deterministic).numpy().astype(np.float32)
        return (action[0] if single else action.reshape(-1, *self.low.shape)), None

    def save(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {"format": FORMAT, "config": asdict(self.config), "keys": self.keys,
                   "shapes": self.shapes, "state": self.state_dict()}
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)
        return path


def read_payload(path: Path, fmt: str, kind: str, fix: str) -> dict:
    """The dict a ``torch.save`` of format ``fmt`` wrote to ``path``: ``FileNotFoundError`` when it is missing,
    ``ValueError`` when unreadable or of another format, each naming ``kind`` and the ``fix``."""
    if not path.is_file():
        raise FileNotFoundError(f"{kind} {path} does not exist; {fix}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several kinds for a corrupt file
        raise ValueError(f"{path} is not a readable {kind} ({exc}); {fix}") from exc
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        raise ValueError(f"{path} is not a file of the {kind} format {fmt!r}; {fix}")
    return payload


def load_mixture_clone(path: str | os.PathLike, observation_space: spaces.Dict,
                       action_space: spaces.Box) -> MixtureClone:
    """A clone :meth:`MixtureClone.save` wrote, for an env of these spaces (``ValueError`` naming the fix when
    the file is not one, or was fitted on other spaces)."""
    path = Path(path)
    payload = read_payload(path, FORMAT, "mixture clone", "fit one with fit_mixture_clone and save it")
    config = payload["config"]
    clone = MixtureClone(observation_space, action_space,  # files from before goal_frame existed had none
                         MixtureCloneConfig(int(config["components"]), tuple(config["hidden"]),
                                            bool(config.get("goal_frame", False)),
                                            float(config.get("std_floor", 0.0))))
    if clone.keys != list(payload["keys"]) or clone.shapes != {k: tuple(v) for k, v in payload["shapes"].items()}:
        raise ValueError(f"{path} was fitted on observations {payload['shapes']}; this env's are {clone.shapes}")
    try:
        clone.load_state_dict(payload["state"])
    except RuntimeError as exc:
        raise ValueError(f"{path} holds weights of other shapes than this env's clone ({exc})") from exc
    return clone


@dataclass
class MixtureCloneReport:
    """What :func:`fit_mixture_clone` did: steps, pairs, the mean NLL (nats per pair) on the training pairs
    and on the held-out episodes, and the step whose weights were kept (lowest held-out NLL)."""

    steps: int
    train_pairs: int
    valid_pairs: int
    train_nll: float
    valid_nll: float
    kept_step: int


def _mean_nll(clone: MixtureClone, x: torch.Tensor, y: torch.Tensor, chunk: int = 8192) -> float:
    if not len(x):
        return float("nan")
    with torch.no_grad():
        total = sum(float(-clone.distribution(x[i:i + chunk]).log_prob(y[i:i + chunk]).sum())
                    for i in range(0, len(x), chunk))
    return total / len(x)


def fit_mixture_clone(clone: MixtureClone, data: ExpertSkills, *, steps: int = 10_000, batch_size: int = 256,
                      lr: float = 1e-3, valid_fraction: float = 0.1, seed: int = 0,
                      check_every: int = 1000, keep: str = "valid") -> MixtureCloneReport:
    """Maximum likelihood of the expert's actions (Adam, ``steps`` minibatches drawn by a ``torch.Generator``
    seeded with ``seed``; the weights are initialised from ``torch.manual_seed(seed)``'s stream). Every
    ``valid_fraction``-th episode (by index, so every source of ``data`` is represented) is held out, and
    ``keep="valid"`` keeps the weights of the check with the lowest held-out NLL (all pairs train when there is
    one episode); ``keep="last"`` keeps the last step's (the held-out NLL is still reported).

    The held-out NLL is a poor guide for a clone that reads the task observation only (no joint state): the
    source strategies of ``skill-bench effect-transfer`` had their lowest held-out NLL at step 1000-2000 of
    10,000, and Slide-BaxterLeft (fit seed 0, 100 evaluation seeds, no self-imitation) succeeded in 25% of
    episodes with those weights, 52 / 73 / 80% with the last of 3,000 / 10,000 / 30,000 steps, while the held-out
    NLL rose from -5.1 to -4.1 / -3.0 / +4.6."""
    if data.actions.shape[1:] != (clone.action_dim,):
        raise ValueError(f"expert skills have actions of shape {data.actions.shape[1:]}; the clone acts in "
                         f"({clone.action_dim},): collect them in the env the clone acts in ({data.env_id})")
    missing = sorted(set(clone.keys) - set(data.observations))
    if missing:
        raise ValueError(f"expert skills lack the observation keys {missing} the clone reads")
    if steps < 1 or batch_size < 1 or check_every < 1 or not 0 <= valid_fraction < 1:
        raise ValueError(f"steps={steps}, batch_size={batch_size}, check_every={check_every}, valid_fraction="
                         f"{valid_fraction}; pass positive counts and a fraction in [0, 1)")
    if keep not in ("valid", "last"):
        raise ValueError(f"keep={keep!r}; pass 'valid' (the lowest held-out NLL's weights) or 'last'")
    torch.manual_seed(seed)
    for module in clone.modules():
        if isinstance(module, nn.Linear):
            module.reset_parameters()
    every = round(1 / valid_fraction) if valid_fraction > 0 else 0
    held = (data.episode % every == every - 1) if every and len(np.unique(data.episode)) >= every else \
        np.zeros(len(data), dtype=bool)
    x_all = clone.flatten(data.observations)
    y_all = torch.as_tensor(np.clip(data.actions, clone.low.numpy(), clone.high.numpy()), dtype=torch.float32)
    clone.set_statistics({k: v[~held] for k, v in data.observations.items()})
    x, y = x_all[torch.as_tensor(~held)], y_all[torch.as_tensor(~held)]
    xv, yv = x_all[torch.as_tensor(held)], y_all[torch.as_tensor(held)]
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.Adam(clone.parameters(), lr=lr)
    best, kept, kept_step = float("inf"), None, steps
    for step in range(1, steps + 1):
        pick = torch.randint(len(x), (min(batch_size, len(x)),), generator=generator)
        loss = -clone.distribution(x[pick]).log_prob(y[pick]).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if keep == "valid" and len(xv) and (step % check_every == 0 or step == steps):
            valid = _mean_nll(clone, xv, yv)
            if valid < best:
                best, kept_step = valid, step
                kept = {k: v.clone() for k, v in clone.state_dict().items()}
    if kept is not None:
        clone.load_state_dict(kept)
    return MixtureCloneReport(steps, len(x), len(xv), _mean_nll(clone, x, y), _mean_nll(clone, xv, yv), kept_step)
