"""The config of one Table 2 cell: which cell (:class:`CellSpec`), its budgets (:class:`TransferBudgets`, shared
with the suite's :class:`~benchmarks.experiments.transfer.stage.TransferStage`) and where it writes
(:class:`CellConfig`). Every default is written here once; ``skill-bench transfer``'s options are built from
these fields (:mod:`benchmarks.experiments.transfer.command`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from benchmarks.paper import PAPER_PAIRS
from skill_envs.robots import ROBOTS
from skill_envs.tasks import TASKS

PAIRS = tuple(f"{source}->{target}" for source, target in PAPER_PAIRS)
"""The paper's domain pairs (source->target)."""
METHODS = ("source", "hrl", "zero_shot", "zero_shot_open_loop", "finetune")
"""The default methods of a cell, in the order they run."""
BASELINES = ("sac_her", "sac_her_joint")
"""Opt-in baselines on the target robot (``--methods``): the learnability benchmark's SAC + HER in the target's
skill space for ``hrl_episodes`` episodes, and in its joint space for the same low-level steps
(:mod:`benchmarks.experiments.transfer.baselines`). They depend on neither the source nor the translator."""
ALL_METHODS = METHODS[:2] + BASELINES + METHODS[2:]
"""Every method a cell can run, in the order they run (the baselines beside HRL)."""
NEED_SOURCE = frozenset({"source", "zero_shot", "zero_shot_open_loop", "finetune"})
"""The methods that need the Source policy."""
NEED_HRL = frozenset({"hrl", "finetune"})
"""The methods that need the HRL baseline (fine-tuning's learning curve is compared with it)."""
EVAL_SEED_BASE = 10_000
"""Evaluation episode ``i`` of every method and cell is ``reset(seed=EVAL_SEED_BASE + i)``."""
BUILTIN_UNTRAINED = ("identity", "random")
"""Translator names built on the fly (no file): references, not learned correspondences."""
_BUDGETS = ("source_episodes", "hrl_episodes", "finetune_episodes")
"""The training budgets that must be whole PPO rollouts."""


@dataclass(frozen=True)
class CellSpec:
    """Which cell: the domain pair, task, seed, translator and skill models."""

    source: str
    """Source robot (the one the task strategy is learned on)."""
    target: str
    """Target robot."""
    task: str
    """Reach, Push or Slide."""
    seed: int = 0
    """Training seed of every policy of the cell (evaluation seeds are fixed, see EVAL_SEED_BASE)."""
    translator: str = "density"
    """Translator: identity | random | density (the shipped translator, unless
    <translator_dir>/density/<S>_to_<T>.pt exists) | NAME (<translator_dir>/NAME/<S>_to_<T>.pt, or a registered
    translator class) | a translator file."""
    translator_dir: str = "runs/translators"
    """Where named trained translators are looked up."""
    skill_models: dict[str, str] = field(default_factory=dict)
    """Robot -> skill model file overriding the shipped one."""


