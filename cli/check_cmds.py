"""``check``: the CI gate, its verdict line first whatever else fails, and its JUnit file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer
from hacaudit_cli.audit_output import CheckFormat, Format, require_episodes, say_truncated
from hacaudit_cli.terminal import (
    EXIT_CHECK_FAILED,
    EXIT_USAGE,
    EXIT_WRITE_FAILED,
    exit_codes,
    fail,
    out,
)


@exit_codes
def check_cmd(
    log: Path = typer.Argument(..., help="The log to gate, usually an eval.mcap."),
    min_reach_rate: float | None = typer.Option(None, "--min-reach-rate", help="Pass only if the lower confidence bound of the mean per-episode reach rate of the agent's goals is at least this (0 to 1)."),
    confidence: float | None = typer.Option(None, help="Confidence level of the bounds (one-sided). Default: the policy's, else 0.95."),
    baseline: Path | None = typer.Option(None, "--baseline", help="A report (report --format json) or a log to compare with; needs --max-drop or a drop rule."),
    max_drop: float | None = typer.Option(None, "--max-drop", help="Pass only if the reach rate is, with --confidence, at most this below the baseline's (--question worse: fail only if confident it is more than this below)."),
    policy: Path | None = typer.Option(None, "--policy", help="A TOML policy file: [[rule]] tables over any figure (see docs/auditing.md)."),
    rules: list[str] = typer.Option([], "--rule", help="A rule, repeatable: 'reach_nontrivial >= 0.8', 'reliability@2 >= 0.3', 'sensitivity@0.5 <= 0.2', 'reach drop <= 0.05'."),
    question: str = typer.Option("noninferior", "--question", help="The question of --max-drop and of the --rule rules: noninferior (pass only when confident it is not worse; the default) or worse (fail only when confident it is worse)."),
    allow_truncated: bool = typer.Option(False, "--allow-truncated", help="Gate a truncated log on its complete episodes (without it, a truncated log fails the check)."),
    junit: Path | None = typer.Option(None, "--junit", help="Also write a JUnit XML report (one test case per rule) to this file (replaced if it exists; missing folders are made)."),
    fmt: CheckFormat = typer.Option(CheckFormat.text, "--format", help="text, json or markdown."),
    across_spaces: bool = typer.Option(False, "--across-spaces", help="Gate against a --baseline of another goal space (env, goal dims, thresholds, H) anyway; every line then says so."),
) -> None:
    """CI gate on any figure of the report, decided on confidence bounds.

    With --min-reach-rate only: passes when the one-sided lower bound (at
    --confidence) of the mean per-episode reach rate, a share (Wilson, never
    of zero width), is at least it, as --rule 'reach >= X' (needs 2+
    episodes); with --baseline, also passes only when the one-sided upper
    bound of the drop below the baseline is at most --max-drop, as --rule
    'reach drop <= D' (--question worse: fails only when its lower bound is
    above).
    Prints a one-line PASS/FAIL verdict first, whatever else fails, then the
    figures. A truncated log fails unless --allow-truncated.

    With --policy FILE or --rule: one line per rule (figures: reach,
    reach_nontrivial, trivial, reliability@K, reliability_state@K, horizon,
    sensitivity@SCALE, return). Each rule answers one question:
    noninferior (default: pass only when confident it is not worse) or
    worse (fail only when confident it is worse).

    Example: hacaudit check run/eval.mcap --rule 'reach_nontrivial >= 0.8' --junit audit.xml

    A --baseline of another goal space (env, goal dims, thresholds, H) is
    refused unless --across-spaces.

    Exit codes: 0 pass, 1 check failed, 2 usage error (a bad policy or rule,
    named), 3 unreadable log or baseline (or no complete episode), 5 --junit
    could not be written (after the verdict line). A baseline of another
    goal space is a usage error (2), its fields named.
    """
    from hacaudit.audit import audit_log, load_baseline
    from hacaudit.audit.engine.policy import QUESTIONS
    from hacaudit.errors import HacauditError

    fmt = Format(fmt.value)
    _check_options(min_reach_rate, confidence, baseline, max_drop, policy, rules)
    if question not in QUESTIONS:
        fail(f"--question must be one of {', '.join(QUESTIONS)}, not {question!r}", EXIT_USAGE)
    chosen, level = _policy_rules(policy, rules, question, min_reach_rate, max_drop)
    level = confidence if confidence is not None else (level or 0.95)
    try:
        base = load_baseline(baseline) if baseline is not None else None
        report = audit_log(log)
        require_episodes(report)
        note = _baseline_space(report, base, across_spaces)
    except HacauditError as e:  # the verdict line still comes (on stdout), then the error
        _not_checked(str(e), fmt, junit)
        raise
    say_truncated(report)
    cut = None if allow_truncated or not report.meta.truncated else _truncation_line(report)
    if chosen is None:
        passed, results = _legacy_check(report, min_reach_rate, level, base, max_drop, question, fmt, cut, note)
    else:
        passed, results = _policy_check(report, chosen, level, base, fmt, cut, note)
    _write_junit(junit, results)
    if not passed:
        raise typer.Exit(EXIT_CHECK_FAILED)


def _baseline_space(report, base, across_spaces: bool) -> str:
    """"" when the baseline shares the log's goal space (or there is none); else a refusal, or
    with --across-spaces the note every line carries (hacaudit.audit.gate.checks.goal_space_note)."""
    from dataclasses import asdict

    from hacaudit.audit.gate.checks import goal_space_note

    if base is None or not isinstance((base.report or {}).get("meta"), dict):
        return ""
    return goal_space_note(base.report["meta"], asdict(report.meta), across_spaces=across_spaces,
                           names=("the baseline", "the log"))


def _not_checked(why: str, fmt: Format, junit: Path | None) -> None:
    """The verdict of a gate that could not look at its log: FAIL, in ``fmt``, and in the
    JUnit file when one is asked for (as far as it can be written: the error is said anyway)."""
    from hacaudit.audit.engine.policy import Rule, RuleResult

    line = f"FAIL: not checked: {why}"
    if fmt is Format.json:
        sys.stdout.write(json.dumps({"schema": "hacaudit.check/2", "passed": False, "error": why,
                                     "rules": []}) + "\n")
    elif fmt is Format.markdown:
        sys.stdout.write(f"### ❌ hacaudit check\n\n{line}\n")
    else:
        out.print(line, soft_wrap=True, markup=False)
    if junit is not None:
        _write_junit(junit, [RuleResult(Rule("hacaudit check", "log", "==", 1.0, "noninferior"), False,
                                        line, None, None, 0)], quiet=True)


def _truncation_line(report) -> str:
    m = report.meta
    return (f"FAIL: {m.path} is truncated: {m.episodes} complete episodes, {m.incomplete_episodes} "
            f"incomplete (pass --allow-truncated to gate on the complete ones)")


def _truncation_result(line: str):
    from hacaudit.audit.engine.policy import Rule, RuleResult

    return RuleResult(Rule("complete log", "complete", "==", 1.0, "noninferior"), False, line, None, None, 0)


def _check_options(min_reach_rate, confidence, baseline, max_drop, policy, rules) -> None:
    if min_reach_rate is None and policy is None and not rules:
        fail("give --min-reach-rate, --rule or --policy", EXIT_USAGE)
    if min_reach_rate is not None and not 0.0 <= min_reach_rate <= 1.0:
        fail(f"--min-reach-rate must be between 0 and 1, got {min_reach_rate:g}", EXIT_USAGE)
    if confidence is not None and not 0.0 < confidence < 1.0:
        fail(f"--confidence must be strictly between 0 and 1, got {confidence:g}", EXIT_USAGE)
    if max_drop is not None and baseline is None:
        fail("--max-drop needs --baseline", EXIT_USAGE)
    if baseline is not None and max_drop is None and policy is None and not rules:
        fail("--baseline and --max-drop go together", EXIT_USAGE)
    if max_drop is not None and max_drop < 0:
        fail(f"--max-drop must be >= 0, got {max_drop:g}", EXIT_USAGE)


def _policy_rules(policy, rules, question, min_reach_rate, max_drop):
    """(rules, policy confidence), or (None, None) for the plain --min-reach-rate gate."""
    from hacaudit.audit.engine.policy import load_policy, parse_rule

    if policy is None and not rules:
        return None, None
    chosen, level = load_policy(policy) if policy is not None else ([], None)
    chosen += [parse_rule(text, question) for text in rules]
    if min_reach_rate is not None:
        chosen.append(parse_rule(f"reach >= {min_reach_rate!r}", "noninferior"))
    if max_drop is not None:
        chosen.append(parse_rule(f"reach drop <= {max_drop!r}", question))
    return chosen, level


def _write_junit(junit, results, quiet: bool = False) -> None:
    """Write the JUnit file, its missing folders made (exit 5, one line, when it cannot be
    written; ``quiet``: nothing said, for a command that is failing already)."""
    from hacaudit.audit.engine.policy import junit_xml

    if junit is None:
        return
    try:
        if junit.is_dir():
            raise IsADirectoryError(21, "it is a directory")
        junit.parent.mkdir(parents=True, exist_ok=True)
        junit.write_text(junit_xml(results), encoding="utf-8")
    except OSError as e:
        if not quiet:
            fail(f"cannot write --junit {junit}: {e.strerror or e}", EXIT_WRITE_FAILED)


def _policy_check(report, chosen, level, base, fmt, cut, note: str = ""):
    """Print the rules' verdict (the overall line first in text); (passed, the results)."""
    from hacaudit.audit import to_json_dict
    from hacaudit.audit.engine.policy import evaluate

    results = evaluate(chosen, to_json_dict(report), level, base.report if base else None)
    if note:
        from dataclasses import replace

        results = [replace(r, line=r.line + note) for r in results]
    if cut is not None:
        results = [_truncation_result(cut), *results]
    passed = all(r.passed for r in results)
    if fmt is Format.json:
        rows = [{"name": r.rule.name, "figure": r.rule.figure, "op": r.rule.op,
                 "threshold": r.rule.threshold, "question": r.rule.question, "passed": r.passed,
                 "value": r.value, "bound": r.bound, "n": r.n, "line": r.line} for r in results]
        sys.stdout.write(json.dumps({"schema": "hacaudit.check/2", "passed": passed,
                                     "confidence": level, "rules": rows}, allow_nan=False) + "\n")
    elif fmt is Format.markdown:
        icon = "✅" if passed else "❌"
        lines = [f"### {icon} hacaudit check", "", "| rule | result |", "|---|---|"]
        lines += [f"| {r.rule.name} | {r.line.replace('|', '/')} |" for r in results]
        sys.stdout.write("\n".join(lines) + "\n")
    else:
        failed = sum(not r.passed for r in results)
        verdict = (f"PASS: {len(results)} of {len(results)} rules" if passed
                   else f"FAIL: {failed} of {len(results)} rules failed") + note
        for line in (verdict, *(r.line for r in results)):
            out.print(line, soft_wrap=True, markup=False)
    return passed, results


