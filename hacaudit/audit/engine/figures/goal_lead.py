"""Goal lead and trivial goals: how far ahead the agent's goals really are.

**Definition.** A goal's *lead* is its distance, in threshold units (the largest
``|goal - state| / threshold`` over the goal dims), from the state it was proposed
from. A goal with lead < 1 is *satisfied at proposal* (trivial): its state half holds
before the agent acts. Reported, per proposer: the share of trivial goals, the reach
rate of all goals and of the non-trivial ones (each with n and an interval, the
episode as the unit), the per-episode reach rate of non-trivial goals (what ``check``
gates on), and the steps used by reached goals, trivial and not.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass

import numpy as np

from hacaudit.audit.engine.figures.base import Bar, Compared, Context, EpisodeView, Gated, json_at
from hacaudit.audit.engine.intervals import ClusterSums, Estimate, from_json
from hacaudit.audit.engine.stats import Distribution, describe
from hacaudit.audit.engine.tables import Section, Table, est_share, interval_words, num

DEFINITION = (
    "lead = max over goal dims of |goal - state proposed from| / threshold; trivial = lead < 1 "
    "(already within the thresholds at proposal); non-trivial reach = reached / goals with lead >= 1"
)


@dataclass(frozen=True)
class GoalLeadByProposer:
    proposer: str
    goals: int
    trivial: Estimate  #: share of goals satisfied at proposal
    reach_all: Estimate  #: reached / all goals
    reach_nontrivial: Estimate  #: reached / goals with lead >= 1
    per_episode_nontrivial: Distribution  #: per-episode reach rate of non-trivial goals
    lead: Distribution  #: threshold units
    steps_trivial: Distribution  #: steps used by reached trivial goals
    steps_nontrivial: Distribution  #: steps used by reached non-trivial goals


@dataclass(frozen=True)
class GoalLeadReport:
    by_proposer: dict[str, GoalLeadByProposer]
    definition: str


class _Acc:
    def __init__(self) -> None:
        self.trivial = ClusterSums()
        self.all = ClusterSums()
        self.hard = ClusterSums()
        self.rates = array("d")
        self.lead = array("d")
        self.steps_t = array("d")
        self.steps_h = array("d")
        self.goals = 0


class GoalLead:
    """Accumulator of :class:`GoalLeadReport` (about 24 bytes per goal, for its quartiles)."""

    name = "goal_lead"
    gates = (Gated("reach_nontrivial", lambda doc, _arg: agent_estimate(doc, "reach_nontrivial"), True, False,
                   "reach rate of the agent's goals not satisfied at proposal"),
             Gated("trivial", lambda doc, _arg: agent_estimate(doc, "trivial"), False, False,
                   "share of the agent's goals satisfied at proposal"))
    verdicts = (Bar("reach_nontrivial", ">=", 0.8, "non-trivial reach", "min_nontrivial_reach_rate"),)
    compared = (
        Compared("non-trivial agent goals reached (pooled)", lambda doc: agent_estimate(doc, "reach_nontrivial"),
                 "estimate", "reach_nontrivial"),
        Compared("agent goals satisfied at proposal", lambda doc: agent_estimate(doc, "trivial"), "estimate",
                 "trivial"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        nontrivial = json_at(doc, "goal_lead", "by_proposer", "agent", "reach_nontrivial")
        if not isinstance(nontrivial, dict):
            return None
        trivial = json_at(doc, "goal_lead", "by_proposer", "agent", "trivial")
        return (f"Of the agent's goals not already satisfied when proposed, {interval_words(nontrivial)} were "
                f"reached; {interval_words(trivial or {})} of its goals were satisfied at proposal.")

    def __init__(self) -> None:
        self.acc: dict[str, _Acc] = {}

    def add(self, v: EpisodeView) -> None:
        lead_of = {p.goal_index: p.lead for p in v.proposals}
        per: dict[str, list] = {}
        for o in v.outcomes:
            lead = lead_of.get(o.goal_index)
            if lead is None or lead != lead:  # no proposal (or no goal dims) logged: unknown
                continue
            per.setdefault(o.proposer, []).append((lead, bool(o.reached), o.steps_used))
        for name, goals in per.items():
            a = self.acc.setdefault(name, _Acc())
            lead = np.array([g[0] for g in goals])
            hit = np.array([g[1] for g in goals])
            used = np.array([g[2] for g in goals], dtype=np.float64)
            triv = lead < 1.0
            a.goals += len(goals)
            a.trivial.add(len(goals), int(triv.sum()))
            a.all.add(len(goals), int(hit.sum()))
            a.hard.add(int((~triv).sum()), int((hit & ~triv).sum()))
            if (~triv).any():
                a.rates.append(float(hit[~triv].mean()))
            a.lead.extend(lead.tolist())
            a.steps_t.extend(used[hit & triv].tolist())
            a.steps_h.extend(used[hit & ~triv].tolist())

    def result(self, ctx: Context) -> GoalLeadReport:
        c = ctx.confidence

        def d(x: array) -> Distribution:
            return describe(np.frombuffer(x, dtype=np.float64) if x else np.zeros(0))

        out = {name: GoalLeadByProposer(name, a.goals, a.trivial.share(c), a.all.share(c),
                                        a.hard.share(c), d(a.rates), d(a.lead), d(a.steps_t),
                                        d(a.steps_h))
               for name, a in sorted(self.acc.items())}
        return GoalLeadReport(out, DEFINITION)

    def sections(self, r: GoalLeadReport) -> list[Section]:
        sec = Section("Goal lead and trivial goals")
        rows = []
        for p in r.by_proposer.values():
            rows += [[f"{p.proposer}: satisfied at proposal", est_share(p.trivial)],
                     [f"{p.proposer}: reach rate, all goals", est_share(p.reach_all)],
                     [f"{p.proposer}: reach rate, non-trivial goals", est_share(p.reach_nontrivial)],
                     [f"{p.proposer}: lead (threshold units), median (quartiles)",
                      f"{num(p.lead.median, 2)} (quartiles {num(p.lead.q1, 2)} to {num(p.lead.q3, 2)})"],
                     [f"{p.proposer}: steps used by reached trivial goals, median (quartiles)",
                      _med(p.steps_trivial)],
                     [f"{p.proposer}: steps used by reached non-trivial goals, median (quartiles)",
                      _med(p.steps_nontrivial)]]
        sec.tables.append(Table(["", "value"], rows))
        sec.notes.append(f"definition: {r.definition}")
        return [sec]


def _med(d: Distribution) -> str:
    return f"{num(d.median, 1)} (quartiles {num(d.q1, 1)} to {num(d.q3, 1)}, n={d.n:,})"


def agent_estimate(doc: dict, key: str) -> Estimate:
    """An estimate of the agent's goals (``reach_nontrivial``, ``trivial``) from a report's JSON."""
    return from_json(json_at(doc, "goal_lead", "by_proposer", "agent", key))


__all__ = ["DEFINITION", "GoalLead", "GoalLeadByProposer", "GoalLeadReport"]
