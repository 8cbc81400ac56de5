"""The IQM and its stratified bootstrap interval (hacaudit.audit.results.seeds), on populations
whose interquartile mean is known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from hacaudit.audit.results.seeds import iqm, iqm_interval


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == pytest.approx(3.0)  # one cut from each end
    assert iqm([5.0, -1.0, 2.0, 8.0]) == pytest.approx(3.5)  # 4 runs: one cut from each end
    assert iqm([7.0]) == 7.0
    with pytest.raises(ValueError):
        iqm([])


def test_one_run_has_no_interval_and_equal_runs_a_point():
    e = iqm_interval([[3.0]])
    assert (e.value, e.low, e.high, e.n) == (3.0, None, None, 1)
    e = iqm_interval([[2.0, 2.0, 2.0]])
    assert e.low == e.high == 2.0


def test_the_same_runs_give_the_same_interval():
    runs = [[1.0, 4.0, 2.5, 9.0, 3.0]]
    assert iqm_interval(runs, seed=3) == iqm_interval(runs, seed=3)


@pytest.mark.parametrize("draw, true", [
    (lambda rng, n: rng.uniform(0.0, 1.0, n), 0.5),
    (lambda rng, n: rng.normal(0.0, 1.0, n), 0.0),
])
def test_five_seed_intervals_cover_the_true_iqm(draw, true):
    """Five runs per interval, 200 intervals: coverage near the nominal 95% (measured 89-93%;
    a percentile bootstrap on five values is a little narrow, as the module says)."""
    rng = np.random.default_rng(0)
    covered = 0
    for r in range(200):
        e = iqm_interval([draw(rng, 5)], resamples=1000, seed=r)
        covered += e.low <= true <= e.high
    assert 0.85 <= covered / 200 <= 0.99


def test_strata_are_resampled_within_themselves():
    """Two envs of five runs each, U(0, 1) and U(2, 3): the pooled IQM is 1.5. A bootstrap
    that pooled the strata before resampling would draw some resamples with more runs of
    one env than the other; stratified, every resample keeps five of each."""
    rng = np.random.default_rng(1)
    covered = 0
    for r in range(200):
        e = iqm_interval([rng.uniform(0, 1, 5), rng.uniform(2, 3, 5)], resamples=1000, seed=r)
        assert e.strata == 2 and e.n == 10
        covered += e.low <= 1.5 <= e.high
    assert covered / 200 >= 0.85
    # every resample keeps five runs of each env, so the interval never reaches what a
    # resample of six runs of the first env and four of the second would give
    e = iqm_interval([[0.0] * 5, [10.0] * 5])
    assert e.low == e.high == 5.0
