"""Success-filtered fine-tuning: seeded episodes, nothing learnt from failures, the successes imitated."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.expert_skills import collect_expert_skills
from agents.skill_clone import MixtureClone, MixtureCloneConfig, fit_mixture_clone
from agents.success_finetune import (
    FINETUNE_SEED_BASE,
    SELF_IMPROVE_SEED_BASE,
    VALIDATION_SEED_BASE,
    SelfImproveConfig,
    SelfImproveReport,
    SuccessFinetuneConfig,
    _finetune,
    _round_config,
    collect_episodes,
    self_improve,
    success_finetune,
)

ENV = "SkillEnvs/Reach-BaxterLeft-Skill-v0"


class ReportSuccess(gym.Wrapper):
    """The env with every episode's end reported as a success (what the target's reward would say)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "is_success": 1.0} if terminated or truncated else info


@pytest.fixture(scope="module")
def fitted():
    data = collect_expert_skills(ENV, [2_000_000, 2_000_001], workers=1, progress=False)
    env = gym.make(ENV)
    clone = MixtureClone(env.observation_space, env.action_space, MixtureCloneConfig(2, (32,)))
    fit_mixture_clone(clone, data, steps=20, seed=0, check_every=10)
    return data, clone.state_dict()


def _clone(state) -> MixtureClone:
    env = gym.make(ENV)
    clone = MixtureClone(env.observation_space, env.action_space, MixtureCloneConfig(2, (32,)))
    clone.load_state_dict(state)
    return clone


def test_failures_leave_the_strategy_unchanged(fitted):
    data, state = fitted
    clone = _clone(state)
    report = success_finetune(clone, data, gym.make(ENV), SuccessFinetuneConfig(episodes=2, steps=5), seed=0)
    assert report.seeds == [FINETUNE_SEED_BASE, FINETUNE_SEED_BASE + 1] and report.successes == [0.0, 0.0]
    assert report.steps == 0 and report.success_pairs == 0
    assert all(torch.equal(v, state[k]) for k, v in clone.state_dict().items())


def test_successes_are_imitated_and_the_same_seed_gives_the_same_strategy(fitted):
    data, state = fitted
    config = SuccessFinetuneConfig(episodes=2, steps=5, batch_size=8)
    first, second = _clone(state), _clone(state)
    report = success_finetune(first, data, ReportSuccess(gym.make(ENV)), config, seed=3)
    success_finetune(second, data, ReportSuccess(gym.make(ENV)), config, seed=3)
    assert report.successes == [1.0, 1.0] and report.steps == 5 and report.success_pairs > 0
    assert np.isfinite(report.final_nll)
    assert not torch.equal(first.state_dict()["head.weight"], state["head.weight"])  # it learnt
    assert all(torch.equal(v, second.state_dict()[k]) for k, v in first.state_dict().items())
    assert torch.equal(first.scale, state["scale"])  # its input statistics are kept


def test_bad_input_is_refused(fitted):
    data, state = fitted
    with pytest.raises(ValueError, match="0 < share <= 1"):
        SuccessFinetuneConfig(share=0.0)
    with pytest.raises(ValueError, match="wrap the env"):
        success_finetune(_clone(state), data, gym.make("SkillEnvs/Reach-BaxterLeft-v0"), SuccessFinetuneConfig(1))


class SeedOfEpisode(gym.Wrapper):
    """The env, remembering the seed its current episode was reset with (``self.seed``)."""

    seed = None

    def reset(self, *, seed=None, options=None):
        self.seed = seed
        return self.env.reset(seed=seed, options=options)


