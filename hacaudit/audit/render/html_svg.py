"""The HTML report's figures as inline SVG: bar charts, box plots, interval plots; and the error
bars and bars a chart of the report document draws (each bar's 95% interval, a verdict's bar)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hacaudit.audit.engine.intervals import wilson
from hacaudit.audit.render.html_format import esc, fmt_num, is_interval, is_num

_W, _H, _PAD_L, _PAD_B, _PAD_T = 560, 220, 52, 40, 14


def _svg(title: str, body: str, w: int = _W, h: int = _H) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" '
            f'height="{h}" role="img" aria-label="{esc(title)}"><title>{esc(title)}</title>'
            f"{body}</svg>")


def _axis(ymax: float, y_label: str, fmt: Callable[[float], str]) -> str:
    out = []
    plot_h = _H - _PAD_B - _PAD_T
    for i in range(5):
        v = ymax * i / 4
        y = _H - _PAD_B - plot_h * i / 4
        out.append(f'<line x1="{_PAD_L}" x2="{_W - 8}" y1="{y:.1f}" y2="{y:.1f}" class="grid"/>'
                   f'<text x="{_PAD_L - 6}" y="{y + 4:.1f}" class="tick" text-anchor="end">{esc(fmt(v))}</text>')
    out.append(f'<text x="12" y="{_PAD_T + plot_h / 2:.1f}" class="label" '
               f'transform="rotate(-90 12 {_PAD_T + plot_h / 2:.1f})" text-anchor="middle">{esc(y_label)}</text>')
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
              x_label: str = "", ymax: float | None = None, share: bool = False,
              errors: list[tuple[float, float] | None] | None = None,
              thresholds: list[float | None] | None = None) -> str:
    """Bars of ``values`` (None: no bar) over ``labels``, as inline SVG; ``errors``: each
    bar's 95% interval (low, high), drawn as an error bar; ``thresholds``: each bar's bar
    to clear, drawn as a dashed line across it."""
    finite = [v for v in values if is_num(v)]
    top = ymax if ymax is not None else (max(finite) if finite else 1.0) or 1.0
    if ymax is None and all(float(v).is_integer() for v in finite):  # counts: round ticks
        top = _nice(top)
    fmt = (lambda v: f"{100 * v:.0f}%") if share else (
        (lambda v: f"{v:,.0f}") if all(float(v).is_integer() for v in finite) else fmt_num)
    n = max(len(values), 1)
    plot_w = _W - _PAD_L - 8
    bw = plot_w / n
    parts = [_axis(top, y_label, fmt)]
    plot_h = _H - _PAD_B - _PAD_T
    step = max(1, math.ceil(n / 16))
    for i, (lab, v) in enumerate(zip(labels, values)):
        x = _PAD_L + i * bw
        if is_num(v):
            h = plot_h * min(max(v / top, 0.0), 1.0)
            parts.append(f'<rect x="{x + bw * 0.1:.1f}" y="{_H - _PAD_B - h:.1f}" width="{bw * 0.8:.1f}" '
                         f'height="{h:.1f}" class="bar"><title>{esc(lab)}: {esc(fmt(v))}</title></rect>')
        err = errors[i] if errors is not None and i < len(errors) else None
        if err is not None and is_num(err[0]) and is_num(err[1]):
            y0, y1 = (_H - _PAD_B - plot_h * min(max(e / top, 0.0), 1.0) for e in err)
            cx = x + bw / 2
            parts.append(f'<path d="M{cx:.1f} {y0:.1f}V{y1:.1f}M{cx - 4:.1f} {y0:.1f}h8M{cx - 4:.1f} {y1:.1f}h8" '
                         f'class="err"><title>95% interval {esc(fmt(err[0]))} to {esc(fmt(err[1]))}</title></path>')
        bar = thresholds[i] if thresholds is not None and i < len(thresholds) else None
        if is_num(bar):
            y = _H - _PAD_B - plot_h * min(max(bar / top, 0.0), 1.0)
            parts.append(f'<path d="M{x + 2:.1f} {y:.1f}H{x + bw - 2:.1f}" class="threshold">'
                         f'<title>bar {esc(fmt(bar))}</title></path>')
        if i % step == 0:
            parts.append(f'<text x="{x + bw / 2:.1f}" y="{_H - _PAD_B + 14}" class="tick" '
                         f'text-anchor="middle">{esc(lab)}</text>')
    parts.append(f'<text x="{_PAD_L + plot_w / 2:.1f}" y="{_H - 6}" class="label" '
                 f'text-anchor="middle">{esc(x_label)}</text>')
    return _svg(title, "".join(parts))


def box_plot(title: str, s: dict[str, Any], label: str = "") -> str:
    """A horizontal box plot of a sample summary (min, q1, median, q3, max, mean)."""
    keys = ("min", "q1", "median", "q3", "max")
    if not all(is_num(s.get(k)) for k in keys):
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
    if is_num(s.get("mean")):
        body.append(f'<circle cx="{x(s["mean"]):.1f}" cy="{(y0 + y1) / 2}" r="3.5" class="mean"/>')
    for k, anchor in (("min", "start"), ("max", "end")):
        body.append(f'<text x="{x(s[k]):.1f}" y="{y1 + 16}" class="tick" text-anchor="{anchor}">'
                    f'{esc(k)} {esc(fmt_num(s[k]))}</text>')
    body.append(f'<text x="{x(s["median"]):.1f}" y="{y0 - 5}" class="tick" text-anchor="middle">'
                f'median {esc(fmt_num(s["median"]))}</text>')
    body.append(f'<text x="{w / 2}" y="{h - 4}" class="label" text-anchor="middle">'
                f'{esc(label)} (box: quartiles, line: median, dot: mean; n = {esc(fmt_num(s.get("n")))})</text>')
    return _svg(title, "".join(body), w, h)


def interval_plot(title: str, rows: list[dict[str, Any]]) -> str:
    """B - A with its interval per row (rows with ``diff``, ``low``, ``high``)."""
    rows = [r for r in rows if all(is_num(r.get(k)) for k in ("diff", "low", "high"))]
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
        body.append(f'<text x="{left - 8}" y="{y + 4}" class="tick" text-anchor="end">{esc(r.get("name", ""))}</text>'
                    f'<line x1="{px(r["low"]):.1f}" x2="{px(r["high"]):.1f}" y1="{y}" y2="{y}" '
                    f'class="{"ci-diff" if excl else "ci"}"/>'
                    f'<circle cx="{px(r["diff"]):.1f}" cy="{y}" r="4" class="{"ci-diff" if excl else "ci"}">'
                    f'<title>{esc(r.get("name", ""))}: {esc(fmt_num(r["diff"]))} '
                    f'[{esc(fmt_num(r["low"]))}, {esc(fmt_num(r["high"]))}]</title></circle>')
    body.append(f'<text x="{left + half}" y="{h - 2}" class="label" text-anchor="middle">B − A, each row '
                f'scaled to its interval; 0 in the middle; red: the interval excludes 0</text>')
    return _svg(title, "".join(body), w, h)


# --------------------------------------------------------------------------- error bars and bars


def count_errors(counts: list[Any]) -> list[tuple[float, float] | None]:
    """Each count's 95% interval, as a share of the total (Wilson) times the total: how far a
    bin of a histogram, or a name's count, could be from what more episodes would give."""
    total = sum(c for c in counts if is_num(c))
    if not total:
        return [None] * len(counts)
    out: list[tuple[float, float] | None] = []
    for c in counts:
        low, high = wilson(c / total, total) if is_num(c) else (None, None)
        out.append((low * total, high * total) if low is not None else None)
    return out


