"""The audit's multi-run results: what a run folder says, learning curves, few-seed
statistics and a sweep's results section, from logs alone.

It reads runs through the engine (:func:`hacaudit.audit.engine.aggregate.audit_log`)
and writes Markdown; nothing of the engine, the renderers or the gate imports it.
Import from the modules; this package re-exports nothing.
"""
