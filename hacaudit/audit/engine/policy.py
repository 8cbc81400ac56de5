"""Gate policies: rules over any figure of the report, each decided on a confidence bound.

A rule names a figure (:data:`GATE_FIGURES`), a comparison and a number:

* ``reach >= 0.9``: an absolute floor (``<=``: a ceiling, for figures where lower is
  better, such as ``sensitivity@0.5``);
* ``reach drop <= 0.05``: against a baseline report, the figure may not get worse
  by more than 0.05 (for a lower-is-better figure, "worse" is an increase).

Each rule answers one of two questions, chosen per rule (``question``) or for the
whole policy:

* ``noninferior`` (the default): **pass only when confident it is not worse**. A floor
  passes when the one-sided lower bound is at least the floor; a drop rule passes
  when the upper bound of the drop is at most D. A pass is evidence.
* ``worse``: **fail only when confident it is worse**. A floor fails only when the
  upper bound is below it; a drop rule fails only when the lower bound of the drop
  is above D (``check --max-drop``'s question: a rerun of the same agent never fails
  by chance, but a real drop on few episodes passes).

``noninferior`` is the default because a gate's PASS is a claim about the agent, and
the audit's rule is that no figure flatters: with too few episodes to show that a
run is as good, it fails and says so, rather than passing on the absence of proof.
A figure with too little data ("not enough data", see
:mod:`hacaudit.audit.engine.intervals`) fails its rule under either question.

Bounds are one-sided at the policy's ``confidence``. Rules are evaluated on the JSON
form of the report (:func:`~hacaudit.audit.engine.report.to_json_dict`), so a baseline can be
a log or a saved ``report --format json``.

A policy file is TOML::

    confidence = 0.95          # optional
    question = "noninferior"   # optional: the default of every rule

    [[rule]]
    figure = "reach_nontrivial"
    min = 0.8                  # or: max = X, or: max_drop = D (needs a baseline)
    question = "worse"         # optional
    name = "agent reaches its real goals"   # optional
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist
from typing import Any

import tomllib

from hacaudit.audit.engine.figures.base import Gated
from hacaudit.audit.engine.intervals import Estimate, bound, standard_error
from hacaudit.audit.engine.stats import t_quantile
from hacaudit.errors import ConfigError

QUESTIONS = ("noninferior", "worse")
DEFAULT_QUESTION = "noninferior"


class PolicyError(ConfigError):
    """A policy file or rule that cannot be used (exit code 2)."""


@dataclass(frozen=True)
class Rule:
    name: str  #: how the rule is shown (its text, or the policy's ``name``)
    figure: str  #: a :data:`GATE_FIGURES` name, with ``@arg`` where it takes one
    op: str  #: ">=", "<=" or "drop<="
    threshold: float
    question: str  #: "noninferior" or "worse"


@dataclass(frozen=True)
class RuleResult:
    rule: Rule
    passed: bool
    line: str  #: one line: PASS/FAIL, the rule, the figure, its bound
    value: float | None
    bound: float | None  #: the bound the decision used
    n: int


# --------------------------------------------------------------------------- figures


def _gate_figures() -> dict[str, Gated]:
    from hacaudit.audit.engine.figures import declared_gates

    return declared_gates()


#: The figures a rule can name (``NAME`` or ``NAME@ARG``): the estimates the figure modules
#: declare (their ``gates``, :class:`~hacaudit.audit.engine.figures.base.Gated`), in report order.
GATE_FIGURES = _gate_figures()


def _figure(name: str) -> tuple[Gated, str | None]:
    base, _, arg = name.partition("@")
    fig = GATE_FIGURES.get(base)
    if fig is None:
        raise PolicyError(f"unknown figure {base!r} (known: {', '.join(GATE_FIGURES)})")
    if fig.takes_arg != bool(arg):
        form = f"{base}@ARG" if fig.takes_arg else base
        raise PolicyError(f"figure {base!r} is written {form}")
    return fig, arg or None


# --------------------------------------------------------------------------- parsing

_RULE = re.compile(r"^\s*([a-z_]+(?:@[0-9.]+)?)\s*(>=|<=|drop\s*<=)\s*([-+]?[0-9.]+(?:e[-+]?\d+)?)\s*$")


def parse_rule(text: str, question: str = DEFAULT_QUESTION) -> Rule:
    """``"reach >= 0.9"``, ``"reliability@2 >= 0.5"``, ``"reach drop <= 0.05"``."""
    m = _RULE.match(text)
    if not m:
        raise PolicyError(f"rule {text!r}: not of the form 'FIGURE >= X', 'FIGURE <= X' or "
                          f"'FIGURE drop <= D'")
    figure, op, x = m.group(1), m.group(2).replace(" ", ""), float(m.group(3))
    return _checked(Rule(text.strip(), figure, op, x, question))


def _checked(rule: Rule) -> Rule:
    try:
        _figure(rule.figure)
        if rule.question not in QUESTIONS:
            raise PolicyError(f"question must be one of {', '.join(QUESTIONS)}, got {rule.question!r}")
        if not math.isfinite(rule.threshold) or (rule.op == "drop<=" and rule.threshold < 0):
            raise PolicyError(f"bad number {rule.threshold!r}")
    except PolicyError as e:
        raise PolicyError(f"rule {rule.name!r}: {e}") from None
    return rule


_KEYS = {"figure", "min", "max", "max_drop", "question", "name"}


def load_policy(path: str | Path) -> tuple[list[Rule], float | None]:
    """The rules of a TOML policy file, and its ``confidence`` (``None`` when not set)."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise PolicyError(f"cannot read policy {path}: {e.strerror or e}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise PolicyError(f"policy {path} is not valid TOML: {e}") from None
    extra = set(data) - {"confidence", "question", "rule"}
    if extra:
        raise PolicyError(f"policy {path}: unknown key(s) {', '.join(sorted(extra))}")
    question = data.get("question", DEFAULT_QUESTION)
    confidence = data.get("confidence")
    if confidence is not None and not (isinstance(confidence, float) and 0 < confidence < 1):
        raise PolicyError(f"policy {path}: confidence must be a number strictly between 0 and 1")
    tables = data.get("rule", [])
    if not isinstance(tables, list) or not tables:
        raise PolicyError(f"policy {path} has no [[rule]]")
    return [_table_rule(i, t, question) for i, t in enumerate(tables, 1)], confidence


