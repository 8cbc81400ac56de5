"""One figure contract: every figure module is registered by one line of
hacaudit/audit/figures/__init__.py, and declares the verdicts it gives the report's summary
(gate figures that ``check --rule`` knows, each with the direction the gate gives it); the
summary, the HTML page and the gate read those declarations and nothing else."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from cli_helpers import invoke
from samples import MOUNTAINCAR

from hacaudit.audit.figures import REPORT_FIGURES, Bar, declared_verdicts
from hacaudit.audit.policy import GATE_FIGURES
from hacaudit.audit.report import Report

FOLDER = Path(__file__).resolve().parents[1] / "hacaudit" / "audit" / "figures"
NOT_FIGURES = {"__init__", "base", "legacy"}  # the protocol, and an old estimator kept for comparison


def test_every_figure_module_is_registered():
    registered = {cls.__module__.rsplit(".", 1)[1] for cls in REPORT_FIGURES}
    modules = {p.stem for p in FOLDER.glob("*.py")} - NOT_FIGURES
    assert modules == registered, f"modules without a registry line: {sorted(modules - registered)}"


def test_every_figure_declares_its_verdicts_and_has_its_report_field():
    fields = {f.name for f in dataclasses.fields(Report)}
    for cls in REPORT_FIGURES:
        assert cls.name in fields, cls
        assert isinstance(cls.verdicts, tuple) and all(isinstance(b, Bar) for b in cls.verdicts), cls


def test_each_declared_verdict_is_a_gate_figure_in_its_direction():
    for bar in declared_verdicts():
        base, _, arg = bar.figure.partition("@")
        fig = GATE_FIGURES[base]
        assert fig.takes_arg == bool(arg), bar
        assert bar.op == (">=" if fig.higher_is_better else "<="), bar
        if bar.config_field:  # a bar the run's config can set is one of its eval fields
            from hacaudit.config import EvalConfig

            assert bar.config_field in {f.name for f in dataclasses.fields(EvalConfig)}, bar


def test_the_summary_is_the_declarations():
    doc = json.loads(invoke("report", MOUNTAINCAR / "eval.mcap", "--format", "json").stdout)
    rows = [(v["figure"].split("@")[0], v["label"]) for v in doc["summary"]["verdicts"]]
    declared = [(b.figure.split("@")[0], b.label) for b in declared_verdicts()]
    assert rows == declared
