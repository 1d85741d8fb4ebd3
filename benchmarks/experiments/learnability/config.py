"""Learnability settings: the agents, the issue-16 targets, :class:`LearnabilityConfig` and its checks."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.demo_sac import CLONE_LOSSES
from skill_envs.envs.skill import SKILL_ACTIONS
from skill_envs.registration import LOW_LEVEL_IDS, SKILL_IDS
from skill_envs.robots import ROBOT_NAMES
from skill_envs.skills.effect_chart import load_effect_chart, shipped_chart_path
from skill_envs.skills.model import load_skill_model, shipped_model_path
from skill_envs.skills.state_prior import load_state_prior, shipped_prior_path

SECTION = "learnability"
TITLE = "Learnability: success after a fixed budget, skill space vs joint space"
"""The heading of :data:`SECTION` (``--title`` gives another section its own)."""
AGENTS = ("sac_her", "ppo", "sac_her_joint", "sac_her_task", "sac_her_demo", "bc_demo", "bc_mixture",
          "bc_mixture_joint", "bc_mixture_sil", "bc_mixture_joint_sil")
"""Every agent; ``sac_her_task`` and the demo agents are opt-in (not in :data:`DEFAULT_AGENTS`)."""
DEFAULT_AGENTS = ("sac_her", "ppo", "sac_her_joint")
SKILL_AGENTS = ("sac_her", "sac_her_task", "ppo", "sac_her_demo", "bc_demo", "bc_mixture", "bc_mixture_sil")
"""Agents that act in skill space (the targets are theirs)."""
JOINT_AGENTS = ("sac_her_joint", "bc_mixture_joint", "bc_mixture_joint_sil")
"""Agents that act in joint space, on the low-level twin ``SkillEnvs/<Task>-<Robot>-v0`` (no skill model)."""
MIXTURE_AGENTS = ("bc_mixture", "bc_mixture_joint", "bc_mixture_sil", "bc_mixture_joint_sil")
"""The mixture clone (:mod:`agents.skill_clone`), in skill space and in joint space: alone, or trained on (``_sil``)."""
SIL_AGENTS = ("bc_mixture_sil", "bc_mixture_joint_sil")
"""The mixture clone, then ``episodes`` training episodes of success-filtered self-imitation in its own env
(:func:`agents.success_finetune.self_improve`): rounds of episodes sampled from the clone, whose successful ones
it then imitates beside its expert data, the best round on validation seeds kept. Its only training signal is the
episodes' final-step success."""
AHEAD_PAIRS = (("sac_her", "sac_her_joint"), ("bc_mixture", "bc_mixture_joint"),
               ("bc_mixture_sil", "bc_mixture_joint_sil"))
"""(skill-space agent, its joint-space twin): the same learner and observation, equal low-level steps (SAC + HER;
the self-imitating clones, which also start from equal expert episodes) or equal expert episodes (the clones,
which train no episode)."""
OBSERVATION = {"sac_her": "full", "sac_her_task": "task", "ppo": "task", "sac_her_joint": "full",
               "sac_her_demo": "full", "bc_demo": "full", "bc_mixture": "full", "bc_mixture_joint": "full",
               "bc_mixture_sil": "full", "bc_mixture_joint_sil": "full"}
"""What each agent observes: ``full`` = task part + proprioception (the env's ``Dict``), ``task`` = the
robot-agnostic task part (+ goals) only."""
AGENT_LABEL = {"sac_her": "SAC+HER, skill space", "sac_her_task": "SAC+HER, skill space",
               "ppo": "PPO HRL, skill space", "sac_her_joint": "SAC+HER, joint space",
               "sac_her_demo": "SAC+HER, skill space, from the expert's skills",
               "bc_demo": "clone of the expert's skills, no RL",
               "bc_mixture": "mixture-density clone of the expert's skills, no RL",
               "bc_mixture_joint": "mixture-density clone of the expert's joint actions, no RL",
               "bc_mixture_sil": "mixture clone of the expert's skills + success-filtered self-imitation",
               "bc_mixture_joint_sil": "mixture clone of the expert's joint actions + success-filtered self-imitation"}
