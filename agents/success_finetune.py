"""Fine-tuning a mixture clone in a new env on its own successful episodes (success-filtered self-imitation).

A strategy that transfers zero-shot (a :class:`~agents.skill_clone.MixtureClone` of the source robot's expert,
run on the target robot through a translator) acts for ``episodes`` episodes in the target env, sampling its
skills from its own mixture (exploration); the pairs of the episodes that end in success (final-step
``info["is_success"]``) are then imitated, each minibatch half from them and half from the strategy's
original data so that it keeps what it knew (``share``), by Adam from the strategy's own weights and input
statistics. The only signal from the target robot is its success; no expert acts there. This is filtered
behaviour cloning (RL by supervised learning on the returns that succeed), the fine-tuning of a clone that
needs no critic within a budget of 50 episodes.

:func:`self_improve` runs rounds of the same on the strategy's *own* robot (its source robot, before any
transfer): a strategy cloned from the expert on the task observation alone solves less than the expert, and its
own successes are data the expert's demonstrations do not hold (the states it reaches). The best round by
deterministic success on validation seeds is kept (without validation seeds: the last round).

Episodes are seeded (``seed_base + i``), sampling and minibatches come from ``torch.Generator``s seeded with
``seed``: same seed, same fine-tuned strategy.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from agents.expert_skills import ExpertSkills, window_skills
from agents.skill_clone import MixtureClone
from skill_envs.envs.skill import SkillEnv

FINETUNE_SEED_BASE = 5_000_000
"""Seeds of the fine-tuning episodes: disjoint from the expert data (2M, 3M, 4M) and evaluation (1M) seeds."""


@dataclass(frozen=True)
class SuccessFinetuneConfig:
    episodes: int = 50
    """Episodes in the new env (the fine-tuning budget)."""
    steps: int = 2_000
    batch_size: int = 256
    lr: float = 3e-4
    share: float = 0.5
    """Share of each minibatch drawn from the successful episodes' pairs (the rest from the original data)."""
    stochastic: bool = True
    """Sample skills from the mixture while collecting (False: its deterministic action)."""
    seed_base: int = FINETUNE_SEED_BASE
    noise: float | None = None
    """How a stochastic collection explores (:meth:`MixtureClone.act`): None draws from the clone's mixture; a
    scale ``s`` adds ``s`` times the most probable component's standard deviation of Gaussian noise to its mean."""
    relabel: bool = False
    """Imitate every low-level step of the successful episodes with the skill the robot executed from there
    (:func:`collect_episodes`' ``relabel``; a skill env only) instead of the skills the clone chose."""

    def __post_init__(self):
        if self.episodes < 1 or self.steps < 0 or self.batch_size < 1 or not self.lr > 0 or not 0 < self.share <= 1 \
                or (self.noise is not None and not self.noise >= 0):
            raise ValueError(f"{self}: pass episodes >= 1, steps >= 0, batch_size >= 1, lr > 0, 0 < share <= 1 and "
                             "noise None or >= 0")


@dataclass
class SuccessFinetuneReport:
    """The fine-tuning episodes (their seeds and final-step successes), the pairs imitated and the steps taken
    (0 when no episode succeeded: the strategy is left as it was)."""

    seeds: list[int]
    successes: list[float]
    success_pairs: int
    steps: int
    final_nll: float


def _own_skill_env(env: gym.Env) -> SkillEnv:
    """The :class:`SkillEnv` under ``env`` when every wrapper keeps its spaces (no translating wrapper: the
    windows are encoded by the env's own skill model)."""
    base = env.unwrapped
    if not isinstance(base, SkillEnv):
        raise TypeError(f"relabel=True encodes the executed low-level path into skills, but {env} is not a skill env "
                         f"({type(base).__name__}): pass relabel=False (a joint-space clone's pairs are already every "
                         "low-level step)")
    if env.action_space != base.action_space or env.observation_space != base.observation_space:
        raise ValueError(f"relabel=True needs the skill env's own actions and observations; {env} changes them "
                         f"({env.action_space} over {base.action_space}): relabel in the clone's own skill env, "
                         "without a translating wrapper")
    return base