class RecordActions(SeedOfEpisode):
    """The env, keeping every action it is sent by the seed of its episode."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = {}

    def step(self, action):
        self.actions.setdefault(self.seed, []).append(np.array(action))
        return self.env.step(action)


def test_noise_sets_how_the_episodes_explore(fitted):
    """``noise=0`` collects the deterministic actions, ``noise > 0`` others; :func:`self_improve` passes its
    ``noise`` to its rounds (validations stay deterministic); a negative scale is refused."""
    data, state = fitted

    def collected(config):
        env = RecordActions(gym.make(ENV))
        success_finetune(_clone(state), data, env, config, seed=0)
        return np.concatenate(env.actions[FINETUNE_SEED_BASE])

    deterministic = collected(SuccessFinetuneConfig(episodes=1, steps=0, stochastic=False))
    np.testing.assert_array_equal(collected(SuccessFinetuneConfig(episodes=1, steps=0, noise=0.0)), deterministic)
    assert not np.allclose(collected(SuccessFinetuneConfig(episodes=1, steps=0, noise=0.5)), deterministic)
    env = RecordActions(gym.make(ENV))
    self_improve(_clone(state), data, env, SelfImproveConfig(rounds=1, episodes=1, steps=0, validation_episodes=1,
                                                            noise=0.0), seed=0)
    probe = RecordActions(gym.make(ENV))
    success_finetune(_clone(state), data, probe, SuccessFinetuneConfig(
        episodes=1, steps=0, stochastic=False, seed_base=SELF_IMPROVE_SEED_BASE), seed=0)
    np.testing.assert_array_equal(np.concatenate(env.actions[SELF_IMPROVE_SEED_BASE]),
                                  np.concatenate(probe.actions[SELF_IMPROVE_SEED_BASE]))
    for make in (SuccessFinetuneConfig, SelfImproveConfig):
        with pytest.raises(ValueError, match="noise None or >= 0"):
            make(noise=-0.1)


def test_relabel_imitates_the_skill_executed_from_every_low_level_step(fitted):
    """``relabel``: the same episodes, but one pair per low-level step: the observation there and the skill
    model's encoding of the next ``H`` executed skill states (checked against a replay of the chosen skills in
    a recording env); the env's ``record_low_level`` is left as it was; refused off a skill env or through a
    wrapper that changes the skill env's actions."""
    data, state = fitted
    clone, env = _clone(state), gym.make(ENV)
    chosen = collect_episodes(env, clone, [11], torch.Generator().manual_seed(0))
    relabelled = collect_episodes(env, clone, [11], torch.Generator().manual_seed(0), relabel=True)
    assert env.unwrapped.record_low_level is False and relabelled[2] == chosen[2]
    (obs,), (labels,), horizon = relabelled[0], relabelled[1], env.unwrapped.skill_length
    steps = env.unwrapped.episode_low_level_steps
    assert labels.shape == (steps, 16) and all(len(v) == steps for v in obs.values())
    assert all(np.array_equal(obs[k][::horizon], chosen[0][0][k]) for k in obs)  # the skill steps' observations
    replay = gym.make(ENV, record_low_level=True)
    replay.reset(seed=11)
    path = [replay.step(a)[4]["skill_states"] for a in chosen[1][0]]
    states = np.concatenate([path[0]] + [p[1:] for p in path[1:]])
    assert len(states) == steps + 1
    model = env.unwrapped.skill_model
    for t in (0, 3, horizon, steps - 1):
        np.testing.assert_allclose(labels[t], model.encode_segments([states[t:t + horizon + 1]])[0], atol=1e-5)
    report = success_finetune(_clone(state), data, ReportSuccess(gym.make(ENV)),
                              SuccessFinetuneConfig(episodes=2, steps=2, batch_size=8, relabel=True), seed=0)
    assert report.success_pairs == 2 * steps and report.steps == 2
    assert _round_config(SelfImproveConfig(relabel=True), 1).relabel is True
    with pytest.raises(TypeError, match="is not a skill env"):
        collect_episodes(gym.make("SkillEnvs/Reach-BaxterLeft-v0"), clone, [0], torch.Generator(), relabel=True)
    unit = np.ones(16, np.float32)
    rescaled = gym.wrappers.RescaleAction(gym.make(ENV), -unit, unit)
    with pytest.raises(ValueError, match="without a translating wrapper"):
        collect_episodes(rescaled, clone, [0], torch.Generator(), relabel=True)


class SuccessFromSeed(SeedOfEpisode):
    """Episodes on validation seeds succeed once the clone's ``head`` has changed (a stand-in for a strategy
    that improved); the rounds' own episodes always succeed, so each round has pairs to imitate."""

    def __init__(self, env, state):
        super().__init__(env)
        self.state, self.clone = state, None

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            changed = not torch.equal(self.clone.state_dict()["head.weight"], self.state["head.weight"])
            won = self.seed < VALIDATION_SEED_BASE or changed
            info = {**info, "is_success": float(won)}
        return obs, reward, terminated, truncated, info


