"""Plan horizon: how many env steps ahead a plan explains before it first breaks.

**Definition.** Over the plans whose every goal is evaluated (the same outcome-free
rule as plan reliability), a plan made at ``t`` whose goals ``1..m`` were realised in
order and in time (reward met), goal ``m + 1`` not, explains ``tau_m - t`` env steps
(0 when its first goal broke; ``tau_n - t`` when it held throughout). Its share of the
remaining episode is that over ``T - t``. Reported: median and quartiles over plans,
and the mean with an interval whose sampling unit is the episode. The steps left,
``T - t``, are reported beside them: no plan can explain more, so they tell whether a
horizon is short for want of episode or of plan.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass

import numpy as np

from hacaudit.audit.figures.base import Context, EpisodeView
from hacaudit.audit.intervals import ClusterSums, Estimate
from hacaudit.audit.stats import Distribution, describe
from hacaudit.audit.tables import Section, Table, est_mean, num, pct

DEFINITION = (
    "over plans whose every goal is evaluated: env steps from the plan to the last goal "
    "realised in order and in time before the first one that was not (0 if goal 1 broke); "
    "share = those steps / steps left in the episode (the most a plan can explain)"
)


@dataclass(frozen=True)
class PlanHorizonReport:
    plans: int  #: plans whose every goal is evaluated
    steps: Distribution  #: env steps explained, per plan
    mean_steps: Estimate  #: mean env steps explained, interval over episodes
    share_of_remaining: Distribution  #: steps explained / steps left in the episode
    steps_left: Distribution  #: steps left in the episode, per plan: the most it could explain
    definition: str


class PlanHorizon:
    """Accumulator of :class:`PlanHorizonReport` (16 bytes per plan, for the quartiles)."""

    name = "plan_horizon"

    def __init__(self) -> None:
        self.steps = array("d")
        self.shares = array("d")
        self.left = array("d")
        self.mean = ClusterSums()

    def add(self, v: EpisodeView) -> None:
        if not v.has_plans:
            return
        ev = v.evaluated
        n = ev.shape[1]
        in_plan = np.arange(1, n + 1)[None, :] <= v.plan_lengths[:, None]
        whole = (v.plan_times < v.T) & (ev == in_plan).all(axis=1)
        if not whole.any():
            return
        tau = v.tau(True)[whole]
        t = v.plan_times[whole]
        last = np.where(tau >= 0, tau, -1).max(axis=1) if n else np.full(t.size, -1)
        steps = np.where(last >= 0, last - t, 0).astype(np.float64)
        self.steps.extend(steps.tolist())
        self.shares.extend((steps / (v.T - t)).tolist())
        self.left.extend((v.T - t).astype(np.float64).tolist())
        self.mean.add(int(steps.size), float(steps.sum()))

    def result(self, ctx: Context) -> PlanHorizonReport:
        steps = np.frombuffer(self.steps, dtype=np.float64) if self.steps else np.zeros(0)
        shares = np.frombuffer(self.shares, dtype=np.float64) if self.shares else np.zeros(0)
        left = np.frombuffer(self.left, dtype=np.float64) if self.left else np.zeros(0)
        return PlanHorizonReport(int(steps.size), describe(steps), self.mean.mean(ctx.confidence),
                                 describe(shares), describe(left), DEFINITION)

    def sections(self, r: PlanHorizonReport) -> list[Section]:
        sec = Section("Plan horizon")
        s, f = r.steps, r.share_of_remaining
        sec.tables.append(Table(["", "median", "q1", "q3", "mean"], [
            ["env steps explained", num(s.median, 1), num(s.q1, 1), num(s.q3, 1), num(s.mean, 1)],
            ["share of the remaining episode", pct(f.median), pct(f.q1), pct(f.q3), pct(f.mean)],
            ["steps left in the episode", num(r.steps_left.median, 1), num(r.steps_left.q1, 1),
             num(r.steps_left.q3, 1), num(r.steps_left.mean, 1)],
        ], caption=f"{r.plans:,} plans whose every goal is evaluated"))
        sec.tables.append(Table(["", "value"], [["mean env steps explained", est_mean(r.mean_steps, 1)]]))
        sec.notes.append(f"definition: {r.definition}")
        return [sec]


__all__ = ["DEFINITION", "PlanHorizon", "PlanHorizonReport"]
