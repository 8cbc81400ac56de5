"""A check's verdict and a comparison in the renderers' words: a comparison as
:class:`~hacaudit.audit.engine.tables.Section` (printed by :mod:`hacaudit.audit.render.text`),
a check as the Markdown of a CI job summary."""

from __future__ import annotations

from hacaudit.audit.engine.tables import DASH, Section, Table, num
from hacaudit.audit.gate.checks import CheckResult, Comparison


def comparison_sections(c: Comparison) -> list[Section]:
    level = f"{c.confidence:.0%}"
    rows = [[row.name, num(row.a), num(row.b), num(row.diff) if row.diff is None else f"{row.diff:+.3f}",
             DASH if row.low is None else f"[{row.low:+.3f}, {row.high:+.3f}]"] for row in c.rows]
    return [Section("Comparison", [Table(["figure", "A", "B", "B - A", f"{level} CI"], rows)],
                    notes=[f"A: {c.a}", f"B: {c.b}",
                           "intervals of B - A: Welch for per-episode means; for shares and means "
                           "with a standard error (episodes as clusters), normal from the two "
                           "estimates' errors; none (—) for medians and plain counts"])]


def check_markdown(result: CheckResult) -> str:
    icon = "✅" if result.passed else "❌"
    rows = "\n".join(f"| {k} | {v if v is not None else DASH} |" for k, v in result.figures.items())
    return f"### {icon} hacaudit check\n\n{result.reason}\n\n| figure | value |\n|---|---|\n{rows}\n"


__all__ = ["check_markdown", "comparison_sections"]
