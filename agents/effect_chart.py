"""Fit a robot's effect chart (:mod:`skill_envs.skills.effect_chart`) on its own skill env.

The data is play, not demonstrations of a task: episodes of the robot's Reach, Push and Slide skill envs in the
state prior's coordinates (``skill_action="prior"``), each skill drawn as ``u ~ N(0, scale^2 I)`` (clipped to
the box), so every skill is one the corpus used from a state like the one it starts in. Each skill step gives
a triple: the skill state where it starts, the skill it ran, and the effect it had (the end effector's
displacement and the gripper opening's change over the step, executed closed loop, contacts included). The
chart's ``cap`` is the 95th percentile of each effect's size; the inverse mixture is fitted by negative
log-likelihood, the forward MLP by squared error, each keeping the weights of its lowest loss on held-out
episodes (every tenth).
"""

from __future__ import annotations

import copy
import json
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from skill_envs.common import atomic_write_text, machine_info
from skill_envs.skills.effect_chart import CHARTS_DIR, EFFECT_DIM, EffectChart, EffectChartNet, shipped_chart_path
from skill_envs.skills.model import SkillModel, load_skill_model
from skill_envs.tasks import TASKS

CHART_SEED_BASE = 9_000_000
"""Play episodes are reset with seeds from here (evaluation seeds are 1,000,000+)."""


@dataclass
class EffectChartConfig:
    robot: str = "Sawyer"
    model: str | None = None
    """The skill model file; default the shipped one."""
    state_prior: str | None = None
    """The state prior file the play skills are drawn from; default the shipped prior of the shipped model."""
    out: str | None = None
    """Where the chart is written; default the shipped location (``skill_envs/skills/charts/<robot>.pt``)."""
    tasks: tuple[str, ...] = ("Reach", "Push", "Slide")
    """The skill envs played in (the robot's scenes; the chart never reads the task)."""
    episodes: int = 800
    """Play episodes per task."""
    scale: float = 1.0
    """Standard deviation of the play skills in the state prior's coordinates."""
    iterations: int = 8000
    """Adam steps of each network."""
    batch_size: int = 256
    lr: float = 1e-3
    hidden: int = 256
    layers: int = 2
    components: int = 5
    """Gaussian components of the inverse mixture."""
    seed: int = 0
    """Seeds the play skills, the networks' initialisation and the batches."""
    workers: int = 1
    """Processes collecting play episodes (one task per process at a time)."""

    def __post_init__(self):
        self.tasks = tuple(self.tasks)
        for name in ("episodes", "iterations", "batch_size", "hidden", "layers", "components", "workers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}; expected a positive integer")
        if not (self.lr > 0 and self.scale > 0):
            raise ValueError(f"lr={self.lr!r}, scale={self.scale!r}; expected both > 0")
        unknown = sorted(set(self.tasks) - set(TASKS))
        if unknown or not self.tasks:
            raise ValueError(f"tasks={list(self.tasks)!r}; expected some of {sorted(TASKS)}")


def play_triples(robot: str, task: str, episodes: int, *, model: str | SkillModel | None = None,
                 state_prior: str | None = None, scale: float = 1.0, seed: int = 0,
                 first_episode: int = 0) -> dict[str, np.ndarray]:
    """Play episodes ``first_episode ..`` of ``task`` in ``robot``'s skill env: ``states (N, state_dim)``,
    ``skills (N, z_dim)``, ``effects (N, 4)``, ``episode (N,)`` (the episode index). Episode ``i`` is reset with
    seed ``CHART_SEED_BASE + i`` and draws its skills from ``default_rng([seed, task index, i])``."""
    from skill_envs.envs.skill import SkillEnv

    env = SkillEnv(robot=robot, task=task, skill_model=model, skill_action="prior", state_prior=state_prior)
    task_index = sorted(TASKS).index(task)
    bound = env.action_space.high
    rows: dict[str, list] = {"states": [], "skills": [], "effects": [], "episode": []}
    for i in range(first_episode, first_episode + episodes):
        rng = np.random.default_rng([seed, task_index, i])
        obs, _ = env.reset(seed=CHART_SEED_BASE + i)
        done = False
        while not done:
            state = env._skill_state()
            u = np.clip(rng.normal(size=env.action_space.shape) * scale, -bound, bound)
            before = np.asarray(obs["observation"][:EFFECT_DIM], dtype=np.float64)
            rows["skills"].append(env.skill_from_action(u))
            obs, _, terminated, truncated, _ = env.step(u.astype(np.float32))
            rows["states"].append(state)
            rows["effects"].append(np.asarray(obs["observation"][:EFFECT_DIM], dtype=np.float64) - before)
            rows["episode"].append(i)
            done = terminated or truncated
    env.close()
    return {k: np.asarray(v) for k, v in rows.items()}


