"""The audit's figures, one module each, registered here in report order.

Each entry of :data:`FIGURES` is an accumulator class (see
:class:`~hacaudit.audit.engine.figures.base.Figure`): the streaming pass in
:mod:`hacaudit.audit.engine.aggregate` makes one of each, hands each complete episode to
all of them, and stores ``result(ctx)`` in the report under the class's ``name``;
:func:`hacaudit.audit.render.text.report_sections` renders each with its own
``sections``. Each declares its contract (:mod:`hacaudit.audit.engine.figures.base`): the
estimates a gate may use (``gates``), the summary's verdicts on them (``verdicts``), its
rows of ``compare`` (``compared``) and its one-line summary (``sentence``). The gate's
figures (:data:`hacaudit.audit.engine.policy.GATE_FIGURES`), ``compare``'s rows, the summary's
verdicts and sentences are read from here and written nowhere else. A new figure is a
new module plus one line here (and its field in :class:`~hacaudit.audit.engine.report.Report`);
:func:`contract_problems` and tests/test_figure_registry.py hold every figure to it.
"""

from hacaudit.audit.engine.figures.base import (
    COMPARE_KINDS,
    Bar,
    Compared,
    Context,
    EpisodeView,
    Figure,
    Gated,
)
from hacaudit.audit.engine.figures.episodes import Episodes
from hacaudit.audit.engine.figures.goal_lead import GoalLead
from hacaudit.audit.engine.figures.hindsight import Hindsight
from hacaudit.audit.engine.figures.plan_horizon import PlanHorizon
from hacaudit.audit.engine.figures.plan_length import PlanLength
from hacaudit.audit.engine.figures.plan_reliability import PlanReliability
from hacaudit.audit.engine.figures.reach import Reach, Reward
from hacaudit.audit.engine.figures.reward_tightness import RewardTightness
from hacaudit.audit.engine.figures.sensitivity import Sensitivity
from hacaudit.audit.engine.figures.stability import Stability
from hacaudit.audit.engine.figures.teacher import Teacher

#: The per-episode figures shown after the reach rate and reward, in report order.
FIGURES = (Reach, Reward, GoalLead, RewardTightness, PlanReliability, PlanHorizon, Stability,
           PlanLength)
#: The per-episode figures shown after sensitivity (which comes from probes, not episodes).
LATE_FIGURES = (Hindsight, Teacher, Episodes)
#: Every per-episode figure the streaming pass feeds.
ALL_FIGURES = FIGURES + LATE_FIGURES
#: Every figure of the report, in report order (sensitivity from probes, between the two).
REPORT_FIGURES = FIGURES + (Sensitivity,) + LATE_FIGURES


def declared_verdicts() -> tuple[Bar, ...]:
    """The verdicts every figure declares (``verdicts``), in report order: the rows of the
    report's summary, its HTML page's badges, and what ``check --rule`` decides alike."""
    return tuple(bar for cls in REPORT_FIGURES for bar in cls.verdicts)


def declared_gates(figures=REPORT_FIGURES) -> dict[str, Gated]:
    """Every estimate a gate may use, by its ``check --rule`` name, in report order."""
    return {g.name: g for cls in figures for g in cls.gates}


def declared_rows(figures=REPORT_FIGURES) -> tuple[Compared, ...]:
    """Every row of ``hacaudit compare``, in report order."""
    return tuple(row for cls in figures for row in cls.compared)


def declared_sentences(doc: dict, figures=REPORT_FIGURES) -> list[tuple[str, str]]:
    """(figure name, its one-line summary) of every figure that has one for the report's JSON
    ``doc``, in report order: what the text, Markdown and HTML reports print alike."""
    out = []
    for cls in figures:
        text = cls.sentence(doc)
        if text:
            out.append((cls.name, text))
    return out


def contract_problems(figures=REPORT_FIGURES) -> list[str]:
    """What breaks the figure contract, one line each (none for the registry as it stands):

    * a figure without its contract (``gates``, ``verdicts``, ``compared``, ``sentence``), or
      with nothing a gate or ``compare`` can read (neither a gate nor a row);
    * a gate name declared twice, or a row name twice;
    * a verdict on a gate its own figure does not declare, or in the other direction, or
      with an argument where the gate takes none (or none where it takes one);
    * a gate that no row of its figure compares, or a row that names a gate its figure
      does not declare (gateable and comparable go together);
    * a row whose kind is not one of :data:`~hacaudit.audit.engine.figures.base.COMPARE_KINDS`.
    """
    problems: list[str] = []
    gates_seen: set[str] = set()
    rows_seen: set[str] = set()
    for cls in figures:
        who = getattr(cls, "__name__", repr(cls))
        missing = [a for a in ("name", "gates", "verdicts", "compared", "sentence") if not hasattr(cls, a)]
        if missing:
            problems.append(f"{who}: no {', '.join(missing)}")
            continue
        if not cls.gates and not cls.compared:
            problems.append(f"{who}: declares neither a gate nor a row of compare")
        own = {g.name: g for g in cls.gates}
        for g in cls.gates:
            if g.name in gates_seen:
                problems.append(f"{who}: gate {g.name!r} declared twice")
            gates_seen.add(g.name)
        for bar in cls.verdicts:
            base, _, arg = bar.figure.partition("@")
            g = own.get(base)
            if g is None:
                problems.append(f"{who}: verdict {bar.figure!r} is on no gate of its figure")
            elif g.takes_arg != bool(arg) or bar.op != (">=" if g.higher_is_better else "<="):
                problems.append(f"{who}: verdict {bar.figure!r} {bar.op} does not match its gate")
        compared = {row.gate.partition("@")[0] for row in cls.compared if row.gate}
        for name in own:
            if name not in compared:
                problems.append(f"{who}: gate {name!r} is not compared (no row of compare names it)")
        for row in cls.compared:
            if row.how not in COMPARE_KINDS:
                problems.append(f"{who}: row {row.name!r} has kind {row.how!r}")
            if row.gate and row.gate.partition("@")[0] not in own:
                problems.append(f"{who}: row {row.name!r} names gate {row.gate!r}, which its figure does not declare")
            if row.name in rows_seen:
                problems.append(f"{who}: row {row.name!r} declared twice")
            rows_seen.add(row.name)
    return problems


__all__ = ["ALL_FIGURES", "FIGURES", "LATE_FIGURES", "REPORT_FIGURES", "Bar", "Compared", "Context", "EpisodeView",
           "Figure", "Gated", "contract_problems", "declared_gates", "declared_rows", "declared_sentences",
           "declared_verdicts"]
