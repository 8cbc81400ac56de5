"""The audit's engine: one pass over a log and what it computes.

:mod:`~hacaudit.audit.engine.aggregate` reads a log once into a typed
:class:`~hacaudit.audit.engine.report.Report`; the figures (``figures/``), the
per-episode metrics, the intervals and statistics, the verification of the log's
claims, the gate rules a verdict is decided by (``policy``) and the summary that opens
every report live here. It imports none of the other sub-rooms (render, gate, results):
they read what it computes. Import from the modules; this package re-exports nothing,
so that importing one module does not load the whole pass.
"""