NORMALIZE_OBS = {"wrapper": "stable_baselines3 VecNormalize", "norm_obs": True, "norm_reward": False, "clip_obs": 5.0}
"""``--sac-normalize-obs``: the observation scaling of a SAC cell (its key's ``normalize_obs``)."""
DEMO_AGENTS = ("sac_her_demo", "bc_demo", "bc_mixture", "bc_mixture_joint", "bc_mixture_sil", "bc_mixture_joint_sil")
"""Agents that start from a clone of the expert's closed-loop skill choices (:mod:`agents.demo_sac`):
``sac_her_demo`` then trains SAC + HER with a KL to it, ``bc_demo`` is the clone alone (no training episode),
``bc_mixture`` a Gaussian-mixture clone alone (:mod:`agents.skill_clone`), ``bc_mixture_joint`` the same clone
of the expert's joint actions on the same expert episodes (seeds) in the low-level env, ``bc_mixture_sil`` /
``bc_mixture_joint_sil`` those clones trained on by self-imitation (:data:`SIL_AGENTS`); their expert and DAgger
episodes are reported beside the training episodes."""
TARGETS = {"Reach": 0.9, "Push": 0.7, "Slide": 0.5}
"""Issue 16: success in skill space after 500 episodes, on every robot."""
AHEAD_TASKS = ("Push", "Slide")
"""Issue 16: skill space ahead of joint space at equal low-level steps on these tasks."""
EVAL_SEED_BASE = 1_000_000
"""Evaluation episode ``i`` is ``reset(seed=EVAL_SEED_BASE + i)`` for every agent and cell."""
KEY_VERSION = 1


