"""The audit's figures, one module each, registered here in report order.

Each entry of :data:`FIGURES` is an accumulator class (see
:class:`~hacaudit.audit.figures.base.Figure`): the streaming pass in
:mod:`hacaudit.audit.aggregate` makes one of each, hands each complete episode to
all of them, and stores ``result(ctx)`` in the report under the class's ``name``;
:func:`hacaudit.audit.render.report_sections` renders each with its own
``sections``. Each declares the verdicts it gives the report's summary (``verdicts``:
:class:`~hacaudit.audit.figures.base.Bar`, empty for a figure that is context only). A
new figure is a new module plus one line here (and its field in
:class:`~hacaudit.audit.report.Report`); tests/test_figure_registry.py holds both to it.
"""

from hacaudit.audit.figures.base import Bar, Context, EpisodeView, Figure
from hacaudit.audit.figures.episodes import Episodes
from hacaudit.audit.figures.goal_lead import GoalLead
from hacaudit.audit.figures.hindsight import Hindsight
from hacaudit.audit.figures.plan_horizon import PlanHorizon
from hacaudit.audit.figures.plan_length import PlanLength
from hacaudit.audit.figures.plan_reliability import PlanReliability
from hacaudit.audit.figures.reach import Reach, Reward
from hacaudit.audit.figures.reward_tightness import RewardTightness
from hacaudit.audit.figures.sensitivity import Sensitivity
from hacaudit.audit.figures.stability import Stability
from hacaudit.audit.figures.teacher import Teacher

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


__all__ = ["ALL_FIGURES", "FIGURES", "LATE_FIGURES", "REPORT_FIGURES", "Bar", "Context", "EpisodeView", "Figure",
           "declared_verdicts"]
