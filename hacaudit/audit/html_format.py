"""Text helpers of the HTML report: escaping, numbers and shares as text, section titles,
and the shapes of the report document's values (intervals, sample summaries)."""

from __future__ import annotations

import html
import math
from typing import Any

_TITLES = {
    "meta": "About the log", "reach": "Goal-reach rate", "reward": "Desired-reward satisfaction",
    "reliability": "Plan reliability", "stability": "Plan stability", "plan_length": "Plan length",
    "sensitivity": "Sensitivity", "hindsight": "Hindsight and teacher corrections",
    "teacher": "Teacher", "episodes": "Returns and episode lengths", "evals": "Evaluations",
}

def esc(v: Any) -> str:
    return html.escape(str(v), quote=True)


def fmt_num(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:,.3f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:,.1f}"
    return str(v)


def fmt_pct(v: Any) -> str:
    return "—" if not isinstance(v, (int, float)) or isinstance(v, bool) else f"{100 * v:.1f}%"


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
    fmt = fmt_pct if v.get("kind") == "share" else fmt_num
    n = f"n = {fmt_num(v['n'])}" + (f", {fmt_num(v['episodes'])} episodes" if is_num(v.get("episodes")) else "")
    if not v.get("enough", True) or not is_num(v.get("value")):
        return esc(f"not enough data ({n})")
    conf = f"{v['confidence']:.0%} " if is_num(v.get("confidence")) else ""
    return esc(f"{fmt(v['value'])} [{fmt(v['low'])}, {fmt(v['high'])}] ({conf}interval; {n})")


def is_summary(v: Any) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("n", "min", "q1", "median", "q3", "max"))
