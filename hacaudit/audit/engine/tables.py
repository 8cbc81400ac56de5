"""The building blocks every figure renders into: titled tables of strings.

:mod:`hacaudit.audit.render.text` turns a list of :class:`Section` into terminal text or
Markdown, so each figure module (:mod:`hacaudit.audit.engine.figures`) only says *what* it
shows, never how a terminal or a CI summary draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hacaudit.audit.engine.intervals import Estimate, wilson
from hacaudit.audit.engine.report import Share

DASH = "—"
NOT_ENOUGH = "not enough data"


@dataclass
class Table:
    headers: list[str]
    rows: list[list[str]]
    caption: str = ""
    plain: bool = False  #: on a terminal: fixed columns without headers, one line per row


@dataclass
class Section:
    title: str
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: the figure's one-line summary (its ``sentence``), printed under the title
    lead: str = ""


# ------------------------------------------------------------------ numbers in words
# The figures' one-line summaries are plain text read from the report's JSON (the same in
# the terminal, in Markdown and, escaped there, in the HTML page).


def fmt_num(v: Any) -> str:
    """A number as a sentence writes it: ``1,234``, ``0.25``, ``1.2e+05``; ``—`` for none."""
    if v is None:
        return DASH
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        if math.isnan(v):
            return DASH
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:,.3f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:,.1f}"
    return str(v)


def fmt_short(v: Any) -> str:
    """A number as a one-line sentence writes it: :func:`fmt_num`, with a float's decimals cut
    to what a reader takes in (three significant digits, one decimal at least from 100 up).

    >>> [fmt_short(x) for x in (293.521, 62.884, 6.584, 2.265, 0.1771, -1.045, 12345.6, 34.0, 45)]
    ['293.5', '62.9', '6.58', '2.27', '0.177', '-1.04', '12,345.6', '34', '45']
    """
    if not isinstance(v, float) or not math.isfinite(v) or v.is_integer() or abs(v) < 1 or abs(v) >= 1e5:
        return fmt_num(v)
    decimals = 1 if abs(v) >= 10 else 2
    return f"{v:,.{decimals}f}"


def fmt_pct(v: Any) -> str:
    return DASH if not isinstance(v, (int, float)) or isinstance(v, bool) else f"{100 * v:.1f}%"


def interval_words(v: dict[str, Any]) -> str:
    """An estimate's JSON form in words: ``96.5% [96.0, 96.9] (95% interval; n = 6,790, 100
    episodes)``, or ``not enough data (n = 3)``."""
    fmt = fmt_pct if v.get("kind") == "share" else fmt_num
    episodes = v.get("episodes")
    n = f"n = {fmt_num(v.get('n'))}" + (f", {fmt_num(episodes)} episodes" if isinstance(episodes, int) else "")
    value = v.get("value")
    if not v.get("enough", True) or not isinstance(value, (int, float)) or value != value:
        return f"not enough data ({n})"
    conf = f"{v['confidence']:.0%} " if isinstance(v.get("confidence"), (int, float)) else ""
    low, high = (interval_end(v.get("low")), interval_end(v.get("high"))) if fmt is fmt_pct else (
        fmt(v.get("low")), fmt(v.get("high")))
    return f"{fmt(value)} [{low}, {high}] ({conf}interval; {n})"


def dim_name(env_id: str, dim: int) -> str:
    """A state dim as reports write it: its name where the env's spec gives one (a built-in
    env's ``dim_names``), with its index, else ``s[i]``.

    >>> dim_name("MountainCarContinuous-v0", 1), dim_name("Unknown-v0", 3)
    ('vx (s[1])', 's[3]')
    """
    from hacaudit.envs.registry import builtin

    env = builtin(env_id)
    names = env.dim_names if env is not None else ()
    return f"{names[dim]} (s[{dim}])" if 0 <= dim < len(names) else f"s[{dim}]"


def dim_label(dim: int, env_id: str = "", goal_space: dict | None = None) -> str:
    """A state dim as reports write it, named by the log itself first: the name the log's goal
    space gives it (``meta.goal_space``, recorded by the env or the recording API's
    ``goal_space(names=...)``; its placeholder ``obs{i}`` names nothing), else the built-in
    env spec's (:func:`dim_name`), else ``s[i]``.

    >>> dim_label(1, "Custom-v0", {"source": "log", "goal_dims": [0, 1], "goal_dim_names": ["pos", "speed"]})
    'speed (s[1])'
    >>> dim_label(1, "MountainCarContinuous-v0", {"source": "log", "goal_dims": [0, 1],
    ...                                           "goal_dim_names": ["obs0", "obs1"]})
    'vx (s[1])'
    """
    gs = goal_space or {}
    dims, names = list(gs.get("goal_dims") or ()), list(gs.get("goal_dim_names") or ())
    if gs.get("source") == "log" and len(dims) == len(names) and dim in dims:
        name = str(names[dims.index(dim)]).strip()
        if name and name != f"obs{dim}":
            return f"{name} (s[{dim}])"
    return dim_name(env_id, dim)


def named_dims(text: str, env_id: str = "", goal_space: dict | None = None) -> str:
    """``text`` with every bare ``s[i]`` written as :func:`dim_label` writes it."""
    import re

    return re.sub(r"(?<![\w(])s\[(\d+)\]", lambda m: dim_label(int(m.group(1)), env_id, goal_space), text)


def pct(x: float | None, digits: int = 1) -> str:
    return DASH if x is None else f"{100 * x:.{digits}f}%"


def num(x: float | None, digits: int = 3) -> str:
    if x is None:
        return DASH
    if isinstance(x, int):
        return f"{x:,}"
    return f"{x:.{digits}f}"


def share(s: Share) -> str:
    """``"93.0% (88/94)"``: a plain count of a total."""
    return f"{pct(s.share)} ({s.count:,}/{s.total:,})"


def interval_end(x: float | None) -> str:
    """An end of a share's interval in percent, with the digits that keep it off the point
    it is not: 0.016% is written ``0.02``, not ``0.0``, so that an interval of a share of
    0 of n never reads as having no width.

    >>> interval_end(0.00016), interval_end(0.999987), interval_end(0.5), interval_end(1e-19)
    ('0.02', '99.999', '50.0', '0.0')
    """
    if x is None:
        return DASH
    v = 100 * x
    if abs(v) < 1e-9 or abs(100 - v) < 1e-9:  # an end at 0 or 100% up to rounding
        v = round(v)
    for digits in range(1, 8):
        text = f"{v:.{digits}f}"
        if (float(text) != 0.0 or v == 0.0) and (float(text) != 100.0 or v == 100.0):
            return text
    return f"{v:.8f}"


def share_ci(s: Share, confidence: float = 0.95) -> str:
    """A count of independent items with its Wilson interval: ``"25.0% [4.6, 69.9] (1/4)"``."""
    if not s.total:
        return share(s)
    low, high = wilson(s.count / s.total, s.total, confidence)
    return f"{pct(s.share)} [{interval_end(low)}, {interval_end(high)}] ({s.count:,}/{s.total:,})"


def est_share(e: Estimate) -> str:
    """``"88.3% [86.1, 90.2] (n=2,953, 44 episodes)"``, or "not enough data (n=...)"."""
    if not e.enough:
        return f"{NOT_ENOUGH} (n={e.n:,}, {e.episodes:,} episodes)"
    return (f"{pct(e.value)} [{interval_end(e.low)}, {interval_end(e.high)}] "
            f"(n={e.n:,}, {e.episodes:,} episodes)")


def est_mean(e: Estimate, digits: int = 2) -> str:
    """A mean with its interval and n, or "not enough data (n=...)"."""
    if not e.enough:
        return f"{NOT_ENOUGH} (n={e.n:,}, {e.episodes:,} episodes)"
    return (f"{e.value:.{digits}f} [{e.low:.{digits}f}, {e.high:.{digits}f}] "
            f"(n={e.n:,}, {e.episodes:,} episodes)")


__all__ = ["DASH", "NOT_ENOUGH", "Section", "Table", "dim_label", "dim_name", "est_mean", "est_share", "fmt_num", "fmt_pct", "fmt_short",
           "interval_end", "interval_words", "named_dims", "num", "pct", "share", "share_ci"]
