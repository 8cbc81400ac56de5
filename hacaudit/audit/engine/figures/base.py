"""What every figure sees: one complete episode, as arrays, and the figure protocol.

The report is one streaming pass over the log (:mod:`hacaudit.audit.engine.aggregate`). The
pass keeps the events of the open episodes; when an episode's ``EpisodeSummary``
arrives it builds one :class:`EpisodeView` and hands it to every registered figure
(:data:`hacaudit.audit.engine.figures.FIGURES`), which folds it into its own running sums.
A figure therefore never sees more than one episode at a time, and its memory is its
own sums (a few bytes per episode at most).

A figure is a module with one accumulator class following :class:`Figure`:
``add(view)`` per episode, ``result(ctx)`` at the end (a frozen dataclass: the
figure's part of the report and of its JSON), and ``sections(result)`` (its text and
Markdown rendering, as :class:`~hacaudit.audit.engine.tables.Section` objects). Beside them the
class declares its contract, which every consumer reads and nothing else writes again:

* ``gates``: the estimates a gate may use (:class:`Gated`: ``check --rule`` names, read
  from the report's JSON), what :data:`hacaudit.audit.engine.policy.GATE_FIGURES` is made of;
* ``verdicts``: the summary's verdicts (:class:`Bar`), each on one of its own gates;
* ``compared``: the rows it gives ``hacaudit compare`` (:class:`Compared`), one per gate
  at least;
* ``sentence(doc)``: its one-line summary in words, from the report's JSON (``None``
  where the report has nothing to say of it), the same in the text, Markdown and HTML.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from itertools import chain
from typing import Any, NamedTuple, Protocol

import numpy as np

from hacaudit.audit.engine import metrics
from hacaudit.audit.engine.intervals import Estimate


@dataclass(frozen=True)
class Context:
    """What a figure needs to know about the run to give its result."""

    H: int | None  #: steps per goal
    thresholds: np.ndarray
    confidence: float = 0.95
    reward_scale: float | None = None  #: mean |reward| per env step over the log


class Proposal(NamedTuple):
    """One goal as it was proposed (its ``GoalProposed``), in episode time.

    A NamedTuple, for the streaming pass's speed (a frozen dataclass costs about four
    times as much to build, once per goal); figures read it by field name only
    (tests/test_audit_report.py holds them to it).
    """

    goal_index: int
    time: int  #: episode time of the proposal
    proposer: str  #: "agent", "teacher", or "actorN" for a code hacaudit does not know
    subgoal_test: bool  #: proposed under a subgoal test
    lead: float  #: the goal's distance from the state it was proposed from, in threshold units (NaN: unknown)


class Outcome(NamedTuple):
    """How one goal ended (its ``GoalOutcome``, recomputed from the episode's states and
    rewards by :func:`~hacaudit.audit.engine.verify.verify_episode`), in episode time; a
    NamedTuple read by field name, as :class:`Proposal`."""

    goal_index: int
    time: int  #: episode time at which the goal's window closed
    level: int
    proposer: str  #: as in :class:`Proposal`
    reached: bool  #: every goal dim within its threshold and the reward minimum met
    reached_dims: list[bool]  #: per goal dim: within its threshold when the window closed
    reward_met: bool
    margin: float  #: reward collected minus the goal's minimum (NaN: a state-only goal)
    steps_used: int


@dataclass
class EpisodeView:
    """One complete episode of the log, in episode time (log step minus its first step).

    ``states`` is ``(T + 1, d)`` (goal dims; ``None`` when the episode's steps could not
    be lined up), ``cum_rewards`` ``(T + 1,)``. Plans are in time order: ``plan_times``
    ``(P,)``, ``goal_states`` ``(P, n, d)`` and ``goal_rewards`` ``(P, n)`` NaN-padded,
    ``plan_lengths`` ``(P,)``, ``plan_stops`` ``(P,)``, ``plan_ends`` ``(P,)`` (the
    :class:`~hacaudit.events.PlanEnd` of each; 0 in logs before schema 1.2). ``proposals``
    and ``outcomes`` are the episode's goals as named records (:class:`Proposal`,
    :class:`Outcome`), in log order; ``hindsight`` the episode's hindsight actions.
    """

    T: int
    terminated: bool
    states: np.ndarray | None
    cum_rewards: np.ndarray | None
    H: int | None
    thresholds: np.ndarray
    plan_times: np.ndarray
    goal_states: np.ndarray
    goal_rewards: np.ndarray
    plan_lengths: np.ndarray
    plan_stops: np.ndarray
    plans_skipped: int
    proposals: list[Proposal] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)
    summary: Any = None  #: the episode's ``EpisodeSummary`` (protobuf message or event)
    goal_dims: tuple[int, ...] = ()  #: the state dims of the goals
    hindsight: list[tuple[int, float]] = field(default_factory=list)  #: (goal index, distance)
    penalties: int = 0  #: SubgoalPenalty events (failed subgoal tests)
    hindsight_goals: int = 0  #: HindsightGoal events (bottom-level relabellings)
    #: (goals, stop, end) of every logged plan, also those left out of the arrays above
    plan_records: list[tuple[int, int, int]] = field(default_factory=list)
    plan_ends: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: positions in the goal dims that the run's env spec calls at rest within their
    #: thresholds of 0 (the velocities; ``env.rest_dims`` of the log's config)
    rest_dims: tuple[int, ...] = ()

    @property
    def has_plans(self) -> bool:
        return self.states is not None and self.H is not None and self.plan_times.size > 0

    def tau(self, use_reward: bool) -> np.ndarray:
        """:func:`~hacaudit.audit.engine.metrics.plan_goals_in_order`, computed once per episode."""
        return self._taus[0] if use_reward else self._taus[1]

    def set_taus(self, tau: np.ndarray, tau_state: np.ndarray) -> None:
        """Give the episode its plan chains, computed elsewhere (batched over episodes)."""
        self.__dict__["_taus"] = (tau, tau_state)

    @cached_property
    def _taus(self) -> tuple[np.ndarray, np.ndarray]:
        return metrics.plan_goals_in_order(
            self.states, self.cum_rewards, self.plan_times, self.goal_states, self.goal_rewards,
            self.plan_lengths, self.H, self.thresholds)

    @cached_property
    def evaluated(self) -> np.ndarray:
        """:func:`~hacaudit.audit.engine.metrics.plan_goals_evaluated` of the episode's plans."""
        return metrics.plan_goals_evaluated(self.plan_times, self.plan_lengths,
                                            self.goal_states.shape[1], self.H, self.T,
                                            self.terminated)


