"""What the audit checks in a log before it counts anything (docs/log_format.md).

A log says things about itself: that a goal was reached, how long an episode was, what
it returned. The audit recomputes every such claim it can from the log's own states,
rewards and goal space, and uses its own value:

* the goal space the figures use comes from :mod:`hacaudit.audit.engine.space`;
* :func:`verify_episode`: one complete episode's steps lined up and checked (consecutive
  steps, no step twice, each goal's window inside its episode, one outcome per goal),
  then its goal outcomes, length, return, end and actor counts recomputed.

Where a claim disagrees with the recomputed value, :class:`Corrections` counts it, and
the report says so once per kind, with the count. Where the log cannot be read
consistently, :class:`~hacaudit.errors.LogError` names the first offending event
(exit code 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hacaudit.audit.engine.space import AuditSpace
from hacaudit.envs.goals import dims_reached, goal_distance, reward_met
from hacaudit.errors import LogError
from hacaudit.events import EpisodeSummary

#: What each kind of correction means, as the report says it ("in N of M ...: ...").
CORRECTION_TEXT: dict[str, tuple[str, str]] = {
    "reached": ("goals", "GoalOutcome.reached disagrees with the logged states and rewards"),
    "reached_dims": ("goals", "GoalOutcome.reached_dims disagrees with the logged states"),
    "reward_met": ("goals", "GoalOutcome.reward_met disagrees with the logged rewards"),
    "reward_collected": ("goals", "GoalOutcome.reward_collected differs from the sum of the window's rewards"),
    "state_reached": ("goals", "GoalOutcome.state_reached differs from the logged state at its step"),
    "steps_used": ("goals", "GoalOutcome.steps_used differs from its window (GoalProposed step to "
                            "GoalOutcome step)"),
    "goal_state": ("goals", "GoalOutcome.goal_state differs from its GoalProposed goal (the proposal is used)"),
    "no_proposal": ("goals", "GoalOutcome has no GoalProposed: its window is taken from its steps_used"),
    "proposal_state": ("goals", "GoalProposed.state differs from the logged state at its step (lead is "
                                "measured from the logged state)"),
    "plan_state": ("plans", "Plan.state differs from the logged state at its step (the plan is judged "
                            "from its step)"),
    "length": ("episodes", "EpisodeSummary.length differs from the episode's EnvStep count"),
    "summary_step": ("episodes", "EpisodeSummary.step is not the step after the episode's last EnvStep"),
    "return": ("episodes", "EpisodeSummary.episode_return differs from the sum of its rewards"),
    "end": ("episodes", "EpisodeSummary.terminated/truncated differ from its last EnvStep"),
    "actor_steps": ("episodes", "EpisodeSummary agent/teacher/random steps differ from its EnvSteps' actors"),
    "goals": ("episodes", "EpisodeSummary.goals/goals_reached differ from its goal outcomes"),
}


@dataclass(frozen=True)
class Correction:
    """Claims of one kind that the audit replaced by its own value."""

    kind: str  #: a key of :data:`CORRECTION_TEXT`
    count: int  #: claims that disagreed
    of: int  #: claims of this kind checked
    unit: str  #: what was counted: goals, plans or episodes
    message: str  #: one line, for people


class Corrections:
    """Counts of disagreeing claims per kind, over the whole log."""

    def __init__(self) -> None:
        self.bad: dict[str, int] = {}
        self.checked: dict[str, int] = {}

    def add(self, kind: str, bad: int, checked: int = 1) -> None:
        self.checked[kind] = self.checked.get(kind, 0) + int(checked)
        if bad:
            self.bad[kind] = self.bad.get(kind, 0) + int(bad)

    def result(self) -> tuple[Correction, ...]:
        out = []
        for kind, (unit, text) in CORRECTION_TEXT.items():
            n = self.bad.get(kind, 0)
            if n:
                of = self.checked.get(kind, n)
                out.append(Correction(kind, n, of, unit,
                                      f"{text} in {n:,} of {of:,} {unit}; the audit uses its own value"))
        return tuple(out)


@dataclass(slots=True)
class EpisodeEvents:
    """The events of one open episode, as the streaming pass collects them."""

    steps: list[int] = field(default_factory=list)
    actors: list[int] = field(default_factory=list)
    first_state: list[float] | None = None
    next_states: list[list[float]] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    last: Any = None  #: the last EnvStep message
    #: (log step, flat goal states, n, stop, goal rewards, end, state)
    plans: list[tuple] = field(default_factory=list)
    #: (goal index, log step, proposer, subgoal test, state, goal state, goal reward)
    proposals: list[tuple] = field(default_factory=list)
    #: (goal index, log step, level, proposer, reached, reached dims, reward met, goal state,
    #: goal reward, state reached, reward collected, steps used)
    outcomes: list[tuple] = field(default_factory=list)
    hindsight: list[tuple[int, float]] = field(default_factory=list)
    penalties: int = 0
    hindsight_goals: int = 0

    def has_events(self) -> bool:
        return bool(self.steps or self.outcomes or self.plans or self.proposals)


@dataclass(frozen=True)
class CheckedEpisode:
    """One complete episode, lined up and checked: what the figures are given."""

    start: int  #: log step of its first EnvStep
    T: int
    states: np.ndarray | None  #: (T + 1, d) goal dims; None without steps or goal dims
    cum_rewards: np.ndarray | None
    summary: EpisodeSummary  #: the summary as the audit recomputed it from the episode's events
    proposals: list[tuple]  #: (goal index, episode time, proposer code, subgoal test, lead)
    outcomes: list[tuple]  #: (goal index, episode time, level, proposer code, reached, dims, met, margin, used)


def _tolerance(rewards: np.ndarray | list[float]) -> float:
    return 1e-9 * (1.0 + float(np.abs(np.asarray(rewards, dtype=np.float64)).sum()))


def _same_vector(a: list[float], b: list[float]) -> bool:
    if a == b:
        return True
    if len(a) != len(b):
        return False
    return bool(np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True))


def _line_up(buf: EpisodeEvents, ep: int, where: str) -> int:
    """The log step of the episode's first EnvStep; a LogError where its steps do not follow
    one another (a step twice, out of order, or missing)."""
    steps = np.asarray(buf.steps, dtype=np.int64)
    bad = np.flatnonzero(np.diff(steps) != 1)
    if bad.size:
        i = int(bad[0])
        a, b = int(steps[i]), int(steps[i + 1])
        if b == a:
            what = "the same step twice"
        elif b < a or np.isin(np.arange(a + 1, b), steps[i + 2:]).any():
            what = "out of order"
        else:
            what = f"{b - a - 1} step{'s' if b - a > 2 else ''} missing"
        raise LogError(f"{where}: episode {ep}: EnvStep at step {b} follows the one at step {a} ({what})")
    return int(steps[0])


def _states(buf: EpisodeEvents, space: AuditSpace, start: int, ep: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    dims = np.asarray(space.goal_dims, dtype=np.int64)
    n = len(buf.first_state)
    if dims.size and int(dims.max()) >= n:
        raise LogError(f"{where}: episode {ep}: goal dim {int(dims.max())} is outside the observation of "
                       f"the EnvStep at step {start} ({n} dims)")
    try:
        full = np.asarray([buf.first_state] + buf.next_states, dtype=np.float64)
    except ValueError:
        raise LogError(f"{where}: episode {ep}: its EnvSteps' states do not all have {n} dims") from None
    if full.ndim != 2:
        raise LogError(f"{where}: episode {ep}: its EnvSteps' states do not all have {n} dims")
    return full, full[:, dims]


def verify_episode(buf: EpisodeEvents, summary: Any, space: AuditSpace, fix: Corrections,
                   where: str) -> CheckedEpisode:
    """Line up one complete episode and recompute what its events claim (see the module)."""
    ep = int(summary.episode)
    T = len(buf.steps)
    d = len(space.goal_dims)
    if T:
        start = _line_up(buf, ep, where)
        full, states = _states(buf, space, start, ep, where)
        rewards = buf.rewards
        cum = np.concatenate([[0.0], np.cumsum(np.asarray(rewards, dtype=np.float64))])
        ret = float(sum(rewards))
        last = buf.last
        terminated = bool(last.terminated)
        truncated = bool(last.truncated) or not terminated
        counts = np.bincount(np.clip(np.asarray(buf.actors, dtype=np.int64), 0, 3), minlength=4)
    else:
        start = int(summary.step) - int(summary.length)
        full = states = cum = None
        rewards, ret = [], 0.0
        terminated, truncated = bool(summary.terminated), bool(summary.truncated)
        counts = np.zeros(4, dtype=np.int64)
    tol = _tolerance(rewards)
    fix.add("length", int(summary.length) != T)
    fix.add("summary_step", int(summary.step) != start + T)
    fix.add("return", not abs(ret - float(summary.episode_return)) <= tol)
    fix.add("end", (bool(summary.terminated), bool(summary.truncated)) != (terminated, truncated))
    claimed = (int(summary.agent_steps), int(summary.teacher_steps), int(summary.random_steps))
    fix.add("actor_steps", claimed != (int(counts[0]), int(counts[1]), int(counts[2] + counts[3:].sum())))
    if full is not None:
        _check_plan_states(buf, full, start, T, fix)
    proposals, started = _proposals(buf, ep, full, states, start, T, space, fix, where)
    outcomes = _outcomes(buf, ep, states, cum, start, T, started, space, fix, tol, where)
    reached = sum(bool(o[4]) for o in outcomes)
    fix.add("goals", (int(summary.goals), int(summary.goals_reached)) != (len(outcomes), reached))
    checked = EpisodeSummary(step=start + T, episode=ep, mode=int(summary.mode), episode_return=ret if T else
                             float(summary.episode_return), length=T, goals=len(outcomes),
                             goals_reached=reached, agent_steps=int(counts[0]), teacher_steps=int(counts[1]),
                             random_steps=int(counts[2] + counts[3:].sum()), terminated=terminated,
                             truncated=truncated)
    return CheckedEpisode(start, T, states if d else None, cum, checked, proposals, outcomes)


def _check_plan_states(buf: EpisodeEvents, full: np.ndarray, start: int, T: int, fix: Corrections) -> None:
    bad = 0
    for p in buf.plans:
        i = p[0] - start
        if 0 <= i <= T and not _same_vector(p[6], full[i].tolist()):
            bad += 1
    fix.add("plan_state", bad, len(buf.plans))


def _proposals(buf, ep, full, states, start, T, space, fix, where) -> tuple[list[tuple], dict[int, tuple]]:
    """``(proposals for the figures, goal index -> (episode time, goal state, goal reward))``."""
    out, started = [], {}
    thr, d = space.thresholds, len(space.goal_dims)
    bad_state = 0
    for gi, step, proposer, test, state, goal_state, goal_reward in buf.proposals:
        t0 = step - start
        if gi in started:
            raise LogError(f"{where}: episode {ep}: goal {gi} is proposed twice (GoalProposed at steps "
                           f"{started[gi][0] + start} and {step})")
        if not 0 <= t0 <= T:
            raise LogError(f"{where}: episode {ep}: GoalProposed of goal {gi} at step {step} lies outside "
                           f"its episode (steps {start} to {start + T})")
        if len(goal_state) != d:
            raise LogError(f"{where}: episode {ep}: GoalProposed of goal {gi} at step {step} has "
                           f"{len(goal_state)} goal dims, the goal space {d}")
        started[gi] = (t0, goal_state, goal_reward)
        lead = math.nan
        if full is not None:
            bad_state += not _same_vector(state, full[t0].tolist())
            if d:
                lead = goal_distance(np.asarray(goal_state, dtype=np.float64), states[t0], thr)
        out.append((gi, t0, proposer, test, lead))
    fix.add("proposal_state", bad_state, len(buf.proposals) if full is not None else 0)
    return out, started


def _outcomes(buf, ep, states, cum, start, T, started, space, fix, tol, where) -> list[tuple]:
    thr, d = space.thresholds, len(space.goal_dims)
    rows, seen = [], set()
    no_proposal = goal_differs = 0
    for o in buf.outcomes:
        gi, step = o[0], o[1]
        if gi in seen:
            raise LogError(f"{where}: episode {ep}: goal {gi} has a second GoalOutcome, at step {step} "
                           "(a goal counted twice)")
        seen.add(gi)
        t1 = step - start
        if gi in started:
            t0, goal_state, goal_reward = started[gi]
            goal_differs += not _same_vector(list(o[7]), list(goal_state))
        else:
            t0, goal_state, goal_reward = t1 - int(o[11]), o[7], o[8]
            no_proposal += 1
        if not 0 <= t0 <= t1 <= T:
            raise LogError(f"{where}: episode {ep}: GoalOutcome of goal {gi} at step {step} does not close "
                           f"a window of its episode (its goal was set at step {t0 + start}; the episode "
                           f"covers steps {start} to {start + T})")
        if len(goal_state) != d:
            raise LogError(f"{where}: episode {ep}: GoalOutcome of goal {gi} at step {step} has "
                           f"{len(goal_state)} goal dims, the goal space {d}")
        rows.append((o, t0, t1, goal_state, goal_reward))
    fix.add("no_proposal", no_proposal, len(rows))
    fix.add("goal_state", goal_differs, len(rows) - no_proposal)
    if not rows:
        return []
    t0 = np.fromiter((r[1] for r in rows), dtype=np.int64, count=len(rows))
    t1 = np.fromiter((r[2] for r in rows), dtype=np.int64, count=len(rows))
    G = np.asarray([r[3] for r in rows], dtype=np.float64).reshape(len(rows), d)
    R = np.fromiter((r[4] for r in rows), dtype=np.float64, count=len(rows))
    claimed_c = np.fromiter((r[0][10] for r in rows), dtype=np.float64, count=len(rows))
    claimed_met = np.fromiter((bool(r[0][6]) for r in rows), dtype=bool, count=len(rows))
    if cum is not None:
        collected = cum[t1] - cum[t0]
        close = np.abs(collected - claimed_c) <= tol
        fix.add("reward_collected", int((~close).sum()), len(rows))
        collected = np.where(close, claimed_c, collected)  # the log's own sum, where it is right
    else:  # no steps: nothing was collected
        collected = np.zeros(len(rows))
        fix.add("reward_collected", int((claimed_c != 0).sum()), len(rows))
    if space.reward_goals:
        met = reward_met(collected, R)
        with np.errstate(invalid="ignore"):  # within rounding of the minimum, the log's own decision stands
            met = np.where(np.abs(collected - R) <= tol, claimed_met, met)
    else:
        met = np.ones(len(rows), dtype=bool)
    if states is not None and d:
        reached_at = states[t1]
        rd = dims_reached(reached_at, G, thr)
    else:
        reached_at = np.zeros((len(rows), d))
        rd = np.zeros((len(rows), d), dtype=bool) if T == 0 else np.ones((len(rows), d), dtype=bool)
    reached = rd.all(axis=1) & met
    used = t1 - t0
    n = len(rows)
    claims = [r[0] for r in rows]
    fix.add("reached", int((np.fromiter((bool(o[4]) for o in claims), bool, n) != reached).sum()), n)
    fix.add("reward_met", int((np.fromiter((bool(o[6]) for o in claims), bool, n) != met).sum()), n)
    fix.add("steps_used", int((np.fromiter((int(o[11]) for o in claims), np.int64, n) != used).sum()), n)
    fix.add("reached_dims", _rows_differ([o[5] for o in claims], rd, exact=True), n)
    if d and states is not None:
        fix.add("state_reached", _rows_differ([o[9] for o in claims], reached_at), n)
    margin = (collected - R).tolist() if space.reward_goals else [math.nan] * n
    rd_rows, t1s, useds, reacheds, mets = rd.tolist(), t1.tolist(), used.tolist(), reached.tolist(), met.tolist()
    return [(o[0], t1s[j], o[2], o[3], reacheds[j], rd_rows[j], mets[j], margin[j], useds[j])
            for j, o in enumerate(claims)]


def _rows_differ(claimed: list, truth: np.ndarray, exact: bool = False) -> int:
    """How many claimed rows differ from the audit's (``exact``: booleans; else floats within
    rounding); a row of another length differs."""
    d = truth.shape[1]
    if all(len(c) == d for c in claimed):
        a = np.asarray(claimed, dtype=truth.dtype).reshape(truth.shape)
        if exact:
            return int((a != truth).any(axis=1).sum())
        same = a == truth
        if same.all():  # the usual case: the log's own values, bit for bit
            return 0
        same |= np.isclose(a, truth, rtol=1e-9, atol=1e-12, equal_nan=True)
        return int((~same.all(axis=1)).sum())
    return sum(len(c) != d or (list(map(bool, c)) != row if exact else not _same_vector(list(c), row))
               for c, row in zip(claimed, truth.tolist()))


__all__ = [
    "CORRECTION_TEXT",
    "CheckedEpisode",
    "Correction",
    "Corrections",
    "EpisodeEvents",
    "verify_episode",
]
