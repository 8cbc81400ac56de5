"""Text helpers of the HTML report: escaping, numbers and shares as text, section titles,
and the shapes of the report document's values (intervals, sample summaries)."""

from __future__ import annotations

import html
import math
from typing import Any

from hacaudit.audit.tables import fmt_num, fmt_pct, interval_words

__all__ = ["esc", "fmt_num", "fmt_pct", "interval_text", "is_interval", "is_num", "is_summary", "point_of",
           "section_title", "slug"]

_TITLES = {
    "meta": "About the log", "reach": "Goal-reach rate", "reward": "Desired-reward satisfaction",
    "reliability": "Plan reliability", "stability": "Plan stability", "plan_length": "Plan length",
    "sensitivity": "Sensitivity", "hindsight": "Hindsight and teacher corrections",
    "teacher": "Teacher", "episodes": "Returns and episode lengths", "evals": "Evaluations",
}

def esc(v: Any) -> str:
    return html.escape(str(v), quote=True)


def section_title(key: str) -> str:
    return _TITLES.get(key, key.replace("_", " ").capitalize())


def slug(*parts: str) -> str:
    return "-".join("".join(c if c.isalnum() else "-" for c in str(p).lower()) for p in parts)


def is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and not (
        isinstance(v, float) and math.isnan(v))



def is_interval(v: Any) -> bool:
    """A share or mean with its confidence interval (``hacaudit.audit.intervals``)."""
    return isinstance(v, dict) and {"value", "low", "high", "n", "kind"} <= set(v)


def point_of(v: Any) -> Any:
    """The number a figure plots: an interval's value, a count/total/share's share, else v."""
    if is_interval(v):
        return v["value"] if v.get("enough", True) else None
    if isinstance(v, dict) and set(v) == {"count", "total", "share"}:
        return v["share"]
    return v


def interval_text(v: dict[str, Any]) -> str:
    """:func:`~hacaudit.audit.tables.interval_words`, escaped for the page."""
    return esc(interval_words(v))


def is_summary(v: Any) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("n", "min", "q1", "median", "q3", "max"))