def _worker_init() -> None:
    torch.set_num_threads(1)


def _play(args: tuple) -> dict[str, np.ndarray]:
    robot, task, episodes, model, state_prior, scale, seed = args
    return play_triples(robot, task, episodes, model=model, state_prior=state_prior, scale=scale, seed=seed)


def collect_play(cfg: EffectChartConfig, progress: bool = True) -> dict[str, np.ndarray]:
    """:func:`play_triples` of every task of ``cfg``, joined in task order (``task (N,)`` added: its index in
    ``cfg.tasks``); the same arrays for any ``workers``."""
    jobs = [(cfg.robot, task, cfg.episodes, cfg.model, cfg.state_prior, cfg.scale, cfg.seed) for task in cfg.tasks]
    if cfg.workers > 1:
        with ProcessPoolExecutor(min(cfg.workers, len(jobs)), mp.get_context("spawn"), _worker_init) as pool:
            parts = list(tqdm(pool.map(_play, jobs), total=len(jobs), desc=f"play {cfg.robot}", disable=not progress))
    else:
        parts = [_play(job) for job in tqdm(jobs, desc=f"play {cfg.robot}", disable=not progress)]
    joined = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    joined["task"] = np.concatenate([np.full(len(p["episode"]), t) for t, p in enumerate(parts)])
    return joined


def effect_cap(effects: np.ndarray) -> np.ndarray:
    """Per effect value, the 95th percentile of its size (at least 1e-3): what one action unit asks for."""
    return np.maximum(np.percentile(np.abs(effects), 95, axis=0), 1e-3)


def _fit(loss_of, module: torch.nn.Module, train: int, valid_loss, cfg: EffectChartConfig,
         generator: torch.Generator, desc: str) -> list[dict]:
    """Adam on ``module``'s parameters against ``loss_of(index)``; leaves the module at its lowest ``valid_loss()``
    and returns the history."""
    optimiser = torch.optim.Adam(module.parameters(), lr=cfg.lr)
    best, best_state, history = float("inf"), None, []
    for it in tqdm(range(1, cfg.iterations + 1), desc=desc, mininterval=5):
        loss = loss_of(torch.randint(train, (cfg.batch_size,), generator=generator))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if it % 250 == 0 or it == cfg.iterations:
            valid = valid_loss()
            history.append({"iteration": it, "train": loss.item(), "valid": valid})
            if valid < best:
                best, best_state = valid, copy.deepcopy(module.state_dict())
    module.load_state_dict(best_state)
    return history


def fit_chart(model: SkillModel, data: dict[str, np.ndarray], cfg: EffectChartConfig) -> tuple[EffectChart, dict]:
    """The chart of ``model`` fitted on play ``data`` (:func:`collect_play`), and its metrics."""
    cap = effect_cap(data["effects"])
    valid_rows = (data["episode"] % 10) == 0
    to_tensor = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)
    states = to_tensor(model.normaliser.state(data["states"]))
    actions, skills = to_tensor(data["effects"] / cap), to_tensor(data["skills"])
    train, valid = torch.as_tensor(~valid_rows), torch.as_tensor(valid_rows)
    if int(valid.sum()) == 0 or int(train.sum()) == 0:
        raise ValueError(f"{len(valid_rows)} play skills of episodes {np.unique(data['episode']).tolist()[:12]}: the "
                         "episodes whose index is a multiple of 10 are held out and the others train, so both must "
                         "be there; play at least 11 episodes per task")
    s_t, a_t, z_t = states[train], actions[train], skills[train]
    s_v, a_v, z_v = states[valid], actions[valid], skills[valid]
    torch.manual_seed(cfg.seed)
    net = EffectChartNet(model.config.state_dim, model.z_dim, cfg.hidden, cfg.layers, cfg.components)
    with torch.no_grad():
        inverse_in, forward_in = torch.cat([s_t, a_t], 1), torch.cat([s_t, z_t], 1)
        net.inverse_shift.copy_(inverse_in.mean(0))
        net.inverse_scale.copy_(1.0 / (inverse_in.std(0).clamp_min(1e-2) + 1e-6))
        net.forward_shift.copy_(forward_in.mean(0))
        net.forward_scale.copy_(1.0 / (forward_in.std(0).clamp_min(1e-2) + 1e-6))
    generator = torch.Generator().manual_seed(cfg.seed)

    def inverse_valid():
        with torch.no_grad():
            return float(-net.inverse(s_v, a_v).log_prob(z_v).mean())

    def forward_valid():
        with torch.no_grad():
            return float(((net.effect(s_v, z_v) - a_v) ** 2).mean())

    inverse_history = _fit(lambda i: -net.inverse(s_t[i], a_t[i]).log_prob(z_t[i]).mean(),
                           torch.nn.ModuleList([net.inverse_trunk, net.inverse_head]), len(s_t), inverse_valid, cfg,
                           generator, f"chart {model.robot}: inverse")
    forward_history = _fit(lambda i: ((net.effect(s_t[i], z_t[i]) - a_t[i]) ** 2).mean(), net.forward_net, len(s_t),
                           forward_valid, cfg, generator, f"chart {model.robot}: forward")
    chart = EffectChart(net, model, cap, model.file_sha256)
    with torch.no_grad():
        forward_error = ((net.effect(s_v, z_v) - a_v).abs().mean(0).double().numpy() * cap)
        round_trip = ((net.effect(s_v, net.closest(s_v, a_v)) - a_v).abs().mean(0).double().numpy() * cap)
    metrics = {"train_skills": int(train.sum()), "valid_skills": int(valid.sum()), "cap": cap.tolist(),
               "effect_abs_mean": np.abs(data["effects"][valid_rows]).mean(0).tolist(),
               "valid_nll": min(h["valid"] for h in inverse_history),
               "forward_abs_error": forward_error.tolist(), "round_trip_abs_error": round_trip.tolist(),
               "round_trip_rule": "closest",
               "history": {"inverse": inverse_history, "forward": forward_history}}
    return chart, metrics


