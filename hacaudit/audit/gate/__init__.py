"""The audit's gate: ``check`` (a report against bars or a baseline) and ``compare`` (two
reports side by side), with their renderings.

It decides on the engine's estimates and rules (:mod:`hacaudit.audit.engine.policy`)
and prints through the renderers; nothing of the engine or the renderers imports it.
Import from the modules; this package re-exports nothing.
"""
