"""Few-seed results: the interquartile mean (IQM) with a stratified bootstrap interval.

With five seeds per algorithm, a mean is at the mercy of one outlier and a median throws
most of the runs away. The IQM, the mean of the middle half of the runs (a 25% trimmed
mean), is the usual compromise for few-seed RL results. Its interval comes from a
stratified percentile bootstrap: the runs of each stratum (an env, when several envs are
pooled) are resampled within that stratum, and the IQM is taken over all of them.

A percentile bootstrap on five values is narrow: it cannot see beyond the values it was
given. ``tests/test_seeds.py`` measures its coverage on populations whose IQM is known,
and the results say n beside every interval.

A share over runs (each run's reach: goals reached / goals) is not left to the bootstrap
alone: when every run has the same reach (100% on all five seeds), every resample is that
value and the percentile interval has zero width, as if the goals behind it left nothing
uncertain. Given the goals behind each run's share (``items``), the interval is widened
where it is narrower than the pooled binomial one of those goals: the Wilson interval that
the report gives the per-episode reach
(:func:`~hacaudit.audit.engine.intervals.share_of_episodes`, the runs in the episodes'
place: a design effect from the spread between runs, never below 1). Its width is positive
for any share, 0 and 1 included.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Share cut from each end of the sorted runs.
TRIM = 0.25


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """The mean of the middle half of ``values`` (``int(0.25 n)`` cut from each end)."""
    from scipy.stats import trim_mean

    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("the IQM of no values")
    return float(trim_mean(x, TRIM))


@dataclass(frozen=True)
class SeedEstimate:
    """An IQM over runs, with its stratified bootstrap interval (``None`` under 2 runs),
    for a share widened to the pooled Wilson interval of its items where that is wider."""

    value: float
    low: float | None
    high: float | None
    n: int  #: runs
    strata: int
    confidence: float


def iqm_interval(strata: Sequence[Sequence[float]], confidence: float = 0.95,
                 resamples: int = 2000, seed: int = 0,
                 items: Sequence[Sequence[float]] | None = None) -> SeedEstimate:
    """The IQM of all runs and its stratified percentile-bootstrap interval.

    :param strata: the runs' values, one sequence per stratum (one env: one sequence).
        Empty strata are left out.
    :param seed: seeds the resampling, so the same runs always give the same interval.
    :param items: for values that are shares (in [0, 1]), the number of items behind each
        (a run's goals), laid out as ``strata``. The interval then reaches at least as far
        as the pooled Wilson interval of those items (:func:`share_floor`), so it never has
        zero width; without a count for every run (0: not in an older log) it is the
        bootstrap's alone.
    """
    est = _bootstrapped(strata, confidence, resamples, seed)
    if items is None or est.low is None:
        return est
    floor = share_floor(strata, items, confidence)
    if floor is None:
        return est
    return dataclasses.replace(est, low=min(est.low, floor[0]), high=max(est.high, floor[1]))


def share_floor(strata: Sequence[Sequence[float]], items: Sequence[Sequence[float]],
                confidence: float = 0.95) -> tuple[float, float] | None:
    """The pooled binomial interval of the items behind the runs' shares: the interval the
    report gives a per-episode reach (:func:`~hacaudit.audit.engine.intervals.share_of_episodes`),
    over the runs; ``None`` under 2 runs, or when a run's count is not positive."""
    from hacaudit.audit.engine.intervals import share_of_episodes

    shares = [float(v) for s in strata for v in s]
    counts = [float(n) for s in items for n in s]
    if len(counts) != len(shares):
        raise ValueError(f"{len(shares)} shares and {len(counts)} item counts")
    if any(not 0.0 <= v <= 1.0 for v in shares):
        raise ValueError("shares must lie in [0, 1]")
    e = share_of_episodes(shares, counts, confidence)
    return (e.low, e.high) if e.enough else None


def _bootstrapped(strata: Sequence[Sequence[float]], confidence: float, resamples: int,
                  seed: int) -> SeedEstimate:
    from scipy.stats import bootstrap, trim_mean

    groups = [np.asarray(s, dtype=np.float64).ravel() for s in strata]
    groups = [g for g in groups if g.size]
    n = sum(g.size for g in groups)
    if n == 0:
        raise ValueError("the IQM of no runs")
    value = iqm(np.concatenate(groups))
    if all(g.size < 2 for g in groups):
        return SeedEstimate(value, None, None, n, len(groups), confidence)
    # a stratum of one run is resampled as itself (scipy needs two values per sample)
    fixed = np.concatenate([g for g in groups if g.size < 2]) if any(g.size < 2 for g in groups) else None
    sampled = tuple(g for g in groups if g.size >= 2)

    def statistic(*xs: np.ndarray, axis: int = -1) -> np.ndarray:
        parts = [np.asarray(x) for x in xs]
        if fixed is not None:
            shape = parts[0].shape[:-1] + (fixed.size,)
            parts.append(np.broadcast_to(fixed, shape))
        return trim_mean(np.concatenate(parts, axis=-1), TRIM, axis=-1)

    res = bootstrap(sampled, statistic, n_resamples=resamples, vectorized=True, paired=False,
                    confidence_level=confidence, method="percentile", rng=np.random.default_rng(seed))
    ci = res.confidence_interval
    return SeedEstimate(value, float(ci.low), float(ci.high), n, len(groups), confidence)


__all__ = ["SeedEstimate", "iqm", "iqm_interval", "share_floor"]
