"""Reports as terminal text (rich) and as Markdown.

Both renderings are built from one list of :class:`Section` (titled tables of
strings), so the terminal and the CI job summary always say the same thing.
"""

from __future__ import annotations

from hacaudit.audit.engine.figures import FIGURES, LATE_FIGURES, declared_sentences
from hacaudit.audit.engine.figures.sensitivity import Sensitivity
from hacaudit.audit.engine.report import Report, SensitivityReport, to_json_dict
from hacaudit.audit.engine.tables import (
    DASH,
    Section,
    Table,
    est_share,
    interval_end,
    named_dims,
    num,
    pct,
    share_ci,
)


def headline_section(r: Report) -> Section:
    """The reach rate both ways: all the agent's goals, and those not satisfied at proposal."""
    sec = Section("Headline")
    d = r.reach.per_episode
    ci = r.reach.per_episode_ci
    interval = f" [{interval_end(ci.low)}, {interval_end(ci.high)}]" if ci is not None and ci.enough else ""
    rows = [["agent's goals reached, mean per episode", f"{pct(d.mean)}{interval} ({d.n:,} episodes)"]]
    agent = r.goal_lead.by_proposer.get("agent")
    if agent is not None:
        rows += [["agent's goals reached (pooled)", est_share(agent.reach_all)],
                 ["non-trivial agent goals reached (pooled)", est_share(agent.reach_nontrivial)],
                 ["agent goals satisfied at proposal", est_share(agent.trivial)]]
    sec.tables.append(Table(["", "value [interval] (n)"], rows))
    if r.reach.per_episode_teacher.n:
        t = r.reach.per_episode_teacher
        sec.notes.append(f"teacher goals (not in the headline): {pct(t.mean)} reached, mean per "
                         f"episode ({t.n:,} episodes)")
    return sec


def summary_section(r: Report) -> Section:
    """The verdict that opens the report (:mod:`hacaudit.audit.engine.summary`): what the run is in
    the title, one row per figure against its bar, then whether it is solved."""
    from hacaudit.audit.engine.summary import counts_line, legend_line, solved_line

    s = r.summary
    sec = Section(f"Summary: {s.run}", notes=[solved_line(s), counts_line(s), legend_line()])
    rows = []
    for v in s.verdicts:
        value = (f"{pct(v.value)} [{interval_end(v.low)}, {interval_end(v.high)}]"
                 if v.value is not None else DASH)
        own = "*" if v.bar_from.startswith("the run") else ""
        rows.append([v.status, v.label, value, f"n={v.n:,}", f"{'≥' if v.op == '>=' else '≤'} {pct(v.bar, 0)}{own}"])
    sec.tables.append(Table(["verdict", "figure", "value [95% interval]", "n", "bar"], rows, plain=True))
    return sec


def _named_dims(sections: list[Section], env_id: str, goal_space: dict | None = None) -> list[Section]:
    """Every ``s[i]`` of the sections' text written with the dim's name: the log's goal space's,
    else the env spec's (``vx (s[1])``; :func:`~hacaudit.audit.engine.tables.dim_label`)."""
    def named(text: str) -> str:
        return named_dims(text, env_id, goal_space)

    for sec in sections:
        sec.lead = named(sec.lead)
        sec.notes = [named(n) for n in sec.notes]
        for t in sec.tables:
            t.rows = [[named(c) for c in row] for row in t.rows]
    return sections


def _goal_space_text(gs: dict | None) -> str:
    if not gs:
        return DASH
    if gs.get("source") != "log":
        return "not in the log: RunStarted's goal dims and thresholds, its config's H"
    names = ", ".join(gs.get("goal_dim_names") or ()) or "unnamed dims"
    kind = "goals carry a minimum reward" if gs.get("reward_goals") else "state-only goals"
    return f"from the log: {names}; {kind}"


def log_notes(m) -> list[str]:
    """What the audit inferred about the log and which of its claims it corrected: one line each."""
    notes = []
    gs = m.goal_space or {}
    if gs.get("source") == "inferred":
        notes.append("goal space: not in the log (schema < 1.6 or another writer): goal dims and "
                     "thresholds from RunStarted, rest dims from its config")
    if m.H_source == "inferred":
        notes.append(f"H = {m.H} inferred once over the whole log (its longest goal window): the log "
                     "gives no H")
    notes += [f"warning: {c['message']}" for c in m.corrections]
    return notes