def collect_episodes(env: gym.Env, clone: MixtureClone, seeds: list[int], generator: torch.Generator,
                     stochastic: bool = True, noise: float | None = None, relabel: bool = False,
                     ) -> tuple[list[dict[str, np.ndarray]], list[np.ndarray], list[float]]:
    """One episode per seed with the clone acting (``stochastic`` with ``noise``: see :meth:`MixtureClone.act`):
    per episode the stacked observations it acted on, its actions, and the final step's ``is_success``.

    ``relabel`` (a skill env): the pairs are instead every *low-level* step's observation and the skill of the
    window the robot then executed (:func:`~agents.expert_skills.window_skills` of the episode's skill states;
    shorter at its end): hindsight relabelling of the skills chosen with the skills run, ``H`` pairs per skill step,
    as :func:`~agents.expert_skills.collect_expert_windows` makes the expert's."""
    base = _own_skill_env(env) if relabel else None
    recording = base.record_low_level if relabel else False
    observations, actions, successes = [], [], []
    try:
        if relabel:
            base.record_low_level = True
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            seen, taken, path = [], [], []
            while True:
                with torch.no_grad():
                    action = clone.act(clone.flatten(obs), not stochastic, generator, noise)[0].numpy()
                seen.append(obs)
                taken.append(action.astype(np.float32))
                obs, _, terminated, truncated, info = env.step(action)
                if relabel:  # the observations before the step's later low-level steps (its last: the next obs)
                    rows, ran = info["low_level_observations"], len(info["skill_states"]) - 1
                    seen.extend({k: v[i] for k, v in rows.items()} for i in range(ran - 1))
                    path.append(info["skill_states"][1 if path else 0:])
                if terminated or truncated:
                    break
            if relabel:
                taken = list(window_skills(base, np.concatenate(path)))
            observations.append({k: np.stack([np.asarray(o[k]) for o in seen]) for k in seen[0]})
            actions.append(np.stack(taken))
            successes.append(float(info.get("is_success", 0.0)))
    finally:
        if relabel:
            base.record_low_level = recording
    return observations, actions, successes


def success_finetune(clone: MixtureClone, data: ExpertSkills, env: gym.Env,
                     config: SuccessFinetuneConfig | None = None, seed: int = 0) -> SuccessFinetuneReport:
    """Fine-tunes ``clone`` in place: ``config.episodes`` episodes in ``env`` (whose observations and actions
    are the clone's: for another robot, a translating wrapper), then ``config.steps`` Adam steps on the
    successful episodes' pairs mixed with ``data`` (the clone's original data)."""
    return _finetune(clone, data, env, config or SuccessFinetuneConfig(), seed)[0]


def _finetune(clone: MixtureClone, data: ExpertSkills, env: gym.Env, config: SuccessFinetuneConfig, seed: int,
              earlier: tuple[torch.Tensor, torch.Tensor] | None = None,
              ) -> tuple[SuccessFinetuneReport, tuple[torch.Tensor, torch.Tensor] | None]:
    """:func:`success_finetune`, imitating ``earlier`` successful pairs (inputs, clipped labels) beside this
    round's; also returns the pairs imitated (``earlier`` and this round's; None when there are none)."""
    missing = sorted(set(clone.keys) - set(data.observations))
    if missing or data.actions.shape[1:] != (clone.action_dim,):
        raise ValueError(f"the original data (keys {sorted(data.observations)}, actions {data.actions.shape[1:]}) are "
                         f"not the clone's (keys {clone.keys}, actions ({clone.action_dim},)): pass the data it was "
                         "fitted on")
    if env.action_space.shape != (clone.action_dim,):
        raise ValueError(f"env actions {env.action_space.shape}; the clone acts in ({clone.action_dim},): wrap the env "
                         "so that it takes the clone's skills")
    seeds = [config.seed_base + i for i in range(config.episodes)]
    sampler = torch.Generator().manual_seed(seed)
    observations, actions, successes = collect_episodes(env, clone, seeds, sampler, config.stochastic, config.noise,
                                                        config.relabel)
    won = [i for i, s in enumerate(successes) if s]
    pairs = earlier
    if won:
        new_x = torch.cat([clone.flatten(observations[i]) for i in won])
        new_y = torch.as_tensor(np.clip(np.concatenate([actions[i] for i in won]), clone.low.numpy(),
                                        clone.high.numpy()))
        pairs = (new_x, new_y) if earlier is None else (torch.cat([earlier[0], new_x]), torch.cat([earlier[1], new_y]))
    if pairs is None or config.steps == 0:
        count = 0 if pairs is None else len(pairs[0])
        return SuccessFinetuneReport(seeds, successes, count, 0, float("nan")), pairs
    new_x, new_y = pairs
    old_x = clone.flatten(data.observations)
    old_y = torch.as_tensor(np.clip(data.actions, clone.low.numpy(), clone.high.numpy()), dtype=torch.float32)
    n_new = max(1, round(config.share * config.batch_size))
    n_old = config.batch_size - n_new
    generator = torch.Generator().manual_seed(seed + 1)
    optimizer = torch.optim.Adam(clone.parameters(), lr=config.lr)
    for _ in range(config.steps):
        pick_new = torch.randint(len(new_x), (n_new,), generator=generator)
        pick_old = torch.randint(len(old_x), (n_old,), generator=generator)
        x = torch.cat([new_x[pick_new], old_x[pick_old]])
        y = torch.cat([new_y[pick_new], old_y[pick_old]])
        loss = -clone.distribution(x).log_prob(y).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        nll = float(-clone.distribution(new_x).log_prob(new_y).mean())
    return SuccessFinetuneReport(seeds, successes, len(new_x), config.steps, nll), pairs


