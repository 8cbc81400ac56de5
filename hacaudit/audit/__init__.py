"""Audit a run from its MCAP log alone: no simulator, no checkpoint.

The room has four sub-rooms, whose imports run one way (``tests/test_layering.py``):

* ``engine/``: the one pass over a log and what it computes. :func:`audit_log` reads a
  log once and returns a :class:`Report` (frozen dataclasses; :func:`to_json_dict` gives
  its ``hacaudit.report/3`` JSON form); its figures, metrics
  (:mod:`hacaudit.audit.engine.metrics`, the per-episode definitions as pure functions),
  intervals, statistics, rules and summary. It imports no other sub-room.
* ``render/``: a report as text, Markdown, HTML or PNG; it may import the engine.
* ``gate/``: :func:`check` gates a report on a confidence bound of its per-episode reach
  rate (or on rules); :func:`compare` puts two reports side by side with Welch
  intervals. It may import the engine and the renderers.
* ``results/``: many runs at once (run folders, learning curves, few-seed statistics, a
  sweep's results section); it may import the engine and the renderers.

The one audit that runs the policy, the sensitivity probe, sits beside the code that
builds agents (:func:`hacaudit.runs.probe.probe`): it writes sensitivity probes
(Appendix D.2) into a companion log, which the report reads
(``audit_log(..., probe=, companion=)``). Nothing here imports torch, the agent or the runs.
"""

from hacaudit.audit.engine.aggregate import PROBE_TOPIC, Auditor, audit_log
from hacaudit.audit.engine.report import REPORT_SCHEMA, Report, to_json_dict
from hacaudit.audit.gate.checks import (
    Baseline,
    CheckResult,
    Comparison,
    check,
    compare,
    load_baseline,
)

__all__ = [
    "PROBE_TOPIC",
    "REPORT_SCHEMA",
    "Auditor",
    "Baseline",
    "CheckResult",
    "Comparison",
    "Report",
    "audit_log",
    "check",
    "compare",
    "load_baseline",
    "to_json_dict",
]
