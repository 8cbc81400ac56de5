"""The plan-reliability estimator of ``hacaudit.report/1``, kept for comparison only.

Not registered in :data:`hacaudit.audit.engine.figures.FIGURES`: it flatters. A goal that
was reached counted whatever its deadline, and one that was not was left out
("censored") when its deadline passed the episode's end; goals counted out of order.
``benchmarks/audit_before_after.py`` and ``tests/test_audit_truth.py`` (which shows its
bias) add it to an :class:`~hacaudit.audit.engine.aggregate.Auditor` by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hacaudit.audit.engine import metrics
from hacaudit.audit.engine.figures.base import Context, EpisodeView


@dataclass(frozen=True)
class OldReliabilityAtK:
    k: int
    realised: int
    evaluated: int  #: realised or failed; censored goals left out
    share: float | None


class OldReliability:
    """Accumulator of the report/1 figure: realised / (realised + failed), per k."""

    name = "old_reliability"

    def __init__(self) -> None:
        self.real = np.zeros(0, dtype=np.int64)
        self.eval = np.zeros(0, dtype=np.int64)

    def add(self, v: EpisodeView) -> None:
        if not v.has_plans:
            return
        real, ev = metrics.plan_goals_realised(v.states, v.plan_times, v.goal_states,
                                               v.plan_lengths, v.H, v.thresholds)
        n = real.shape[1]
        if n > self.real.size:
            self.real = np.concatenate([self.real, np.zeros(n - self.real.size, dtype=np.int64)])
            self.eval = np.concatenate([self.eval, np.zeros(n - self.eval.size, dtype=np.int64)])
        self.real[:n] += real.sum(axis=0)
        self.eval[:n] += ev.sum(axis=0)

    def result(self, ctx: Context | None) -> tuple[OldReliabilityAtK, ...]:
        return tuple(OldReliabilityAtK(k + 1, int(r), int(e), r / e if e else None)
                     for k, (r, e) in enumerate(zip(self.real, self.eval)))

    def sections(self, result) -> list:
        return []


__all__ = ["OldReliability", "OldReliabilityAtK"]