SELF_IMPROVE_SEED_BASE = 6_000_000
"""Seeds of :func:`self_improve`'s episodes (round ``k``: ``+ k * episodes``)."""
VALIDATION_SEED_BASE = 7_000_000
"""Seeds of :func:`self_improve`'s validation episodes: the choice of the best round never sees the evaluation
seeds (1M)."""


@dataclass(frozen=True)
class SelfImproveConfig:
    """Rounds of :func:`success_finetune` in the clone's own env, each of ``episodes`` episodes, until the
    deterministic success on ``validation_episodes`` validation seeds reaches ``target`` or ``rounds`` are
    spent; the weights of the best validated round are kept. ``validation_episodes=0``: no validation, every
    round is run and the last one's weights are kept (each round's own success, on its ``episodes`` episodes,
    measures the weights of the round before)."""

    rounds: int = 3
    episodes: int = 100
    steps: int = 2_000
    validation_episodes: int = 50
    target: float = 0.8
    noise: float | None = None
    """How the rounds' episodes explore (:attr:`SuccessFinetuneConfig.noise`; None: draws from the mixture)."""
    relabel: bool = False
    """The rounds imitate the skills executed from every low-level step (:attr:`SuccessFinetuneConfig.relabel`)."""
    accumulate: bool = False
    """Each round imitates the successful episodes of every round so far, not only its own (a growing buffer of
    successes, as filtered behaviour cloning keeps one; still half of each minibatch beside the expert data)."""

    def __post_init__(self):
        if self.rounds < 0 or self.episodes < 1 or self.steps < 0 or self.validation_episodes < 0 \
                or not 0 < self.target <= 1 or (self.noise is not None and not self.noise >= 0):
            raise ValueError(f"{self}: pass rounds >= 0, episodes >= 1, steps >= 0, validation_episodes >= 0, "
                             "0 < target <= 1 and noise None or >= 0")


@dataclass
class SelfImproveReport:
    """Validation success before the first round and after each (``validation[0]``: the clone as given; empty
    without validation episodes), the successes of each round's episodes, the round whose weights were kept (0:
    none improved on the clone; the last without validation), and every episode the rounds and validations took
    (the strategy's training budget on its own robot)."""

    validation: list[float]
    round_successes: list[list[float]]
    kept_round: int
    episodes: int


def _round_config(config: SelfImproveConfig, k: int) -> SuccessFinetuneConfig:
    """Round ``k``'s :func:`success_finetune`: its own seeds (``SELF_IMPROVE_SEED_BASE + k * episodes`` on)."""
    return SuccessFinetuneConfig(episodes=config.episodes, steps=config.steps, noise=config.noise,
                                 relabel=config.relabel, seed_base=SELF_IMPROVE_SEED_BASE + k * config.episodes)


def self_improve(clone: MixtureClone, data: ExpertSkills, env: gym.Env, config: SelfImproveConfig | None = None,
                 seed: int = 0) -> SelfImproveReport:
    """Improves ``clone`` in place on its own robot by rounds of success-filtered imitation of its own episodes
    (:func:`success_finetune`, round ``k`` seeded ``seed * 1000 + k``); stops at ``config.target`` validation
    success. The clone ends with the weights of its best validated round (ties: the earlier), or of its last
    round without validation episodes. ``config.accumulate``: each round imitates the successes of the rounds
    before it too."""
    config = config or SelfImproveConfig()
    kept = None  # with accumulate: every round's successful pairs so far

    def run_round(k: int) -> list[float]:
        nonlocal kept
        report, pairs = _finetune(clone, data, env, _round_config(config, k), seed * 1000 + k, kept)
        kept = pairs if config.accumulate else None
        return report.successes

    if config.validation_episodes == 0:
        rounds = [run_round(k) for k in range(config.rounds)]
        return SelfImproveReport([], rounds, config.rounds, config.rounds * config.episodes)
    seeds = [VALIDATION_SEED_BASE + i for i in range(config.validation_episodes)]
    generator = torch.Generator().manual_seed(seed)

    def validate() -> float:
        return float(np.mean(collect_episodes(env, clone, seeds, generator, stochastic=False)[2]))

    def snapshot() -> dict[str, torch.Tensor]:
        return {name: value.clone() for name, value in clone.state_dict().items()}

    validation, rounds = [validate()], []
    best = (snapshot(), 0)
    for k in range(config.rounds):
        if max(validation) >= config.target:
            break
        rounds.append(run_round(k))
        validation.append(validate())
        if validation[-1] > validation[best[1]]:
            best = (snapshot(), k + 1)
    clone.load_state_dict(best[0])
    episodes = len(validation) * config.validation_episodes + len(rounds) * config.episodes
    return SelfImproveReport(validation, rounds, best[1], episodes)


__all__ = ["FINETUNE_SEED_BASE", "SELF_IMPROVE_SEED_BASE", "VALIDATION_SEED_BASE", "SelfImproveConfig",
           "SelfImproveReport", "SuccessFinetuneConfig", "SuccessFinetuneReport", "collect_episodes", "self_improve",
           "success_finetune"]
