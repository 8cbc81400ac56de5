"""The IQM and its stratified bootstrap interval (hacaudit.audit.results.seeds), on populations
whose interquartile mean is known by construction; for a share over runs (a reach), the
interval floored by the pooled Wilson interval of the goals behind it, on seeds whose true
reach is known."""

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


# --------------------------------------------------------------------------- shares over runs


def test_runs_all_at_one_reach_get_the_pooled_wilson_interval_not_a_point():
    """Five seeds that each reached all 100 of their goals: the bootstrap alone gives [1, 1]
    (every resample is 1.0); given the goals behind each share, the interval is the pooled
    Wilson one of those 500 goals, of positive width. Likewise at 0% and at 50%."""
    from hacaudit.audit.engine.intervals import wilson

    assert iqm_interval([[1.0] * 5]).low == 1.0  # the defect, without the goals
    for share in (1.0, 0.0, 0.5):
        e = iqm_interval([[share] * 5], items=[[100] * 5])
        low, high = wilson(share, 500)  # equal counts: the effective n is the 500 goals
        assert (e.value, e.n) == (share, 5)
        assert e.low == pytest.approx(low) and e.high == pytest.approx(high)
        assert e.low < e.high and e.low <= share <= e.high
    assert iqm_interval([[1.0] * 5], items=[[100] * 5]).high == 1.0 > iqm_interval([[1.0] * 5], items=[[100] * 5]).low
    assert iqm_interval([[0.0] * 5], items=[[100] * 5]).high > 0.0


def test_fewer_goals_behind_the_runs_give_a_wider_interval():
    """The floor is the goals' binomial uncertainty: 5 runs of 10 goals each at 100% leave
    far more room below 100% than 5 runs of 1,000."""
    few = iqm_interval([[1.0] * 5], items=[[10] * 5])
    many = iqm_interval([[1.0] * 5], items=[[1000] * 5])
    assert few.low < many.low < 1.0


@pytest.mark.parametrize("p, goals", [(0.998, 100), (0.5, 50)])
def test_share_intervals_cover_the_runs_true_reach(p, goals):
    """Five seeds whose true reach is p by construction, each reaching Binomial(goals, p) of
    its goals: 200 intervals. At p = 0.998 most seeds reach all their goals, and the
    bootstrap alone, often of zero width at 100%, misses p in about a third of them
    (measured 63.5%); with the goals' floor it covers p (measured 98.5%; 98% at p = 0.5,
    where the bootstrap alone gave 93%)."""
    rng = np.random.default_rng(0)
    alone = floored = 0
    for r in range(200):
        shares = rng.binomial(goals, p, 5) / goals
        a = iqm_interval([shares], resamples=1000, seed=r)
        b = iqm_interval([shares], resamples=1000, seed=r, items=[[goals] * 5])
        assert b.low <= a.low and b.high >= a.high and b.low < b.high  # only ever widened
        alone += a.low <= p <= a.high
        floored += b.low <= p <= b.high
    assert floored / 200 >= 0.95
    if p > 0.99:
        assert alone / 200 <= 0.75


def test_a_share_without_its_goals_or_out_of_range_is_left_or_refused():
    """A run whose goal count is 0 (an older log that did not count them) leaves the
    bootstrap interval as it is; a share outside [0, 1] or counts that do not match are refused."""
    assert iqm_interval([[1.0] * 5], items=[[100, 100, 0, 100, 100]]).low == 1.0
    assert iqm_interval([[1.0]], items=[[100]]).low is None  # one run: no interval at all
    with pytest.raises(ValueError):
        iqm_interval([[97.0, 98.0]], items=[[100, 100]])  # a percentage, not a share
    with pytest.raises(ValueError):
        iqm_interval([[0.9, 0.8]], items=[[100]])


def test_the_held_out_table_gives_the_goal_reach_a_width():
    """The results page's held-out row: five runs at 100% reach of 200 goals each print an
    interval below 100%, the pooled Wilson one of their 1,000 goals."""
    from pathlib import Path

    from hacaudit.audit.engine.intervals import wilson
    from hacaudit.audit.results.runs import Explanation, RunSummary
    from hacaudit.audit.results.section import held_out_row
    from hacaudit.events import EvalResult

    def run(seed):
        held = EvalResult(step=0, episodes=20, mean_return=95.0, std_return=0.0, mean_reach_rate=1.0,
                          solved=True, train_steps=0, goals=200)
        ex = Explanation(nontrivial_reach=None, not_trivial=None, reliability_k2=None, reliability_k3=None,
                         horizon_median=None, goal_moved=None)
        return RunSummary(folder=Path("."), env_id="x", algorithm="a", seed=seed, config_json="{}",
                          solved_return=90.0, ended=None, held_out=(ex, held))

    reach = held_out_row("a", [run(s) for s in range(5)], 90.0)[3]
    assert reach == f"100.0% [{100 * wilson(1.0, 1000)[0]:.1f}, 100.0] (n = 5)" and reach != "100.0% [100.0, 100.0] (n = 5)"


def test_explanation_shares_over_seeds_never_get_a_zero_width_interval():
    """Five runs whose plans never came true (0 of 400 each) and whose goals were all non-trivial:
    the seeds agree exactly, and the interval still says how far the truth may lie, from the
    2,000 items behind them; without counts (older logs) the bootstrap's interval stands."""
    from types import SimpleNamespace

    from hacaudit.audit.results.runs import Explanation
    from hacaudit.audit.results.section import explanation_row

    def run(items):
        ex = Explanation(nontrivial_reach=0.5, not_trivial=1.0, reliability_k2=0.0, reliability_k3=0.0,
                         horizon_median=12.0, goal_moved=None, items=items)
        return SimpleNamespace(explanation=ex)

    counted = {"nontrivial_reach": 400, "not_trivial": 400, "reliability_k2": 400, "reliability_k3": 400}
    row = explanation_row("x", [run(counted) for _ in range(5)])
    assert row[2].startswith("100.0% [99.") and row[2].endswith(", 100.0] (n = 5)"), row[2]
    assert row[3].startswith("0.0% [0.0, 0.") and not row[3].startswith("0.0% [0.0, 0.0]"), row[3]
    assert row[5] == "12 [12, 12] (n = 5)" and row[6] == "—"  # a median of steps is no share
    bare = explanation_row("x", [run({}) for _ in range(5)])
    assert bare[3] == "0.0% [0.0, 0.0] (n = 5)"


def test_a_share_of_none_over_runs_is_written_with_a_width():
    """Two runs that realised none of their ~8,700 plans' goal 3: the pooled Wilson interval's
    upper end is 0.02%, and the table must not round it to [0.0, 0.0]."""
    from hacaudit.audit.results.section import _iqm

    text = _iqm([0.0, 0.0], ".1f", "%", scale=100.0, items=[8768, 8569])
    assert text == "0.0% [0.0, 0.02] (n = 2)"
    assert "[0.0, 0.0]" not in text
