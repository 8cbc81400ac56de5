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
  by its first field, a map of integer keys to counts a bar chart;
* everything else is a plain table (nested keys as dotted names, lists of rows
  as tables), so sections and figures added to the report later appear without
  editing this module.

Sections it knows (reach, reward, reliability, stability, plan length,
sensitivity, hindsight, teacher, episodes) also get a sentence in the summary at the
top: whether the explanations can be trusted on that count, and why, with the
figure it rests on and a link to the section. The rules of thumb behind those
sentences are printed with them.

The file has no script, loads nothing (figures are inline SVG, fonts are the
reader's own) and has a print style sheet.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Iterable
from typing import Any

#: What the summary calls good, doubtful and poor: (good at least, poor below).
REACH_RULE = (0.9, 0.7)
RELIABLE_SHARE = 0.8  #: a plan goal "holds" when at least this share of them is realised

_TITLES = {
    "meta": "About the log", "reach": "Goal-reach rate", "reward": "Desired-reward satisfaction",
    "reliability": "Plan reliability", "stability": "Plan stability", "plan_length": "Plan length",
    "sensitivity": "Sensitivity", "hindsight": "Hindsight and teacher corrections",
    "teacher": "Teacher", "episodes": "Returns and episode lengths", "evals": "Evaluations",
}
_ABOUT = {
    "reach": "The share of each episode's goals that were reached (Appendix C): each goal "
             "is a state to reach within the thresholds, and a minimum reward, within H steps.",
    "reward": "The share of goals whose collected reward met the goal's desired minimum, and "
              "the margin (collected minus desired).",
    "plan_length": "How many goals a plan holds under Appendix E's stabilisation heuristic "
                   "(the plan stops when its goals stop moving, or at the maximum).",
    "sensitivity": "How far goals and plans move when the state is perturbed by noise of a "
                   "given scale (in thresholds), from the probes of hacaudit probe (Appendix D.2).",
    "hindsight": "How often a missed goal was replaced by the state actually reached "
                 "(hindsight action), and how far off it was.",
    "teacher": "The teacher's share of the env steps, over the whole log and per tenth.",
    "episodes": "Returns and lengths of the episodes, and their trend over the log.",
    "evals": "The evaluations the log records.",
    "meta": "Which log this report was computed from.",
}


# --------------------------------------------------------------------------- formatting
def _esc(v: Any) -> str:
    return html.escape(str(v), quote=True)


def _num(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:,.3f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:,.1f}"
    return str(v)


def _pct(v: Any) -> str:
    return "—" if not isinstance(v, (int, float)) or isinstance(v, bool) else f"{100 * v:.1f}%"


def _title(key: str) -> str:
    return _TITLES.get(key, key.replace("_", " ").capitalize())


def _slug(*parts: str) -> str:
    return "-".join("".join(c if c.isalnum() else "-" for c in str(p).lower()) for p in parts)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and not (
        isinstance(v, float) and math.isnan(v))


# --------------------------------------------------------------------------- figures (SVG)
_W, _H, _PAD_L, _PAD_B, _PAD_T = 560, 220, 52, 40, 14


def _svg(title: str, body: str, w: int = _W, h: int = _H) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" '
            f'height="{h}" role="img" aria-label="{_esc(title)}"><title>{_esc(title)}</title>'
            f"{body}</svg>")


def _axis(ymax: float, y_label: str, fmt: Callable[[float], str]) -> str:
    out = []
    plot_h = _H - _PAD_B - _PAD_T
    for i in range(5):
        v = ymax * i / 4
        y = _H - _PAD_B - plot_h * i / 4
        out.append(f'<line x1="{_PAD_L}" x2="{_W - 8}" y1="{y:.1f}" y2="{y:.1f}" class="grid"/>'
                   f'<text x="{_PAD_L - 6}" y="{y + 4:.1f}" class="tick" text-anchor="end">{_esc(fmt(v))}</text>')
    out.append(f'<text x="12" y="{_PAD_T + plot_h / 2:.1f}" class="label" '
               f'transform="rotate(-90 12 {_PAD_T + plot_h / 2:.1f})" text-anchor="middle">{_esc(y_label)}</text>')
    return "".join(out)


