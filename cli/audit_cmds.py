"""The audit commands: ``report``, ``check``, ``compare`` and ``probe``.

Thin wrappers over :mod:`hacaudit.audit`: read the log(s), render, pick the exit code.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer
from hacaudit_cli.audit_output import (
    Format,
    check_out,
    print_sections,
    say_truncated,
    selected_episodes,
)
from hacaudit_cli.terminal import (
    EXIT_CHECK_FAILED,
    EXIT_USAGE,
    EXIT_WRITE_FAILED,
    err,
    exit_codes,
    fail,
    out,
)


@exit_codes
def report_cmd(
    log: Path = typer.Argument(..., help="A hacaudit log: train.mcap or eval.mcap."),
    fmt: Format = typer.Option(Format.text, "--format", help="text (terminal), json (one document on stdout, schema hacaudit.report/3), markdown (CI job summary) or html (one self-contained page: summary, sections, figures)."),
    out_path: Path | None = typer.Option(None, "--out", help="Write the json, markdown or html output to this file instead of stdout."),
    plots: Path | None = typer.Option(None, "--plots", help="Also write PNG figures into this folder (needs matplotlib: pip install matplotlib)."),
    probe: Path | None = typer.Option(None, "--probe", help="Read the sensitivity figures from this probe log (hacaudit probe) instead of the log's /probe topic or RUN.probe.mcap."),
    episodes: str | None = typer.Option(None, "--episodes", help="Only these episodes, e.g. 0-4,9: read through the log's index, so a few episodes of a long log are quick. Evaluation results are then left out."),
) -> None:
    """Report how far the agent's goals and plans can be trusted, from the log alone.

    Goal-reach rate (Appendix C), desired-reward satisfaction, plan
    reliability (Appendix D.1), plan stability, sensitivity, plan length
    (Appendix E), hindsight and teacher statistics, returns and their
    trend. A truncated log gives the report of its complete episodes (said
    on stderr and in the JSON).

    Sensitivity (Appendix D.2) comes from the probe log given with --probe,
    else from the log's own /probe topic, else from the companion
    RUN.probe.mcap beside the log (written by hacaudit probe), when any.

    --format html --out report.html writes one self-contained page (no
    network, no script): a summary of whether the explanations can be
    trusted, every section with its definition, and the figures.

    Exit codes: 0 ok, 2 usage error (or --plots without matplotlib, or
    --episodes matching no episode of the log), 3 unreadable log or --probe
    log (missing, not MCAP, not a hacaudit log, unknown schema version, a
    probe log of another env), 5 --out cannot be written.
    """
    from hacaudit.audit import audit_log, to_json_dict
    from hacaudit.audit.plots import matplotlib_available, write_plots
    from hacaudit.audit.render import report_sections

    if plots is not None and not matplotlib_available():
        fail("--plots needs matplotlib, which is not installed: pip install matplotlib "
             "(or the 'plots' extra of hacaudit)", EXIT_USAGE)
    check_out(out_path, fmt)
    selected = selected_episodes(log, episodes)
    report = audit_log(log, probe=probe, companion=True, episodes=selected)
    if selected is not None and report.meta.episodes == 0:
        from hacaudit.recording import LogReader
        from hacaudit.recording.reader import check_episodes

        check_episodes(LogReader(log), selected)  # a log without an index: raises, naming its range
    say_truncated(report)
    if report.sensitivity.problem:
        err.print(f"warning: {report.sensitivity.note}", soft_wrap=True, markup=False)
    from hacaudit.audit.html import report_html

    title = f"hacaudit report: {log}" + (f" (episodes {episodes})" if episodes else "")
    print_sections(report_sections(report), fmt, title,
                    to_json_dict(report) if fmt in (Format.json, Format.html) else None,
                   out_path, report_html)
    if plots is not None:
        try:
            paths = write_plots(report, plots)
        except OSError as e:
            fail(f"cannot write figures to {plots}: {e.strerror or e}", EXIT_USAGE)
        err.print(f"wrote {len(paths)} figures to {plots}")


@exit_codes
def check_cmd(
    log: Path = typer.Argument(..., help="The log to gate, usually an eval.mcap."),
    min_reach_rate: float | None = typer.Option(None, "--min-reach-rate", help="Pass only if the lower confidence bound of the mean per-episode reach rate of the agent's goals is at least this (0 to 1)."),
    confidence: float | None = typer.Option(None, help="Confidence level of the bounds (one-sided). Default: the policy's, else 0.95."),
    baseline: Path | None = typer.Option(None, "--baseline", help="A report (report --format json) or a log to compare with; needs --max-drop or a drop rule."),
    max_drop: float | None = typer.Option(None, "--max-drop", help="Fail if the reach rate is, with --confidence, more than this below the baseline's (question: worse)."),
    policy: Path | None = typer.Option(None, "--policy", help="A TOML policy file: [[rule]] tables over any figure (see docs/auditing.md)."),
    rules: list[str] = typer.Option([], "--rule", help="A rule, repeatable: 'reach_nontrivial >= 0.8', 'reliability@2 >= 0.3', 'sensitivity@0.5 <= 0.2', 'reach drop <= 0.05'."),
    question: str = typer.Option("noninferior", "--question", help="Default question of the --rule rules: noninferior (pass only when confident it is not worse; the default) or worse (fail only when confident it is worse)."),
    junit: Path | None = typer.Option(None, "--junit", help="Also write a JUnit XML report (one test case per rule) to this file."),
    fmt: Format = typer.Option(Format.text, "--format", help="text, json or markdown."),
    across_spaces: bool = typer.Option(False, "--across-spaces", help="Gate against a --baseline of another goal space (env, goal dims, thresholds, H) anyway; every line then says so."),
) -> None:
    """CI gate on any figure of the report, decided on confidence bounds.

    With --min-reach-rate only: passes when the one-sided Student-t lower
    bound (at --confidence) of the mean per-episode reach rate is at least
    it (needs 2+ episodes); with --baseline, also fails when the one-sided
    Welch-t lower bound of the drop below the baseline exceeds --max-drop.
    Prints a one-line PASS/FAIL reason, then the figures.

    With --policy FILE or --rule: one line per rule (figures: reach,
    reach_nontrivial, trivial, reliability@K, reliability_state@K, horizon,
    sensitivity@SCALE, return). Each rule answers one question:
    noninferior (default: pass only when confident it is not worse) or
    worse (fail only when confident it is worse).

    Example: hacaudit check run/eval.mcap --rule 'reach_nontrivial >= 0.8' --junit audit.xml

    A --baseline of another goal space (env, goal dims, thresholds, H) is
    refused unless --across-spaces.

    Exit codes: 0 pass, 1 check failed, 2 usage error (a bad policy or rule,
    named), 3 unreadable log or baseline, 5 --junit could not be written.
    A baseline of another goal space is a usage error (2), its fields named.
    """
    from hacaudit.audit import audit_log, load_baseline

    if fmt is Format.html:
        fail("check prints text, json or markdown; for a page use: hacaudit report --format html",
             EXIT_USAGE)
    _check_options(min_reach_rate, confidence, baseline, max_drop, policy, rules)
    chosen, level = _policy_rules(policy, rules, question, min_reach_rate, max_drop)
    level = confidence if confidence is not None else (level or 0.95)
    base = load_baseline(baseline) if baseline is not None else None
    report = audit_log(log)
    say_truncated(report)
    note = _baseline_space(report, base, across_spaces)
    if chosen is None:
        passed = _legacy_check(report, min_reach_rate, level, base, max_drop, fmt, junit, note)
    else:
        passed = _policy_check(report, chosen, level, base, fmt, junit, note)
    if not passed:
        raise typer.Exit(EXIT_CHECK_FAILED)


def _checkpoint_or_picker(checkpoint: Path, log: Path | None, picker: str | None) -> tuple[Path | None, Path]:
    """(checkpoint, log): ``probe CHECKPOINT LOG``, or ``probe LOG --picker SPEC``."""
    if picker is not None:
        if log is not None:
            fail(f"with --picker, give the log only (not {checkpoint} and {log})", EXIT_USAGE)
        return None, checkpoint
    if log is None:
        fail("give a checkpoint and a log (or a log and --picker module:factory)", EXIT_USAGE)
    return checkpoint, log


def _baseline_space(report, base, across_spaces: bool) -> str:
    """"" when the baseline shares the log's goal space (or there is none); else a refusal, or
    with --across-spaces the note every line carries (hacaudit.audit.gate.goal_space_note)."""
    from dataclasses import asdict

    from hacaudit.audit.gate import goal_space_note

    if base is None or not isinstance((base.report or {}).get("meta"), dict):
        return ""
    return goal_space_note(base.report["meta"], asdict(report.meta), across_spaces=across_spaces,
                           names=("the baseline", "the log"))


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
    from hacaudit.audit.policy import load_policy, parse_rule

    if policy is None and not rules:
        return None, None
    chosen, level = load_policy(policy) if policy is not None else ([], None)
    chosen += [parse_rule(text, question) for text in rules]
    if min_reach_rate is not None:
        chosen.append(parse_rule(f"reach >= {min_reach_rate!r}", "noninferior"))
    if max_drop is not None:
        chosen.append(parse_rule(f"reach drop <= {max_drop!r}", "worse"))
    return chosen, level


def _write_junit(junit, results) -> None:
    from hacaudit.audit.policy import junit_xml

    if junit is None:
        return
    try:
        junit.write_text(junit_xml(results), encoding="utf-8")
    except OSError as e:
        fail(f"cannot write {junit}: {e.strerror or e}", EXIT_WRITE_FAILED)


def _policy_check(report, chosen, level, base, fmt, junit, note: str = "") -> bool:
    from dataclasses import replace

    from hacaudit.audit import to_json_dict
    from hacaudit.audit.policy import evaluate

    results = evaluate(chosen, to_json_dict(report), level, base.report if base else None)
    results = [replace(r, line=r.line + note) for r in results] if note else results
    passed = all(r.passed for r in results)
    _write_junit(junit, results)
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
        for r in results:
            out.print(r.line, soft_wrap=True, markup=False)
    return passed


def _legacy_check(report, min_reach_rate, level, base, max_drop, fmt, junit, note: str = "") -> bool:
    from dataclasses import replace

    from hacaudit.audit import check
    from hacaudit.audit.policy import RuleResult, parse_rule
    from hacaudit.audit.render import check_markdown

    result = check(report, min_reach_rate, level, base, max_drop)
    result = replace(result, reason=result.reason + note) if note else result
    rule = parse_rule(f"reach >= {min_reach_rate!r}", "noninferior")
    _write_junit(junit, [RuleResult(rule, result.passed, result.reason,
                                    result.figures.get("mean"),
                                    result.figures.get("lower_bound"),
                                    int(result.figures.get("episodes") or 0))])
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
    return result.passed


@exit_codes
def compare_cmd(
    a: Path = typer.Argument(..., help="Log A (e.g. the baseline)."),
    b: Path = typer.Argument(..., help="Log B (e.g. the candidate)."),
    confidence: float = typer.Option(0.95, help="Confidence level of the two-sided intervals."),
    fmt: Format = typer.Option(Format.text, "--format", help="text, json, markdown or html."),
    out_path: Path | None = typer.Option(None, "--out", help="Write the json, markdown or html output to this file instead of stdout."),
    across_spaces: bool = typer.Option(False, "--across-spaces", help="Compare two logs of different goal spaces (env, goal dims, thresholds, H) anyway; every line then says so."),
) -> None:
    """The headline figures of two logs side by side: B - A, with Welch-t intervals.

    Intervals are given for per-episode figures (reach rate, return,
    length); pooled figures show the difference only. Two logs of different
    goal spaces (env, goal dims, thresholds, H, reward goals) are refused:
    their figures measure different things.

    Exit codes: 0 ok, 2 usage error, 3 unreadable log, 5 --out cannot be written.
    Goal spaces that differ are a usage error (2), and the line names the fields.
    """
    from dataclasses import asdict

    from hacaudit.audit import audit_log, compare
    from hacaudit.audit.render import comparison_sections

    if not 0.0 < confidence < 1.0:
        fail(f"--confidence must be strictly between 0 and 1, got {confidence:g}", EXIT_USAGE)
    check_out(out_path, fmt)
    ra = audit_log(a)
    rb = audit_log(b)
    say_truncated(ra)
    say_truncated(rb)
    c = compare(ra, rb, confidence, across_spaces=across_spaces)
    data = {"schema": "hacaudit.compare/1", **asdict(c)} if fmt in (Format.json, Format.html) else None
    from hacaudit.audit.html import compare_html

    print_sections(comparison_sections(c), fmt, f"hacaudit compare: A={a} B={b}", data, out_path,
                   compare_html)


@exit_codes
def probe_cmd(
    checkpoint: Path = typer.Argument(..., help="A checkpoint.pt written by hacaudit train (with --picker: the log)."),
    log: Path | None = typer.Argument(None, help="The log whose logged states are probed (eval.mcap or train.mcap)."),
    picker: str | None = typer.Option(None, "--picker", help="module:factory: probe any agent's goal picker (the factory returns propose(state), giving a goal state or (goal state, minimum reward)) in the log's goal space; give the log only."),
    out_path: Path | None = typer.Option(None, "--out", help="Probe log to write (default: RUN.probe.mcap beside the log, where report finds it)."),
    samples: int = typer.Option(200, "--samples", help="Logged states to probe, drawn uniformly from the log's env steps."),
    noise: str = typer.Option("0.25,0.5,1.0", "--noise", help="Noise scales, comma-separated: perturbation std in units of the reach thresholds."),
    seed: int = typer.Option(0, "--seed", help="Seeds the sampling and the noise: the same seed gives the same probe log."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out file."),
) -> None:
    """Probe how much the agent's goals and plans move when a logged state is perturbed.

    The one audit that runs the policy (Appendix D.2), without the env: for
    --samples states drawn from the log, the goal dims are perturbed by
    Gaussian noise of std scale x threshold (each --noise scale; the other
    dims as logged), and the top policy's goal and plan are re-queried.
    The results are written as /probe events into a companion log, which
    hacaudit report RUN.mcap then summarises.

    Example: hacaudit probe runs/x/checkpoint.pt runs/x/eval.mcap
    Any agent: hacaudit probe mine.mcap --picker my_agent:make_picker

    Exit codes: 0 ok, 2 usage error (bad option, output exists, a log and a
    checkpoint of different envs), 3 unreadable log or checkpoint.
    """
    from hacaudit.audit.aggregate import Sensitivity
    from hacaudit.audit.probe import companion_path, parse_noise_scales
    from hacaudit.audit.probe import probe as run_probe
    from hacaudit.audit.render import Section, sensitivity_section, to_rich

    checkpoint, log = _checkpoint_or_picker(checkpoint, log, picker)
    if samples <= 0:
        fail(f"--samples must be positive, got {samples}", EXIT_USAGE)
    if seed < 0:
        fail(f"--seed must be >= 0, got {seed}", EXIT_USAGE)
    outcome = run_probe(checkpoint, log, out_path, samples=samples,
                        noise_scales=parse_noise_scales(noise), seed=seed, overwrite=overwrite, picker=picker)
    if outcome.log_truncated:
        err.print(f"warning: {log} is truncated: sampled from its complete chunks",
                  soft_wrap=True, markup=False)
    acc = Sensitivity()
    for r in outcome.results:
        acc.add(r)
    sens = acc.report(str(outcome.path))
    out.print(f"probed {outcome.samples:,} of {outcome.env_steps:,} logged states at noise "
              f"scales {', '.join(f'{s:g}' for s in outcome.noise_scales)} (threshold units)",
              soft_wrap=True, markup=False)
    sec = sensitivity_section(sens)
    for r in to_rich([Section(sec.title, sec.tables)]):
        out.print(r)
    out.print(f"wrote {outcome.path}", soft_wrap=True, markup=False)
    same = outcome.path.resolve() == companion_path(log).resolve()
    out.print(f"next: hacaudit report {log}" + ("" if same else f" --probe {outcome.path}"),
              soft_wrap=True, markup=False)


def _fig(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "n/a" if v is None else str(v)
