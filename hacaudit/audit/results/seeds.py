"""Few-seed results: the interquartile mean (IQM) with a stratified bootstrap interval.

With five seeds per algorithm, a mean is at the mercy of one outlier and a median throws
most of the runs away. The IQM, the mean of the middle half of the runs (a 25% trimmed
mean), is the usual compromise for few-seed RL results. Its interval comes from a
stratified percentile bootstrap: the runs of each stratum (an env, when several envs are
pooled) are resampled within that stratum, and the IQM is taken over all of them.

A percentile bootstrap on five values is narrow: it cannot see beyond the values it was
given. ``tests/test_seeds.py`` measures its coverage on populations whose IQM is known,
and the results say n beside every interval.
"""

from __future__ import annotations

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
    """An IQM over runs, with its stratified bootstrap interval (``None`` under 2 runs)."""

    value: float
    low: float | None
    high: float | None
    n: int  #: runs
    strata: int
    confidence: float


def iqm_interval(strata: Sequence[Sequence[float]], confidence: float = 0.95,
                 resamples: int = 2000, seed: int = 0) -> SeedEstimate:
    """The IQM of all runs and its stratified percentile-bootstrap interval.

    :param strata: the runs' values, one sequence per stratum (one env: one sequence).
        Empty strata are left out.
    :param seed: seeds the resampling, so the same runs always give the same interval.
    """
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


__all__ = ["SeedEstimate", "iqm", "iqm_interval"]