@dataclass
class LearnabilityConfig:
    """Which cells to run, their budgets and where the files go."""

    envs: tuple[str, ...] = ()
    """Skill env ids, e.g. SkillEnvs/Reach-Sawyer-Skill-v0 (none: all 9); the joint-space agents run on each
    one's low-level twin."""
    agents: tuple[str, ...] = DEFAULT_AGENTS
    """Agents, comma-separated, of :data:`AGENTS`."""
    episodes: int = 500
    """Training episodes per cell (the joint-space agent: this many episodes' low-level steps)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds, e.g. 0,1,2 (SB3 ``seed=``: networks, sampling, the training env's resets)."""
    eval_episodes: int = 100
    """Final evaluation episodes, one per seed ``1000000 + i`` (``EVAL_SEED_BASE + i``)."""
    curve_every: int = 100
    """Learning-curve evaluation every this many episodes (0: final evaluation only)."""
    curve_episodes: int = 20
    """Episodes of each learning-curve evaluation (the first of the evaluation seeds)."""
    skill_models: dict[str, str] = field(default_factory=dict)
    """Skill model file of a robot, ROBOT=PATH (repeatable; others: the shipped model)."""
    skill_action: str = "raw"
    """The skill envs' action space: ``raw`` (the skill z), ``whitened`` (needs a model with a skill prior),
    ``prior`` (the state-conditioned skill prior's coordinates; needs the robot's prior file) or ``effect`` (the
    skill's end-effector effect through the robot's effect chart; needs its chart file)."""
    state_priors: dict[str, str] = field(default_factory=dict)
    """State prior file of a robot, ROBOT=PATH (repeatable; others: the shipped prior), for ``--skill-action prior``."""
    effect_charts: dict[str, str] = field(default_factory=dict)
    """Effect chart file of a robot, ROBOT=PATH (repeatable; others: the shipped chart), for ``--skill-action
    effect``."""
    action_bound: float | None = None
    """Half-width of the ``whitened`` / ``prior`` action box in standard deviations (the skill env's
    ``action_bound``; none: the env's default, 2, which clips every skill of the expert's with a coordinate beyond
    2: a third to a half of them, section ``skill_replay_whitened``). Keyed only when given, so the cells of the
    default box keep their keys."""
    out: str = "runs/learnability"
    """Folder of the cell files and curves.png."""
    threads: int = 1
    """Torch threads."""
    checkpoint_every: int = 50
    """SAC agents: save the model, its replay buffer and the progress every this many training episodes (at an
    episode's end, under ``<out>/work``; 0: never); a rerun of an unfinished cell resumes from its last checkpoint.
    Not in the cell key: it changes what a broken run keeps, not what an unbroken one learns."""
    ppo_episodes_per_update: int = 10
    """Whole episodes per PPO rollout (``episodes`` must be a multiple)."""
    sac_learning_starts: int | None = None
    """SAC's random-action steps before learning (none: SB3's 100); raised to one episode if below (HER needs
    one)."""
    sac_ent_coef: str = "auto"
    """SAC's ``ent_coef``: ``auto`` (SB3's: tuned, starting at 1.0), ``auto_X`` (tuned, starting at X) or a fixed
    positive number. The entropy bonus of a tuned coefficient starting at 1.0 outweighs a sparse-ish reward for
    the first thousands of updates, and a skill-space agent gets only that many."""
    sac_target_entropy: float | None = None
    """SAC's ``target_entropy``, the entropy a tuned ``ent_coef`` holds (none: SB3's ``-action_dim``; the demo agents
    hold ``demo_target_kl`` instead, as they ignore ``sac_ent_coef``). A policy
    whose best actions lie on the box's faces (a long reach asks for the largest move) cannot hold ``-action_dim``:
    its squashed Gaussian's entropy falls below it, the tuned coefficient then grows all through training (0.1 ->
    0.5 on Reach in the effect space) and the bonus comes to outweigh the reward."""
    sac_gamma: float = 0.99
    """SAC's discount (SB3's 0.99). A skill-space episode is a few skill steps long (Reach: 4), each step's reward
    the sum of its low-level rewards, so a shorter horizon costs nothing and lowers the variance of the targets."""
    sac_her_goals: int = 4
    """HER's ``n_sampled_goal``: relabelled transitions per real one in a batch (SB3's 4)."""
    sac_normalize_obs: bool = False
    """SAC agents (not the demo ones, whose clone is fitted on raw observations): observations and goals scaled by
    running statistics (SB3's ``VecNormalize``, ``norm_reward=False``, ``clip_obs=5``; HER relabels and rewards on
    the raw goals), as HER's reference implementation does. The task observation is in metres (goal-to-hand gaps of
    3-15 cm) and an effect action in units of the robot's chart cap (6-10 cm); with the scaling, SAC on Reach's task
    observation in the effect space went from 77-81% to 93-94% on the Baxter arms (section
    ``learnability_effect_norm``)."""
    sac_gradient_steps: int = 1
    """SAC gradient steps per env step (SB3's 1). At equal low-level steps a skill-space SAC gets ``H`` times fewer
    updates than a joint-space one; ``H`` (14) here gives it about as many."""
    demo_expert_episodes: int = 400
    """``sac_her_demo``: episodes of the expert choosing skills closed loop, cloned before training (offline)."""
    demo_window_episodes: int = 0
    """``sac_her_demo`` / ``bc_demo``: the expert's own low-level episodes (seeds 4,000,000+) every step of which
    adds a pair (the observation, the encoding of the expert's next ``H`` steps) to the cloned data; 0: none."""
    demo_layouts_of: str | None = None
    """The expert data's layouts: ``None`` the robot's own; a robot name: that robot's layouts placed on this
    robot's table (the env's ``layouts_of``, :class:`skill_envs.envs.manipulation.ManipulationEnv`). Set by
    ``skill-bench effect-transfer --source-layouts`` for a source strategy's data; not a learnability option."""
    demo_dagger_rounds: int = 0
    """``sac_her_demo``: DAgger rounds (the clone acts, the expert labels) before training."""
    demo_dagger_episodes: int = 200
    """``sac_her_demo``: episodes per DAgger round."""
    demo_clone_steps: int = 10000
    """``sac_her_demo``: gradient steps of behaviour cloning (DAgger refits: half)."""
    demo_clone_loss: str = "nll"
    """``sac_her_demo`` / ``bc_demo``: how the clone is fitted (``agents.demo_sac.CLONE_LOSSES``): ``nll`` the
    squashed Gaussian's likelihood, ``mse`` the deterministic action's squared error (the std by likelihood)
    with the weights of lowest held-out error kept."""
    demo_mixture_components: int = 5
    """``bc_mixture``: Gaussian components of the mixture clone."""
    demo_goal_frame: bool = True
    """``bc_mixture``: the clone also reads the goal-frame features (``agents.skill_clone.goal_frame_features``:
    the gap to the goal, the push direction, the end effector along and across it)."""
    demo_target_kl: float = 1.0
    """``sac_her_demo``: the KL to the cloned prior that SAC's coefficient tuning holds (SAC's
    ``target_entropy = -demo_target_kl``; unused with ``demo_kl_coef``)."""
    demo_kl_coef: float = 0.0
    """``sac_her_demo``: a fixed KL coefficient (SAC's ``ent_coef``); 0: tuned toward ``demo_target_kl``."""
    demo_critic_warmup: int = 0
    """``sac_her_demo``: training episodes in which only the critic learns (the clone acts; they count)."""
    sil_rounds: int = 4
    """``bc_mixture_sil`` / ``bc_mixture_joint_sil``: rounds of self-imitation. The ``episodes`` budget holds the
    validations (before the first round and after each) and the rounds' episodes: each round gets
    ``(episodes - (sil_rounds + 1) * sil_validation_episodes) / sil_rounds`` episodes."""
    sil_validation_episodes: int = 20
    """``*_sil``: deterministic episodes on validation seeds (7,000,000+) that choose the round whose weights are
    kept (they count in the budget); 0: no validation, the last round's weights are kept."""
    sil_steps: int = 2000
    """``*_sil``: Adam steps of each round's imitation (half of each minibatch from its successful episodes)."""
    sil_noise: float | None = None
    """``*_sil``: how the rounds' episodes explore. Unset: skills (joint actions) drawn from the clone's mixture;
    a scale ``s``: the clone's deterministic action plus ``s`` times its most probable component's standard
    deviation of Gaussian noise (``agents.skill_clone.MixtureClone.act``)."""
    sil_relabel: bool = False
    """``bc_mixture_sil``: imitate every low-level step of the successful episodes with the skill the robot
    executed from there (hindsight relabelling, ``agents.success_finetune.collect_episodes``), ``H`` pairs per
    skill step, instead of the skills the clone chose. The joint-space cells' pairs are every low-level step
    already: they ignore it (their keys stay as they are)."""
    sil_accumulate: bool = False
    """``*_sil``: each round imitates the successful episodes of every round so far (a growing buffer of
    successes) instead of its own only."""

    def sil_rounds_episodes(self) -> int:
        """The ``episodes`` left for the self-imitation rounds once the ``sil_rounds + 1`` validations are run."""
        return self.episodes - (self.sil_rounds + 1) * self.sil_validation_episodes

    def sil_round_episodes(self) -> int:
        """Episodes of each self-imitation round (see :attr:`sil_rounds`)."""
        return self.sil_rounds_episodes() // max(1, self.sil_rounds)

    def __post_init__(self) -> None:
        self.envs = tuple(self.envs) or tuple(SKILL_IDS)
        self.agents, self.seeds = tuple(self.agents), tuple(int(s) for s in self.seeds)

    def model_path(self, robot: str) -> Path:
        return Path(self.skill_models[robot]) if robot in self.skill_models else shipped_model_path(robot)

    def prior_path(self, robot: str) -> Path:
        """The robot's state prior file (``--skill-action prior``)."""
        return Path(self.state_priors[robot]) if robot in self.state_priors else shipped_prior_path(robot)

    def chart_path(self, robot: str) -> Path:
        """The robot's effect chart file (``--skill-action effect``)."""
        return Path(self.effect_charts[robot]) if robot in self.effect_charts else shipped_chart_path(robot)

    def env_kwargs(self) -> dict[str, float]:
        """The skill env's keywords that shape the action box besides the action space: ``action_bound`` when
        given, else none."""
        return {} if self.action_bound is None else {"action_bound": float(self.action_bound)}

    def action_files(self, robot: str) -> dict[str, Path]:
        """The files the skill env's action space reads besides the skill model, by ``SkillEnv`` keyword:
        ``state_prior`` (``prior``), ``effect_chart`` (``effect``), none otherwise."""
        if self.skill_action == "prior":
            return {"state_prior": self.prior_path(robot)}
        if self.skill_action == "effect":
            return {"effect_chart": self.chart_path(robot)}
        return {}

    def eval_seeds(self) -> list[int]:
        return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + self.eval_episodes))

    def curve_points(self) -> list[int]:
        """Episode counts of the learning-curve evaluations before the final one (0 = before training)."""
        if not self.curve_every:
            return []
        return [p for p in range(0, self.episodes, self.curve_every)]


