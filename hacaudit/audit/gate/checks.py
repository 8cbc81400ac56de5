"""The CI gate (``hacaudit check``) and the side-by-side comparison (``hacaudit compare``).

**The gate decides on confidence bounds over episodes, not on raw means**, so that a
handful of lucky or unlucky episodes does not flip it:

* ``--min-reach-rate X``: the mean of the per-episode reach rates is a share, and its
  one-sided lower bound at ``--confidence`` c must be at least X: the Wilson bound on an
  effective n whose variance is the larger of the rates' own (t-scaled) and the
  binomial one (:func:`hacaudit.audit.engine.intervals.share_of_episodes`), so that rates of
  100% in every episode still give a bound below 1. It is ``check --rule 'reach >= X'``
  exactly, and needs at least 2 episodes with a goal. The burden is on the run: a run
  passes only when its reach rate is, with confidence c, at least X.
* ``--baseline REPORT --max-drop D``: the drop ``mean(baseline) - mean(run)`` passes
  the gate only when its one-sided upper bound at c is at most D, i.e. when the run is,
  with confidence c, not more than D worse than the baseline (the question
  ``noninferior``, as for every rule: the burden is on the run). The bound is the rule
  ``reach drop <= D``'s: normal, from the two reach shares' standard errors (Welch's t on
  the per-episode rates for a baseline written before those shares, or of one episode). The lenient question
  ``worse`` fails only when the lower bound exceeds D (the burden on the regression: a
  rerun of the same agent never fails it by chance, and neither does a run with too few
  episodes to tell). A baseline with fewer than 2 episodes is taken as an exact figure
  (no variance of its own).

Welch's t is used for the differences in :func:`compare` as well, with two-sided
intervals.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist

from hacaudit.audit.engine.figures.base import Compared
from hacaudit.audit.engine.intervals import Estimate, standard_error
from hacaudit.audit.engine.intervals import bound as one_sided_bound
from hacaudit.audit.engine.report import REPORT_SCHEMA, Report, to_json_dict
from hacaudit.audit.engine.space import space_differences
from hacaudit.audit.engine.stats import (
    Difference,
    Distribution,
    mean_lower_bound,
    t_quantile,
    welch,
)
from hacaudit.errors import ConfigError, LogError
from hacaudit.recording.format import MAGIC


@dataclass(frozen=True)
class Baseline:
    """The reach-rate figures of a baseline (a JSON report or a log)."""

    source: str
    n: int
    mean: float | None
    std: float | None
    report: dict | None = field(default=None, repr=False)  #: the whole report, as JSON data


@dataclass(frozen=True)
class CheckResult:
    passed: bool
    reason: str  #: one line
    figures: dict[str, float | int | bool | None]


@dataclass(frozen=True)
class CompareRow:
    name: str
    a: float | None
    b: float | None
    diff: float | None  #: b - a
    low: float | None  #: confidence interval of the difference (per-episode figures only)
    high: float | None


@dataclass(frozen=True)
class Comparison:
    a: str
    b: str
    confidence: float
    rows: tuple[CompareRow, ...]
    #: where A's and B's goal spaces differ ("thresholds [...] vs [...]"), compared anyway
    #: (``across_spaces``); empty: one goal space
    spaces_differ: tuple[str, ...] = ()


#: The option that compares the figures of two goal spaces anyway.
ACROSS_SPACES_OPTION = "--across-spaces"


def goal_space_note(a: dict, b: dict, *, across_spaces: bool, names: tuple[str, str] = ("A", "B")) -> str:
    """"" when two reports' ``meta`` (JSON data) share one goal space (env, goal dims,
    thresholds, H, reward goals); else a :class:`~hacaudit.errors.ConfigError` naming the
    differing fields, or with ``across_spaces`` the note each line of the output then carries.

    >>> m = {"env_id": "E", "goal_dims": [0], "thresholds": [0.05], "H": 20}
    >>> goal_space_note(m, {**m, "H": 10}, across_spaces=True)
    ' [goal spaces differ: H 20 vs 10]'
    """
    diff = space_differences(a, b)
    if not diff:
        return ""
    if not across_spaces:
        raise ConfigError(f"{names[0]} and {names[1]} have different goal spaces ({'; '.join(diff)}): their "
                          f"figures measure different things; compare logs of one goal space, or pass "
                          f"{ACROSS_SPACES_OPTION} to compare them anyway")
    return f" [goal spaces differ: {'; '.join(diff)}]"


def load_baseline(path: str | os.PathLike[str]) -> Baseline:
    """Reach-rate figures from a ``hacaudit report --format json`` file or from a log (``.mcap``).

    Raises :class:`~hacaudit.errors.LogError` (one line) for anything unreadable.
    """
    p = Path(path)
    if not p.exists():
        raise LogError(f"no such baseline: {p}")
    with open(p, "rb") as f:
        head = f.read(8)
    if head == MAGIC:
        from hacaudit.audit.engine.aggregate import audit_log

        data = to_json_dict(audit_log(p))
    else:
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError, OSError) as e:
            raise LogError(f"baseline {p} is neither a JSON report nor an MCAP log "
                           f"({type(e).__name__})") from None
    if not isinstance(data, dict) or data.get("schema") != REPORT_SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else None
        raise LogError(f"baseline {p} is not a {REPORT_SCHEMA} report (schema: {found!r}); write it "
                       f"again from its log (hacaudit report LOG --format json), or give the log itself")
    try:
        d = data["reach"]["per_episode"]
        n, mean, std = int(d["n"]), d["mean"], d["std"]
        mean = None if mean is None else float(mean)
        std = None if std is None else float(std)
    except (KeyError, TypeError, ValueError):
        raise LogError(f"baseline {p} lacks reach.per_episode (n, mean, std)") from None
    return Baseline(str(p), n, mean, std, data)


def drop_lower_bound(current: Distribution, baseline: Baseline, confidence: float) -> float | None:
    """One-sided Welch-t lower bound on ``mean(baseline) - mean(current)``.

    ``None`` when either mean is missing or the run has fewer than 2 episodes.
    """
    return _drop_bound(current, baseline, confidence, -1.0)


def drop_upper_bound(current: Distribution, baseline: Baseline, confidence: float) -> float | None:
    """One-sided Welch-t upper bound on ``mean(baseline) - mean(current)`` (``None`` as for
    :func:`drop_lower_bound`)."""
    return _drop_bound(current, baseline, confidence, 1.0)


def _drop_bound(current: Distribution, baseline: Baseline, confidence: float, side: float) -> float | None:
    if current.mean is None or baseline.mean is None or current.n < 2 or current.std is None:
        return None
    drop = baseline.mean - current.mean
    va = current.std**2 / current.n
    vb = baseline.std**2 / baseline.n if baseline.n >= 2 and baseline.std is not None else 0.0
    se = math.sqrt(va + vb)
    if se == 0.0:
        return drop
    den = va * va / (current.n - 1) + (vb * vb / (baseline.n - 1) if vb else 0.0)
    df = (va + vb) ** 2 / den
    return drop + side * t_quantile(confidence, df) * se


def _drop(report: Report, d: Distribution, baseline: Baseline,
          confidence: float) -> tuple[float | None, float | None, float | None]:
    """(drop, lower, upper bound) of the reach rate against the baseline's, as the rule
    ``reach drop <= D`` decides it (:func:`hacaudit.audit.engine.policy.drop_bounds` on the two
    reach shares); Welch's t on the per-episode rates where either report lacks that share
    (one written before it) or the baseline has too few episodes for one (then exact)."""
    from hacaudit.audit.engine.figures.reach import reach_estimate
    from hacaudit.audit.engine.policy import drop_bounds

    est, base = report.reach.per_episode_ci, reach_estimate(baseline.report) if baseline.report else None
    if est is not None and est.enough and base is not None and base.enough and base.kind == "share":
        return drop_bounds(est, base, confidence)
    drop = None if baseline.mean is None else baseline.mean - d.mean
    return drop, drop_lower_bound(d, baseline, confidence), drop_upper_bound(d, baseline, confidence)


def check(
    report: Report,
    min_reach_rate: float,
    confidence: float = 0.95,
    baseline: Baseline | None = None,
    max_drop: float | None = None,
    question: str = "noninferior",
) -> CheckResult:
    """Gate a report on its per-episode reach rate (see the module docstring); ``question``
    is the drop's: ``noninferior`` passes only when the upper bound of the drop is at most
    ``max_drop``, ``worse`` fails only when its lower bound is above it."""
    d = report.reach.per_episode
    pct = f"{confidence:.0%}" if round(confidence * 100) == confidence * 100 else f"{confidence:g}"
    est = report.reach.per_episode_ci
    if est is None:  # a report built before it: the t on the per-episode rates
        lb = mean_lower_bound(d.mean, d.std, d.n, confidence) if d.n >= 2 else None
    else:
        lb = one_sided_bound(est, confidence, "lower")
    lb = None if lb is None else min(1.0, max(0.0, lb))
    figs: dict[str, float | int | bool | None] = {
        "episodes": d.n, "mean": d.mean, "std": d.std, "lower_bound": lb,
        "confidence": confidence, "min_reach_rate": min_reach_rate,
        "truncated": report.meta.truncated,
        "nontrivial_reach": _value(_nontrivial(report)),
    }
    if d.n == 0:
        return CheckResult(False, "FAIL: no complete episode with a goal in the log", figs)
    if lb is None:
        return CheckResult(
            False, f"FAIL: {d.n} episode with goals; a confidence bound needs at least 2", figs
        )
    head = f"mean reach rate {d.mean:.3f} over {d.n} episodes, {pct} lower bound {lb:.3f}"
    if lb < min_reach_rate:
        return CheckResult(False, f"FAIL: {head} < --min-reach-rate {min_reach_rate:g}", figs)
    reason = f"PASS: {head} >= --min-reach-rate {min_reach_rate:g}"
    if baseline is not None and max_drop is not None:
        drop, dlb, dub = _drop(report, d, baseline, confidence)
        figs.update(baseline_mean=baseline.mean, baseline_episodes=baseline.n, drop=drop,
                    drop_lower_bound=dlb, drop_upper_bound=dub, max_drop=max_drop,
                    drop_question=question)
        if drop is None:
            return CheckResult(False, "FAIL: the baseline has no reach rate to compare with", figs)
        strict = question == "noninferior"
        name, bound = ("upper", dub) if strict else ("lower", dlb)
        said = (f"reach rate {d.mean:.3f} against the baseline's {baseline.mean:.3f}, drop {drop:+.3f}; "
                f"{pct} {name} bound on the drop {bound:.3f}")
        if bound > max_drop:
            why = "" if strict else ": confident it is worse"
            return CheckResult(False, f"FAIL: {said} > --max-drop {max_drop:g}{why}", figs)
        reason += f"; {said} <= --max-drop {max_drop:g}"
    return CheckResult(True, reason, figs)


def estimate_difference(a: Estimate | None, b: Estimate | None,
                        confidence: float) -> tuple[float | None, float | None, float | None]:
    """``b - a`` of two independent estimates (two logs), with a normal interval from their
    own standard errors (:func:`~hacaudit.audit.engine.intervals.standard_error`: a share's from its
    effective n, never zero, a mean's cluster-robust one). ``(None, None, None)`` unless both
    have enough data."""
    if a is None or b is None or not (a.enough and b.enough):
        return None, None, None
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    half = z * math.hypot(standard_error(a), standard_error(b))
    diff = b.value - a.value
    return diff, diff - half, diff + half


def _plain(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def _distribution(d) -> Distribution:
    d = d if isinstance(d, dict) else {}
    return Distribution(int(d.get("n") or 0), *(d.get(k) for k in ("mean", "std", "min", "q1", "median", "q3", "max")))


def compared_row(row: Compared, a: dict, b: dict, confidence: float) -> CompareRow:
    """One declared row (:class:`~hacaudit.audit.engine.figures.base.Compared`) of two reports' JSON."""
    if row.how == "welch":
        da, db = _distribution(row.get(a)), _distribution(row.get(b))
        w: Difference = welch(da, db, confidence)
        return CompareRow(row.name, da.mean, db.mean, w.diff, w.low, w.high)
    if row.how == "estimate":
        ea, eb = row.get(a), row.get(b)
        diff, low, high = estimate_difference(ea, eb, confidence)
        return CompareRow(row.name, ea.value if ea else None, eb.value if eb else None, diff, low, high)
    va, vb = _plain(row.get(a)), _plain(row.get(b))
    return CompareRow(row.name, va, vb, None if va is None or vb is None else vb - va, None, None)


def _nontrivial(report: Report) -> Estimate | None:
    agent = report.goal_lead.by_proposer.get("agent")
    return agent.reach_nontrivial if agent is not None else None


def _value(e: Estimate | None) -> float | None:
    return e.value if e is not None else None


def compare(a: Report, b: Report, confidence: float = 0.95, *, across_spaces: bool = False) -> Comparison:
    """The figures of two reports, ``b - a``, one row per row the figure modules declare
    (:func:`hacaudit.audit.engine.figures.declared_rows`): Welch intervals for per-episode samples,
    normal intervals from the two estimates' standard errors for shares and means that carry
    one (:func:`estimate_difference`), none for the rest (medians, plain counts).

    Two reports of different goal spaces are refused (:func:`goal_space_note`); with
    ``across_spaces`` they are compared, and every row's name says the spaces differ."""
    from hacaudit.audit.engine.figures import declared_rows

    meta_a, meta_b = dataclasses.asdict(a.meta), dataclasses.asdict(b.meta)
    note = goal_space_note(meta_a, meta_b, across_spaces=across_spaces)
    doc_a, doc_b = to_json_dict(a), to_json_dict(b)
    rows = [compared_row(row, doc_a, doc_b, confidence) for row in declared_rows()]
    if note:
        rows = [dataclasses.replace(r, name=r.name + note) for r in rows]
    diff = tuple(space_differences(meta_a, meta_b)) if note else ()
    return Comparison(a.meta.path, b.meta.path, confidence, tuple(rows), diff)


__all__ = [
    "ACROSS_SPACES_OPTION",
    "Baseline",
    "CheckResult",
    "CompareRow",
    "Comparison",
    "check",
    "compare",
    "drop_lower_bound",
    "drop_upper_bound",
    "goal_space_note",
    "load_baseline",
]
