"""Hindsight actions (goals missed and replaced by the state reached) and subgoal tests.

A goal counts once it has a ``GoalOutcome``; its hindsight action, if any, is the
``HindsightAction`` of the same goal index in the episode. Subgoal tests are the goals
proposed as tests; a failed one is a ``SubgoalPenalty``. Both shares carry intervals
with episodes as clusters. Memory: a few counters, and one float per hindsight action
(the distances whose quartiles the report gives).
"""

from __future__ import annotations

from array import array

import numpy as np

from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, json_at
from hacaudit.audit.engine.intervals import ClusterSums
from hacaudit.audit.engine.report import HindsightReport, Share
from hacaudit.audit.engine.stats import describe
from hacaudit.audit.engine.tables import (
    Section,
    Table,
    est_share,
    fmt_pct,
    interval_words,
    num,
    share,
)

#: said under a log that relabelled and tested nothing, where a 0% says nothing
NOT_TRAINED = ("nothing in this log was relabelled or tested, as in an evaluation, which does not "
               "train: its 0% of goals replaced is not a figure of the agent")


class Hindsight:
    """Accumulator of :class:`~hacaudit.audit.engine.report.HindsightReport`."""

    name = "hindsight"
    gates = ()
    verdicts = ()  # context: an evaluation relabels nothing
    compared = (
        Compared("goals replaced by hindsight", lambda doc: json_at(doc, "hindsight", "replaced", "share"), "plain"),
        Compared("subgoal tests failed", lambda doc: json_at(doc, "hindsight", "subgoal_test_failures", "share"),
                 "plain"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        if not isinstance(doc.get("hindsight"), dict):
            return None
        est = json_at(doc, "hindsight", "replaced_estimate")
        replaced = interval_words(est) if isinstance(est, dict) else fmt_pct(json_at(doc, "hindsight", "replaced", "share"))
        return f"Hindsight: {replaced} of goals were replaced by what was reached (hindsight actions)."

    def __init__(self) -> None:
        self.goals_by: dict[str, int] = {}  # proposer -> goals with an outcome
        self.replaced_by: dict[str, int] = {}
        self.distances = array("d")
        self.relabellings = self.tested = self.test_failures = 0
        self.replaced_sums, self.test_sums = ClusterSums(), ClusterSums()

    def add(self, v: EpisodeView) -> None:
        tested = sum(1 for p in v.proposals if p.subgoal_test)
        self.tested += tested
        self.test_failures += v.penalties
        self.test_sums.add(tested, v.penalties)
        self.replaced_sums.add(len(v.outcomes), len(v.hindsight))
        self.relabellings += v.hindsight_goals
        for o in v.outcomes:
            self.goals_by[o.proposer] = self.goals_by.get(o.proposer, 0) + 1
        proposer_of = {p.goal_index: p.proposer for p in v.proposals}
        for gi, dist in v.hindsight:
            name = proposer_of.get(gi, "agent")
            self.replaced_by[name] = self.replaced_by.get(name, 0) + 1
            self.distances.append(dist)

    def result(self, ctx: Context) -> HindsightReport:
        goals = sum(self.goals_by.values())
        dist = np.frombuffer(self.distances, dtype=np.float64) if self.distances else np.zeros(0)
        return HindsightReport(
            replaced=Share.of(sum(self.replaced_by.values()), goals),
            replaced_by_proposer={k: Share.of(self.replaced_by.get(k, 0), n)
                                  for k, n in sorted(self.goals_by.items())},
            distance=describe(dist),
            hindsight_goals=self.relabellings,
            subgoal_test_failures=Share.of(self.test_failures, self.tested),
            replaced_estimate=self.replaced_sums.share(ctx.confidence),
            subgoal_test_failures_estimate=self.test_sums.share(ctx.confidence),
        )

    def sections(self, h: HindsightReport) -> list[Section]:
        sec = Section("Hindsight and subgoal tests")
        rows = [["goals replaced by a hindsight action",
                 est_share(h.replaced_estimate) if h.replaced_estimate else share(h.replaced)]]
        rows += [[f"  proposed by {k}", share(v)] for k, v in h.replaced_by_proposer.items()]
        rows += [
            ["hindsight distance, mean / median / max",
             f"{num(h.distance.mean)} / {num(h.distance.median)} / {num(h.distance.max)}"],
            ["hindsight-goal relabellings", f"{h.hindsight_goals:,}"],
            ["subgoal tests failed", est_share(h.subgoal_test_failures_estimate)
             if h.subgoal_test_failures_estimate else share(h.subgoal_test_failures)],
        ]
        sec.tables.append(Table(["", ""], rows))
        if h.replaced.total and not (h.replaced.count or h.hindsight_goals or h.subgoal_test_failures.total):
            sec.notes.append(NOT_TRAINED)
        return [sec]
