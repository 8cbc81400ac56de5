"""One figure contract: every figure module is registered by one line of
hacaudit/audit/engine/figures/__init__.py, and declares the verdicts it gives the report's summary
(gate figures that ``check --rule`` knows, each with the direction the gate gives it); the
summary, the HTML page and the gate read those declarations and nothing else."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from cli_helpers import invoke
from samples import MOUNTAINCAR

from hacaudit.audit.engine.figures import REPORT_FIGURES, Bar, Compared, Gated, declared_verdicts
from hacaudit.audit.engine.policy import GATE_FIGURES
from hacaudit.audit.engine.report import Report

FOLDER = Path(__file__).resolve().parents[1] / "hacaudit" / "audit" / "engine" / "figures"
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


# ----------------------------------------------------------------- the gate and compare


def test_the_contract_holds_for_every_registered_figure():
    from hacaudit.audit.engine.figures import contract_problems

    assert contract_problems() == []


def test_the_gate_s_figures_are_the_declared_gates():
    from hacaudit.audit.engine.figures import declared_gates

    assert GATE_FIGURES == declared_gates()
    # the names that check --rule, .ci/gate.toml and docs/ci.md use are all still there
    assert list(GATE_FIGURES) == ["reach", "reach_nontrivial", "trivial", "reliability", "reliability_state",
                                  "horizon", "sensitivity", "return"]
    owner = {g.name: cls.name for cls in REPORT_FIGURES for g in cls.gates}
    assert owner["reach"] == "reach" and owner["return"] == "episodes" and owner["horizon"] == "plan_horizon"


def test_compare_s_rows_are_the_declared_rows():
    from hacaudit.audit import audit_log, compare
    from hacaudit.audit.engine.figures import declared_rows

    r = audit_log(MOUNTAINCAR / "eval.mcap")
    rows = compare(r, r).rows
    assert [row.name for row in rows] == [row.name for row in declared_rows()]
    assert all(row.diff in (None, 0.0) for row in rows)


def _figure(name="made_up", gates=(), verdicts=(), compared=(), **more):
    attrs = {"name": name, "gates": gates, "verdicts": verdicts, "compared": compared,
             "sentence": staticmethod(lambda doc: None), **more}
    return type(name.title(), (), attrs)


def _gate(name="made_up"):
    return Gated(name, lambda doc, arg: None, True, False, "a made-up figure")


def test_the_contract_check_can_fail():
    """Each way to break the contract is named: a figure that declares a gate nobody compares,
    a row that names a gate its figure lacks, a verdict on no gate, a figure with neither, a
    name twice, a verdict in the wrong direction."""
    from hacaudit.audit.engine.figures import contract_problems

    row = Compared("made-up row", lambda doc: None, "estimate", "made_up")
    cases = {
        "is not compared": [_figure(gates=(_gate(),))],  # gateable, not comparable
        "which its figure does not declare": [_figure(compared=(row,))],  # comparable, not gateable
        "is on no gate": [_figure(compared=(Compared("r", lambda d: None, "plain"),),
                                  verdicts=(Bar("made_up", ">=", 0.5, "made up"),))],
        "neither a gate nor a row": [_figure()],
        "declared twice": [_figure(gates=(_gate(),), compared=(row,)), _figure("other", gates=(_gate(),),
                                                                              compared=(row,))],
        "does not match its gate": [_figure(gates=(_gate(),), compared=(row,),
                                            verdicts=(Bar("made_up", "<=", 0.5, "made up"),))],
        "has kind": [_figure(compared=(Compared("r", lambda d: None, "median"),))],
        "no sentence": [type("Bare", (), {"name": "bare", "gates": (), "verdicts": (), "compared": ()})],
    }
    for words, figures in cases.items():
        problems = contract_problems(REPORT_FIGURES + tuple(figures))
        assert problems and all(words in p for p in problems), (words, problems)


def test_every_figure_has_one_sentence_for_all_renderings(tmp_path):
    """The one-line summaries are the figures' own: the text and Markdown reports lead each
    figure's section with it and the HTML page lists it, the same words."""
    import html as html_mod

    from hacaudit.audit.engine.figures import declared_sentences

    doc = json.loads(invoke("report", MOUNTAINCAR / "eval.mcap", "--format", "json").stdout)
    said = declared_sentences(doc)
    assert {name for name, _ in said} >= {"reach", "reliability", "plan_horizon", "stability", "episodes"}
    text = " ".join(invoke("report", MOUNTAINCAR / "eval.mcap", "--full").stdout.split())
    md = invoke("report", MOUNTAINCAR / "eval.mcap", "--format", "markdown").stdout
    page = tmp_path / "r.html"
    assert invoke("report", MOUNTAINCAR / "eval.mcap", "--format", "html", "--out", page).exit_code == 0
    top = page.read_text(encoding="utf-8").split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    for _name, sentence in said:
        assert " ".join(sentence.split()) in text, sentence
        assert sentence in md, sentence
        assert html_mod.escape(sentence, quote=True) in top, sentence