def _nice(top: float) -> float:
    """The smallest of 1, 2, 4, 5, 8 or 10 times a power of ten, times 4 ticks, at least ``top``."""
    if top <= 0:
        return 1.0
    base = 10 ** math.floor(math.log10(top / 4))
    for m in (1, 2, 2.5, 5, 10):
        if 4 * m * base >= top:
            return 4 * m * base
    return 40 * base


def bar_chart(title: str, labels: list[str], values: list[float | None], *, y_label: str = "",
              x_label: str = "", ymax: float | None = None, share: bool = False) -> str:
    """Bars of ``values`` (None: no bar) over ``labels``, as inline SVG."""
    finite = [v for v in values if _is_num(v)]
    top = ymax if ymax is not None else (max(finite) if finite else 1.0) or 1.0
    if ymax is None and all(float(v).is_integer() for v in finite):  # counts: round ticks
        top = _nice(top)
    fmt = (lambda v: f"{100 * v:.0f}%") if share else (
        (lambda v: f"{v:,.0f}") if all(float(v).is_integer() for v in finite) else _num)
    n = max(len(values), 1)
    plot_w = _W - _PAD_L - 8
    bw = plot_w / n
    parts = [_axis(top, y_label, fmt)]
    plot_h = _H - _PAD_B - _PAD_T
    step = max(1, math.ceil(n / 16))
    for i, (lab, v) in enumerate(zip(labels, values)):
        x = _PAD_L + i * bw
        if _is_num(v):
            h = plot_h * min(max(v / top, 0.0), 1.0)
            parts.append(f'<rect x="{x + bw * 0.1:.1f}" y="{_H - _PAD_B - h:.1f}" width="{bw * 0.8:.1f}" '
                         f'height="{h:.1f}" class="bar"><title>{_esc(lab)}: {_esc(fmt(v))}</title></rect>')
        if i % step == 0:
            parts.append(f'<text x="{x + bw / 2:.1f}" y="{_H - _PAD_B + 14}" class="tick" '
                         f'text-anchor="middle">{_esc(lab)}</text>')
    parts.append(f'<text x="{_PAD_L + plot_w / 2:.1f}" y="{_H - 6}" class="label" '
                 f'text-anchor="middle">{_esc(x_label)}</text>')
    return _svg(title, "".join(parts))


def box_plot(title: str, s: dict[str, Any], label: str = "") -> str:
    """A horizontal box plot of a sample summary (min, q1, median, q3, max, mean)."""
    keys = ("min", "q1", "median", "q3", "max")
    if not all(_is_num(s.get(k)) for k in keys):
        return ""
    lo, hi = s["min"], s["max"]
    span = (hi - lo) or 1.0
    w, h, pad = _W, 90, 40

    def x(v: float) -> float:
        return pad + (w - 2 * pad) * (v - lo) / span

    y0, y1 = 22, 52
    body = [
        f'<line x1="{x(lo):.1f}" x2="{x(hi):.1f}" y1="{(y0 + y1) / 2}" y2="{(y0 + y1) / 2}" class="whisker"/>',
        f'<rect x="{x(s["q1"]):.1f}" y="{y0}" width="{max(x(s["q3"]) - x(s["q1"]), 1):.1f}" '
        f'height="{y1 - y0}" class="box"/>',
        f'<line x1="{x(s["median"]):.1f}" x2="{x(s["median"]):.1f}" y1="{y0}" y2="{y1}" class="median"/>',
    ]
    if _is_num(s.get("mean")):
        body.append(f'<circle cx="{x(s["mean"]):.1f}" cy="{(y0 + y1) / 2}" r="3.5" class="mean"/>')
    for k, anchor in (("min", "start"), ("max", "end")):
        body.append(f'<text x="{x(s[k]):.1f}" y="{y1 + 16}" class="tick" text-anchor="{anchor}">'
                    f'{_esc(k)} {_esc(_num(s[k]))}</text>')
    body.append(f'<text x="{x(s["median"]):.1f}" y="{y0 - 5}" class="tick" text-anchor="middle">'
                f'median {_esc(_num(s["median"]))}</text>')
    body.append(f'<text x="{w / 2}" y="{h - 4}" class="label" text-anchor="middle">'
                f'{_esc(label)} (box: quartiles, line: median, dot: mean; n = {_esc(_num(s.get("n")))})</text>')
    return _svg(title, "".join(body), w, h)


