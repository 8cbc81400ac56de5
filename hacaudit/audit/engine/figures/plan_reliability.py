"""Plan reliability (Appendix D.1), in order and in time, with outcome-independent inclusion.

**Definition.** Goal ``k`` of a plan made at step ``t`` is *realised* when it comes
true after goal ``k - 1`` did (goal 0 being the plan's own state) and no later than
``t + (k + 1) * H``: the state is within its thresholds and the reward collected since
the previous goal came true is at least its minimum
(:func:`~hacaudit.audit.engine.metrics.plan_goals_in_order`). The *state-only* figure drops
the reward condition. A goal is *evaluated* when its window ``(t, t + (k + 1) * H]``
fits in the episode or the episode ended by termination
(:func:`~hacaudit.audit.engine.metrics.plan_goals_evaluated`); whether it came true plays
no part in whether it counts. Reliability at ``k`` = realised / evaluated, with the
episode as the sampling unit for its interval (:mod:`hacaudit.audit.engine.intervals`).

Where plans break: over the plans whose every goal is evaluated, the first goal that
was not realised (or "held" when all were).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from hacaudit.audit.engine.figures.base import Bar, Compared, Context, EpisodeView, Gated, json_at
from hacaudit.audit.engine.intervals import ClusterSums, Estimate, from_json
from hacaudit.audit.engine.tables import Section, Table, est_share, interval_words, pct

DEFINITION = (
    "goal k of a plan made at step t is realised when, after goal k-1 came true (goal 0: the "
    "plan's own state) and by step t + (k+1)*H, a state is within its thresholds and the reward "
    "collected since goal k-1 came true is at least its minimum (state-only: no reward condition); "
    "a goal is evaluated when (t, t + (k+1)*H] fits in the episode or the episode terminated, "
    "whatever its outcome; share = realised / evaluated, interval with the episode as the unit"
)


@dataclass(frozen=True)
class ReliabilityAtK:
    """Goal ``k`` of the plans: realised / evaluated, with and without the reward condition."""

    k: int
    realised: Estimate  #: state within thresholds and reward met, in order and in time
    state_only: Estimate  #: state within thresholds, in order and in time
    not_evaluated: int  #: goals whose window ran past a time-limit end (not terminated)


@dataclass(frozen=True)
class ReliabilityReport:
    """Plan reliability; see the module docstring for the definition."""

    plans: int  #: plans analysed (made before the episode's last step)
    plans_skipped: int  #: plans whose steps could not be lined up
    per_k: tuple[ReliabilityAtK, ...]
    fully_evaluated: int  #: plans whose every goal is evaluated
    first_break: dict[int, int]  #: k -> fully evaluated plans whose first unrealised goal is k
    held: int  #: fully evaluated plans whose every goal was realised
    definition: str


class PlanReliability:
    """Accumulator of :class:`ReliabilityReport` (one :class:`ClusterSums` per k and kind)."""

    name = "reliability"
    gates = (Gated("reliability", lambda doc, arg: goal_k(doc, arg, "realised"), True, True,
                   "plan reliability at goal k (reward met), reliability@K"),
             Gated("reliability_state", lambda doc, arg: goal_k(doc, arg, "state_only"), True, True,
                   "plan reliability at goal k, state only, reliability_state@K"))
    compared = tuple(
        Compared(f"plan goal {k} realised (in order, in time)", lambda doc, k=k: goal_k(doc, str(k), "realised"),
                 "estimate", f"reliability@{k}") for k in (1, 2, 3)
    ) + (Compared("plan goal 1 realised, state only", lambda doc: goal_k(doc, "1", "state_only"), "estimate",
                  "reliability_state@1"),)
    verdicts = (Bar("reliability@1", ">=", 0.7, "plan goal 1 true"),
                Bar("reliability@2", ">=", 0.5, "plan goal 2 true", "min_reliability_k2"),
                Bar("reliability@3", ">=", 0.3, "plan goal 3 true", "min_reliability_k3"))

    @staticmethod
    def sentence(doc: dict) -> str | None:
        return reliability_sentence(doc)

    def __init__(self) -> None:
        self.full: list[ClusterSums] = []
        self.state: list[ClusterSums] = []
        self.not_eval: list[int] = []
        self.plans = 0
        self.skipped = 0
        self.fully = 0
        self.breaks: Counter[int] = Counter()

    def add(self, v: EpisodeView) -> None:
        self.skipped += v.plans_skipped
        if not v.has_plans:
            if v.states is None or v.H is None:
                self.skipped += int(v.plan_times.size)
            return
        ev = v.evaluated
        live = v.plan_times < v.T
        self.plans += int(live.sum())
        n = ev.shape[1]
        while len(self.full) < n:
            self.full.append(ClusterSums())
            self.state.append(ClusterSums())
            self.not_eval.append(0)
        in_plan = np.arange(1, n + 1)[None, :] <= v.plan_lengths[:, None]
        real = v.tau(True) >= 0
        real_s = v.tau(False) >= 0
        for k in range(n):
            e = ev[:, k]
            self.full[k].add(int(e.sum()), int((real[:, k] & e).sum()))
            self.state[k].add(int(e.sum()), int((real_s[:, k] & e).sum()))
            self.not_eval[k] += int((in_plan[:, k] & live & ~e).sum())
        whole = live & (ev == in_plan).all(axis=1)
        self.fully += int(whole.sum())
        unreal = in_plan & ~real
        first = np.where(unreal.any(axis=1), unreal.argmax(axis=1) + 1, 0)
        self.breaks.update(first[whole].tolist())

    def result(self, ctx: Context) -> ReliabilityReport:
        c = ctx.confidence
        per_k = tuple(ReliabilityAtK(k + 1, self.full[k].share(c), self.state[k].share(c),
                                     self.not_eval[k]) for k in range(len(self.full)))
        return ReliabilityReport(
            plans=self.plans, plans_skipped=self.skipped, per_k=per_k,
            fully_evaluated=self.fully,
            first_break={int(k): int(n) for k, n in sorted(self.breaks.items()) if k > 0},
            held=int(self.breaks.get(0, 0)), definition=DEFINITION)

    def plot(self, report, plt) -> list:
        """Reliability per k with its interval; a k without enough data has no bar."""
        rel = report.reliability
        if not rel.per_k:
            return []
        fig, ax = plt.subplots(figsize=(6, 4))
        for offset, kind, label in ((-0.2, "realised", "reward met"), (0.2, "state_only", "state only")):
            ks = [x.k + offset for x in rel.per_k if getattr(x, kind).enough]
            es = [getattr(x, kind) for x in rel.per_k if getattr(x, kind).enough]
            ax.bar(ks, [e.value for e in es], width=0.4, label=label,
                   yerr=[[max(0.0, e.value - e.low) for e in es], [max(0.0, e.high - e.value) for e in es]],
                   capsize=2)  # (a share of 100% has its upper end a rounding error below it)
        ax.set_xlabel("plan goal k (in order, in time)")
        ax.set_ylabel("share realised (95% interval)")
        ax.set_ylim(0, 1)
        ax.legend()
        ax.set_title(f"Plan reliability ({rel.plans:,} plans)")
        return [("plan_reliability.png", fig)]

    def sections(self, r: ReliabilityReport) -> list[Section]:
        sec = Section("Plan reliability (Appendix D.1), in order and in time")
        sec.tables.append(Table(
            ["goal k", "realised (reward met)", "state only", "not evaluated"],
            [[str(x.k), est_share(x.realised), est_share(x.state_only), f"{x.not_evaluated:,}"]
             for x in r.per_k],
            caption=f"{r.plans:,} plans; share [{_level(r)} interval] (n = goals evaluated)"))
        if r.fully_evaluated:
            f = r.fully_evaluated
            rows = [[f"breaks at goal {k}", f"{n:,}", pct(n / f)] for k, n in r.first_break.items()]
            rows.append(["held (every goal realised)", f"{r.held:,}", pct(r.held / f)])
            sec.tables.append(Table(["where plans break", "plans", "share"], rows,
                                    caption=f"{f:,} plans whose every goal is evaluated"))
        if r.plans_skipped:
            sec.notes.append(f"{r.plans_skipped:,} plans skipped (their steps could not be lined up)")
        sec.notes.append(f"definition: {r.definition}")
        return [sec]


def _level(r: ReliabilityReport) -> str:
    c = r.per_k[0].realised.confidence if r.per_k else 0.95
    return f"{100 * c:g}%"


#: A plan goal "holds" in the one-line summary when its interval's lower end is at least this.
RELIABLE_SHARE = 0.8


def goal_k(doc: dict, arg: str | None, key: str) -> Estimate:
    """Goal ``arg`` of the plans (``realised`` or ``state_only``) from a report's JSON."""
    from hacaudit.audit.engine.policy import PolicyError

    if arg is None or not arg.isdigit() or int(arg) < 1:
        raise PolicyError(f"needs a goal number k >= 1 after '@', got {arg!r}")
    per_k = json_at(doc, "reliability", "per_k") or []
    k = int(arg)
    return from_json(json_at(per_k[k - 1], key)) if k <= len(per_k) else from_json(None)


