"""SAC in skill space started from, and held near, the expert's skill choices (SPiRL's prior, goal-aware).

SPiRL (Pertsch et al., 2020) replaces SAC's entropy bonus by a KL divergence to a skill prior learned from
offline data: the agent maximises ``r - alpha * KL(pi(.|s) || p(.|s))``, with ``alpha`` tuned so the KL stays
near a target. Here the prior ``p`` is a behaviour-cloned copy of the actor itself, fitted to the scripted
expert's closed-loop skill choices (:mod:`agents.expert_skills`) on the agent's own observation (goal
included), then frozen. The agent starts at the prior, and RL is meant to improve on it.

Measured (Reach-Sawyer, raw skills, 400 expert episodes, seed 0, 20 curve seeds): the clone alone succeeds
100%; once the actor trains it falls to 35-55% by 200 episodes, with the coefficient tuned to a KL of 1 or
0.1 nat or fixed at 1 or 10, with or without 100 critic-only episodes first (:class:`DemoSAC`). The skills
are sensitive to small changes of ``z`` (the expert's own skills with noise of 0.1 half-widths of the box
succeed 35% on Push instead of 93%), so the actor's small moves under a critic fitted to a few hundred
episodes already break them.

It is a stock SB3 ``SAC``: :class:`PriorKLActor` returns ``log pi(a|s) - log p(a|s)`` (a one-sample estimate
of the KL, through the reparameterised action) wherever SAC reads ``log pi``, so SAC's critic target, actor
loss and entropy-coefficient tuning all see the KL; ``target_entropy = -target_kl``. HER relabelling is
sound: the prior is evaluated on the relabelled observation, never on the stored action.

    model = DemoSAC(PriorKLPolicy, env, replay_buffer_class=HerReplayBuffer, target_entropy=-target_kl, ...)
    fit_prior(model, expert_skills)      # clone the expert into the actor, freeze a copy as the prior
    model.learn(...)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import Actor, MultiInputPolicy

from agents.expert_skills import ExpertSkills, collect_expert_skills, collect_expert_windows

ACTION_MARGIN = 1e-3
"""Cloned actions are kept this far inside the squashed box (``atanh`` of +-1 is infinite)."""
MIN_SCALE = 1e-2
"""Observation features that vary less than this in the expert data are scaled by this instead (a block's
height barely varies while it sits on the table, and a fall must not read as 100 standard deviations)."""
CLIP = 10.0
"""Normalised features are clipped to +-this."""


class NormalizedDictExtractor(BaseFeaturesExtractor):
    """SB3's ``CombinedExtractor`` for Box-only Dict observations, with a fixed per-feature affine
    normalisation (buffers, saved with the policy) set from the expert data by :func:`fit_prior`. Our
    observations are positions in metres and joint angles whose spread is 0.01-0.2: unscaled, an MLP barely
    sees a 2 cm error in where the block is."""

    def __init__(self, observation_space: spaces.Dict):
        keys = list(observation_space.spaces)
        for key, space in observation_space.spaces.items():
            if not isinstance(space, spaces.Box):
                raise TypeError(f"observation key {key!r} is a {type(space).__name__}; NormalizedDictExtractor "
                                "reads Box entries only")
        sizes = [int(np.prod(observation_space.spaces[k].shape)) for k in keys]
        super().__init__(observation_space, features_dim=sum(sizes))
        self.keys = keys
        self.register_buffer("mean", torch.zeros(sum(sizes)))
        self.register_buffer("scale", torch.ones(sum(sizes)))

    def set_statistics(self, observations: dict[str, np.ndarray]) -> None:
        flat = np.concatenate([np.asarray(observations[k]).reshape(len(observations[k]), -1) for k in self.keys], 1)
        self.mean.copy_(torch.as_tensor(flat.mean(0)))
        self.scale.copy_(torch.as_tensor(np.maximum(flat.std(0), MIN_SCALE)))

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        flat = torch.cat([observations[k].flatten(1) for k in self.keys], dim=1)
        return torch.clamp((flat - self.mean) / self.scale, -CLIP, CLIP)


class PriorKLActor(Actor):
    """SB3's SAC actor with a frozen twin, the prior: ``action_log_prob`` returns ``log pi - log p`` once the
    prior is set (:meth:`set_prior`), plain ``log pi`` before. The twin and its on/off flag are part of the
    state dict, so ``SAC.save`` / ``SAC.load`` keep them."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        twin = Actor(*args, **kwargs)
        for parameter in twin.parameters():
            parameter.requires_grad_(False)
        self.prior = twin.eval()
        self.register_buffer("prior_active", torch.zeros((), dtype=torch.bool))

    def set_prior(self) -> None:
        """Freezes a copy of the actor's current weights as the prior and switches the KL on."""
        own = {k: v for k, v in self.state_dict().items() if not k.startswith("prior.") and k != "prior_active"}
        self.prior.load_state_dict(own)
        self.prior_active.fill_(True)

    def train(self, mode: bool = True):
        super().train(mode)
        self.prior.eval()  # the prior never trains
        return self

    def prior_log_prob(self, obs, actions: torch.Tensor) -> torch.Tensor:
        """``log p(a | s)`` of squashed actions ``(B, action_dim)`` in ``[-1, 1]``."""
        mean, log_std, _ = self.prior.get_action_dist_params(obs)
        return self.prior.action_dist.proba_distribution(mean, log_std).log_prob(actions)

    def action_log_prob(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        actions, log_prob = super().action_log_prob(obs)
        if not bool(self.prior_active):
            return actions, log_prob
        return actions, log_prob - self.prior_log_prob(obs, actions)


class PriorKLPolicy(MultiInputPolicy):
    """``MultiInputPolicy`` (Dict observations, as goal-conditioned envs and HER need) with a :class:`PriorKLActor`
    and, unless told otherwise, :class:`NormalizedDictExtractor` features."""

    def __init__(self, *args, features_extractor_class=NormalizedDictExtractor, **kwargs):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)

    def make_actor(self, features_extractor=None) -> PriorKLActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return PriorKLActor(**actor_kwargs).to(self.device)


