"""The typed audit report (frozen dataclasses) and its JSON form.

:class:`Report` is what :func:`hacaudit.audit.audit_log` returns. :func:`to_json_dict`
turns it into plain JSON data with ``"schema": "hacaudit.report/3"`` first; undefined
figures (a mean of nothing, a share of zero goals) are ``null``. Field names in the
JSON are the dataclass field names; mappings keyed by an int (plan lengths, levels,
first breaks) have string keys there.

The schema version changes its number when a field is removed or changes meaning;
fields may be added within a version. Version 3 differs from 2 in the plan horizon alone:
``plan_horizon.steps``, ``mean_steps`` and ``share_of_remaining`` count the rest of the
episode for a plan whose stable end came true; version 2's figure is ``to_last_goal``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hacaudit.audit.engine.intervals import Estimate
from hacaudit.audit.engine.stats import Distribution, Histogram

#: Version of the JSON report written by ``hacaudit report --format json``.
REPORT_SCHEMA = "hacaudit.report/3"


@dataclass(frozen=True)
class Share:
    """``count`` of ``total``; ``share`` is ``None`` when ``total`` is 0."""

    count: int
    total: int
    share: float | None

    @staticmethod
    def of(count: int, total: int) -> Share:
        return Share(int(count), int(total), count / total if total else None)


@dataclass(frozen=True)
class Trend:
    """How a per-episode figure moved over the log, in episode order.

    ``tenth`` episodes (10 % of the episodes, rounded up) are averaged at each end;
    ``slope`` is the least-squares slope per episode.
    """

    tenth: int
    first_tenth_mean: float | None
    last_tenth_mean: float | None
    slope_per_episode: float | None


@dataclass(frozen=True)
class Meta:
    """What the log is, and how much of it the report used."""

    path: str
    env_id: str
    kind: str  #: "train" or "eval"
    seed: int
    schema_version: str
    goal_dims: tuple[int, ...]
    thresholds: tuple[float, ...]
    H: int | None  #: steps per goal, from the log's goal space (else its config, else inferred)
    #: "goal space", "config", "argument", "inferred" (the longest goal window of the whole
    #: log, found before the figures were computed) or "unknown"
    H_source: str
    env_steps: int  #: env steps of the complete episodes
    episodes: int  #: complete episodes: those whose EpisodeSummary is in the log
    incomplete_episodes: int  #: episodes with events but no EpisodeSummary: left out
    truncated: bool  #: the log was cut (killed writer): only complete episodes are used
    stop_reason: str | None  #: where and why reading stopped early
    #: the goal space the figures used (hacaudit.audit.engine.verify.AuditSpace.describe): its
    #: ``source`` says whether the log gave it (``"log"``) or the audit inferred it
    goal_space: dict | None = None
    #: claims of the log the audit recomputed and found wrong, one per kind
    #: (hacaudit.audit.engine.verify.Correction as a dict: kind, count, of, unit, message)
    corrections: tuple = ()


@dataclass(frozen=True)
class DimMiss:
    """Goals whose goal state was missed in one goal dim (``|s - g| >= threshold``)."""

    dim: int  #: index into the state
    missed: Share  #: of all goals with an outcome
    estimate: Any = None  #: the same share with its interval (episodes as the unit)


@dataclass(frozen=True)
class ReachReport:
    """Goal-reach rate (Appendix C): share of an episode's goals that were reached.

    The headline ``per_episode`` counts the agent's own goals only: in a training log
    the teacher's goals (always "reached": its window ends where it ends) would
    otherwise lift it. ``per_episode_teacher`` and ``per_episode_pooled`` give the rest.
    """

    per_episode: Distribution  #: per-episode reach rates of the agent's goals (episodes with one)
    per_episode_teacher: Distribution  #: per-episode reach rates of the teacher's goals
    per_episode_pooled: Distribution  #: per-episode reach rates of all goals
    histogram: Histogram  #: 10 bins of the per-episode rates over [0, 1] (Figure 8)
    episodes_without_goals: int
    goals: Share  #: all goals pooled: reached / goals
    by_proposer: dict[str, Share]  #: "agent" / "teacher": pooled over their goals
    by_level: dict[int, Share]
    dims_missed: tuple[DimMiss, ...]
    trend: Trend
    goals_ci: Estimate | None = None  #: ``goals`` with its interval (episodes as clusters)
    by_proposer_ci: dict[str, Estimate] = field(default_factory=dict)  #: likewise per proposer
    by_level_ci: dict[int, Estimate] = field(default_factory=dict)  #: likewise per level
    #: goals missed with every goal dim within its threshold: on the reward half alone
    #: (``dim`` -1; None in reports written before it)
    missed_on_reward: DimMiss | None = None
    #: ``per_episode``'s mean as a share with a bounded 95% interval of positive width (the
    #: binomial floor of :func:`~hacaudit.audit.engine.intervals.share_of_episodes`): what the gate's
    #: ``reach`` and the summary use (None in reports written before it)
    per_episode_ci: Estimate | None = None
    definition: str = (
        "a goal is reached when every goal dim of the state at its window's end is within its "
        "threshold and the reward collected in the window is at least its minimum; per-episode "
        "rate = reached / goals of the episode; the headline counts the agent's goals only")


@dataclass(frozen=True)
class RewardReport:
    """Desired-reward satisfaction: collected reward >= the goal's minimum.

    Only goals with a minimum count: a goal reward of NaN (the state-only goals of
    the HAC baseline) sets no reward condition, so ``met.total`` is 0 in such a log.
    """

    met: Share
    margin: Distribution  #: reward collected - desired minimum, per goal
    met_ci: Estimate | None = None  #: ``met`` with its interval (episodes as clusters)
    definition: str = ("over goals with a minimum reward (NaN: none): met = collected >= minimum; "
                       "margin = collected - minimum")


@dataclass(frozen=True)
class StabilityAtJ:
    """Distance (threshold units) between goal ``j`` of a plan and its counterpart in the next."""

    j: int
    pairs: int
    mean: float | None
    beyond: float | None  #: share of pairs at distance >= 1 (outside the thresholds)
    max: float | None
    beyond_ci: Estimate | None = None  #: that share with its interval (episodes as clusters)


@dataclass(frozen=True)
class Revisions:
    """How far a plan's first goal moved from the previous plan's prediction of it."""

    pairs: int
    mean: float | None
    beyond: float | None
    beyond_ci: Estimate | None = None  #: ``beyond`` with its interval (episodes as clusters)


@dataclass(frozen=True)
class StabilityReport:
    """Plan stability; see :func:`hacaudit.audit.engine.metrics.consecutive_plan_distances`."""

    same_goal: tuple[StabilityAtJ, ...]  #: same goal in force: goal j vs goal j
    goal_change: tuple[StabilityAtJ, ...]  #: next goal in force: goal j + 1 vs goal j
    after_missed_goal: Revisions  #: goal-change pairs whose ended goal was missed
    after_reached_goal: Revisions  #: goal-change pairs whose ended goal was reached
    after_state_jump: Revisions  #: compared pairs with a state jump between them
    steady: Revisions  #: same-goal pairs without a state jump
    definition: str


@dataclass(frozen=True)
class PlanLengthReport:
    """Plan lengths under Appendix E's stabilisation heuristic."""

    plans: int
    stabilised: int  #: stopped because the next goal stayed within the thresholds
    #: stopped at the requested number of goals (the goal limit, or a fixed number asked
    #: for); a plan that ended at a goal in the env's terminal region is in neither count
    max_goals: int
    lengths: dict[int, int]  #: goals in the plan -> plans
    mean: float | None
    ends: dict[str, int] = field(default_factory=dict)  #: how plans ended (PlanEnd name) -> plans


