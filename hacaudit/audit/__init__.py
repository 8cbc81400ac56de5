"""Audit a run from its MCAP log alone: no simulator, no checkpoint.

* :func:`audit_log` reads a log once and returns a :class:`Report` (frozen
  dataclasses; :func:`to_json_dict` gives its ``hacaudit.report/3`` JSON form).
* :func:`check` gates a report on a confidence bound of its per-episode reach rate;
  :func:`compare` puts two reports side by side with Welch intervals.
* :mod:`hacaudit.audit.metrics` holds the per-episode definitions (plan reliability,
  stability, ...) as pure functions; :mod:`hacaudit.audit.stats` the statistics.
* :func:`hacaudit.audit.probe.probe` is the one audit that runs the policy (from a
  checkpoint, without the env): it writes sensitivity probes (Appendix D.2) into a
  companion log, which the report reads (``audit_log(..., probe=, companion=)``).
"""

from hacaudit.audit.aggregate import PROBE_TOPIC, Auditor, audit_log
from hacaudit.audit.gate import Baseline, CheckResult, Comparison, check, compare, load_baseline
from hacaudit.audit.report import REPORT_SCHEMA, Report, to_json_dict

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
