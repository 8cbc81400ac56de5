"""The audit's renderers: a report as terminal text, Markdown, one HTML page or PNG figures.

They read the engine's :class:`~hacaudit.audit.engine.report.Report` (or its JSON
form) and its figures' declarations, and import nothing else of the audit. Import from
the modules; this package re-exports nothing.
"""
