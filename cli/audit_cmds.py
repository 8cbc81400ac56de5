"""The audit commands: ``report``, ``compare`` and ``probe`` (``check``: check_cmds.py).

Thin wrappers over :mod:`hacaudit.audit`: read the log(s), render, pick the exit code.
"""

from __future__ import annotations

from pathlib import Path

import typer
from hacaudit_cli.audit_output import (
    Format,
    check_out,
    print_sections,
    require_complete_episode,
    require_episodes,
    say_truncated,
    selected_episodes,
)
from hacaudit_cli.terminal import (
    EXIT_USAGE,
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
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out file."),
    plots: Path | None = typer.Option(None, "--plots", help="Also write PNG figures into this folder (needs matplotlib: pip install matplotlib)."),
    probe: Path | None = typer.Option(None, "--probe", help="Read the sensitivity figures from this probe log (hacaudit probe) instead of the log's /probe topic or RUN.probe.mcap."),
    episodes: str | None = typer.Option(None, "--episodes", help="Only these episodes, e.g. 0-4,9: read through the log's index, so a few episodes of a long log are quick. Evaluation results are then left out."),
    full: bool = typer.Option(False, "--full", help="Text: every section (by default the summary, then the details that fit in 120 lines)."),
) -> None:
    """Report how far the agent's goals and plans can be trusted, from the log alone.

    The report opens with its summary: what the run is, whether it is
    solved, and each figure's verdict (trusted, not trusted, not enough
    data, does not apply) with its 95% interval and the bar it was judged
    against (on the one-sided 95% bound, as check --rule judges it).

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

    Exit codes: 0 ok, 2 usage error (or --plots without matplotlib,
    --episodes matching no episode of the log, or --out exists and no
    --overwrite), 3 unreadable log or --probe
    log (missing, not MCAP, not a hacaudit log, unknown schema version, a
    probe log of another env), 5 --out cannot be written.
    """
    from hacaudit.audit import audit_log, to_json_dict
    from hacaudit.audit.render.plots import matplotlib_available, write_plots
    from hacaudit.audit.render.text import report_sections

    if plots is not None and not matplotlib_available():
        fail("--plots needs matplotlib, which is not installed: pip install matplotlib "
             "(or the 'plots' extra of hacaudit)", EXIT_USAGE)
    check_out(out_path, fmt, overwrite)
    selected = selected_episodes(log, episodes)
    report = audit_log(log, probe=probe, companion=True, episodes=selected)
    if selected is not None and report.meta.episodes == 0:
        from hacaudit.recording import LogReader
        from hacaudit.recording.reader import check_episodes

        check_episodes(LogReader(log), selected)  # a log without an index: raises, naming its range
    require_episodes(report)
    say_truncated(report)
    if report.sensitivity.problem:
        err.print(f"warning: {report.sensitivity.note}", soft_wrap=True, markup=False)
    from hacaudit.audit.render.html import report_html

    title = f"hacaudit report: {log}" + (f" (episodes {episodes})" if episodes else "")
    print_sections(report_sections(report), fmt, title,
                   to_json_dict(report) if fmt in (Format.json, Format.html) else None,
                   out_path, report_html, summary_first=report.summary is not None, full=full,
                   more=f"hacaudit report {log}" + (f" --episodes {episodes}" if episodes else "") + " --full")
    if plots is not None:
        try:
            paths = write_plots(report, plots)
        except OSError as e:
            fail(f"cannot write figures to {plots}: {e.strerror or e}", EXIT_USAGE)
        err.print(f"wrote {len(paths)} figures to {plots}")


@exit_codes
def _checkpoint_or_picker(checkpoint: Path, log: Path | None, picker: str | None) -> tuple[Path | None, Path]:
    """(checkpoint, log): ``probe CHECKPOINT LOG``, or ``probe LOG --picker SPEC``."""
    if picker is not None:
        if log is not None:
            fail(f"with --picker, give the log only (not {checkpoint} and {log})", EXIT_USAGE)
        return None, checkpoint
    if log is None:
        fail("give a checkpoint and a log (or a log and --picker module:factory)", EXIT_USAGE)
    return checkpoint, log


@exit_codes
def compare_cmd(
    a: Path = typer.Argument(..., help="Log A (e.g. the baseline)."),
    b: Path = typer.Argument(..., help="Log B (e.g. the candidate)."),
    confidence: float = typer.Option(0.95, help="Confidence level of the two-sided intervals."),
    fmt: Format = typer.Option(Format.text, "--format", help="text, json, markdown or html."),
    out_path: Path | None = typer.Option(None, "--out", help="Write the json, markdown or html output to this file instead of stdout."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out file."),
    across_spaces: bool = typer.Option(False, "--across-spaces", help="Compare two logs of different goal spaces (env, goal dims, thresholds, H) anyway; every line then says so."),
) -> None:
    """The figures of two logs side by side: B - A, with its interval where it has one.

    One row per row the figure modules declare: Welch-t intervals for
    per-episode samples (return, length), normal ones from the two standard
    errors for shares and means (reach, plan reliability, horizon); medians
    and plain counts show the difference only. Two logs of different
    goal spaces (env, goal dims, thresholds, H, reward goals) are refused:
    their figures measure different things.

    Exit codes: 0 ok, 2 usage error (or --out exists and no --overwrite),
    3 unreadable log, 5 --out cannot be written. Goal spaces that differ are
    a usage error (2), and the line names the fields.
    """
    from dataclasses import asdict

    from hacaudit.audit import audit_log, compare
    from hacaudit.audit.gate.text import comparison_sections

    if not 0.0 < confidence < 1.0:
        fail(f"--confidence must be strictly between 0 and 1, got {confidence:g}", EXIT_USAGE)
    check_out(out_path, fmt, overwrite)
    ra = audit_log(a)
    rb = audit_log(b)
    require_episodes(ra)
    require_episodes(rb)
    say_truncated(ra)
    say_truncated(rb)
    c = compare(ra, rb, confidence, across_spaces=across_spaces)
    data = {"schema": "hacaudit.compare/1", **asdict(c)} if fmt in (Format.json, Format.html) else None
    from hacaudit.audit.render.html import compare_html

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
    from hacaudit.audit.engine.aggregate import Sensitivity
    from hacaudit.audit.render.text import Section, sensitivity_section, to_rich
    from hacaudit.runs.probe import companion_path, parse_noise_scales
    from hacaudit.runs.probe import probe as run_probe

    checkpoint, log = _checkpoint_or_picker(checkpoint, log, picker)
    if samples <= 0:
        fail(f"--samples must be positive, got {samples}", EXIT_USAGE)
    if not 0 <= seed <= 2**32 - 1:
        fail(f"--seed must be a whole number from 0 to {2**32 - 1:,}, got {seed}", EXIT_USAGE)
    scales = parse_noise_scales(noise)
    require_complete_episode(log)
    outcome = run_probe(checkpoint, log, out_path, samples=samples, noise_scales=scales, seed=seed,
                        overwrite=overwrite, picker=picker)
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