@dataclass(frozen=True)
class TransferBudgets:
    """The training and evaluation budgets of a cell and the methods it runs (defaults: the paper's)."""

    source_episodes: int = 500
    """Training episodes of the source strategy on the source robot."""
    hrl_episodes: int = 500
    """Training episodes of the HRL baseline on the target robot (paper: 500)."""
    finetune_episodes: int = 50
    """Fine-tuning episodes on the target robot (paper: 50)."""
    finetune_value_warmup: int = 0
    """Fine-tuning's first this many PPO rollouts train only the value net, the policy frozen (ours, not the
    paper's): the source's critic predicts another robot's returns. They count in ``finetune_episodes``. Off
    by default: over Table 2's 27 cells one warm-up rollout did not help (fine-tune - zero-shot +1.2 with it,
    +2.0 without; the session-4 note in issue 6 has the table)."""
    eval_episodes: int = 100
    """Evaluation episodes per method, on the fixed seeds EVAL_SEED_BASE + i (paper: 10; 100 give success
    rates to a few points)."""
    curve_eval_episodes: int = 20
    """Evaluation episodes of each learning-curve point: the first this many evaluation seeds (at most
    eval_episodes). The curves show the trend; every final number uses all eval_episodes."""
    episodes_per_update: int = 10
    """Whole episodes per PPO rollout."""
    hrl_curve_every: int = 50
    """HRL learning-curve evaluation every this many episodes (plus every finetune_curve_every up to the
    fine-tuning budget, so both curves share their first points)."""
    finetune_curve_every: int = 10
    """Fine-tuning learning-curve evaluation every this many episodes."""
    methods: tuple[str, ...] = METHODS
    """Methods to run (the ones they need are run too); sac_her and sac_her_joint (SAC + HER baselines on the
    target robot at the HRL budget) are opt-in."""

    @property
    def finetune_value_warmup_episodes(self) -> int:
        """The fine-tuning episodes whose rollouts train the value net only."""
        return self.finetune_value_warmup * self.episodes_per_update

    @property
    def eval_seeds(self) -> list[int]:
        """The evaluation seeds of every method (:data:`EVAL_SEED_BASE` on)."""
        return [EVAL_SEED_BASE + i for i in range(self.eval_episodes)]

    @property
    def curve_seeds(self) -> list[int]:
        """The evaluation seeds of every learning-curve point (the first :attr:`curve_eval_episodes`)."""
        return self.eval_seeds[: self.curve_eval_episodes]

    def curve_points(self, episodes: int, every: int) -> list[int]:
        """Learning-curve points of a run of ``episodes``: 0, the end, every ``every`` episodes, and every
        ``finetune_curve_every`` up to the fine-tuning budget (so HRL and Fine-tune share their first points)."""
        points = {0, episodes}
        points |= set(range(0, min(episodes, self.finetune_episodes) + 1, self.finetune_curve_every or episodes or 1))
        points |= set(range(0, episodes + 1, every or episodes or 1))
        return sorted(p for p in points if p <= episodes)

    def check_budgets(self) -> None:
        """``ValueError`` naming the option unless the budgets are whole rollouts and leave room to fine-tune."""
        for name in _BUDGETS:
            value = getattr(self, name)
            if value < 0 or value % self.episodes_per_update:
                raise ValueError(f"--{name.replace('_', '-')} {value} must be >= 0 and a multiple of "
                                 f"--episodes-per-update {self.episodes_per_update}")
        warmup = self.finetune_value_warmup_episodes
        if self.finetune_value_warmup < 0 or (self.finetune_episodes and warmup >= self.finetune_episodes):
            raise ValueError(f"--finetune-value-warmup {self.finetune_value_warmup} rollouts ({warmup} episodes) must "
                             f"be >= 0 and leave at least one policy update in --finetune-episodes "
                             f"{self.finetune_episodes}")
        if self.eval_episodes < 1:
            raise ValueError(f"--eval-episodes {self.eval_episodes} must be >= 1")
        if self.curve_eval_episodes < 1:
            raise ValueError(f"--curve-eval-episodes {self.curve_eval_episodes} must be >= 1")
        unknown = set(self.methods) - set(ALL_METHODS)
        if unknown:
            raise ValueError(f"unknown methods {sorted(unknown)}; expected some of {list(ALL_METHODS)}")
        baselines = [m for m in self.methods if m in BASELINES]
        if baselines and self.hrl_episodes < 1:
            raise ValueError(f"--methods {' '.join(baselines)} train for --hrl-episodes episodes; pass "
                             f"--hrl-episodes >= 1 (it is {self.hrl_episodes})")


@dataclass(frozen=True)
class CellConfig(TransferBudgets, CellSpec):
    """One Table 2 cell and its budgets (fields: :class:`CellSpec`'s, :class:`TransferBudgets`', then these)."""

    out_dir: str = "runs/transfer"
    """Root of policies/, baselines/ and cells/."""
    gif: bool = False
    """Write transfer.gif (Source on S beside Zero-shot on T, eval seed 0)."""

    def __post_init__(self) -> None:
        for name, robot in (("source", self.source), ("target", self.target)):
            if robot not in ROBOTS:
                raise ValueError(f"{name} robot {robot!r} is unknown; expected one of {list(ROBOTS)}")
        if self.task not in TASKS:
            raise ValueError(f"task {self.task!r} is unknown; expected one of {sorted(TASKS)}")
        self.check_budgets()

    @property
    def pair(self) -> str:
        """``"Source->Target"``."""
        return f"{self.source}->{self.target}"


def parse_pair(text: str) -> tuple[str, str]:
    """``"BaxterRight->Sawyer"`` -> ``("BaxterRight", "Sawyer")``."""
    parts = text.split("->")
    if len(parts) != 2 or not all(parts):
        raise ValueError(f"--pair {text!r} must look like SOURCE->TARGET, e.g. {PAIRS[2]}")
    return parts[0], parts[1]
