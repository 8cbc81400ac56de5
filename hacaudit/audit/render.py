"""Reports, checks and comparisons as terminal text (rich) and as Markdown.

Both renderings are built from one list of :class:`Section` (titled tables of
strings), so the terminal and the CI job summary always say the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hacaudit.audit.gate import CheckResult, Comparison
from hacaudit.audit.report import Report, Revisions, SensitivityReport, Share, StabilityAtJ
from hacaudit.audit.stats import Distribution

DASH = "—"


@dataclass
class Table:
    headers: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass
class Section:
    title: str
    tables: list[Table] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def pct(x: float | None, digits: int = 1) -> str:
    return DASH if x is None else f"{100 * x:.{digits}f}%"


def num(x: float | None, digits: int = 3) -> str:
    if x is None:
        return DASH
    if isinstance(x, int):
        return f"{x:,}"
    return f"{x:.{digits}f}"


def share(s: Share) -> str:
    return f"{pct(s.share)} ({s.count:,}/{s.total:,})"


def _dist_rows(label: str, d: Distribution, fmt=num) -> list[str]:
    return [label, f"{d.n:,}", fmt(d.mean), fmt(d.median), fmt(d.q1), fmt(d.q3), fmt(d.min), fmt(d.max)]


_DIST_HEADERS = ["", "n", "mean", "median", "q1", "q3", "min", "max"]


def _bar(count: int, top: int, width: int = 24) -> str:
    return "█" * (round(width * count / top) if top else 0)


def report_sections(r: Report) -> list[Section]:
    m = r.meta
    out: list[Section] = []

    log = Section("Log")
    status = "TRUNCATED: only complete episodes are used" if m.truncated else "complete"
    log.tables.append(Table(["", ""], [
        ["file", m.path],
        ["env / kind / seed", f"{m.env_id} / {m.kind} / {m.seed}"],
        ["schema", m.schema_version],
        ["goal dims (thresholds)", ", ".join(f"s[{d}] ({t:g})" for d, t in zip(m.goal_dims, m.thresholds))],
        ["H (steps per goal)", f"{m.H} ({m.H_source})" if m.H is not None else DASH],
        ["complete episodes", f"{m.episodes:,} ({m.env_steps:,} env steps)"],
        ["incomplete episodes (left out)", f"{m.incomplete_episodes:,}"],
        ["log", status],
    ]))
    out.append(log)

    rc = r.reach
    reach = Section("Goal-reach rate (Appendix C)")
    reach.tables.append(Table(_DIST_HEADERS, [_dist_rows("per-episode reach rate", rc.per_episode, pct)]))
    top = max(rc.histogram.counts) if rc.histogram.counts else 0
    edges = rc.histogram.edges
    reach.tables.append(Table(["reach rate", "episodes", ""], [
        [f"{100 * edges[i]:.0f}–{100 * edges[i + 1]:.0f}%", str(c), _bar(c, top)]
        for i, c in enumerate(rc.histogram.counts)
    ], caption="per-episode reach rates (like Figure 8)"))
    rows = [["all goals", share(rc.goals)]]
    rows += [[f"proposer: {k}", share(v)] for k, v in rc.by_proposer.items()]
    rows += [[f"level {k}", share(v)] for k, v in rc.by_level.items()]
    rows += [[f"missed in s[{dm.dim}]", share(dm.missed)] for dm in rc.dims_missed]
    reach.tables.append(Table(["goals", "reached"], rows))
    t = rc.trend
    reach.notes.append(f"trend: first {t.tenth} episodes {pct(t.first_tenth_mean)}, "
                       f"last {t.tenth} {pct(t.last_tenth_mean)}")
    if rc.episodes_without_goals:
        reach.notes.append(f"{rc.episodes_without_goals} episodes without a goal are left out")
    out.append(reach)

    rw = Section("Desired-reward satisfaction")
    rw.tables.append(Table(["", ""], [
        ["reward minimum met", share(r.reward.met)],
        ["margin (collected - desired), mean", num(r.reward.margin.mean)],
        ["margin, median", num(r.reward.margin.median)],
    ]))
    if r.reward.met.total == 0 and r.reach.goals.total:
        rw.notes.append("no goal sets a minimum reward (state-only goals, e.g. the HAC baseline)")
    out.append(rw)

    rel = r.reliability
    sec = Section("Plan reliability (Appendix D.1)")
    sec.tables.append(Table(["goal k", "realised", "evaluated", "share", "censored"], [
        [str(x.k), f"{x.realised:,}", f"{x.evaluated:,}", pct(x.share), f"{x.censored:,}"]
        for x in rel.per_k
    ], caption=f"{rel.plans:,} plans"))
    if rel.plans:
        brk = [[f"breaks at goal {k}", f"{v:,}", pct(v / rel.plans)] for k, v in rel.first_break.items()]
        brk += [["held (every goal realised)", f"{rel.held:,}", pct(rel.held / rel.plans)],
                ["episode ended first (censored)", f"{rel.censored:,}", pct(rel.censored / rel.plans)]]
        sec.tables.append(Table(["where plans break", "plans", "share"], brk))
    if rel.plans_skipped:
        sec.notes.append(f"{rel.plans_skipped:,} plans skipped (their steps could not be lined up)")
    sec.notes.append(f"definition: {rel.definition}")
    out.append(sec)

    st = r.stability
    sec = Section("Plan stability")

    def stab_rows(kind: str, items: tuple[StabilityAtJ, ...]) -> list[list[str]]:
        return [[kind, str(s.j), f"{s.pairs:,}", num(s.mean), pct(s.beyond), num(s.max)] for s in items]

    rows = stab_rows("same goal in force", st.same_goal) + stab_rows("after a goal change", st.goal_change)
    if rows:
        sec.tables.append(Table(["pairs of plans", "goal j", "pairs", "mean dist.", ">= 1 thr.", "max"],
                                rows, caption="distances in threshold units"))
    else:
        sec.notes.append("no consecutive plans under the same or the next goal to compare")

    def rev(label: str, v: Revisions) -> list[str]:
        return [label, f"{v.pairs:,}", num(v.mean), pct(v.beyond)]

    sec.tables.append(Table(["first goal revised", "pairs", "mean dist.", ">= 1 thr."], [
        rev("after a missed goal", st.after_missed_goal),
        rev("after a reached goal", st.after_reached_goal),
        rev("after a state jump", st.after_state_jump),
        rev("steady (same goal, no jump)", st.steady),
    ]))
    sec.notes.append(f"definition: {st.definition}")
    out.append(sec)

    pl = r.plan_length
    sec = Section("Plan length (Appendix E)")
    sec.tables.append(Table(["", ""], [
        ["plans", f"{pl.plans:,}"],
        ["stopped: stabilised", f"{pl.stabilised:,}" + (f" ({pct(pl.stabilised / pl.plans)})" if pl.plans else "")],
        ["stopped: max goals", f"{pl.max_goals:,}"],
        ["mean goals per plan", num(pl.mean, 2)],
    ]))
    if pl.lengths:
        top = max(pl.lengths.values())
        sec.tables.append(Table(["goals", "plans", ""], [
            [str(k), f"{v:,}", _bar(v, top)] for k, v in pl.lengths.items()
        ]))
    out.append(sec)

    out.append(sensitivity_section(r.sensitivity))

    h, te = r.hindsight, r.teacher
    sec = Section("Hindsight and teacher")
    rows = [["goals replaced by a hindsight action", share(h.replaced)]]
    rows += [[f"  proposed by {k}", share(v)] for k, v in h.replaced_by_proposer.items()]
    rows += [
        ["hindsight distance, mean / median / max",
         f"{num(h.distance.mean)} / {num(h.distance.median)} / {num(h.distance.max)}"],
        ["hindsight-goal relabellings", f"{h.hindsight_goals:,}"],
        ["subgoal tests failed", share(h.subgoal_test_failures)],
        ["teacher share of env steps", share(te.teacher)],
    ]
    sec.tables.append(Table(["", ""], rows))
    if te.teacher.count:
        sec.tables.append(Table(["tenth of the log", "steps", "teacher share"], [
            [f"{d.index + 1}", f"{d.first_step:,}–{d.last_step:,}", pct(d.teacher.share)] for d in te.deciles
        ]))
    out.append(sec)

    ep = r.episodes
    sec = Section("Returns and episode lengths")
    sec.tables.append(Table(_DIST_HEADERS, [
        _dist_rows("return", ep.returns, lambda x: num(x, 2)),
        _dist_rows("length", ep.lengths, lambda x: num(x, 1)),
    ]))
    sec.tables.append(Table(["trend", "first 10%", "last 10%", "slope / episode"], [
        ["return", num(ep.return_trend.first_tenth_mean, 2), num(ep.return_trend.last_tenth_mean, 2),
         num(ep.return_trend.slope_per_episode, 4)],
        ["length", num(ep.length_trend.first_tenth_mean, 1), num(ep.length_trend.last_tenth_mean, 1),
         num(ep.length_trend.slope_per_episode, 4)],
    ], caption=f"{ep.return_trend.tenth} episodes at each end"))
    sec.notes.append(f"{ep.terminated:,} terminated, {ep.truncated:,} truncated (time limit or budget)")
    if r.evals.results:
        ev = r.evals
        sec.notes.append(f"{ev.results} EvalResult(s); last: mean return {num(ev.last_mean_return, 2)}, "
                         f"reach {pct(ev.last_mean_reach_rate)}, "
                         f"{'solved' if ev.last_solved else 'not solved'}")
    out.append(sec)
    return out


def sensitivity_section(sv: SensitivityReport) -> Section:
    """Sensitivity figures per noise scale (also printed by ``hacaudit probe``)."""
    sec = Section("Sensitivity (Appendix D.2)")
    if sv.per_scale:
        sec.tables.append(Table(
            ["noise", "probes", "mean / unit", "median / unit", "goal >= 1 thr.", "plan >= 1 thr."],
            [[f"{x.noise_scale:g}", f"{x.n:,}", num(x.per_unit.mean), num(x.per_unit.median),
              share(x.goal_beyond), share(x.plan_beyond)] for x in sv.per_scale],
            caption="noise: std in threshold units; per unit: goal change / perturbation; "
                    ">= 1 thr.: moved beyond the thresholds",
        ))
    sec.notes.append(sv.note)
    if sv.definition:
        sec.notes.append(f"definition: {sv.definition}")
    return sec


def comparison_sections(c: Comparison) -> list[Section]:
    level = f"{c.confidence:.0%}"
    rows = [[row.name, num(row.a), num(row.b), num(row.diff) if row.diff is None else f"{row.diff:+.3f}",
             DASH if row.low is None else f"[{row.low:+.3f}, {row.high:+.3f}]"] for row in c.rows]
    return [Section("Comparison", [Table(["figure", "A", "B", "B - A", f"{level} CI (Welch)"], rows)],
                    notes=[f"A: {c.a}", f"B: {c.b}"])]


# --------------------------------------------------------------------------- renderers


def to_markdown(sections: list[Section], title: str = "") -> str:
    lines: list[str] = []
    if title:
        lines += [f"## {title}", ""]
    for s in sections:
        lines += [f"### {s.title}", ""]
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
        for t in s.tables:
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


def check_markdown(result: CheckResult) -> str:
    icon = "✅" if result.passed else "❌"
    rows = "\n".join(f"| {k} | {v if v is not None else DASH} |" for k, v in result.figures.items())
    return f"### {icon} hacaudit check\n\n{result.reason}\n\n| figure | value |\n|---|---|\n{rows}\n"


__all__ = [
    "Section",
    "Table",
    "check_markdown",
    "comparison_sections",
    "report_sections",
    "sensitivity_section",
    "to_markdown",
    "to_rich",
]