def parse_env(env_id: str) -> tuple[str, str]:
    """``(task, robot)`` of a skill or low-level id; ``ValueError`` listing the ids otherwise."""
    if env_id not in SKILL_IDS and env_id not in LOW_LEVEL_IDS:
        raise ValueError(f"--envs {env_id!r} is not a skill_envs id; expected skill ids like {SKILL_IDS[0]} "
                         f"(or their low-level twins), one of: {', '.join(SKILL_IDS)}")
    task, robot = env_id.split("/")[1].split("-")[:2]
    return task, robot


def _check_agents(config: LearnabilityConfig) -> None:
    unknown = [a for a in config.agents if a not in AGENTS]
    if unknown or not config.agents:
        raise ValueError(f"--agents {','.join(config.agents) or '(none)'}: unknown {unknown or 'empty list'}; "
                         f"agents are {','.join(AGENTS)}")
    if len(set(config.agents)) != len(config.agents):
        raise ValueError(f"--agents {','.join(config.agents)} names an agent twice")


def _check_budgets(config: LearnabilityConfig) -> None:
    if config.episodes < 1:
        raise ValueError(f"--episodes {config.episodes}; pass at least 1")
    if not config.seeds or min(config.seeds) < 0 or len(set(config.seeds)) != len(config.seeds):
        raise ValueError(f"--seeds {list(config.seeds)}: pass distinct non-negative integers, e.g. --seeds 0,1,2")
    if config.eval_episodes < 1:
        raise ValueError(f"--eval-episodes {config.eval_episodes}; pass at least 1")
    if config.curve_every < 0:
        raise ValueError(f"--curve-every {config.curve_every}; pass 0 (no curve) or a positive episode count")
    if not 1 <= config.curve_episodes <= config.eval_episodes:
        raise ValueError(f"--curve-episodes {config.curve_episodes} must be in 1..--eval-episodes "
                         f"({config.eval_episodes}): the curve uses the first of the evaluation seeds")
    if config.threads < 1:
        raise ValueError(f"--threads {config.threads}; pass at least 1")
    if config.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every {config.checkpoint_every}; pass 0 (no checkpoint) or a number of "
                         "training episodes")
    if config.skill_action not in SKILL_ACTIONS:
        raise ValueError(f"--skill-action {config.skill_action!r}; expected one of {', '.join(SKILL_ACTIONS)}")
    if config.action_bound is not None:
        if config.skill_action not in ("whitened", "prior"):
            raise ValueError(f"--action-bound {config.action_bound:g} with --skill-action {config.skill_action}: the "
                             "bound is the half-width of the whitened / prior box; pass --skill-action whitened or "
                             "prior, or drop --action-bound")
        if isinstance(config.action_bound, bool) or not (np.isfinite(config.action_bound) and config.action_bound > 0):
            raise ValueError(f"--action-bound {config.action_bound}; pass a positive number of standard deviations, "
                             "e.g. 3.5")
    sb3_ent_coef(config.sac_ent_coef)
    if config.sac_target_entropy is not None:
        if not config.sac_ent_coef.startswith("auto"):
            raise ValueError(f"--sac-target-entropy {config.sac_target_entropy} with a fixed --sac-ent-coef "
                             f"{config.sac_ent_coef}: the target only steers a tuned coefficient; pass --sac-ent-coef "
                             "auto or auto_X, or drop --sac-target-entropy")
        if not np.isfinite(config.sac_target_entropy):
            raise ValueError(f"--sac-target-entropy {config.sac_target_entropy}; pass a finite number, e.g. -12")
    if not 0 < config.sac_gamma <= 1:
        raise ValueError(f"--sac-gamma {config.sac_gamma}; pass a discount in (0, 1], e.g. 0.95")
    if config.sac_her_goals < 1:
        raise ValueError(f"--sac-her-goals {config.sac_her_goals}; pass at least 1 (SB3's default: 4)")
    if config.sac_normalize_obs and any(a in DEMO_AGENTS for a in config.agents):
        raise ValueError(f"--sac-normalize-obs with {', '.join(a for a in config.agents if a in DEMO_AGENTS)}: the "
                         "demo agents clone the expert on raw observations; run them without it, or run only the SAC "
                         "agents (sac_her, sac_her_task, sac_her_joint) with it")
    if config.sac_gradient_steps < 1:
        raise ValueError(f"--sac-gradient-steps {config.sac_gradient_steps}; pass at least 1")
    if config.sac_learning_starts is not None and config.sac_learning_starts < 0:
        raise ValueError(f"--sac-learning-starts {config.sac_learning_starts}; pass >= 0")
    if any(a in DEMO_AGENTS for a in config.agents):
        for name in ("demo_expert_episodes", "demo_dagger_episodes", "demo_clone_steps"):
            if getattr(config, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(config, name)}; pass at least 1")
        if config.demo_dagger_rounds < 0:
            raise ValueError(f"--demo-dagger-rounds {config.demo_dagger_rounds}; pass 0 (clone only) or more")
        if config.demo_clone_loss not in CLONE_LOSSES:
            raise ValueError(f"--demo-clone-loss {config.demo_clone_loss!r}; expected one of {', '.join(CLONE_LOSSES)}")
        mixture = [a for a in config.agents if a in MIXTURE_AGENTS]
        if mixture and (config.demo_mixture_components < 1 or config.demo_dagger_rounds):
            raise ValueError(f"{','.join(mixture)} with --demo-mixture-components {config.demo_mixture_components} and "
                             f"--demo-dagger-rounds {config.demo_dagger_rounds}: pass >= 1 components and no DAgger "
                             "round (the DAgger refits clone into SAC's actor)")
        if config.demo_window_episodes < 0:
            raise ValueError(f"--demo-window-episodes {config.demo_window_episodes}; pass 0 (none) or more")
        if config.demo_kl_coef < 0 or config.demo_critic_warmup < 0:
            raise ValueError(f"--demo-kl-coef {config.demo_kl_coef}, --demo-critic-warmup "
                             f"{config.demo_critic_warmup}; pass >= 0 each")
        if not config.demo_target_kl > 0:
            raise ValueError(f"--demo-target-kl {config.demo_target_kl}; pass a positive number (e.g. 1.0)")
    sil = [a for a in config.agents if a in SIL_AGENTS]
    if sil:
        left = config.sil_rounds_episodes()
        if config.sil_noise is not None and not config.sil_noise >= 0:
            raise ValueError(f"--sil-noise {config.sil_noise}; pass a scale >= 0 of the clone's standard deviation "
                             "(e.g. 0.5), or leave it out to draw from the clone's mixture")
        if config.sil_rounds < 1 or config.sil_validation_episodes < 0 or config.sil_steps < 1 \
                or left < config.sil_rounds or left % config.sil_rounds:
            raise ValueError(f"{','.join(sil)} with --episodes {config.episodes}, --sil-rounds {config.sil_rounds}, "
                             f"--sil-validation-episodes {config.sil_validation_episodes}, --sil-steps "
                             f"{config.sil_steps}: pass rounds and steps >= 1 and validation episodes >= 0 such "
                             "that the episodes left after the (rounds + 1) validations split evenly into the rounds "
                             "(e.g. 500 episodes, 4 rounds, 20 validation episodes: 4 rounds of 100)")
    if "ppo" in config.agents:
        if config.ppo_episodes_per_update < 1 or config.episodes % config.ppo_episodes_per_update:
            raise ValueError(f"--episodes {config.episodes} is not a multiple of --ppo-episodes-per-update "
                             f"{config.ppo_episodes_per_update} (PPO trains on whole rollouts of that many episodes)")
        bad = [p for p in config.curve_points() if p % config.ppo_episodes_per_update]
        if bad:
            raise ValueError(f"--curve-every {config.curve_every} is not a multiple of --ppo-episodes-per-update "
                             f"{config.ppo_episodes_per_update}: PPO can only be evaluated between rollouts")