def test_self_improve_keeps_the_best_validated_round_and_stops_at_the_target(fitted):
    data, state = fitted
    clone = _clone(state)
    env = SuccessFromSeed(gym.make(ENV), state)
    env.clone = clone
    config = SelfImproveConfig(rounds=3, episodes=2, steps=3, validation_episodes=2, target=1.0)
    report = self_improve(clone, data, env, config, seed=1)
    # validation 0% as fitted, 100% after round 1: the target is met, no second round
    assert report.validation == [0.0, 1.0] and report.kept_round == 1 and len(report.round_successes) == 1
    assert report.episodes == 2 * 2 + 2 and not torch.equal(clone.state_dict()["head.weight"], state["head.weight"])
    # no round helps (nothing succeeds anywhere): the clone as fitted is kept, every round spent
    clone = _clone(state)
    report = self_improve(clone, data, gym.make(ENV), config, seed=1)
    assert report.validation == [0.0] * 4 and report.kept_round == 0 and len(report.round_successes) == 3
    assert all(torch.equal(v, state[k]) for k, v in clone.state_dict().items())
    with pytest.raises(ValueError, match="rounds >= 0"):
        SelfImproveConfig(rounds=-1)


def test_self_improve_without_validation_runs_every_round_and_keeps_the_last(fitted):
    """``validation_episodes=0``: no validation episode (the target cannot stop it), every round is run and the
    clone ends with the last round's weights: those of two rounds run one by one with the same seeds."""
    data, state = fitted
    config = SelfImproveConfig(rounds=2, episodes=2, steps=3, validation_episodes=0, target=0.1)
    clone, env = _clone(state), RecordActions(ReportSuccess(gym.make(ENV)))
    report = self_improve(clone, data, env, config, seed=1)
    assert report.validation == [] and report.kept_round == 2 and report.episodes == 4
    assert report.round_successes == [[1.0, 1.0], [1.0, 1.0]]
    assert sorted(env.actions) == [SELF_IMPROVE_SEED_BASE + i for i in range(4)]  # no validation seed
    by_hand = _clone(state)
    for k in range(2):
        success_finetune(by_hand, data, ReportSuccess(gym.make(ENV)), SuccessFinetuneConfig(
            episodes=2, steps=3, seed_base=SELF_IMPROVE_SEED_BASE + 2 * k), seed=1000 + k)
    assert all(torch.equal(v, by_hand.state_dict()[k]) for k, v in clone.state_dict().items())
    with pytest.raises(ValueError, match="validation_episodes >= 0"):
        SelfImproveConfig(validation_episodes=-1)


class SucceedBelow(SeedOfEpisode):
    """The env with the episodes of seeds below ``limit`` reported as successes at their end, the others not."""

    def __init__(self, env, limit: int):
        super().__init__(env)
        self.limit = limit

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info = {**info, "is_success": float(self.seed < self.limit)}
        return obs, reward, terminated, truncated, info


def test_self_improve_accumulate_imitates_the_earlier_rounds_successes(fitted):
    """Only round 0's episodes succeed. Without ``accumulate`` round 1 has nothing to imitate and the clone ends
    as round 0 left it; with it, round 1 imitates round 0's pairs again (by hand: ``_finetune`` given them)."""
    data, state = fitted
    limit = SELF_IMPROVE_SEED_BASE + 2  # round 0's two seeds

    def improved(accumulate: bool) -> tuple[MixtureClone, SelfImproveReport]:
        clone = _clone(state)
        config = SelfImproveConfig(rounds=2, episodes=2, steps=3, validation_episodes=0, accumulate=accumulate)
        return clone, self_improve(clone, data, SucceedBelow(gym.make(ENV), limit), config, seed=1)

    (plain, plain_report), (grown, grown_report) = improved(False), improved(True)
    assert plain_report.round_successes == grown_report.round_successes == [[1.0, 1.0], [0.0, 0.0]]
    first = _clone(state)
    round0 = SuccessFinetuneConfig(episodes=2, steps=3, seed_base=SELF_IMPROVE_SEED_BASE)
    report, pairs = _finetune(first, data, SucceedBelow(gym.make(ENV), limit), round0, 1000)
    assert report.steps == 3 and pairs is not None and len(pairs[0]) == report.success_pairs > 0
    assert all(torch.equal(v, first.state_dict()[k]) for k, v in plain.state_dict().items())
    assert not all(torch.equal(v, first.state_dict()[k]) for k, v in grown.state_dict().items())
    round1 = SuccessFinetuneConfig(episodes=2, steps=3, seed_base=SELF_IMPROVE_SEED_BASE + 2)
    again, kept = _finetune(first, data, SucceedBelow(gym.make(ENV), limit), round1, 1001, pairs)
    assert again.success_pairs == len(pairs[0]) and again.steps == 3 and kept is pairs
    assert all(torch.equal(v, first.state_dict()[k]) for k, v in grown.state_dict().items())
