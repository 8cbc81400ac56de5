"""Reward tightness: how much of a goal's minimum-reward demand actually binds.

**Definition.** Over goals that set a minimum reward (a NaN minimum sets none) and
whose state half was reached: the *binding* share is the share whose reward fell
short (the reward half alone decided that the goal was missed). The *margin* is the
reward collected minus the minimum, and the *relative margin* is the margin in units
of the reward a typical step brings: ``margin / (steps used x mean |reward per env
step| over the log)``. A relative margin far above 1 says the reward half of the
goals asks for almost nothing.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass

import numpy as np

from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, json_at
from hacaudit.audit.engine.intervals import ClusterSums, Estimate, from_json
from hacaudit.audit.engine.stats import Distribution, describe
from hacaudit.audit.engine.tables import Section, Table, est_share, interval_words, num

DEFINITION = (
    "goals with a minimum reward whose state was reached: binding = reward fell short; "
    "margin = collected - minimum; relative margin = margin / (steps used x mean |reward| per step)"
)


@dataclass(frozen=True)
class RewardTightnessReport:
    goals: int  #: goals with a reward condition whose state was reached
    binding: Estimate  #: of those, the share whose reward fell short
    margin: Distribution  #: env reward units
    relative_margin: Distribution  #: in units of a typical step's reward (see the definition)
    reward_per_step: float | None  #: mean |reward| per env step over the log
    definition: str


class RewardTightness:
    """Accumulator of :class:`RewardTightnessReport` (16 bytes per goal)."""

    name = "reward_tightness"
    gates = ()
    verdicts = ()
    compared = (Compared("reward minimum binding (state reached, reward short)",
                         lambda doc: from_json(json_at(doc, "reward_tightness", "binding")), "estimate"),)

    @staticmethod
    def sentence(doc: dict) -> str | None:
        binding = json_at(doc, "reward_tightness", "binding")
        if not isinstance(binding, dict) or not binding.get("n"):
            return None
        return (f"Reward demands: of the goals whose state was reached, {interval_words(binding)} fell short "
                "of their minimum reward.")

    def __init__(self) -> None:
        self.binding = ClusterSums()
        self.margins = array("d")
        self.used = array("d")

    def add(self, v: EpisodeView) -> None:
        n = short = 0
        for o in v.outcomes:
            margin, rdims = o.margin, o.reached_dims
            if margin != margin or not len(rdims) or not all(rdims):
                continue
            n += 1
            short += not o.reward_met
            self.margins.append(margin)
            self.used.append(max(int(o.steps_used), 1))
        self.binding.add(n, short)

    def result(self, ctx: Context) -> RewardTightnessReport:
        m = np.frombuffer(self.margins, dtype=np.float64) if self.margins else np.zeros(0)
        u = np.frombuffer(self.used, dtype=np.float64) if self.used else np.zeros(0)
        scale = ctx.reward_scale
        rel = describe(m / (u * scale)) if scale else describe(np.zeros(0))
        return RewardTightnessReport(int(m.size), self.binding.share(ctx.confidence), describe(m),
                                     rel, scale, DEFINITION)

    def sections(self, r: RewardTightnessReport) -> list[Section]:
        sec = Section("Reward tightness")
        m, q = r.margin, r.relative_margin
        sec.tables.append(Table(["", "value"], [
            ["reward fell short (of goals whose state was reached)", est_share(r.binding)],
            ["margin, median (quartiles)", f"{num(m.median)} (quartiles {num(m.q1)} to {num(m.q3)})"],
            ["margin, mean", num(m.mean)],
            ["relative margin (typical steps' reward), median (quartiles)",
             f"{num(q.median, 2)} (quartiles {num(q.q1, 2)} to {num(q.q3, 2)})"],
            ["mean |reward| per env step", num(r.reward_per_step, 4)],
        ], caption=f"{r.goals:,} goals with a reward condition whose state was reached"))
        sec.notes.append(f"definition: {r.definition}")
        return [sec]


__all__ = ["DEFINITION", "RewardTightness", "RewardTightnessReport"]
