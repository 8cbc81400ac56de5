"""A report (or a comparison) as one self-contained HTML file.

:func:`report_html` renders the JSON document of ``hacaudit report --format json``
(the dict of :func:`hacaudit.audit.to_json_dict`), :func:`compare_html` that of
``hacaudit compare --format json``. The renderer reads the document, never the
report's classes, and is generic:

* every top-level key becomes a section with an anchor, in the document's order,
  listed in the table of contents; a ``definition`` string is shown under its title;
* shapes it recognises get a figure, wherever they are: ``{"edges", "counts"}`` a
  histogram, a summary of a sample (``n``, ``min``, ``q1``, ``median``, ``q3``,
  ``max``) a box plot, a list of rows with a ``share`` (or a ``mean``) a bar chart
  by its first field, a map of values or names to counts a bar chart of the counts;
* everything else is a plain table (nested keys as dotted names, lists of rows
  as tables), so sections and figures added to the report later appear without
  editing this module.

The summary at the top is the report's own (its ``summary``: each figure's verdict with its
95% interval and bar, and whether the run is solved), then each figure's one-line summary
(its ``sentence``, :mod:`hacaudit.audit.engine.figures`, the words the text and Markdown reports
print), each linked to its section. Every bar chart draws each bar's 95% interval, and the
bar a verdict judges it against where there is one.

The file has no script, loads nothing (figures are inline SVG, fonts are the
reader's own) and has a print style sheet.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from hacaudit.audit.engine.summary import SOLVED_BY
from hacaudit.audit.engine.tables import interval_end, named_dims
from hacaudit.audit.render.html_format import (
    ABOUT,
    esc,
    fmt_num,
    fmt_pct,
    human,
    interval_text,
    is_interval,
    is_num,
    is_summary,
    point_of,
    section_title,
    slug,
)
from hacaudit.audit.render.html_svg import (
    bar_chart,
    box_plot,
    count_errors,
    interval_plot,
    mean_error,
    row_error,
    verdict_bars,
)


class _Figures:
    """Collects the figures of one section; each gets an id and a caption."""

    def __init__(self, section: str) -> None:
        self.section = section
        self.items: list[str] = []
        self.ids: list[str] = []
        self.drawn: set[str] = set()  # the charts' bodies: the same data is drawn once

    def add(self, name: str, svg: str, caption: str) -> None:
        body = svg.split(">", 1)[1] if ">" in svg else svg
        body = body.split("</title>", 1)[-1]  # the data, not the title it was given
        if not svg or body in self.drawn:
            return
        self.drawn.add(body)
        fid = slug("fig", self.section, name)
        if fid in self.ids:
            fid = f"{fid}-{len(self.ids)}"
        self.ids.append(fid)
        self.items.append(f'<figure id="{fid}" class="figure" data-figure="{esc(fid)}">{svg}'
                          f"<figcaption>{esc(caption)}</figcaption></figure>")


def _is_hist(v: Any) -> bool:
    return isinstance(v, dict) and isinstance(v.get("edges"), list) and isinstance(v.get("counts"), list) \
        and len(v["edges"]) == len(v["counts"]) + 1


def _counts(v: Any) -> bool:
    """A map of values or names to counts (``{"1": 405, "2": 233}``, ``{"came_true": 7}``)."""
    return isinstance(v, dict) and bool(v) and all(
        isinstance(x, int) and not isinstance(x, bool) for x in v.values())


def _count_keys(v: dict[str, int]) -> list[str]:
    """Integer keys in numeric order, names in the document's order."""
    try:
        return sorted(v, key=int)
    except ValueError:
        return list(v)


def _rows(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(r, dict) for r in v)


