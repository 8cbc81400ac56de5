"""PNG figures of a report. Needs matplotlib (``pip install 'hacaudit[plots]'``).

matplotlib is imported only inside :func:`write_plots` (with the non-interactive
Agg backend), so the rest of the audit works without it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hacaudit.audit.report import Report


def matplotlib_available() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def write_plots(report: Report, folder: str | os.PathLike[str]) -> list[Path]:
    """Write the report's figures as PNG files into ``folder``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig, name: str) -> None:
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)

    h = report.reach.histogram
    d = report.reach.per_episode
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar(np.array(h.edges[:-1]) * 100, h.counts, width=10, align="edge", edgecolor="black")
    ax.set_xlabel("goals reached in the episode (%)")
    ax.set_ylabel("episodes")
    ax.set_title(f"Goal-reach rate: median {_p(d.median)}, mean {_p(d.mean)} ({d.n} episodes)")
    save(fig, "reach_rate_histogram.png")

    rel = report.reliability.per_k
    if rel:
        fig, ax = plt.subplots(figsize=(6, 4))
        ks = [r.k for r in rel]
        ax.bar(ks, [r.realised.value if r.realised.enough else 0.0 for r in rel])
        ax.set_xlabel("plan goal k (no bar: not enough data)")
        ax.set_ylabel("share realised")
        ax.set_ylim(0, 1)
        ax.set_title(f"Plan reliability ({report.reliability.plans} plans)")
        save(fig, "plan_reliability.png")

    lengths = report.plan_length.lengths
    if lengths:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.bar(list(lengths), list(lengths.values()))
        ax.set_xlabel("goals in the plan")
        ax.set_ylabel("plans")
        ax.set_title("Plan length (Appendix E stabilisation)")
        save(fig, "plan_length.png")

    s = report.series
    if s.returns.size:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(s.end_steps, s.returns, ".", ms=3)
        ax.set_xlabel("env step (episode end)")
        ax.set_ylabel("episode return")
        ax.set_title("Returns")
        save(fig, "returns.png")

    dec = report.teacher.deciles
    if dec and report.teacher.teacher.count:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.bar([x.index + 1 for x in dec], [x.teacher.share or 0.0 for x in dec])
        ax.set_xlabel("tenth of the log")
        ax.set_ylabel("teacher share of env steps")
        ax.set_ylim(0, 1)
        save(fig, "teacher_share.png")
    return written


def _p(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.0f}%"


__all__ = ["matplotlib_available", "write_plots"]
