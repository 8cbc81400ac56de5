"""Plan horizon: how many env steps ahead a plan explains before it first breaks.

**Definition.** Over the plans whose every goal is evaluated (the same outcome-free
rule as plan reliability), a plan made at ``t`` whose goals ``1..m`` were realised in
order and in time (reward met), goal ``m + 1`` not, explains ``tau_m - t`` env steps
(0 when its first goal broke; ``tau_n - t`` when it held throughout). A plan that
ended at a stable goal (``PlanEnd.FIXED_POINT``, Appendix E's "stay here", or
``PlanEnd.ENDS_EPISODE``: landed, the flag) also said *the episode ends there*; when
that came true too
(:func:`~hacaudit.audit.engine.metrics.plan_end_outcomes`: it held, and the episode
terminated in time with its last state within that goal's thresholds, or every state
after that goal came true stayed within them to the episode's end) it explains the
whole rest of its episode, ``T - t``. Its share of the remaining episode is the steps
explained over ``T - t``. Reported: median and quartiles over plans, and the mean with
an interval whose sampling unit is the episode. Beside them: the steps to the last goal
alone (without the end), the share of plans whose foretold end came true (n and
interval), and the steps left, ``T - t``: no plan can explain more, so they tell
whether a horizon is short for want of episode or of plan.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field

import numpy as np

from hacaudit.audit.engine import metrics
from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, Gated, json_at
from hacaudit.audit.engine.intervals import ClusterSums, Estimate, from_json
from hacaudit.audit.engine.stats import Distribution, describe
from hacaudit.audit.engine.tables import (
    Section,
    Table,
    est_mean,
    est_share,
    fmt_pct,
    fmt_short,
    num,
    pct,
)
from hacaudit.envs.goals import at_rest, dims_reached
from hacaudit.events import PlanEnd

DEFINITION = (
    "over plans whose every goal is evaluated: env steps from the plan to the last goal "
    "realised in order and in time before the first one that was not (0 if goal 1 broke), "
    "or to the episode's end when the plan ended at a stable goal (a fixed point or a goal "
    "that ends the episode), held, and the episode terminated by t + (n+2)*H with its last "
    "state within that goal's thresholds, or every state after that goal stayed within them; "
    "share = those steps / steps left in the episode (the most a plan can explain)"
)


#: the report's words for each outcome of a plan that ended at a stable goal
END_LABEL = {
    "came_true": "the episode ended there (came true)",
    "broke": "a goal broke before the last",
    "ended_elsewhere": "held; the episode ended elsewhere",
    "ended_there_late": "held; ended there after t + (n+2)*H",
    "cut_off": "held; a time limit, after the states left it",
}

#: the plan ends that say where the episode ends: at the plan's last goal
STABLE_ENDS = (int(PlanEnd.FIXED_POINT), int(PlanEnd.ENDS_EPISODE))
#: the kinds of stable end, in the report's order, and its words for each: a fixed point
#: is split by whether its goal is at rest by the env spec (its rest dims, the velocities,
#: within their thresholds of 0) where the log's config names rest dims
END_KIND_LABEL = {
    "fixed_point_at_rest": "at a fixed point at rest",
    "fixed_point_moving": "at a fixed point in motion",
    "fixed_point": "at a fixed point",
    "ends_episode": "at a goal that ends the episode",
}
_KIND_ROW = {k: i for i, k in enumerate(END_KIND_LABEL)}


@dataclass(frozen=True)
class PlanHorizonReport:
    plans: int  #: plans whose every goal is evaluated
    steps: Distribution  #: env steps explained, per plan
    mean_steps: Estimate  #: mean env steps explained, interval over episodes
    share_of_remaining: Distribution  #: steps explained / steps left in the episode
    steps_left: Distribution  #: steps left in the episode, per plan: the most it could explain
    to_last_goal: Distribution  #: env steps to the last goal realised, not counting a foretold end
    end_came_true: Estimate  #: share of the plans whose foretold end of the episode came true
    definition: str
    #: the plans that ended at a stable goal, by how that end turned out
    #: (:data:`~hacaudit.audit.engine.metrics.END_OUTCOMES`: came_true, broke, ended_elsewhere,
    #: ended_there_late, cut_off)
    end_outcomes: dict[str, int] = field(default_factory=dict)
    #: of the plans that held while the episode ended elsewhere: per goal dim (``s[i]``), in
    #: how many the last state lay a threshold or more from the last goal (what differed)
    elsewhere_off_in: dict[str, int] = field(default_factory=dict)
    #: ``end_outcomes`` split by the kind of stable goal the plan ended at
    #: (:data:`END_KIND_LABEL`: a fixed point at rest or in motion, or ``fixed_point`` where
    #: the env spec names no rest dims; ``ends_episode``), the kinds that ended a plan;
    #: each kind's counts sum to its plans, the kinds to ``end_outcomes``
    end_outcomes_by_end: dict[str, dict[str, int]] = field(default_factory=dict)


class PlanHorizon:
    """Accumulator of :class:`PlanHorizonReport` (32 bytes per plan, for the quartiles)."""

    name = "plan_horizon"
    gates = (Gated("horizon", lambda doc, _arg: from_json(json_at(doc, "plan_horizon", "mean_steps")), True,
                   False, "mean plan horizon, env steps"),)
    verdicts = ()
    compared = (
        Compared("plan horizon (median env steps)", lambda doc: json_at(doc, "plan_horizon", "steps", "median"),
                 "plain"),
        Compared("plan horizon (mean env steps)", lambda doc: from_json(json_at(doc, "plan_horizon", "mean_steps")),
                 "estimate", "horizon"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        return horizon_sentence(doc)

    def __init__(self) -> None:
        self.steps = array("d")
        self.shares = array("d")
        self.left = array("d")
        self.to_goal = array("d")
        self.mean = ClusterSums()
        self.ended = ClusterSums()
        self.outcomes = np.zeros((len(END_KIND_LABEL), len(metrics.END_OUTCOMES) + 1), dtype=np.int64)
        self.off_in: dict[int, int] = {}

    def add(self, v: EpisodeView) -> None:
        if not v.has_plans:
            return
        ev = v.evaluated
        n = ev.shape[1]
        in_plan = np.arange(1, n + 1)[None, :] <= v.plan_lengths[:, None]
        whole = (v.plan_times < v.T) & (ev == in_plan).all(axis=1)
        if not whole.any():
            return
        tau, t = v.tau(True)[whole], v.plan_times[whole]
        goals, lengths = v.goal_states[whole], v.plan_lengths[whole]
        ends = v.plan_ends[whole]
        foretold = np.isin(ends, STABLE_ENDS)
        outcome = metrics.plan_end_outcomes(v.states, v.terminated, t, goals, lengths, foretold, tau,
                                            v.H, v.thresholds)
        kinds = self._kinds(ends, goals, lengths, v)
        for i in range(len(END_KIND_LABEL)):
            self.outcomes[i] += np.bincount(outcome[kinds == i], minlength=self.outcomes.shape[1])
        elsewhere = np.flatnonzero(outcome == metrics.END_ELSEWHERE)
        if elsewhere.size:
            last_goal = goals[elsewhere, lengths[elsewhere] - 1]
            off = (~dims_reached(v.states[v.T], last_goal, v.thresholds)).sum(axis=0)
            for dim, c in zip(v.goal_dims, off.tolist()):
                self.off_in[dim] = self.off_in.get(dim, 0) + int(c)
        came_true = outcome == metrics.END_CAME_TRUE
        last = np.where(tau >= 0, tau, -1).max(axis=1) if n else np.full(t.size, -1)
        to_goal = np.where(last >= 0, last - t, 0).astype(np.float64)
        steps = np.where(came_true, v.T - t, to_goal).astype(np.float64)
        self.steps.extend(steps.tolist())
        self.to_goal.extend(to_goal.tolist())
        self.ended.add(int(foretold.sum()), float(came_true.sum()))
        self.shares.extend((steps / (v.T - t)).tolist())
        self.left.extend((v.T - t).astype(np.float64).tolist())
        self.mean.add(int(steps.size), float(steps.sum()))

    def result(self, ctx: Context) -> PlanHorizonReport:
        steps = np.frombuffer(self.steps, dtype=np.float64) if self.steps else np.zeros(0)
        shares = np.frombuffer(self.shares, dtype=np.float64) if self.shares else np.zeros(0)
        left = np.frombuffer(self.left, dtype=np.float64) if self.left else np.zeros(0)
        to_goal = np.frombuffer(self.to_goal, dtype=np.float64) if self.to_goal else np.zeros(0)
        return PlanHorizonReport(int(steps.size), describe(steps), self.mean.mean(ctx.confidence),
                                 describe(shares), describe(left), describe(to_goal),
                                 self.ended.share(ctx.confidence), DEFINITION,
                                 self._counts(self.outcomes.sum(axis=0)),
                                 {f"s[{d}]": c for d, c in sorted(self.off_in.items())},
                                 {kind: self._counts(self.outcomes[i]) for i, kind in enumerate(END_KIND_LABEL)
                                  if self.outcomes[i].sum()})

    @staticmethod
    def _kinds(ends: np.ndarray, goals: np.ndarray, lengths: np.ndarray, v: EpisodeView) -> np.ndarray:
        """Per plan: its row of :data:`END_KIND_LABEL` (-1: not a stable end)."""
        kinds = np.full(ends.size, -1, dtype=np.int64)
        row = _KIND_ROW
        kinds[ends == int(PlanEnd.ENDS_EPISODE)] = row["ends_episode"]
        fixed = ends == int(PlanEnd.FIXED_POINT)
        if not v.rest_dims:
            kinds[fixed] = row["fixed_point"]
            return kinds
        rest = at_rest(goals[np.arange(ends.size), np.clip(lengths - 1, 0, None)], v.rest_dims, v.thresholds)
        kinds[fixed & rest] = row["fixed_point_at_rest"]
        kinds[fixed & ~rest] = row["fixed_point_moving"]
        return kinds

    @staticmethod
    def _counts(by_code: np.ndarray) -> dict[str, int]:
        return {name: int(by_code[code]) for code, name in metrics.END_OUTCOMES.items()}

    def sections(self, r: PlanHorizonReport) -> list[Section]:
        sec = Section("Plan horizon")
        s, f, g = r.steps, r.share_of_remaining, r.to_last_goal
        sec.tables.append(Table(["", "median", "q1", "q3", "mean"], [
            ["env steps explained", num(s.median, 1), num(s.q1, 1), num(s.q3, 1), num(s.mean, 1)],
            ["  to the last goal (no end)", num(g.median, 1), num(g.q1, 1), num(g.q3, 1), num(g.mean, 1)],
            ["share of the remaining episode", pct(f.median), pct(f.q1), pct(f.q3), pct(f.mean)],
            ["steps left in the episode", num(r.steps_left.median, 1), num(r.steps_left.q1, 1),
             num(r.steps_left.q3, 1), num(r.steps_left.mean, 1)],
        ], caption=f"{r.plans:,} plans whose every goal is evaluated"))
        sec.tables.append(Table(["", "value"], [
            ["mean env steps explained", est_mean(r.mean_steps, 1)],
            ["plans that ended at a stable goal: the episode ended there", est_share(r.end_came_true)],
        ]))
        foretold = sum(r.end_outcomes.values())
        if foretold:
            kinds = [(k, c, sum(c.values())) for k, c in r.end_outcomes_by_end.items()]
            kinds = [(k, c, n) for k, c, n in kinds if n]
            sec.tables.append(Table(
                ["plans that ended at a stable goal", "plans", "share"] + [END_KIND_LABEL[k] for k, _, _ in kinds],
                [[END_LABEL[k], f"{v:,}", pct(v / foretold)] + [f"{c[k]:,} ({pct(c[k] / n)})" for _, c, n in kinds]
                 for k, v in r.end_outcomes.items()]))
        elsewhere = r.end_outcomes.get("ended_elsewhere", 0)
        if elsewhere:
            sec.notes.append("ended elsewhere, last state a threshold or more off the last goal in: " + ", ".join(
                f"{d} {pct(c / elsewhere)}" for d, c in r.elsewhere_off_in.items()))
        sec.notes.append(f"definition: {r.definition}")
        return [sec]


def _quartiles(v) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("n", "q1", "median", "q3"))


def horizon_sentence(doc: dict) -> str | None:
    hz = doc.get("plan_horizon")
    if not isinstance(hz, dict) or not _quartiles(hz.get("steps")) or not hz["steps"].get("n"):
        return None  # no plans: plan reliability says so
    left, goal = hz.get("steps_left"), hz.get("to_last_goal")
    room = f"; the median plan had {fmt_short(left['median'])} steps left in its episode" if _quartiles(left) else ""
    alone = f"; to their last goal alone, {fmt_short(goal['median'])}" if _quartiles(goal) else ""
    steps = hz["steps"]
    return (f"Plans explain a median of {fmt_short(steps['median'])} env steps ahead before their first goal "
            "that fails, or to the episode's end where it ended, or stayed, at their stable last goal "
            f"(quartiles {fmt_short(steps['q1'])} to {fmt_short(steps['q3'])}, {fmt_short(hz.get('plans'))} plans"
            f"{alone}{room}).{_moving_fixed_points(hz)}")


def _moving_fixed_points(hz: dict) -> str:
    """A sentence on the plans that ended at a fixed point in motion, where there are any."""
    by_end = hz.get("end_outcomes_by_end")
    if not isinstance(by_end, dict) or not isinstance(by_end.get("fixed_point_moving"), dict):
        return ""
    moving = by_end["fixed_point_moving"]
    n = sum(v for v in moving.values() if isinstance(v, int))
    stable = sum(v for c in by_end.values() if isinstance(c, dict) for v in c.values() if isinstance(v, int))
    if not n or not stable:
        return ""
    return (f" {fmt_short(n)} of the {fmt_short(stable)} plans that ended at a stable goal ({fmt_pct(n / stable)}) "
            f"ended at a fixed point in motion, a goal that the world cannot hold; "
            f"{fmt_short(moving.get('came_true', 0))} of those came true.")


__all__ = ["DEFINITION", "PlanHorizon", "PlanHorizonReport"]
