"""Plan length under Appendix E's stopping rule, and how each plan ended.

Every logged plan counts, also one whose goals cannot be laid out against the episode's
states (the other plan figures leave those out). Memory: a counter per plan length,
stop reason and end reason.
"""

from __future__ import annotations

from collections import Counter

from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, json_at
from hacaudit.audit.engine.report import PlanLengthReport
from hacaudit.audit.engine.tables import DASH, Section, Table, fmt_pct, fmt_short, num, pct
from hacaudit.events import PlanEnd, PlanStop

_STABILISED = int(PlanStop.STABILISED)
#: the ends at which a plan stopped because it had as many goals as it was asked for
_AT_LIMIT = (int(PlanEnd.MAX_GOALS), int(PlanEnd.FIXED_K))

END_LABEL = {
    "fixed_point": "a fixed point (Appendix E)",
    "ends_episode": "a goal that ends the episode",
    "max_goals": "the goal limit",
    "fixed_k": "a fixed number of goals",
    "unknown": "unknown (a log older than schema 1.2)",
}


def end_name(v: int) -> str:
    """The report's name of a :class:`~hacaudit.events.PlanEnd` value."""
    try:
        return PlanEnd(v).name.lower()
    except ValueError:
        return "unknown"


def bar(count: int, top: int, width: int = 24) -> str:
    return "█" * (round(width * count / top) if top else 0)


class PlanLength:
    """Accumulator of :class:`~hacaudit.audit.engine.report.PlanLengthReport`."""

    name = "plan_length"
    gates = ()
    verdicts = ()
    compared = (
        Compared("plan length (mean goals)", lambda doc: json_at(doc, "plan_length", "mean"), "plain"),
        Compared("plans stabilised", lambda doc: _of_plans(doc, "stabilised"), "plain"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        pl = doc.get("plan_length")
        if not isinstance(pl, dict) or not isinstance(pl.get("plans"), int) or not pl["plans"]:
            return None  # no plans: plan reliability says so
        limited = _of_plans(doc, "max_goals")
        return (f"Plans hold {fmt_short(pl.get('mean'))} goals on average; "
                f"{fmt_pct(None if limited is None else 1.0 - limited)} of them stopped before the goal limit "
                "(at a fixed point, or a goal that ends the episode).")

    def __init__(self) -> None:
        self.lengths: Counter[int] = Counter()
        self.stops: Counter[int] = Counter()
        self.ends: Counter[int] = Counter()
        self.at_limit = 0

    def add(self, v: EpisodeView) -> None:
        for n, stop, end in v.plan_records:
            self.lengths[n] += 1
            self.stops[stop] += 1
            self.ends[end] += 1
            # a plan that ended at a goal in the terminal region is not stabilised either;
            # only a log without end reasons leaves the stop flag to say it
            self.at_limit += end in _AT_LIMIT or (end == int(PlanEnd.UNKNOWN) and stop != _STABILISED)

    def result(self, ctx: Context) -> PlanLengthReport:
        n_plans = sum(self.lengths.values())
        stabilised = int(self.stops.get(_STABILISED, 0))
        return PlanLengthReport(
            plans=n_plans, stabilised=stabilised, max_goals=self.at_limit,
            lengths={int(k): int(v) for k, v in sorted(self.lengths.items())},
            mean=(sum(k * v for k, v in self.lengths.items()) / n_plans) if n_plans else None,
            ends={end_name(k): int(v) for k, v in sorted(self.ends.items())},
        )

    def sections(self, pl: PlanLengthReport) -> list[Section]:
        sec = Section("Plan length (Appendix E)")
        stabilised = f"{pl.stabilised:,}" + (f" ({pct(pl.stabilised / pl.plans)})" if pl.plans else "")
        sec.tables.append(Table(["", ""], [
            ["plans", f"{pl.plans:,}"],
            ["stopped: stabilised", stabilised],
            ["stopped: max goals", f"{pl.max_goals:,}"],
            ["mean goals per plan", num(pl.mean, 2)],
        ]))
        if pl.ends:
            sec.tables.append(Table(["how plans ended", "plans", "share"], [
                [END_LABEL.get(k, k), f"{v:,}", pct(v / pl.plans) if pl.plans else DASH]
                for k, v in pl.ends.items()]))
        if pl.lengths:
            top = max(pl.lengths.values())
            sec.tables.append(Table(["goals", "plans", ""], [
                [str(k), f"{v:,}", bar(v, top)] for k, v in pl.lengths.items()]))
        return [sec]


def _of_plans(doc: dict, key: str) -> float | None:
    """``plan_length[key]`` over its plans, from a report's JSON (None without plans)."""
    plans, n = json_at(doc, "plan_length", "plans"), json_at(doc, "plan_length", key)
    return n / plans if isinstance(n, int) and isinstance(plans, int) and plans else None