def interval_plot(title: str, rows: list[dict[str, Any]]) -> str:
    """B - A with its interval per row (rows with ``diff``, ``low``, ``high``)."""
    rows = [r for r in rows if all(_is_num(r.get(k)) for k in ("diff", "low", "high"))]
    if not rows:
        return ""
    w, row_h, left = _W + 200, 22, 260
    h = 30 + row_h * len(rows)
    # each row on its own scale: the interval's width relative to the difference
    body = [f'<line x1="{left + (w - left - 20) / 2}" x2="{left + (w - left - 20) / 2}" y1="8" '
            f'y2="{h - 16}" class="zero"/>']
    half = (w - left - 20) / 2
    for i, r in enumerate(rows):
        y = 20 + i * row_h
        m = max(abs(r["low"]), abs(r["high"]), abs(r["diff"])) or 1.0
        cx = left + half

        def px(v: float, m: float = m, cx: float = cx) -> float:
            return cx + half * 0.95 * v / m

        excl = r["low"] > 0 or r["high"] < 0
        body.append(f'<text x="{left - 8}" y="{y + 4}" class="tick" text-anchor="end">{_esc(r.get("name", ""))}</text>'
                    f'<line x1="{px(r["low"]):.1f}" x2="{px(r["high"]):.1f}" y1="{y}" y2="{y}" '
                    f'class="{"ci-diff" if excl else "ci"}"/>'
                    f'<circle cx="{px(r["diff"]):.1f}" cy="{y}" r="4" class="{"ci-diff" if excl else "ci"}">'
                    f'<title>{_esc(r.get("name", ""))}: {_esc(_num(r["diff"]))} '
                    f'[{_esc(_num(r["low"]))}, {_esc(_num(r["high"]))}]</title></circle>')
    body.append(f'<text x="{left + half}" y="{h - 2}" class="label" text-anchor="middle">B − A, each row '
                f'scaled to its interval; 0 in the middle; red: the interval excludes 0</text>')
    return _svg(title, "".join(body), w, h)


# --------------------------------------------------------------------------- generic rendering
class _Figures:
    """Collects the figures of one section; each gets an id and a caption."""

    def __init__(self, section: str) -> None:
        self.section = section
        self.items: list[str] = []
        self.ids: list[str] = []

    def add(self, name: str, svg: str, caption: str) -> None:
        if not svg:
            return
        fid = _slug("fig", self.section, name)
        if fid in self.ids:
            fid = f"{fid}-{len(self.ids)}"
        self.ids.append(fid)
        self.items.append(f'<figure id="{fid}" class="figure" data-figure="{_esc(fid)}">{svg}'
                          f"<figcaption>{_esc(caption)}</figcaption></figure>")


def _is_interval(v: Any) -> bool:
    """A share or mean with its confidence interval (``hacaudit.audit.intervals``)."""
    return isinstance(v, dict) and {"value", "low", "high", "n", "kind"} <= set(v)


def _point(v: Any) -> Any:
    """The number a figure plots: an interval's value, a count/total/share's share, else v."""
    if _is_interval(v):
        return v["value"] if v.get("enough", True) else None
    if isinstance(v, dict) and set(v) == {"count", "total", "share"}:
        return v["share"]
    return v


def _interval_text(v: dict[str, Any]) -> str:
    fmt = _pct if v.get("kind") == "share" else _num
    n = f"n = {_num(v['n'])}" + (f", {_num(v['episodes'])} episodes" if _is_num(v.get("episodes")) else "")
    if not v.get("enough", True) or not _is_num(v.get("value")):
        return _esc(f"not enough data ({n})")
    conf = f"{v['confidence']:.0%} " if _is_num(v.get("confidence")) else ""
    return _esc(f"{fmt(v['value'])} [{fmt(v['low'])}, {fmt(v['high'])}] ({conf}interval; {n})")


def _is_summary(v: Any) -> bool:
    return isinstance(v, dict) and all(k in v for k in ("n", "min", "q1", "median", "q3", "max"))


def _is_hist(v: Any) -> bool:
    return isinstance(v, dict) and isinstance(v.get("edges"), list) and isinstance(v.get("counts"), list) \
        and len(v["edges"]) == len(v["counts"]) + 1


def _int_counts(v: Any) -> bool:
    if not isinstance(v, dict) or not v:
        return False
    try:
        [int(k) for k in v]
    except (TypeError, ValueError):
        return False
    return all(_is_num(x) for x in v.values())


def _rows(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(r, dict) for r in v)