def _legacy_check(report, min_reach_rate, level, base, max_drop, question, fmt, cut, note: str = ""):
    """Print the reach-rate gate's verdict line, then its figures; (passed, its result as a rule)."""
    from dataclasses import replace

    from hacaudit.audit import check
    from hacaudit.audit.engine.policy import RuleResult, parse_rule
    from hacaudit.audit.gate.text import check_markdown

    result = check(report, min_reach_rate, level, base, max_drop, question)
    if note:
        result = replace(result, reason=result.reason + note)
    if cut is not None:
        result = replace(result, passed=False, reason=f"{cut}; {result.reason}")
    rule = parse_rule(f"reach >= {min_reach_rate!r}", "noninferior")
    results = [RuleResult(rule, result.passed, result.reason, result.figures.get("mean"),
                          result.figures.get("lower_bound"), int(result.figures.get("episodes") or 0))]
    if fmt is Format.json:
        sys.stdout.write(json.dumps({"schema": "hacaudit.check/1", "passed": result.passed,
                                     "reason": result.reason, "figures": result.figures},
                                    allow_nan=False) + "\n")
    elif fmt is Format.markdown:
        sys.stdout.write(check_markdown(result))
    else:
        out.print(result.reason, soft_wrap=True, markup=False)
        out.print("  " + "  ".join(f"{k}={_fig(v)}" for k, v in result.figures.items()),
                  soft_wrap=True, markup=False)
    return result.passed, results


def _fig(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "n/a" if v is None else str(v)
