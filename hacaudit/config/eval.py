"""When and how a run is evaluated: the schedule, the bars of a solved run and the
evaluations that follow training. Part of :class:`hacaudit.config.TrainConfig`."""

from __future__ import annotations

from dataclasses import dataclass

from hacaudit.config.data import positive
from hacaudit.errors import ConfigError


@dataclass(frozen=True)
class EvalConfig:
    """When and how the agent is evaluated during and after training."""

    every_episodes: int = 2
    """Training episodes between quick evaluations (cheap: a screen stops at its first
    unsolved episode)."""
    screen_episodes: int = 5
    """Episodes of the quick evaluation. It stops at the first episode below the solved
    return; a full evaluation follows only if all of them pass."""
    episodes: int = 100
    """Episodes of the full (final) evaluation."""
    stop_when_solved: bool = True
    """End training at the first full evaluation that is solved (see ``min_reach_rate``)."""
    min_reach_rate: float = 0.95
    """An evaluation counts as solved only if its mean goal-reach rate is at least this:
    an agent that wins while ignoring its own goals explains nothing."""
    min_nontrivial_reach_rate: float = 0.0
    """And only if, of its goals not satisfied at proposal (at least one threshold from the
    state they were proposed from), at least this share was reached, pooled over its
    episodes (an evaluation with no such goal fails a bar above 0): a reach rate made of
    goals that hold before the agent acts explains nothing either. 0: not asked."""
    min_nontrivial_share: float = 0.0
    """And only if at least this share of its goals were not satisfied at proposal, pooled
    over its episodes: the bar above counts how often such goals are reached, this one how
    often the agent proposes them, so that a run cannot clear the reach bar by drifting
    towards goals that hold before it acts. 0: not asked."""
    min_reliability_k2: float = 0.0
    """And only if goal 2 of its plans came true at least this often (the report's plan
    reliability at k = 2: in order and in time, pooled over its episodes; an evaluation
    with no goal 2 evaluated fails a bar above 0): a plan that breaks after its first
    goal forecasts nothing. Above 0, evaluations make a plan at every step. 0: not asked."""
    min_reliability_k3: float = 0.0
    """The same bar on goal 3 of the plans. 0: not asked."""
    confirm_episodes: int = 100
    """And only if, when a full evaluation clears every bar, the same weights clear them
    again on this many other episodes (a confirming evaluation; each one of a run uses
    env seeds that no evaluation of the run used before). Full evaluations see the same
    episodes every time, and training stops at the first that clears the bars, so a
    checkpoint whose true figures lie just under a bar is often stopped at by luck; a
    second, independent look makes that much rarer. 0: not asked."""
    return_confidence: float = 0.0
    """And only if the full and the confirming evaluations clear the solved return with
    this one-sided confidence: their mean return less z s / sqrt(n) (z the normal quantile
    of this level, s the standard deviation of their n episodes' returns) is at least the
    solved return. The bar is then on the agent's mean return, not only on these
    episodes': an env whose returns vary much from episode to episode (Pendulum's start
    angle) otherwise stops at checkpoints whose true mean lies under the bar. 0: the mean
    itself (the screens always use the mean)."""
    seed_offset: int = 1_000_000
    """Evaluation episodes use env seeds seed_offset + i, never a training seed."""
    held_out_episodes: int = 0
    """After the final evaluation, evaluate the checkpoint again on this many episodes with
    env seeds 2**31 + i, which neither training nor its evaluations use, into the run's
    held_out.mcap: a figure that a solved bar selected on is at least the bar on the
    evaluation that stopped training, and is judged here on other episodes. 0: none."""
    probe_samples: int = 0
    """After the final evaluation, probe the goal-picker at this many states of eval.mcap
    (``hacaudit probe CKPT eval.mcap --samples N --seed 0``) into eval.probe.mcap, where
    ``hacaudit report`` and the results page find its sensitivity figures. 0: no probe."""

    @property
    def plan_positions(self) -> int:
        """Plan goals an evaluation must count for these bars (0: it need make no plans)."""
        return 3 if self.min_reliability_k3 > 0 else 2 if self.min_reliability_k2 > 0 else 0

    def __post_init__(self) -> None:
        positive(self, "every_episodes", "screen_episodes", "episodes")
        for name in ("confirm_episodes", "held_out_episodes", "probe_samples"):
            if getattr(self, name) < 0:
                raise ConfigError(f"eval.{name} must be 0 (none) or positive, not {getattr(self, name)}")
        for name in ("min_reach_rate", "min_nontrivial_reach_rate", "min_nontrivial_share", "min_reliability_k2",
                     "min_reliability_k3"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"eval.{name} must be in [0, 1], not {getattr(self, name)}")
        if not 0.0 <= self.return_confidence < 1.0:
            raise ConfigError(f"eval.return_confidence must be in [0, 1) (0: the mean return itself), "
                              f"not {self.return_confidence}")