@dataclass(frozen=True)
class SensitivityAtScale:
    """The probes of one noise scale (see :data:`hacaudit.audit.engine.aggregate.SENSITIVITY_DEFINITION`)."""

    noise_scale: float  #: perturbation std, in threshold units
    n: int  #: probes at this scale
    per_unit: Distribution  #: goal_change / perturbation, over the probes with perturbation > 0
    goal_change: Distribution  #: goal change, threshold units
    plan_change: Distribution  #: plan change, threshold units
    goal_beyond: Share  #: probes whose goal moved out of the thresholds (goal_change >= 1)
    plan_beyond: Share  #: probes whose plan moved out of the thresholds or changed length
    length_changed: Share | None = None  #: probes whose plans differ in length (of those logging it)
    reward_change: Distribution | None = None  #: max |minimum reward change| over common goals


@dataclass(frozen=True)
class SensitivityReport:
    """Sensitivity to state perturbations (Appendix D.2), from ``/probe`` (``hacaudit probe``)."""

    available: bool
    note: str
    source: str | None = None  #: "log" (the log's own /probe topic) or the probe log's path
    problem: str | None = None  #: why a companion probe log beside the log was not used
    samples: int = 0  #: distinct probed states
    probes: int = 0  #: ProbeResult events (samples x noise scales)
    per_scale: tuple[SensitivityAtScale, ...] = ()
    definition: str = ""