def report_sections(r: Report) -> list[Section]:
    """The report's sections: the summary first (when the report has one), then the details."""
    m = r.meta
    out: list[Section] = [summary_section(r)] if r.summary is not None else []

    log = Section("Log")
    status = "TRUNCATED: only complete episodes are used" if m.truncated else "complete"
    log.tables.append(Table(["", ""], [
        ["file", m.path],
        ["env / kind / seed", f"{m.env_id} / {m.kind} / {m.seed}"],
        ["schema", m.schema_version],
        ["goal dims (thresholds)", ", ".join(f"s[{d}] ({t:g})" for d, t in zip(m.goal_dims, m.thresholds))],
        ["H (steps per goal)", f"{m.H} ({m.H_source})" if m.H is not None else DASH],
        ["goal space", _goal_space_text(m.goal_space)],
        ["complete episodes", f"{m.episodes:,} ({m.env_steps:,} env steps)"],
        ["incomplete episodes (left out)", f"{m.incomplete_episodes:,}"],
        ["log", status],
    ]))
    log.notes += log_notes(m)
    out.append(log)

    out.append(headline_section(r))
    said = dict(declared_sentences(to_json_dict(r)))

    def led(cls, secs: list[Section]) -> list[Section]:  # the figure's sentence opens its first section
        if secs and said.get(cls.name):
            secs[0].lead = said[cls.name]
        return secs

    for cls in FIGURES:
        out += led(cls, cls().sections(getattr(r, cls.name)))
    out += led(Sensitivity, [sensitivity_section(r.sensitivity)])
    for cls in LATE_FIGURES:
        out += led(cls, cls().sections(getattr(r, cls.name)))
    if r.evals.results:
        ev = r.evals
        confirming = f", {ev.confirmations} of them confirming" if ev.confirmations else ""
        last = "last (a confirmation, on fresh episodes)" if ev.last_confirmation else "last"
        out.append(Section("Evaluations during training", notes=[
            f"{ev.results} EvalResult(s){confirming}; {last}: mean return {num(ev.last_mean_return, 2)}, "
            f"reach {pct(ev.last_mean_reach_rate)}, {'solved' if ev.last_solved else 'not solved'}"
            + (f" (missed: {'; '.join(ev.last_missed)})" if ev.last_missed else "")]))
    return _named_dims(out, m.env_id, m.goal_space)


def sensitivity_section(sv: SensitivityReport) -> Section:
    """Sensitivity figures per noise scale (also printed by ``hacaudit probe``)."""
    sec = Section("Sensitivity (Appendix D.2)")
    if sv.per_scale:
        sec.tables.append(Table(
            ["noise", "probes", "mean / unit", "median / unit", "goal >= 1 thr."],
            [[f"{x.noise_scale:g}", f"{x.n:,}", num(x.per_unit.mean), num(x.per_unit.median),
              share_ci(x.goal_beyond)] for x in sv.per_scale],
            caption="noise: std in threshold units; per unit: goal change / perturbation; "
                    ">= 1 thr.: moved beyond the thresholds",
        ))
        sec.tables.append(Table(
            ["noise", "plan >= 1 thr.", "length changed", "reward change, median"],
            [[f"{x.noise_scale:g}", share_ci(x.plan_beyond),
              share_ci(x.length_changed) if x.length_changed and x.length_changed.total else DASH,
              num(x.reward_change.median, 2) if x.reward_change else DASH] for x in sv.per_scale],
            caption="a plan moved when a goal both have moved >= 1 threshold or the lengths differ; "
                    "95% Wilson intervals, probes as independent draws",
        ))
    sec.notes.append(sv.note)
    if sv.definition:
        sec.notes.append(f"definition: {sv.definition}")
    return sec


# --------------------------------------------------------------------------- renderers


def to_markdown(sections: list[Section], title: str = "") -> str:
    lines: list[str] = []
    if title:
        lines += [f"## {title}", ""]
    for s in sections:
        lines += [f"### {s.title}", ""]
        if s.lead:
            lines += [s.lead, ""]
        for t in s.tables:
            if t.caption:
                lines += [f"*{t.caption}*", ""]
            heads = [h or " " for h in t.headers]
            lines.append("| " + " | ".join(heads) + " |")
            lines.append("|" + "|".join("---" for _ in heads) + "|")
            for row in t.rows:
                lines.append("| " + " | ".join(c.replace("|", "\\|") or " " for c in row) + " |")
            lines.append("")
        for n in s.notes:
            lines += [f"- {n}"]
        if s.notes:
            lines.append("")
    return "\n".join(lines)


def to_rich(sections: list[Section]) -> list:
    """rich renderables (one per table or note), to print on a Console."""
    from rich import box
    from rich.table import Table as RichTable
    from rich.text import Text

    out: list = []
    for s in sections:
        out.append(Text(s.title, style="bold cyan"))
        if s.lead:
            out.append(Text(f"  {s.lead}"))
        for t in s.tables:
            if t.plain:  # fixed columns, one line per row: never wrapped inside a cell
                widths = [max(len(c) for c in col) for col in zip(*t.rows)] if t.rows else []
                for row in t.rows:
                    out.append(Text("  " + "  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip(),
                                    style="bold red" if row[0] == "not trusted" else ""))
                continue
            show_header = any(t.headers)
            rt = RichTable(box=box.SIMPLE if show_header else None, show_header=show_header,
                           caption=t.caption or None, pad_edge=False)
            for i, h in enumerate(t.headers):
                rt.add_column(h, justify="left" if i == 0 else "right" if show_header else "left")
            for row in t.rows:
                rt.add_row(*row)
            out.append(rt)
        for n in s.notes:
            out.append(Text(f"  {n}", style="dim"))
        out.append(Text(""))
    return out


__all__ = [
    "Section",
    "Table",
    "report_sections",
    "sensitivity_section",
    "to_markdown",
    "to_rich",
]