def sb3_ent_coef(text: str) -> str | float:
    """SB3's ``ent_coef`` from ``--sac-ent-coef``'s text: ``auto`` / ``auto_X`` as they are, a fixed number as a
    float; ``ValueError`` naming the forms otherwise."""
    try:
        ok = text == "auto" or float(text.removeprefix("auto_")) > 0
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"--sac-ent-coef {text!r}; pass auto, auto_X (tuned from X, e.g. auto_0.1) or a positive "
                         "number (fixed)")
    return text if text.startswith("auto") else float(text)


def _check_skill_models(config: LearnabilityConfig) -> None:
    unknown_robots = sorted((set(config.skill_models) | set(config.state_priors) | set(config.effect_charts))
                            - set(ROBOT_NAMES))
    if unknown_robots:
        raise ValueError(f"--skill-model names unknown robots {unknown_robots}; robots are {list(ROBOT_NAMES)}")
    if not any(a in SKILL_AGENTS for a in config.agents):
        return
    for robot in sorted({parse_env(e)[1] for e in config.envs}):
        path = config.model_path(robot)
        if not path.is_file():
            raise FileNotFoundError(f"no skill model for {robot} at {path}: pass --skill-model {robot}=PATH")
        if config.skill_action == "whitened" and load_skill_model(path, robot).prior is None:
            raise ValueError(f"--skill-action whitened needs skill models with a skill prior; the {robot} "
                             f"model {path} has none (use --skill-action raw, or a model trained by the "
                             "reference recipe)")
        if config.skill_action == "prior":
            load_state_prior(config.prior_path(robot), load_skill_model(path, robot))  # names what is wrong
        if config.skill_action == "effect":
            load_effect_chart(config.chart_path(robot), load_skill_model(path, robot))  # likewise


def check_config(config: LearnabilityConfig) -> None:
    """Raises ``ValueError`` naming the option for every bad setting, before anything runs or is written."""
    for env_id in config.envs:
        parse_env(env_id)
    _check_agents(config)
    _check_budgets(config)
    _check_skill_models(config)


__all__ = ["AGENTS", "AGENT_LABEL", "AHEAD_PAIRS", "AHEAD_TASKS", "DEFAULT_AGENTS", "DEMO_AGENTS", "EVAL_SEED_BASE",
           "JOINT_AGENTS", "KEY_VERSION", "MIXTURE_AGENTS", "OBSERVATION", "SECTION", "SIL_AGENTS", "SKILL_ACTIONS",
           "SKILL_AGENTS", "TARGETS", "TITLE", "LearnabilityConfig", "check_config", "parse_env", "sb3_ent_coef"]