@dataclass(frozen=True)
class HindsightReport:
    """Hindsight actions (missed goals replaced) and subgoal testing."""

    replaced: Share  #: goals replaced by a hindsight action / goals
    replaced_by_proposer: dict[str, Share]
    distance: Distribution  #: HindsightAction.distance (threshold units)
    hindsight_goals: int  #: bottom-level hindsight-goal relabellings
    subgoal_test_failures: Share  #: SubgoalPenalty / goals proposed as subgoal tests
    replaced_estimate: Any = None  #: ``replaced`` with its interval (episodes as the unit)
    subgoal_test_failures_estimate: Any = None  #: likewise for the subgoal tests


@dataclass(frozen=True)
class TeacherDecile:
    """One tenth of the log's step range; an episode counts in the tenth of its midpoint."""

    index: int
    first_step: int
    last_step: int
    teacher: Share  #: teacher steps / env steps


@dataclass(frozen=True)
class TeacherReport:
    teacher: Share  #: teacher steps / env steps, whole log
    agent_steps: int
    random_steps: int
    deciles: tuple[TeacherDecile, ...]
    estimate: Any = None  #: ``teacher`` with its interval (episodes as the unit)


@dataclass(frozen=True)
class EpisodesReport:
    """Returns and episode lengths, and their trend over the log."""

    returns: Distribution
    return_trend: Trend
    lengths: Distribution
    length_trend: Trend
    terminated: int
    truncated: int


@dataclass(frozen=True)
class EvalSummary:
    """The ``EvalResult`` events of the log: how many, how many of them confirmed a stop
    (the same weights on episodes no evaluation of the run saw), and the last one."""

    results: int
    last_mean_return: float | None
    last_mean_reach_rate: float | None
    last_solved: bool | None
    last_train_steps: int | None
    confirmations: int = 0
    last_confirmation: bool | None = None  #: the last one was a confirming evaluation
    #: the bars of the run's config the last one missed (empty: solved, or not known)
    last_missed: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class EpisodeSeries:
    """Per-episode values in episode order (not in the JSON; for plots and tests)."""

    reach_rates: np.ndarray  #: episodes with at least one goal only
    returns: np.ndarray
    lengths: np.ndarray
    end_steps: np.ndarray


@dataclass(frozen=True)
class Report:
    """Everything ``hacaudit report`` says about one log."""

    meta: Meta
    reach: ReachReport
    reward: RewardReport
    goal_lead: Any  #: :class:`~hacaudit.audit.engine.figures.goal_lead.GoalLeadReport`
    reward_tightness: Any  #: :class:`~hacaudit.audit.engine.figures.reward_tightness.RewardTightnessReport`
    reliability: Any  #: :class:`~hacaudit.audit.engine.figures.plan_reliability.ReliabilityReport`
    plan_horizon: Any  #: :class:`~hacaudit.audit.engine.figures.plan_horizon.PlanHorizonReport`
    stability: StabilityReport
    plan_length: PlanLengthReport
    sensitivity: SensitivityReport
    hindsight: HindsightReport
    teacher: TeacherReport
    episodes: EpisodesReport
    evals: EvalSummary
    series: EpisodeSeries = field(repr=False, compare=False)
    schema: str = REPORT_SCHEMA
    #: the verdict that opens the report (:class:`~hacaudit.audit.engine.summary.RunSummary`)
    summary: Any = None


# --------------------------------------------------------------------------- JSON


def _plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: _plain(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not isinstance(getattr(obj, f.name), EpisodeSeries)
        }
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_plain(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def to_json_dict(report: Report) -> dict[str, Any]:
    """The report as JSON data, ``"schema"`` first."""
    data = _plain(report)
    schema = data.pop("schema")
    return {"schema": schema, **data}


__all__ = [
    "REPORT_SCHEMA",
    "DimMiss",
    "EpisodeSeries",
    "EpisodesReport",
    "EvalSummary",
    "HindsightReport",
    "Meta",
    "PlanLengthReport",
    "ReachReport",
    "Report",
    "Revisions",
    "RewardReport",
    "SensitivityAtScale",
    "SensitivityReport",
    "Share",
    "StabilityAtJ",
    "StabilityReport",
    "TeacherDecile",
    "TeacherReport",
    "Trend",
    "to_json_dict",
]
