"""Fit a state-conditioned skill prior ``p(z | s)`` to a robot's corpus (SPiRL's skill prior, on our skills).

The training pairs are (the robot's skill state where a skill starts, the skill ``z`` the skill model encodes
there) from the corpus's training demos; the loss is the Gaussian's negative log-likelihood. The held-out
demos give a validation NLL, reported beside the NLL of the state-independent prior
(:class:`~skill_envs.skills.SkillPrior`, as in the ``whitened`` coordinates) fitted to the same skills: the
conditioning is worth using only where it is lower.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.distributions import MultivariateNormal
from tqdm import tqdm

from agents.tvi.train import corpus_split

from skill_envs.common import atomic_write_text, file_sha256, machine_info
from skill_envs.skills.model import SkillModel, fit_skill_prior, load_skill_model
from skill_envs.skills.state_prior import PRIORS_DIR, StatePrior, StatePriorNet, shipped_prior_path


@dataclass
class StatePriorConfig:
    robot: str = "Sawyer"
    corpus: str = ""
    """The robot's corpus (``skill-bench collect``); default ``data/<robot>.hdf5``."""
    model: str | None = None
    """The skill model file; default the shipped one."""
    out: str | None = None
    """Where the prior is written; default the shipped location (``skill_envs/skills/priors/<robot>.pt``)."""
    iterations: int = 4000
    """Adam steps."""
    batch_size: int = 256
    """Skills per step."""
    lr: float = 1e-3
    """Adam learning rate."""
    hidden: int = 256
    """Width of the MLP's hidden layers."""
    layers: int = 2
    """Hidden layers."""
    seed: int = 0
    """Seeds the network's initialisation and the batches."""

    def __post_init__(self):
        for name in ("iterations", "batch_size", "hidden", "layers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}; expected a positive integer")
        if not self.lr > 0:
            raise ValueError(f"lr={self.lr!r}; expected > 0")


