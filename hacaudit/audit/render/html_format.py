"""Text helpers of the HTML report: escaping, numbers and shares as text, section titles,
and the shapes of the report document's values (intervals, sample summaries)."""

from __future__ import annotations

import html
import math
from typing import Any

from hacaudit.audit.engine.tables import fmt_num, fmt_pct, interval_words

__all__ = ["ABOUT", "esc", "fmt_num", "fmt_pct", "interval_text", "is_interval", "is_num", "is_summary", "point_of",
           "section_title", "slug", "human"]

_TITLES = {
    "meta": "About the log", "reach": "Goal-reach rate", "reward": "Desired-reward satisfaction",
    "reliability": "Plan reliability", "stability": "Plan stability", "plan_length": "Plan length",
    "sensitivity": "Sensitivity", "hindsight": "Hindsight and teacher corrections",
    "teacher": "Teacher", "episodes": "Returns and episode lengths", "evals": "Evaluations",
}

#: What a section of the page is, where the report gives no definition of its own.
ABOUT = {
    "reach": "The share of each episode's goals that were reached (Appendix C): each goal "
             "is a state to reach within the thresholds, and a minimum reward, within H steps.",
    "reward": "The share of goals whose collected reward met the goal's desired minimum, and "
              "the margin (collected minus desired).",
    "plan_length": "How many goals a plan holds under Appendix E's stabilisation heuristic "
                   "(the plan stops when its goals stop moving, or at the maximum).",
    "sensitivity": "How far goals and plans move when the state is perturbed by noise of a "
                   "given scale (in thresholds), from the probes of hacaudit probe (Appendix D.2).",
    "hindsight": "How often a missed goal was replaced by the state actually reached "
                 "(hindsight action), and how far off it was.",
    "teacher": "The teacher's share of the env steps, over the whole log and per tenth.",
    "episodes": "Returns and lengths of the episodes, and their trend over the log.",
    "evals": "The evaluations the log records.",
    "meta": "Which log this report was computed from.",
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
    """A share or mean with its confidence interval (``hacaudit.audit.engine.intervals``)."""
    return isinstance(v, dict) and {"value", "low", "high", "n", "kind"} <= set(v)


def point_of(v: Any) -> Any:
    """The number a figure plots: an interval's value, a count/total/share's share, else v."""
    if is_interval(v):
        return v["value"] if v.get("enough", True) else None
    if isinstance(v, dict) and set(v) == {"count", "total", "share"}:
        return v["share"]
    return v


def interval_text(v: dict[str, Any]) -> str:
    """:func:`~hacaudit.audit.engine.tables.interval_words`, escaped for the page."""
    return esc(interval_words(v))


def is_summary(v: Any) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("n", "min", "q1", "median", "q3", "max"))


#: JSON key words as a reader says them.
_WORDS = {"ci": "95% interval", "n eff": "effective n", "se": "standard error", "q1": "first quartile",
          "q3": "third quartile", "first tenth mean": "mean of the first tenth",
          "last tenth mean": "mean of the last tenth", "std": "standard deviation"}


def human(name: str) -> str:
    """A dotted JSON path as a label: ``by_proposer_ci.agent`` -> ``by proposer, 95% interval: agent``.

    >>> human("trend.first_tenth_mean"), human("by_proposer_ci.agent")
    ('trend: mean of the first tenth', 'by proposer, 95% interval: agent')
    """
    parts = []
    for part in name.split("."):
        words = part.replace("_", " ")
        if words.endswith(" ci"):
            words = words[:-3] + ", 95% interval"
        parts.append(_WORDS.get(words, words))
    return ": ".join(parts)