class DemoSAC(SAC):
    """SB3's ``SAC`` whose actor and KL coefficient stand still for the first ``actor_delay`` env steps.

    A freshly built critic is noise: actor updates against it pull a cloned actor anywhere (measured:
    Reach-Sawyer's clone 100% -> 70% -> 45% over its first 200 episodes), and a coefficient tuned while the
    KL is still ~0 shrinks toward 0 before it is needed. While the delay lasts the clone acts and the critic
    learns its values; only then does the actor move. Everything else is SAC's (``_update_learning_rate``
    sets the two optimisers' rates to 0 during the delay; Adam then takes no step).
    """

    def __init__(self, *args, actor_delay: int = 0, **kwargs):
        if actor_delay < 0:
            raise ValueError(f"actor_delay={actor_delay}; pass 0 (no delay) or a number of env steps")
        self.actor_delay = int(actor_delay)
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self.num_timesteps <= self.actor_delay:  # the updates after env steps 1..actor_delay
            for optimizer in (self.actor.optimizer, self.ent_coef_optimizer):
                for group in getattr(optimizer, "param_groups", []):
                    group["lr"] = 0.0


@dataclass
class CloneReport:
    """What :func:`fit_prior` did: gradient steps, pairs used, the mean negative log-likelihood of the
    expert's (squashed) actions and the mean squared error of the deterministic action (in the actor's
    ``[-1, 1]`` units) on the training pairs and on the held-out episodes (``nan``: none held out), and the
    step whose weights were kept (``steps`` unless the held-out error chose an earlier one)."""

    steps: int
    train_pairs: int
    valid_pairs: int
    train_nll: float
    valid_nll: float
    train_mse: float = float("nan")
    valid_mse: float = float("nan")
    kept_step: int = 0


CLONE_LOSSES = ("nll", "mse")
"""``nll``: maximum likelihood of the expert's actions under the squashed Gaussian (mean and std together).
``mse``: the deterministic action's squared error fits the mean, the likelihood with the mean held fixed fits
the std, and the weights of the check (every ``check_every`` steps) with the lowest held-out squared error are
kept: with few, hard-to-predict labels the likelihood shrinks the std on the training pairs and fits the mean
to them alone (Push-Sawyer, 400 expert episodes: train NLL -35, held-out +265). Measured on Push-Sawyer (400
expert + 1000 window episodes, fit seeds 0-2, 100 evaluation seeds) ``mse`` is the worse: 27/21/21% success
against ``nll``'s 38/31/48%; the labels are multimodal (see :mod:`agents.skill_clone`), and a mean fits none."""


def _tensors(data: ExpertSkills, index: np.ndarray, device) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v[index], device=device) for k, v in data.observations.items()}


def _nll_mse(actor: Actor, obs: dict, actions: torch.Tensor, detach_mean: bool = False):
    mean, log_std, _ = actor.get_action_dist_params(obs)
    mse = ((torch.tanh(mean) - actions) ** 2).mean()
    nll = -actor.action_dist.proba_distribution(mean.detach() if detach_mean else mean, log_std).log_prob(actions).mean()
    return nll, mse