def _table_rule(i: int, t: Any, question: str) -> Rule:
    label = t.get("name") or t.get("figure") or f"#{i}" if isinstance(t, dict) else f"#{i}"
    where = f"rule {i} ({label!r})"
    if not isinstance(t, dict):
        raise PolicyError(f"{where}: not a table")
    if set(t) - _KEYS:
        raise PolicyError(f"{where}: unknown key(s) {', '.join(sorted(set(t) - _KEYS))}")
    limits = [k for k in ("min", "max", "max_drop") if k in t]
    if "figure" not in t or len(limits) != 1:
        raise PolicyError(f"{where}: needs a figure and exactly one of min, max, max_drop")
    x = t[limits[0]]
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        raise PolicyError(f"{where}: {limits[0]} must be a number")
    op = {"min": ">=", "max": "<=", "max_drop": "drop<="}[limits[0]]
    name = t.get("name") or f"{t['figure']} {op.replace('drop', 'drop ')} {x:g}"
    try:
        return _checked(Rule(str(name), str(t["figure"]), op, float(x), t.get("question", question)))
    except PolicyError as e:
        raise PolicyError(f"{where}: {str(e).split(': ', 1)[-1]}") from None


# --------------------------------------------------------------------------- deciding


def evaluate(rules: list[Rule], report: dict, confidence: float = 0.95,
             baseline: dict | None = None) -> list[RuleResult]:
    """Decide every rule on ``report`` (and ``baseline``, for drop rules): JSON dicts."""
    return [_decide(r, report, confidence, baseline) for r in rules]