def _flat(d: dict[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and v and not _is_summary(v) and not _is_hist(v) and not _int_counts(v) \
                and set(v) != {"count", "total", "share"} and not _is_interval(v):
            yield from _flat(v, name + ".")
        else:
            yield name, v


def _value(v: Any) -> str:
    if _is_interval(v):
        return _interval_text(v)
    if isinstance(v, dict) and set(v) == {"count", "total", "share"}:
        return f"{_pct(v['share'])} ({_num(v['count'])} of {_num(v['total'])})"
    if _is_summary(v):
        return (f"mean {_num(v.get('mean'))}, median {_num(v['median'])} "
                f"[{_num(v['q1'])}, {_num(v['q3'])}], range {_num(v['min'])} to {_num(v['max'])}, "
                f"n = {_num(v['n'])}")
    if isinstance(v, list) and all(not isinstance(x, (dict, list)) for x in v):
        return ", ".join(_num(x) for x in v) if v else "—"
    if _int_counts(v):
        return _esc(", ".join(f"{k}: {_num(n)}" for k, n in sorted(v.items(), key=lambda kv: int(kv[0]))))
    if isinstance(v, (dict, list)):
        return f'<code>{_esc(v)}</code>'
    return _esc(_num(v))


def _table_of_rows(rows: list[dict[str, Any]], caption: str = "") -> str:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    head = "".join(f"<th>{_esc(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_value(r.get(c))}</td>" for c in cols) + "</tr>" for r in rows)
    cap = f"<caption>{_esc(caption)}</caption>" if caption else ""
    return f'<table class="rows">{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _row_metrics(rows: list[dict[str, Any]]) -> list[tuple[str, Callable[[dict], Any]]]:
    """The columns of ``rows`` worth a bar chart: shares (plain, or count/total/share), then means."""
    out: list[tuple[str, Callable[[dict], Any]]] = []
    keys = list(rows[0])
    for k in keys:
        vals = [r.get(k) for r in rows]
        if k in ("share", "beyond") and any(_is_num(x) for x in vals) and all(_is_num(x) or x is None for x in vals):
            out.append((k, lambda r, k=k: r.get(k)))
        elif all(isinstance(x, dict) and set(x) == {"count", "total", "share"} for x in vals):
            out.append((k, lambda r, k=k: r[k].get("share")))
        elif all(_is_interval(x) and x.get("kind") == "share" for x in vals):
            out.append((f"{k}-share", lambda r, k=k: _point(r[k])))
    if not out and "mean" in keys and all(_is_num(r.get("mean")) or r.get("mean") is None for r in rows):
        out.append(("mean", lambda r: r.get("mean")))
    return out


def _generic(section: str, data: Any, figs: _Figures) -> str:
    """Tables for anything, plus the figures whose shape is recognised."""
    if not isinstance(data, dict):
        return f'<table class="kv"><tr><th>{_esc(section)}</th><td>{_value(data)}</td></tr></table>'
    kv, tables = [], []
    for name, v in _flat(data):
        if name.endswith("definition") and isinstance(v, str):
            continue
        label = name.replace("_", " ")
        if _is_hist(v):
            e, c = v["edges"], v["counts"]
            figs.add(name, bar_chart(f"{_title(section)}: {label}", [f"{a:g}" for a in e[:-1]],
                                     c, y_label="count", x_label=f"{label} (bin start)"),
                     f"{_title(section)}: {label} ({len(c)} bins, {_num(sum(c))} in all).")
            kv.append((label, ", ".join(f"{_num(a)}: {_num(n)}" for a, n in zip(e[:-1], c))))
            continue
        if _is_summary(v):
            figs.add(name, box_plot(f"{_title(section)}: {label}", v, label),
                     f"{_title(section)}: distribution of {label}.")
        if _int_counts(v):
            keys = sorted(v, key=int)
            figs.add(name, bar_chart(f"{_title(section)}: {label}", keys, [v[k] for k in keys],
                                     y_label="count", x_label=label),
                     f"{_title(section)}: {label}, count per value.")
        if _rows(v):
            first = next(iter(v[0]))
            for metric, get in _row_metrics(v)[:3]:
                if metric == first:
                    continue
                is_share = metric != "mean"
                metric_label = metric.removesuffix("-share")
                figs.add(f"{name}-{metric}", bar_chart(
                    f"{_title(section)}: {label}, {metric_label.replace('_', ' ')}", [str(r.get(first)) for r in v],
                    [get(r) for r in v], y_label=metric_label.replace("_", " "), x_label=first.replace("_", " "),
                    ymax=1.0 if is_share else None, share=is_share),
                    f"{_title(section)}: {metric_label.replace('_', ' ')} per {first.replace('_', ' ')} ({label}).")
            tables.append(_table_of_rows(v, label))
            continue
        kv.append((label, _value(v) if not (isinstance(v, str)) else _esc(v)))
    rows = "".join(f"<tr><th>{_esc(k)}</th><td>{v}</td></tr>" for k, v in kv)
    return (f'<table class="kv">{rows}</table>' if rows else "") + "".join(tables)


# --------------------------------------------------------------------------- the summary
def _get(d: Any, *path: Any) -> Any:
    for p in path:
        if isinstance(d, dict):
            d = d.get(p)
        elif isinstance(d, list) and isinstance(p, int) and -len(d) <= p < len(d):
            d = d[p]
        else:
            return None
    return d


def _verdict(value: float | None, good: float, poor: float, higher_is_better: bool = True) -> str:
    if not _is_num(value):
        return "none"
    v = value if higher_is_better else -value
    g, p = (good, poor) if higher_is_better else (-good, -poor)
    return "good" if v >= g else ("poor" if v < p else "doubtful")


def _summary(doc: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(section, verdict, sentence) for each area the document has."""
    out: list[tuple[str, str, str]] = []
    reach = doc.get("reach")
    if isinstance(reach, dict):
        m = _get(reach, "per_episode", "mean")
        v = _verdict(m, *REACH_RULE)
        word = {"good": "can be trusted", "doubtful": "can be trusted only in part",
                "poor": "cannot be trusted", "none": "cannot be judged"}[v]
        nontrivial = _get(doc, "goal_lead", "by_proposer", "agent", "reach_nontrivial")
        trivial = _get(doc, "goal_lead", "by_proposer", "agent", "trivial")
        lead = (f" Of the goals not already satisfied when proposed, {_interval_text(nontrivial)} were "
                f"reached; {_pct(_point(trivial))} of goals were satisfied at proposal."
                if _is_interval(nontrivial) else "")
        out.append(("reach", v, f"Goals {word}: a mean of {_pct(m)} of each episode's goals were "
                                f"reached, over {_num(_get(reach, 'per_episode', 'n'))} episodes.{lead}"))
    reward = doc.get("reward")
    if isinstance(reward, dict):
        m = _get(reward, "met", "share")
        v = _verdict(m, *REACH_RULE)
        out.append(("reward", v, f"The desired rewards {'hold' if v == 'good' else 'hold only in part' if v == 'doubtful' else 'do not hold' if v == 'poor' else 'cannot be judged'}: "
                                 f"{_pct(m)} of goals collected at least their minimum "
                                 f"(median margin {_num(_get(reward, 'margin', 'median'))})."))
    rel = doc.get("reliability")
    if isinstance(rel, dict):
        per_k = rel.get("per_k") if isinstance(rel.get("per_k"), list) else []
        # (k, realised interval): judged on the interval's lower bound, so that few plans
        # cannot make a plan look reliable; "not enough data" ends the run of trusted goals
        rows = [(r.get("k"), r.get("realised")) for r in per_k if isinstance(r, dict)]
        held = 0
        for k, iv in rows:
            if _is_interval(iv) and iv.get("enough", True) and _is_num(iv.get("low")) \
                    and iv["low"] >= RELIABLE_SHARE:
                held = k
            else:
                break
        first = _point(rows[0][1]) if rows else None
        after = next((iv for k, iv in rows if k == held + 1), None)
        v = "none" if not rows else ("good" if held >= 2 else "doubtful" if held == 1 else "poor")
        upto = "goal 1 of a plan was" if held == 1 else f"goals 1 to {held} of a plan were each"
        nxt = f"; goal {held + 1}: {_interval_text(after)}" if _is_interval(after) else ""
        if not rows:
            sentence = "Plan reliability cannot be judged: the log has no plans."
        elif held:
            sentence = (f"Plans can be trusted up to goal {held}: {upto} realised, in order and in time, "
                        f"at least {RELIABLE_SHARE:.0%} of the time with 95% confidence. Goal 1: "
                        f"{_interval_text(rows[0][1])}{nxt}.")
        else:
            sentence = (f"Plans cannot be trusted beyond the current goal: goal 1 was realised in order "
                        f"and in time in {_pct(first)} of plans ({_interval_text(rows[0][1])}).")
        out.append(("reliability", v, sentence))
    hz = doc.get("plan_horizon")
    if isinstance(hz, dict) and _is_summary(hz.get("steps")):
        out.append(("plan_horizon", "info", f"Plans explain a median of {_num(hz['steps']['median'])} env "
                                            f"steps ahead before their first goal that fails (quartiles "
                                            f"{_num(hz['steps']['q1'])} to {_num(hz['steps']['q3'])}, "
                                            f"{_num(hz.get('plans'))} plans)."))
    st = doc.get("stability")
    if isinstance(st, dict):
        b = _get(st, "same_goal", 0, "beyond")
        v = _verdict(b, 0.2, 0.5, higher_is_better=False)
        out.append(("stability", v, f"Plans are {'stable' if v == 'good' else 'somewhat unstable' if v == 'doubtful' else 'unstable' if v == 'poor' else 'of unknown stability'}: "
                                    f"while the same goal is in force, the next plan's first goal moved by "
                                    f"a threshold or more {_pct(b)} of the time."))
    pl = doc.get("plan_length")
    if isinstance(pl, dict) and _is_num(pl.get("plans")):
        stab = pl.get("stabilised")
        share = stab / pl["plans"] if _is_num(stab) and pl["plans"] else None
        out.append(("plan_length", "info", f"Plans hold {_num(pl.get('mean'))} goals on average; "
                                           f"{_pct(share)} of them stabilised before the maximum."))
    sens = doc.get("sensitivity")
    if isinstance(sens, dict):
        if not sens.get("available"):
            out.append(("sensitivity", "none", "Sensitivity cannot be judged: "
                                               f"{sens.get('note') or 'no probe data'}."))
        else:
            rows = [r for r in sens.get("per_scale") or [] if isinstance(r, dict)]
            last = rows[-1] if rows else {}
            moved = next((x for x in (_get(last, "goal_beyond", "share"), last.get("goal_beyond"),
                                      last.get("beyond")) if _is_num(x)), None)
            v = _verdict(moved, 0.2, 0.5, higher_is_better=False)
            out.append(("sensitivity", v, f"Goals {'are robust' if v == 'good' else 'are sensitive' if v == 'poor' else 'are somewhat sensitive' if v == 'doubtful' else 'were probed'} to small "
                                          f"changes of the state: at the largest noise scale "
                                          f"({_num(last.get('noise_scale', last.get('scale')))}), {_pct(moved)} of goals moved a threshold or more."))
    hs = doc.get("hindsight")
    if isinstance(hs, dict):
        s = _get(hs, "replaced", "share")
        out.append(("hindsight", _verdict(s, 0.1, 0.3, higher_is_better=False),
                    f"{_pct(s)} of goals were replaced by what was reached (hindsight actions)."))
    te = doc.get("teacher")
    if isinstance(te, dict):
        s = _get(te, "teacher", "share")
        out.append(("teacher", "info", f"The teacher took {_pct(s)} of the env steps: "
                                       + ("the agent's own goals are what is audited." if _is_num(s) and s == 0
                                          else "part of what is audited is the teacher's.")))
    ep = doc.get("episodes")
    if isinstance(ep, dict):
        out.append(("episodes", "info", f"Mean return {_num(_get(ep, 'returns', 'mean'))} over "
                                        f"{_num(_get(ep, 'returns', 'n'))} episodes (slope "
                                        f"{_num(_get(ep, 'return_trend', 'slope_per_episode'))} per episode)."))
    return out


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
    toc = "".join(f'<a href="#{sid}">{_esc(t)}</a>' for sid, t, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{_esc(t)} <a class="back" href="#top">back to the top</a></h2>{inner}</section>'
        for sid, t, inner in sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{_esc(title)}</title><style>{_CSS}</style></head><body>"
            f'<header id="top"><h1>{_esc(title)}</h1><div class="meta">{subtitle}</div></header>'
            f'<nav class="toc" aria-label="Sections"><a href="#summary">Summary</a>{toc}</nav>'
            f"{summary_html}{body}"
            "<footer>Written by hacaudit from the log alone. Every figure here is recomputed from the "
            "MCAP file; the summary's rules of thumb are stated with it.</footer></body></html>\n")


def report_html(doc: dict[str, Any], title: str = "hacaudit report") -> str:
    """The HTML page of a report document (``hacaudit report --format json``)."""
    meta = doc.get("meta") if isinstance(doc.get("meta"), dict) else {}
    subtitle = " · ".join(_esc(x) for x in (
        meta.get("path"), meta.get("env_id"), meta.get("kind") and f"{meta.get('kind')} log",
        _is_num(meta.get("episodes")) and f"{_num(meta['episodes'])} episodes",
        _is_num(meta.get("env_steps")) and f"{_num(meta['env_steps'])} env steps",
        meta.get("truncated") and "TRUNCATED: complete episodes only",
        doc.get("schema")) if x)
    sections = []
    for key, data in doc.items():
        if key == "schema":
            continue
        figs = _Figures(key)
        tables = _generic(key, data, figs)
        definition = data.get("definition") if isinstance(data, dict) else None
        about = definition or _ABOUT.get(key, "")
        intro = f'<p class="definition">{_esc(about)}</p>' if about else ""
        sections.append((_slug(key), _title(key), intro + "".join(figs.items) + tables))
    items = _summary(doc)
    words = {"good": "trusted", "doubtful": "in part", "poor": "not trusted", "none": "no data", "info": "context"}
    lis = "".join(f'<li><span class="badge {v}">{words[v]}</span>{_esc(text)} '
                  f'<a href="#{_slug(sec)}">{_esc(_title(sec))}</a></li>' for sec, v, text in items)
    rules = (f"Rules of thumb: a share of reached goals or met rewards of {REACH_RULE[0]:.0%} or more is "
             f"trusted, below {REACH_RULE[1]:.0%} not; a plan goal holds when {RELIABLE_SHARE:.0%} of them "
             "are realised; plans are stable when under 20% of next plans move their first goal a "
             "threshold or more (unstable above 50%).")
    summary_html = (f'<section id="summary"><h2>Summary: can the explanations be trusted?</h2>'
                    f'<ul class="summary">{lis}</ul><p class="definition">{_esc(rules)}</p></section>')
    return _page(title, subtitle, summary_html, sections)


def compare_html(doc: dict[str, Any], title: str = "hacaudit compare") -> str:
    """The HTML page of a comparison document (``hacaudit compare --format json``)."""
    rows = [r for r in doc.get("rows") or [] if isinstance(r, dict)]
    conf = doc.get("confidence")
    subtitle = f"A = {_esc(doc.get('a', ''))} · B = {_esc(doc.get('b', ''))} · {_esc(doc.get('schema', ''))}"
    figs = _Figures("differences")
    figs.add("intervals", interval_plot("B − A with intervals", rows),
             f"B − A per figure with its Welch {_pct(conf) if _is_num(conf) else ''} interval, where it has one.")
    differ = [r for r in rows if _is_num(r.get("low")) and _is_num(r.get("high")) and (r["low"] > 0 or r["high"] < 0)]
    tested = [r for r in rows if _is_num(r.get("low")) and _is_num(r.get("high"))]
    verdict = "good" if not differ else "doubtful"
    text = (f"B differs from A in {len(differ)} of the {len(tested)} figures that have an interval"
            + (f" ({', '.join(str(r.get('name')) for r in differ)})" if differ else "")
            + f"; {len(rows) - len(tested)} more are compared without one.")
    summary_html = (f'<section id="summary"><h2>Summary</h2><ul class="summary"><li><span class="badge {verdict}">'
                    f'{"same" if verdict == "good" else "differs"}</span>{_esc(text)} '
                    f'<a href="#differences">Differences</a></li></ul></section>')
    sections = [("differences", "Differences (B − A)",
                 '<p class="definition">Each figure of A and of B, B − A, and its interval at the given '
                 'confidence (Welch t over episodes) where the figure is a mean over episodes.</p>'
                 + "".join(figs.items) + (_table_of_rows(rows) if rows else ""))]
    rest = {k: v for k, v in doc.items() if k not in ("rows", "schema")}
    if rest:
        f2 = _Figures("details")
        sections.append(("details", "Details", "".join(f2.items) + _generic("details", rest, f2)))
    return _page(title, subtitle, summary_html, sections)


__all__ = ["REACH_RULE", "RELIABLE_SHARE", "bar_chart", "box_plot", "compare_html", "interval_plot",
           "report_html"]