def _flat(d: dict[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and v and not is_summary(v) and not _is_hist(v) and not _counts(v) \
                and set(v) != {"count", "total", "share"} and not is_interval(v):
            yield from _flat(v, name + ".")
        else:
            yield name, v


def _value(v: Any) -> str:
    if is_interval(v):
        return interval_text(v)
    if isinstance(v, dict) and set(v) == {"count", "total", "share"}:
        return f"{fmt_pct(v['share'])} ({fmt_num(v['count'])} of {fmt_num(v['total'])})"
    if is_summary(v):
        if _degenerate(v):
            return f"every one of the {fmt_num(v['n'])} values is {fmt_num(v['min'])}" if v.get("n") else "none"
        return (f"mean {fmt_num(v.get('mean'))}, median {fmt_num(v['median'])} "
                f"(quartiles {fmt_num(v['q1'])} to {fmt_num(v['q3'])}), range {fmt_num(v['min'])} to "
                f"{fmt_num(v['max'])}, n = {fmt_num(v['n'])}")
    if isinstance(v, list) and all(not isinstance(x, (dict, list)) for x in v):
        return ", ".join(fmt_num(x) for x in v) if v else "—"
    if _counts(v):
        return esc(", ".join(f"{k.replace('_', ' ')}: {fmt_num(v[k])}" for k in _count_keys(v)))
    if isinstance(v, (dict, list)):
        return f'<code>{esc(v)}</code>'
    return esc(fmt_num(v))


def _degenerate(v: dict[str, Any]) -> bool:
    """A distribution with no spread (or no values): a number, not a box."""
    return not v.get("n") or v.get("min") == v.get("max")


def _dim(v: Any) -> str:
    """A state dim as the page writes it before naming it (``s[1]``; -1: the reward half)."""
    return "the reward" if v == -1 else f"s[{v}]"


def _cell(column: str, v: Any) -> str:
    return esc(_dim(v)) if column == "dim" and isinstance(v, int) else _value(v)


def _table_of_rows(rows: list[dict[str, Any]], caption: str = "") -> str:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    head = "".join(f"<th>{esc(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_cell(c, r.get(c))}</td>" for c in cols) + "</tr>" for r in rows)
    cap = f"<caption>{esc(caption)}</caption>" if caption else ""
    return f'<table class="rows">{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _row_metrics(rows: list[dict[str, Any]]) -> list[tuple[str, Callable[[dict], Any]]]:
    """The columns of ``rows`` worth a bar chart: shares (plain, or count/total/share), then means."""
    out: list[tuple[str, Callable[[dict], Any]]] = []
    keys = list(rows[0])
    for k in keys:
        vals = [r.get(k) for r in rows]
        if f"{k}_ci" in keys:  # the same share with its interval: drawn there, with its error bars
            continue
        if k in ("share", "beyond") and any(is_num(x) for x in vals) and all(is_num(x) or x is None for x in vals):
            out.append((k, lambda r, k=k: r.get(k)))
        elif all(isinstance(x, dict) and set(x) == {"count", "total", "share"} for x in vals):
            out.append((k, lambda r, k=k: r[k].get("share")))
        elif all(is_interval(x) and x.get("kind") == "share" for x in vals):
            out.append((f"{k}-share", lambda r, k=k: point_of(r[k])))
    if not out and "mean" in keys and all(is_num(r.get("mean")) or r.get("mean") is None for r in rows):
        out.append(("mean", lambda r: r.get("mean")))
    return out


def _row_key(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _generic(section: str, data: Any, figs: _Figures, bars: dict[tuple[str, str, str], float] | None = None) -> str:
    """Tables for anything, plus the figures whose shape is recognised; ``bars`` (of
    :func:`verdict_bars`) draws the bar a verdict judges a charted share against."""
    bars = bars or {}
    if not isinstance(data, dict):
        return f'<table class="kv"><tr><th>{esc(section)}</th><td>{_value(data)}</td></tr></table>'
    kv, tables = [], []
    for name, v in _flat(data):
        if name.endswith("definition") and isinstance(v, str):
            continue
        label = human(name)
        if _is_hist(v):
            e, c = v["edges"], v["counts"]
            figs.add(name, bar_chart(f"{section_title(section)}: {label}", [f"{a:g}" for a in e[:-1]],
                                     c, y_label="count", x_label=f"{label} (bin start)", errors=count_errors(c)),
                     f"{section_title(section)}: {label} ({len(c)} bins, {fmt_num(sum(c))} in all; error bars: "
                     "each count's 95% interval).")
            kv.append((label, ", ".join(f"{fmt_num(a)}: {fmt_num(n)}" for a, n in zip(e[:-1], c))))
            continue
        if is_summary(v) and not _degenerate(v):
            figs.add(name, box_plot(f"{section_title(section)}: {label}", v, label),
                     f"{section_title(section)}: distribution of {label}.")
        if _counts(v) and len(v) > 1 and any(v.values()):
            keys = _count_keys(v)
            figs.add(name, bar_chart(f"{section_title(section)}: {label}", [k.replace("_", " ") for k in keys],
                                     [v[k] for k in keys], y_label="count", x_label=label,
                                     errors=count_errors([v[k] for k in keys])),
                     f"{section_title(section)}: {label}, count of each (error bars: its 95% interval).")
        if _rows(v):
            first = next(iter(v[0]))
            for metric, get in _row_metrics(v)[:3]:
                if metric == first or not any(is_num(get(r)) and get(r) for r in v):  # nothing to draw
                    continue
                is_share = metric != "mean"
                metric_label = metric.removesuffix("-share")
                rows_n = next((k for k in ("n", "total", "probes") if all(is_num(r.get(k)) for r in v)), None)
                errors = [row_error(r, metric_label, rows_n) if is_share else mean_error(r) for r in v]
                marks = [bars.get((section, metric_label, _row_key(r.get(first)))) for r in v]
                barred = " and the bar its verdict is judged against (dashed)" if any(m is not None for m in marks) else ""
                figs.add(f"{name}-{metric}", bar_chart(
                    f"{section_title(section)}: {label}, {metric_label.replace('_', ' ')}",
                    [_dim(r.get(first)) if first == "dim" else str(r.get(first)) for r in v],
                    [get(r) for r in v], y_label=metric_label.replace("_", " "), x_label=first.replace("_", " "),
                    ymax=1.0 if is_share else None, share=is_share, errors=errors, thresholds=marks),
                    f"{section_title(section)}: {metric_label.replace('_', ' ')} per {first.replace('_', ' ')} ({label}); "
                    f"error bars: the 95% interval{barred}.")
            tables.append(_table_of_rows(v, label))
            continue
        kv.append((label, _value(v) if not (isinstance(v, str)) else esc(v)))
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{v}</td></tr>" for k, v in kv)
    return (f'<table class="kv">{rows}</table>' if rows else "") + "".join(tables)


# --------------------------------------------------------------------------- the summary
# --------------------------------------------------------------------------- the page
_CSS = """
:root{--fg:#1d2330;--muted:#5b6475;--line:#d9dde5;--bar:#3d6fb6;--good:#1d7a46;--doubtful:#a86a00;--poor:#b3261e;--bg:#fff}
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",Arial,sans-serif;color:var(--fg);background:var(--bg);margin:0 auto;max-width:980px;padding:24px 28px 60px;line-height:1.45}
h1{font-size:1.6em;margin:.2em 0}h2{font-size:1.25em;margin:1.6em 0 .4em;border-bottom:2px solid var(--line);padding-bottom:.2em}
.meta{color:var(--muted);font-size:.92em}
nav.toc{border:1px solid var(--line);border-radius:6px;padding:8px 14px;margin:14px 0;font-size:.92em;display:flex;flex-wrap:wrap;gap:4px 16px}
nav.toc a{white-space:nowrap}
a{color:#2351a0}
.summary li{margin:.35em 0;list-style:none}.summary ul{padding-left:0}
.badge{display:inline-block;min-width:6.2em;text-align:center;border-radius:4px;padding:0 6px;margin-right:8px;font-size:.82em;font-weight:600;color:#fff}
.badge.good{background:var(--good)}.badge.doubtful{background:var(--doubtful)}.badge.poor{background:var(--poor)}.badge.none,.badge.info{background:#7b8494}
.definition{color:var(--muted);font-style:italic;margin:.2em 0 .8em}
table{border-collapse:collapse;margin:.6em 0 1em;font-size:.88em;width:100%}
th,td{border-bottom:1px solid var(--line);padding:3px 8px;text-align:left;vertical-align:top}
table.kv th{width:34%;font-weight:600;color:#394254}
table.rows caption{text-align:left;font-weight:600;padding:4px 0;color:#394254}
table.rows td{font-variant-numeric:tabular-nums}
figure{margin:10px 0 18px;page-break-inside:avoid;break-inside:avoid}
figcaption{color:var(--muted);font-size:.85em}
svg{max-width:100%;height:auto;font-family:inherit}
svg .grid{stroke:#e7e9ee}svg .tick{font-size:10px;fill:#4a5263}svg .label{font-size:11px;fill:#394254}
svg .bar{fill:var(--bar)}svg .box{fill:#cfe0f7;stroke:var(--bar)}svg .median{stroke:#1d2330;stroke-width:2}
svg .whisker{stroke:#7b8494}svg .mean{fill:var(--poor)}svg .zero{stroke:#7b8494;stroke-dasharray:3 3}
svg .err{stroke:#1d2330;stroke-width:1.5;fill:none}svg .threshold{stroke:var(--poor);stroke-width:2;stroke-dasharray:5 3}
svg .ci{stroke:var(--bar);fill:var(--bar);stroke-width:2}svg .ci-diff{stroke:var(--poor);fill:var(--poor);stroke-width:2}
.back{font-size:.8em;margin-left:8px;font-weight:400}
code{font-size:.85em;word-break:break-all}
footer{margin-top:40px;color:var(--muted);font-size:.8em}
@media print{
 body{max-width:none;padding:0;font-size:10.5pt}
 nav.toc,.back{display:none}
 a{color:inherit;text-decoration:none}
 h2{break-after:avoid;page-break-after:avoid}
 section{break-inside:auto}
 table,figure{break-inside:avoid;page-break-inside:avoid}
 .badge{border:1px solid #000;color:#000!important;background:none!important}
}
"""


def _page(title: str, subtitle: str, summary_html: str, sections: list[tuple[str, str, str]]) -> str:
    toc = "".join(f'<a href="#{sid}">{esc(t)}</a>' for sid, t, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{esc(t)} <a class="back" href="#top">back to the top</a></h2>{inner}</section>'
        for sid, t, inner in sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>"
            f'<header id="top"><h1>{esc(title)}</h1><div class="meta">{subtitle}</div></header>'
            f'<nav class="toc" aria-label="Sections"><a href="#summary">Summary</a>{toc}</nav>'
            f"{summary_html}{body}"
            "<footer>Written by hacaudit from the log alone. Every figure here is recomputed from the "
            "MCAP file.</footer></body></html>\n")


def report_html(doc: dict[str, Any], title: str = "hacaudit report") -> str:
    """The HTML page of a report document (``hacaudit report --format json``)."""
    meta = doc.get("meta") if isinstance(doc.get("meta"), dict) else {}
    subtitle = " · ".join(esc(x) for x in (
        meta.get("path"), meta.get("env_id"), meta.get("kind") and f"{meta.get('kind')} log",
        is_num(meta.get("episodes")) and f"{fmt_num(meta['episodes'])} episodes",
        is_num(meta.get("env_steps")) and f"{fmt_num(meta['env_steps'])} env steps",
        meta.get("truncated") and "TRUNCATED: complete episodes only",
        doc.get("schema")) if x)
    sections = []
    bars = verdict_bars(doc)
    for key, data in doc.items():
        if key in ("schema", "summary"):  # the summary opens the page
            continue
        figs = _Figures(key)
        tables = _generic(key, data, figs, bars)
        definition = data.get("definition") if isinstance(data, dict) else None
        about = definition or ABOUT.get(key, "")
        intro = f'<p class="definition">{esc(about)}</p>' if about else ""
        sections.append((slug(key), section_title(key), intro + "".join(figs.items) + tables))
    # Each area in a sentence, as context: the verdicts are the table above it, decided as
    # the text report and check --rule decide them (hacaudit/audit/engine/summary.py).
    from hacaudit.audit.engine.figures import declared_sentences

    lis = "".join(f'<li><span class="badge info">context</span>{esc(text)} '
                  f'<a href="#{slug(sec)}">{esc(section_title(sec))}</a></li>' for sec, text in declared_sentences(doc))
    summary_html = (f'<section id="summary"><h2>Summary: can the explanations be trusted?</h2>'
                    f'{_verdicts_html(doc.get("summary"))}<ul class="summary">{lis}</ul></section>')
    page = _page(title, subtitle, summary_html, sections)
    return named_dims(page, str(meta.get("env_id") or ""), meta.get("goal_space"))


_BADGE = {"trusted": "good", "not trusted": "poor", "not enough data": "doubtful", "does not apply": "none"}


def _verdicts_html(s: Any) -> str:
    """The report's verdicts (its ``summary``): a count of each verdict, then one row per
    figure with its 95% interval, its n, its bar and its verdict."""
    if not isinstance(s, dict) or not isinstance(s.get("verdicts"), list):
        return ""
    vs = [v for v in s["verdicts"] if isinstance(v, dict)]
    counts = " · ".join(f'<span class="badge {_BADGE.get(st, "none")}">{n} {esc(st)}</span>'
                        for st in _BADGE if (n := sum(v.get("status") == st for v in vs)))
    rows = "".join(
        f'<tr><td><span class="badge {_BADGE.get(v.get("status"), "none")}">{esc(v.get("status"))}</span></td>'
        f'<td>{esc(v.get("label"))}</td>'
        f'<td>{fmt_pct(v.get("value"))}' + (f' [{interval_end(v["low"])}, {interval_end(v["high"])}]'
                                           if is_num(v.get("low")) and is_num(v.get("high")) else "")
        + f'</td><td>{fmt_num(v.get("n"))}</td>'
        f'<td>{"≥" if v.get("op") == ">=" else "≤"} {fmt_pct(v.get("bar"))} ({esc(v.get("bar_from"))})</td></tr>'
        for v in vs)
    shown = [v for v in vs if is_num(v.get("value"))]
    chart = bar_chart("Each figure against its bar", [str(v.get("label")) for v in shown],
                      [v["value"] for v in shown], y_label="share", ymax=1.0, share=True,
                      errors=[(v.get("low"), v.get("high")) for v in shown],
                      thresholds=[v.get("bar") for v in shown]) if shown else ""
    figure = (f'<figure id="fig-summary" class="figure" data-figure="fig-summary">{chart}<figcaption>Each '
              "figure's value with its 95% interval (error bar) and the bar it is judged against (dashed)."
              "</figcaption></figure>") if chart else ""
    solved = s.get("solved")
    head = f"solved ({SOLVED_BY}):"
    said = (f"{head} not known (no evaluation result in the log)" if solved is None else
            f"{head} yes" if solved else f"{head} no; missed " + "; ".join(map(str, s.get("missed") or [])))
    return (f'<p class="meta">{esc(s.get("run"))}.</p><p class="solved">{esc(said)}</p><p class="counts">{counts}</p>'
            '<table class="rows verdicts"><tr><th>verdict</th><th>figure</th><th>value [95% interval]</th>'
            f'<th>n</th><th>bar</th></tr>{rows}</table>{figure}<p class="definition">Verdicts are judged on the '
            'one-sided 95% bound against the bar (the lower bound where higher is better), as '
            '<code>hacaudit check --rule</code> decides; the bar is the run\'s own where its config sets one. '
            '"solved" is the trainer\'s rule instead: the run\'s own bars on point estimates, so a solved run '
            'can still have figures that are not trusted.</p>')


def compare_html(doc: dict[str, Any], title: str = "hacaudit compare") -> str:
    """The HTML page of a comparison document (``hacaudit compare --format json``)."""
    rows = [r for r in doc.get("rows") or [] if isinstance(r, dict)]
    conf = doc.get("confidence")
    subtitle = f"A = {esc(doc.get('a', ''))} · B = {esc(doc.get('b', ''))} · {esc(doc.get('schema', ''))}"
    figs = _Figures("differences")
    figs.add("intervals", interval_plot("B − A with intervals", rows),
             f"B − A per figure with its {fmt_pct(conf) if is_num(conf) else ''} interval, where it has one.")
    differ = [r for r in rows if is_num(r.get("low")) and is_num(r.get("high")) and (r["low"] > 0 or r["high"] < 0)]
    tested = [r for r in rows if is_num(r.get("low")) and is_num(r.get("high"))]
    verdict = "good" if not differ else "doubtful"
    text = (f"B differs from A in {len(differ)} of the {len(tested)} figures that have an interval"
            + (f" ({', '.join(str(r.get('name')) for r in differ)})" if differ else "")
            + f"; {len(rows) - len(tested)} more are compared without one.")
    summary_html = (f'<section id="summary"><h2>Summary</h2><ul class="summary"><li><span class="badge {verdict}">'
                    f'{"same" if verdict == "good" else "differs"}</span>{esc(text)} '
                    f'<a href="#differences">Differences</a></li></ul></section>')
    sections = [("differences", "Differences (B − A)",
                 '<p class="definition">Each figure of A and of B, B − A, and its interval at the given '
                 'confidence where the figure has one: Welch\'s t for per-episode samples, the normal interval '
                 'of the two standard errors for shares and means (episodes as clusters).</p>'
                 + "".join(figs.items) + (_table_of_rows(rows) if rows else ""))]
    rest = {k: v for k, v in doc.items() if k not in ("rows", "schema")}
    if rest:
        f2 = _Figures("details")
        sections.append(("details", "Details", "".join(f2.items) + _generic("details", rest, f2)))
    return _page(title, subtitle, summary_html, sections)


__all__ = ["compare_html",
           "report_html"]