def _decide(rule: Rule, report: dict, c: float, baseline: dict | None) -> RuleResult:
    fig, arg = _figure(rule.figure)
    est = fig.get(report, arg)
    lvl = f"{100 * c:g}%"
    head = f"{rule.name} [{rule.question}]"
    if not est.enough:
        return RuleResult(rule, False, f"FAIL {head}: not enough data (n={est.n})", None, None, est.n)
    if rule.op == "drop<=":
        if baseline is None:
            raise PolicyError(f"rule {rule.name!r} compares with a baseline, and none was given")
        return _decide_drop(rule, fig, est, fig.get(baseline, arg), c, head, lvl)
    floor = rule.op == ">="
    low, high = bound(est, c, "lower"), bound(est, c, "upper")
    if rule.question == "noninferior":
        used = low if floor else high
        ok = used >= rule.threshold if floor else used <= rule.threshold
        side = "lower" if floor else "upper"
    else:
        used = high if floor else low
        ok = not (used < rule.threshold if floor else used > rule.threshold)
        side = "upper" if floor else "lower"
    line = (f"{'PASS' if ok else 'FAIL'} {head}: {est.value:.4g} (n={est.n}), {lvl} {side} bound "
            f"{used:.4g} {'>=' if floor else '<='} {rule.threshold:g}" if ok else
            f"FAIL {head}: {est.value:.4g} (n={est.n}), {lvl} {side} bound {used:.4g}, "
            f"needs {'>=' if floor else '<='} {rule.threshold:g}")
    return RuleResult(rule, ok, line, est.value, used, est.n)


def drop_bounds(est: Estimate, base: Estimate, confidence: float,
                higher_is_better: bool = True) -> tuple[float, float, float]:
    """(drop, lower, upper): how much worse ``est`` is than ``base`` (``base - est`` where higher
    is better), with one-sided bounds at ``confidence`` from the two standard errors
    (:func:`~hacaudit.audit.engine.intervals.standard_error`): Welch's t for means, normal for
    shares. What a drop rule and ``check --max-drop`` decide on alike."""
    drop = (base.value - est.value) if higher_is_better else (est.value - base.value)
    se_a, se_b = standard_error(est), standard_error(base)
    se = math.hypot(se_a, se_b)
    if est.kind == "mean" and se > 0:
        va, vb = se_a**2, se_b**2
        df = (va + vb) ** 2 / ((va**2 / max(est.episodes - 1, 1)) + (vb**2 / max(base.episodes - 1, 1)))
        q = t_quantile(confidence, df)
    else:
        q = NormalDist().inv_cdf(confidence)
    return drop, drop - q * se, drop + q * se


def _decide_drop(rule: Rule, fig, est: Estimate, base: Estimate, c: float,
                 head: str, lvl: str) -> RuleResult:
    if not base.enough:
        return RuleResult(rule, False, f"FAIL {head}: the baseline has not enough data "
                                       f"(n={base.n})", None, None, est.n)
    drop, low, high = drop_bounds(est, base, c, fig.higher_is_better)
    if rule.question == "noninferior":
        ok, used, side = high <= rule.threshold, high, "upper"
    else:
        ok, used, side = not (low > rule.threshold), low, "lower"
    line = (f"{'PASS' if ok else 'FAIL'} {head}: {est.value:.4g} vs baseline {base.value:.4g}, "
            f"drop {drop:+.4g}, {lvl} {side} bound of the drop {used:.4g} "
            f"{'<=' if ok else '>'} {rule.threshold:g}")
    return RuleResult(rule, ok, line, est.value, used, est.n)


def junit_xml(results: list[RuleResult], suite: str = "hacaudit check") -> str:
    """A JUnit XML report: one test case per rule, a failure element for each failed one."""
    from xml.etree import ElementTree as ET

    fails = sum(not r.passed for r in results)
    root = ET.Element("testsuites", tests=str(len(results)), failures=str(fails))
    ts = ET.SubElement(root, "testsuite", name=suite, tests=str(len(results)),
                       failures=str(fails), errors="0")
    for r in results:
        case = ET.SubElement(ts, "testcase", classname="hacaudit.check", name=r.rule.name)
        if not r.passed:
            ET.SubElement(case, "failure", message=r.line, type=r.rule.question).text = r.line
        else:
            ET.SubElement(case, "system-out").text = r.line
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


__all__ = ["DEFAULT_QUESTION", "GATE_FIGURES", "QUESTIONS", "PolicyError", "Rule", "RuleResult",
           "drop_bounds", "evaluate", "junit_xml", "load_policy", "parse_rule"]
