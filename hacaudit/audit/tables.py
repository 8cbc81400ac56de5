"""The building blocks every figure renders into: titled tables of strings.

:mod:`hacaudit.audit.render` turns a list of :class:`Section` into terminal text or
Markdown, so each figure module (:mod:`hacaudit.audit.figures`) only says *what* it
shows, never how a terminal or a CI summary draws it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hacaudit.audit.intervals import Estimate, wilson
from hacaudit.audit.report import Share

DASH = "—"
NOT_ENOUGH = "not enough data"


@dataclass
class Table:
    headers: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass
class Section:
    title: str
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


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


def share_ci(s: Share, confidence: float = 0.95) -> str:
    """A count of independent items with its Wilson interval: ``"25.0% [4.6, 69.9] (1/4)"``."""
    if not s.total:
        return share(s)
    low, high = wilson(s.count / s.total, s.total, confidence)
    return f"{pct(s.share)} [{100 * low:.1f}, {100 * high:.1f}] ({s.count:,}/{s.total:,})"


def est_share(e: Estimate) -> str:
    """``"88.3% [86.1, 90.2] (n=2,953, 44 episodes)"``, or "not enough data (n=...)"."""
    if not e.enough:
        return f"{NOT_ENOUGH} (n={e.n:,}, {e.episodes:,} episodes)"
    return (f"{pct(e.value)} [{100 * e.low:.1f}, {100 * e.high:.1f}] "
            f"(n={e.n:,}, {e.episodes:,} episodes)")


def est_mean(e: Estimate, digits: int = 2) -> str:
    """A mean with its interval and n, or "not enough data (n=...)"."""
    if not e.enough:
        return f"{NOT_ENOUGH} (n={e.n:,}, {e.episodes:,} episodes)"
    return (f"{e.value:.{digits}f} [{e.low:.{digits}f}, {e.high:.{digits}f}] "
            f"(n={e.n:,}, {e.episodes:,} episodes)")


__all__ = ["DASH", "NOT_ENOUGH", "Section", "Table", "est_mean", "est_share", "num", "pct", "share", "share_ci"]