def row_error(r: dict[str, Any], metric: str, rows_n: str | None) -> tuple[float, float] | None:
    """The 95% interval of a row's share: its own interval, else Wilson's on its count/total
    (or on the row's ``n``)."""
    v = r.get(metric)
    if is_interval(v):
        return (v.get("low"), v.get("high")) if v.get("enough", True) else None
    if isinstance(v, dict) and set(v) == {"count", "total", "share"} and v.get("total"):
        return wilson(v["count"] / v["total"], v["total"])
    n = r.get(rows_n) if rows_n else None
    if is_num(v) and is_num(n) and n > 0:
        return wilson(float(v), float(n))
    return None


def verdict_bars(doc: dict[str, Any]) -> dict[tuple[str, str, str], float]:
    """The bars the report's verdicts judge a row of a chart against: (section, metric, the row's
    first field) -> bar, e.g. ``("reliability", "realised", "2")`` for ``reliability@2``."""
    out: dict[tuple[str, str, str], float] = {}
    verdicts = (doc.get("summary") or {}).get("verdicts") if isinstance(doc.get("summary"), dict) else None
    for v in verdicts or []:
        base, _, arg = str(v.get("figure", "")).partition("@")
        if not arg or not is_num(v.get("bar")):
            continue
        if base == "reliability":
            out[("reliability", "realised", arg)] = v["bar"]
        elif base == "sensitivity":
            out[("sensitivity", "plan_beyond", f"{float(arg):g}")] = v["bar"]
    return out


def mean_error(r: dict[str, Any]) -> tuple[float, float] | None:
    """A row's mean with its 95% Student-t interval, from its ``std`` and ``n``."""
    mean, std, n = r.get("mean"), r.get("std"), r.get("n")
    if not (is_num(mean) and is_num(std) and is_num(n)) or n < 2:
        return None
    from hacaudit.audit.engine.stats import t_quantile

    half = t_quantile(0.975, n - 1) * std / n ** 0.5
    return mean - half, mean + half


# --------------------------------------------------------------------------- generic rendering