def skill_pairs(model: SkillModel, skill_states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(start states ``(N, state_dim)``, skills ``(N, z_dim)``): one row per skill the model encodes."""
    states, skills = [], []
    for trajectory, (z, starts) in zip(skill_states, model.encode_many(skill_states)):
        states.append(np.asarray(trajectory)[starts])
        skills.append(z[starts])
    return np.concatenate(states), np.concatenate(skills)


def _split(corpus: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Skill states of the corpus's train and valid demos (:func:`agents.tvi.train.corpus_split`; every tenth
    demo held out where the corpus has no valid split)."""
    _, train, valid = corpus_split(corpus)
    train, valid = [t.skill_states for t in train], [t.skill_states for t in valid]
    if not valid:
        valid, train = train[::10], [s for i, s in enumerate(train) if i % 10]
    return train, valid


def marginal_nll(train_skills: np.ndarray, valid_skills: np.ndarray) -> float:
    """Mean NLL of ``valid_skills`` under the state-independent Gaussian of ``train_skills`` (the ``whitened``
    coordinates' prior, fitted to the same skills): what the state conditioning must beat."""
    prior = fit_skill_prior(train_skills)
    covariance = prior.transform @ prior.transform.T
    dist = MultivariateNormal(torch.as_tensor(prior.mean), covariance_matrix=torch.as_tensor(covariance))
    return float(-dist.log_prob(torch.as_tensor(valid_skills, dtype=torch.float64)).mean())


def train_state_prior(cfg: StatePriorConfig, command: str = "") -> tuple[Path, dict]:
    """Fits, saves and returns (path, metrics) of the prior of ``cfg.robot``'s skill model."""
    model = load_skill_model(cfg.model or cfg.robot, cfg.robot)
    corpus = cfg.corpus or f"data/{cfg.robot}.hdf5"
    if not Path(corpus).is_file():
        raise FileNotFoundError(f"corpus {corpus} not found: collect it with `skill-bench collect --robot {cfg.robot}`"
                                " or pass --corpus")
    started = time.perf_counter()
    train_states, valid_states = _split(corpus)
    s_train, z_train = skill_pairs(model, train_states)
    s_valid, z_valid = skill_pairs(model, valid_states)
    to_tensor = lambda a: torch.as_tensor(a, dtype=torch.float32)
    x_train, y_train = to_tensor(model.normaliser.state(s_train)), to_tensor(z_train)
    x_valid, y_valid = to_tensor(model.normaliser.state(s_valid)), to_tensor(z_valid)
    generator = torch.Generator().manual_seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    net = StatePriorNet(model.config.state_dim, model.z_dim, cfg.hidden, cfg.layers)
    optimiser = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    with torch.no_grad():
        history = [{"iteration": 0, "train_nll": float("nan"),
                    "valid_nll": float(-net.distribution(x_valid).log_prob(y_valid).mean())}]
    for it in tqdm(range(1, cfg.iterations + 1), desc=f"state prior {cfg.robot}", mininterval=5):
        index = torch.randint(len(x_train), (cfg.batch_size,), generator=generator)
        loss = -net.distribution(x_train[index]).log_prob(y_train[index]).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if it % 500 == 0 or it == cfg.iterations:
            with torch.no_grad():
                valid = float(-net.distribution(x_valid).log_prob(y_valid).mean())
            history.append({"iteration": it, "train_nll": loss.item(), "valid_nll": valid})
    metrics = {"train_skills": len(z_train), "valid_skills": len(z_valid), "valid_nll": history[-1]["valid_nll"],
               "marginal_valid_nll": marginal_nll(z_train, z_valid), "seconds": time.perf_counter() - started,
               "history": history}
    provenance = {"config": asdict(cfg), "corpus": str(corpus), "corpus_sha256": file_sha256(corpus),
                  "command": command, "machine": machine_info(), **{k: v for k, v in metrics.items() if k != "history"}}
    prior = StatePrior(net, model, model.file_sha256, provenance)
    path = prior.save(cfg.out or shipped_prior_path(cfg.robot))
    if path.resolve().parent == PRIORS_DIR.resolve():
        write_card(PRIORS_DIR)
    return path, metrics


def write_card(directory: Path = PRIORS_DIR) -> Path:
    """``README.md`` of the priors in ``directory``: per prior, its skill model, data and validation NLL beside the
    state-independent Gaussian's (from each file's provenance; what a file does not record is said so)."""
    rows = []
    for path in sorted(Path(directory).glob("*.pt")):
        blob = torch.load(path, map_location="cpu", weights_only=True)
        p = json.loads(blob["provenance"])
        machine = p.get("machine") or {}
        rows.append([path.name, blob["robot"], blob["model_sha256"][:10], p.get("train_skills"), p.get("valid_skills"),
                     f"{p.get('valid_nll', float('nan')):.2f}", f"{p.get('marginal_valid_nll', float('nan')):.2f}",
                     p.get("config", {}).get("iterations"), f"`{p.get('command') or 'not recorded'}`",
                     (machine.get("git_commit") or "not recorded")[:12], machine.get("cpu_model") or "not recorded"])
    header = ["file", "robot", "skill model sha256", "train skills", "valid skills", "valid NLL",
              "state-independent NLL", "iterations", "command", "commit", "machine"]
    lines = ["# Shipped state-conditioned skill priors", "",
             "`p(z | s)` of each shipped skill model (`skill_envs.skills.state_prior`; `SkillEnv(skill_action=\"prior\")`).",
             "NLL: mean negative log-likelihood (nats per skill) of the held-out demos' skills given their start",
             "states; the state-independent Gaussian is fitted to the same training skills (the `whitened` action's",
             "kind of prior). Written by `agents.state_prior.write_card` from the files' provenance.", "",
             "| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in rows]
    return atomic_write_text(Path(directory) / "README.md", "\n".join(lines) + "\n")
