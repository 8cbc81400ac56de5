"""PNG figures of a report. Needs matplotlib (``pip install 'hacaudit[plots]'``).

matplotlib is imported only inside :func:`write_plots` (with the non-interactive
Agg backend), so the rest of the audit works without it. Each figure module that has a
plot draws it (``plot(report, plt)`` returns ``(file name, figure)`` pairs); the plan
length histogram is drawn here.
"""

from __future__ import annotations

import os
from pathlib import Path

from hacaudit.audit.engine.figures import ALL_FIGURES
from hacaudit.audit.engine.report import Report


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

    for cls in ALL_FIGURES:  # each figure module draws its own, when it has a plot
        if hasattr(cls, "plot"):
            for name, fig in cls().plot(report, plt):
                save(fig, name)

    lengths = report.plan_length.lengths
    if lengths:
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.bar(list(lengths), list(lengths.values()))
        ax.set_xlabel("goals in the plan")
        ax.set_ylabel("plans")
        ax.set_title("Plan length (how plans ended: see the report)")
        save(fig, "plan_length.png")

    return written


__all__ = ["matplotlib_available", "write_plots"]
