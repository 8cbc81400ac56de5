"""Small statistics for the audit (numpy, and scipy for Student's t).

* :func:`describe`: count, mean, sample std, min, quartiles, max of a sample.
  Quartiles use numpy's default (linear interpolation between order statistics,
  "type 7"), so the median of ``[0, 0.5, 1, 1]`` is ``0.75``.
* :func:`histogram`: fixed bins over ``[low, high]``, the last bin closed.
* :func:`t_cdf` / :func:`t_quantile`: Student's t, from scipy (``scipy.special.stdtr`` and
  ``stdtrit``, what ``scipy.stats.t.cdf`` and ``ppf`` compute, without loading
  ``scipy.stats``: 27 MB of memory instead of 73).
* :func:`mean_lower_bound`: the one-sided Student-t lower confidence bound on a mean.
* :func:`welch`: the Welch t interval for a difference of two means.
* :func:`slope`: the least-squares slope of ``y`` against ``0, 1, ..., n - 1``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Distribution:
    """Summary of a sample; every figure is ``None`` when the sample is empty (std: n < 2)."""

    n: int
    mean: float | None
    std: float | None  #: sample standard deviation (ddof = 1)
    min: float | None
    q1: float | None
    median: float | None
    q3: float | None
    max: float | None


@dataclass(frozen=True)
class Histogram:
    """Counts per bin; bin ``i`` is ``[edges[i], edges[i + 1])``, the last one closed."""

    edges: tuple[float, ...]
    counts: tuple[int, ...]


@dataclass(frozen=True)
class Difference:
    """``b - a`` with a two-sided confidence interval (``None`` where undefined)."""

    a: float | None
    b: float | None
    diff: float | None
    low: float | None
    high: float | None
    confidence: float
    df: float | None


def describe(values: Sequence[float] | np.ndarray) -> Distribution:
    x = np.asarray(values, dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return Distribution(0, None, None, None, None, None, None, None)
    q1, med, q3 = (float(v) for v in np.percentile(x, [25, 50, 75]))
    std = float(x.std(ddof=1)) if n > 1 else None
    return Distribution(n, float(x.mean()), std, float(x.min()), q1, med, q3, float(x.max()))


def histogram(
    values: Sequence[float] | np.ndarray, bins: int = 10, low: float = 0.0, high: float = 1.0
) -> Histogram:
    """Fixed-width bins over ``[low, high]``; values outside are clipped into the end bins."""
    x = np.asarray(values, dtype=np.float64)
    edges = np.linspace(low, high, bins + 1)
    idx = np.clip(np.floor((x - low) / (high - low) * bins + 1e-9).astype(np.int64), 0, bins - 1)
    counts = np.bincount(idx, minlength=bins) if x.size else np.zeros(bins, dtype=np.int64)
    return Histogram(tuple(round(float(e), 12) for e in edges), tuple(int(c) for c in counts))


def slope(y: Sequence[float] | np.ndarray) -> float | None:
    """Least-squares slope of ``y`` against its index (``None`` for fewer than 2 points)."""
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    if n < 2:
        return None
    x = np.arange(n, dtype=np.float64)
    x -= x.mean()
    # sums, not np.dot: BLAS picks its kernel (and so its order of summation) for the CPU
    return float(np.sum(x * (y - y.mean())) / np.sum(x * x))


# --------------------------------------------------------------------------- Student t


def t_cdf(t: float, df: float) -> float:
    """``P(T <= t)`` for Student's t with ``df`` degrees of freedom (``df > 0``, may be fractional)."""
    if df <= 0:
        raise ValueError(f"degrees of freedom must be positive, got {df}")
    import scipy.special  # here, not at the top: it takes a third of a second to import

    return float(scipy.special.stdtr(df, t))


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t (``df > 0``, may be fractional or infinite)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p}")
    if df <= 0:
        raise ValueError(f"degrees of freedom must be positive, got {df}")
    import scipy.special

    return float(scipy.special.stdtrit(df, p))


def mean_lower_bound(mean: float, std: float, n: int, confidence: float) -> float | None:
    """One-sided Student-t lower bound: ``mean - t(confidence, n - 1) * std / sqrt(n)``.

    ``None`` for fewer than 2 values (no spread to go by). With ``std == 0`` the bound
    is the mean itself.
    """
    if n < 2 or mean is None or std is None:
        return None
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return mean - t_quantile(confidence, n - 1) * std / math.sqrt(n)


def welch_df(std_a: float, n_a: int, std_b: float, n_b: int) -> float | None:
    """Welch-Satterthwaite degrees of freedom (``None`` when both variances are 0)."""
    va, vb = std_a * std_a / n_a, std_b * std_b / n_b
    den = va * va / (n_a - 1) + vb * vb / (n_b - 1)
    if den == 0.0:
        return None
    return (va + vb) ** 2 / den


def welch(a: Distribution, b: Distribution, confidence: float = 0.95, sided: int = 2) -> Difference:
    """Interval for ``mean(b) - mean(a)`` (Welch's t, unequal variances).

    ``sided=2``: the two-sided ``confidence`` interval. ``sided=1``: ``low`` and ``high``
    are each a one-sided ``confidence`` bound. Undefined (``None``) when either sample
    has fewer than 2 values; zero-width when both have zero spread.
    """
    if a.mean is None or b.mean is None:
        return Difference(a.mean, b.mean, None, None, None, confidence, None)
    diff = b.mean - a.mean
    if a.n < 2 or b.n < 2 or a.std is None or b.std is None:
        return Difference(a.mean, b.mean, diff, None, None, confidence, None)
    df = welch_df(a.std, a.n, b.std, b.n)
    if df is None:
        return Difference(a.mean, b.mean, diff, diff, diff, confidence, None)
    se = math.sqrt(a.std**2 / a.n + b.std**2 / b.n)
    p = confidence if sided == 1 else 0.5 + confidence / 2.0
    half = t_quantile(p, df) * se
    return Difference(a.mean, b.mean, diff, diff - half, diff + half, confidence, df)


__all__ = [
    "Difference",
    "Distribution",
    "Histogram",
    "describe",
    "histogram",
    "mean_lower_bound",
    "slope",
    "t_cdf",
    "t_quantile",
    "welch",
    "welch_df",
]