def reliability_sentence(doc: dict) -> str | None:
    """How many of a plan's goals come true, in words: the goals whose interval's lower end is
    at least :data:`RELIABLE_SHARE`, then the first that is not (few plans cannot make a plan
    look reliable: "not enough data" ends the run)."""
    rel = doc.get("reliability")
    if not isinstance(rel, dict):
        return None
    rows = [(r.get("k"), r.get("realised")) for r in rel.get("per_k") or [] if isinstance(r, dict)]
    if not rows:
        return "Plan reliability cannot be judged: the log has no plans."
    held = 0
    for k, iv in rows:
        if isinstance(iv, dict) and iv.get("enough", True) and isinstance(iv.get("low"), (int, float)) \
                and iv["low"] >= RELIABLE_SHARE:
            held = k
        else:
            break
    after = next((iv for k, iv in rows if k == held + 1), None)
    first = rows[0][1] if isinstance(rows[0][1], dict) else {}
    if not held:
        return f"Plans: goal 1 was realised in order and in time in {interval_words(first)} of plans."
    upto = "goal 1 of a plan was" if held == 1 else f"goals 1 to {held} of a plan were each"
    nxt = f"; goal {held + 1}: {interval_words(after)}" if isinstance(after, dict) else ""
    return (f"Plans: {upto} realised, in order and in time, at least {RELIABLE_SHARE:.0%} of the time with "
            f"95% confidence. Goal 1: {interval_words(first)}{nxt}.")


__all__ = ["DEFINITION", "PlanReliability", "ReliabilityAtK", "ReliabilityReport"]