def plan_arrays(plans: list[tuple], d: int, start: int, T: int) -> tuple[np.ndarray, ...]:
    """Lay an episode's logged plans out as time-ordered, NaN-padded arrays.

    ``plans`` are ``(log step, flat goal states, n goals, stop, goal rewards, end)``; plans
    whose time is outside the episode or whose goal states do not have ``d`` dims are
    left out. Returns ``(times, goal_states, goal_rewards, lengths, stops, ends, skipped)``.
    """
    P = len(plans)
    times = np.fromiter((p[0] for p in plans), dtype=np.int64, count=P) - start
    lengths = np.fromiter((p[2] for p in plans), dtype=np.int64, count=P)
    good = (times >= 0) & (times <= T) & np.fromiter(
        (len(p[1]) == p[2] * d for p in plans), dtype=bool, count=P)
    idx = np.flatnonzero(good)
    order = idx[np.argsort(times[idx], kind="stable")]
    times, lengths = times[order], lengths[order]
    stops = np.fromiter((plans[p][3] for p in order), dtype=np.int64, count=order.size)
    ends = np.fromiter((plans[p][5] for p in order), dtype=np.int64, count=order.size)
    n_max = int(lengths.max()) if lengths.size else 0
    G = np.full((order.size, n_max, d), np.nan)
    R = np.full((order.size, n_max), np.nan)
    total = int(lengths.sum())
    if total:  # scatter every plan's flat goal list into its NaN-padded row at once
        flat = np.fromiter(chain.from_iterable(plans[p][1] for p in order), dtype=np.float64,
                           count=total * d)
        rows = np.repeat(np.arange(order.size), lengths)
        cols = np.arange(total) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        G[rows, cols] = flat.reshape(total, d)
        R[rows, cols] = np.fromiter(chain.from_iterable(plans[p][4] for p in order),
                                    dtype=np.float64, count=total)
    return times, G, R, lengths, stops, ends, int(P - order.size)


@dataclass(frozen=True)
class Bar:
    """A verdict a figure declares: the gate figure it is (a name of
    :data:`hacaudit.audit.engine.policy.GATE_FIGURES`, with ``@ARG`` where it takes one) judged
    ``op`` a bar, on the one-sided 95% bound (:mod:`hacaudit.audit.engine.summary`). The bar is
    hacaudit's default, or the run's ``eval.<config_field>`` where its config sets one."""

    figure: str
    op: str  #: ">=" (higher is better) or "<="
    bar: float
    label: str  #: how the summary names it (a few words)
    config_field: str = ""


@dataclass(frozen=True)
class Gated:
    """An estimate a gate may use: ``check --rule 'NAME >= X'`` (``NAME@ARG`` where it takes
    an argument), read from the report's JSON by ``get(doc, arg)``."""

    name: str
    get: Callable[[dict, str | None], Estimate]
    higher_is_better: bool
    takes_arg: bool
    what: str  #: what it is, in a few words (``check --help`` and docs/ci.md)


#: How a :class:`Compared` row's two values are set against each other: ``welch`` (per-episode
#: samples, a Distribution's JSON: Welch's t), ``estimate`` (an :class:`Estimate`: the normal
#: interval of the two standard errors), ``plain`` (a number: the difference alone).
COMPARE_KINDS = ("welch", "estimate", "plain")


@dataclass(frozen=True)
class Compared:
    """A row of ``hacaudit compare``: ``get(doc)`` on each report's JSON, set against each
    other as ``how`` says (:data:`COMPARE_KINDS`). ``gate`` names the gate estimate the row
    is (``NAME`` or ``NAME@ARG``; empty for a row that no gate uses)."""

    name: str
    get: Callable[[dict], Any]
    how: str
    gate: str = ""


def json_at(doc: Any, *path: Any) -> Any:
    """``doc[path[0]][path[1]]...``: ``None`` where a key or an index is missing."""
    for key in path:
        if isinstance(doc, dict):
            doc = doc.get(key)
        elif isinstance(doc, list) and isinstance(key, int) and -len(doc) <= key < len(doc):
            doc = doc[key]
        else:
            return None
    return doc


class Figure(Protocol):
    """One audit figure: an accumulator over episodes, its result, its rendering, and its
    contract (see the module docstring): ``gates``, ``verdicts``, ``compared``, ``sentence``."""

    name: str  #: its key in the report and in the JSON
    gates: tuple[Gated, ...]
    verdicts: tuple[Bar, ...]
    compared: tuple[Compared, ...]

    @staticmethod
    def sentence(doc: dict) -> str | None: ...

    def add(self, view: EpisodeView) -> None: ...

    def result(self, ctx: Context) -> Any: ...

    def sections(self, result: Any) -> list: ...


__all__ = ["COMPARE_KINDS", "Bar", "Compared", "Context", "EpisodeView", "Figure", "Gated", "Outcome", "Proposal",
           "json_at", "plan_arrays"]