def _scores(actor: Actor, data: ExpertSkills, index: np.ndarray, actions: torch.Tensor, device,
            chunk: int = 8192) -> tuple[float, float]:
    """Mean NLL and squared error over ``index`` (in chunks: the windows' data can be large)."""
    if not len(index):
        return float("nan"), float("nan")
    nll = mse = 0.0
    with torch.no_grad():
        for first in range(0, len(index), chunk):
            part = index[first:first + chunk]
            a, b = _nll_mse(actor, _tensors(data, part, device), actions[part])
            nll, mse = nll + float(a) * len(part), mse + float(b) * len(part)
    return nll / len(index), mse / len(index)


def fit_prior(model, data: ExpertSkills, *, steps: int = 3000, batch_size: int = 256, lr: float = 1e-3,
              valid_fraction: float = 0.1, seed: int = 0, loss: str = "nll", check_every: int = 500) -> CloneReport:
    """Sets the observation statistics of every :class:`NormalizedDictExtractor` from ``data``,
    behaviour-clones ``data`` into ``model``'s actor (``loss``, one of :data:`CLONE_LOSSES`; Adam, ``steps``
    minibatches drawn by a ``torch.Generator`` seeded with ``seed``), then freezes it as the prior
    (:meth:`PriorKLActor.set_prior`). The last ``valid_fraction`` of the episodes are held out: for the
    reported scores, and with ``loss="mse"`` to choose the weights kept."""
    actor = model.actor
    if not isinstance(actor, PriorKLActor):
        raise TypeError(f"model's actor is a {type(actor).__name__}; build the SAC with policy=PriorKLPolicy")
    if loss not in CLONE_LOSSES:
        raise ValueError(f"loss={loss!r}; expected one of {CLONE_LOSSES}")
    space = model.action_space
    if data.actions.shape[1:] != space.shape:
        raise ValueError(f"expert skills have actions of shape {data.actions.shape[1:]}; the model acts in "
                         f"{space}: collect them in the env the model trains on ({data.env_id}, "
                         f"skill_action={data.skill_action!r})")
    missing = sorted(set(model.observation_space.spaces) - set(data.observations))
    if missing:
        raise ValueError(f"expert skills lack the observation keys {missing} the model reads")
    if steps < 1 or batch_size < 1 or check_every < 1:
        raise ValueError(f"steps={steps}, batch_size={batch_size}, check_every={check_every}; pass at least 1 each")
    device = model.device
    for module in model.policy.modules():  # actor, critic and target critic each have one
        if isinstance(module, NormalizedDictExtractor):
            module.set_statistics(data.observations)
    episodes = np.unique(data.episode)
    held = episodes[len(episodes) - round(valid_fraction * len(episodes)):] if len(episodes) > 1 else episodes[:0]
    valid_mask = np.isin(data.episode, held)
    train_index, valid_index = np.flatnonzero(~valid_mask), np.flatnonzero(valid_mask)
    scaled = np.clip(model.policy.scale_action(data.actions), -1 + ACTION_MARGIN, 1 - ACTION_MARGIN)
    actions = torch.as_tensor(scaled, dtype=torch.float32, device=device)
    generator = torch.Generator().manual_seed(seed)
    weights = [p for n, p in actor.named_parameters() if not n.startswith("prior.")]
    optimizer = torch.optim.Adam(weights, lr=lr)
    choose = loss == "mse" and len(valid_index) > 0
    best, kept, kept_step = float("inf"), None, steps
    for step in range(1, steps + 1):
        actor.set_training_mode(True)
        pick = train_index[torch.randint(len(train_index), (min(batch_size, len(train_index)),),
                                         generator=generator).numpy()]
        nll, mse = _nll_mse(actor, _tensors(data, pick, device), actions[pick], detach_mean=loss == "mse")
        optimizer.zero_grad()
        (nll if loss == "nll" else mse + nll).backward()
        optimizer.step()
        if choose and (step % check_every == 0 or step == steps):
            actor.set_training_mode(False)
            _, valid_mse = _scores(actor, data, valid_index, actions, device)
            if valid_mse < best:
                best, kept_step = valid_mse, step
                kept = {n: p.detach().clone() for n, p in actor.named_parameters() if not n.startswith("prior.")}
    actor.set_training_mode(False)
    if kept is not None:
        with torch.no_grad():
            for n, p in actor.named_parameters():
                if n in kept:
                    p.copy_(kept[n])
    train_nll, train_mse = _scores(actor, data, train_index, actions, device)
    valid_nll, valid_mse = _scores(actor, data, valid_index, actions, device)
    actor.set_prior()
    return CloneReport(steps, len(train_index), len(valid_index), train_nll, valid_nll, train_mse, valid_mse,
                       kept_step)