def train_effect_chart(cfg: EffectChartConfig, command: str = "", progress: bool = True) -> tuple[Path, dict]:
    """Plays, fits, saves and returns (path, metrics) of the chart of ``cfg.robot``'s skill model."""
    model = load_skill_model(cfg.model or cfg.robot, cfg.robot)
    started = time.perf_counter()
    data = collect_play(cfg, progress)
    play_seconds = time.perf_counter() - started
    chart, metrics = fit_chart(model, data, cfg)
    metrics |= {"play_seconds": play_seconds, "seconds": time.perf_counter() - started}
    chart.provenance = {"config": asdict(cfg), "command": command, "machine": machine_info(),
                        **{k: v for k, v in metrics.items() if k != "history"}}
    path = chart.save(cfg.out or shipped_chart_path(cfg.robot))
    if path.resolve().parent == CHARTS_DIR.resolve():
        write_card(CHARTS_DIR)
    return path, metrics


def write_card(directory: Path = CHARTS_DIR) -> Path:
    """``README.md`` of the charts in ``directory`` (from each file's provenance)."""
    rows = []
    for path in sorted(Path(directory).glob("*.pt")):
        blob = torch.load(path, map_location="cpu", weights_only=True)
        p = json.loads(blob["provenance"])
        machine = p.get("machine") or {}
        mm = lambda values: " / ".join(f"{1000 * v:.0f}" for v in (values or [])[:3]) or "—"
        rows.append([path.name, blob["robot"], blob["model_sha256"][:10], p.get("train_skills"), p.get("valid_skills"),
                     mm(p.get("cap")), mm(p.get("effect_abs_mean")), f"{p.get('valid_nll', float('nan')):.2f}",
                     mm(p.get("forward_abs_error")),
                     mm(p.get("round_trip_abs_error")) + ("" if p.get("round_trip_rule") else " (1)"),
                     f"`{p.get('command') or 'not recorded'}`", (machine.get("git_commit") or "not recorded")[:12],
                     machine.get("cpu_model") or "not recorded"])
    header = ["file", "robot", "skill model sha256", "train skills", "valid skills", "cap x / y / z (mm)",
              "mean effect (mm)", "valid NLL", "forward error (mm)", "round trip (mm)", "command", "commit", "machine"]
    lines = ["# Shipped effect charts", "",
             "Skills addressed by their effect on the end effector (`skill_envs.skills.effect_chart`;",
             "`SkillEnv(skill_action=\"effect\")`), fitted on play in the robot's skill envs (skills drawn from its",
             "state prior). **cap**: the effect one action unit asks for (95th percentile of the play's effects);",
             "**mean effect**: the held-out play's mean effect size; **valid NLL**: the inverse mixture's nats per",
             "held-out skill; **forward error**: mean |predicted - executed| effect of the held-out skills;",
             "**round trip**: mean |f(s, chart(s, e)) - e| on the held-out effects (the forward model's word on the",
             "chart's skills). (1): measured when fitted with the most probable component's mean as the chart's",
             "skill; the chart now takes the component whose predicted effect is nearest the request.",
             "Written by `agents.effect_chart.write_card` from the files' provenance.", "",
             "| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in rows]
    return atomic_write_text(Path(directory) / "README.md", "\n".join(lines) + "\n")


__all__ = ["CHART_SEED_BASE", "EffectChartConfig", "collect_play", "effect_cap", "fit_chart", "play_triples",
           "train_effect_chart", "write_card"]