EXPERT_SEED_BASE = 2_000_000
"""Expert episode ``i`` resets with seed ``EXPERT_SEED_BASE + i``; DAgger round ``r`` uses
``DAGGER_SEED_BASE + r * episodes + i``. Neither range meets the learnability evaluation seeds (1,000,000+)."""
DAGGER_SEED_BASE = 3_000_000
WINDOW_SEED_BASE = 4_000_000
"""Low-level expert episode ``i`` of :attr:`CloneConfig.window_episodes` resets with ``WINDOW_SEED_BASE + i``."""


@dataclass(frozen=True)
class CloneConfig:
    """How :func:`expert_clone_data` builds the data the actor clones."""

    expert_episodes: int = 400
    """Episodes of the expert choosing skills closed loop (offline data; no agent episode)."""
    window_episodes: int = 0
    """The expert's own low-level episodes whose every step starts a pair (:func:`collect_expert_windows`),
    added to the closed-loop pairs before any DAgger round; 0: none."""
    dagger_rounds: int = 0
    """DAgger rounds after the first clone: the clone acts, the expert labels the states it reaches."""
    dagger_episodes: int = 200
    """Episodes per DAgger round."""
    steps: int = 10000
    """Gradient steps of the first clone (each DAgger round refits for half as many)."""
    loss: str = "nll"
    """The DAgger refits' :func:`fit_prior` loss (:data:`CLONE_LOSSES`)."""

    def __post_init__(self):
        if (self.expert_episodes < 1 or self.dagger_rounds < 0 or self.dagger_episodes < 1 or self.steps < 1
                or self.window_episodes < 0):
            raise ValueError(f"{self}: expert_episodes, dagger_episodes and steps must be >= 1, dagger_rounds and "
                             "window_episodes >= 0")
        if self.loss not in CLONE_LOSSES:
            raise ValueError(f"loss={self.loss!r}; expected one of {CLONE_LOSSES}")


def expert_clone_data(env_id: str, make_model: Callable[[], object], clone: CloneConfig, *, skill_action: str = "raw",
                      workers: int = 0, progress: bool = True, **env_kwargs) -> tuple[ExpertSkills, list[dict]]:
    """The expert's closed-loop skill choices on ``env_id`` plus ``clone.dagger_rounds`` DAgger rounds.

    ``make_model()`` builds the SAC (``policy=PriorKLPolicy``) whose actor is cloned between rounds (:func:`fit_prior`
    with seed ``r`` in round ``r``), so the data depend on the env, the skill model and ``clone`` only. Returns the data and
    one record per round: the acting policy's success on the round's episodes (the expert's in round 0), the
    pairs so far and the clone's NLLs.
    """
    data = collect_expert_skills(env_id, [EXPERT_SEED_BASE + i for i in range(clone.expert_episodes)],
                                 skill_action=skill_action, workers=workers, progress=progress, **env_kwargs)
    rounds = [{"round": 0, "acting": "expert", "episodes": clone.expert_episodes,
               "success_rate": float(data.successes.mean()), "pairs": len(data)}]
    if clone.window_episodes:
        windows = collect_expert_windows(env_id, [WINDOW_SEED_BASE + i for i in range(clone.window_episodes)],
                                         skill_action=skill_action, workers=workers, progress=progress, **env_kwargs)
        data = data.extend(windows)
        rounds[0] |= {"window_episodes": clone.window_episodes,
                      "window_success_rate": float(windows.successes.mean()), "pairs": len(data)}
    model = make_model() if clone.dagger_rounds else None
    for r in range(clone.dagger_rounds):
        report = fit_prior(model, data, steps=clone.steps if r == 0 else clone.steps // 2, seed=r, loss=clone.loss)
        rounds[-1] |= {"clone_train_nll": report.train_nll, "clone_valid_nll": report.valid_nll}
        first = DAGGER_SEED_BASE + r * clone.dagger_episodes
        new = collect_expert_skills(env_id, list(range(first, first + clone.dagger_episodes)),
                                    skill_action=skill_action, policy=model.policy, workers=workers,
                                    progress=progress, **env_kwargs)
        data = data.extend(new)
        rounds.append({"round": r + 1, "acting": "clone", "episodes": clone.dagger_episodes,
                       "success_rate": float(new.successes.mean()), "pairs": len(data)})
    return data, rounds
