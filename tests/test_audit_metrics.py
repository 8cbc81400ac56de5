"""The audit's pure functions: per-episode definitions and statistics, on hand-made cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hacaudit.audit.engine import metrics as M
from hacaudit.audit.engine import stats as S

THR = np.array([1.0, 1.0])


def line(T):
    """s_t = (t, 0) for t = 0..T."""
    return np.array([[float(t), 0.0] for t in range(T + 1)])


# ----------------------------------------------------------------- plan reliability


def test_goal_k_is_due_within_k_plus_one_windows():
    states = line(10)  # T = 10
    H = 2
    # plan at t=1, goals at x = 5 (visited at step 5: within (1, 1 + 2H] = (1, 5]) and at
    # x = 8 (visited at step 8: within (1, 1 + 3H] = (1, 7]? no: 8 > 7, failed)
    g = np.array([[[5.0, 0.0], [8.0, 0.0]]])
    realised, evaluable = M.plan_goals_realised(states, np.array([1]), g, np.array([2]), H, THR)
    assert realised.tolist() == [[True, False]]
    assert evaluable.tolist() == [[True, True]]


def test_the_state_the_plan_was_made_from_does_not_count():
    states = line(6)
    g = np.array([[[2.0, 0.0]]])  # s_2 itself
    realised, _ = M.plan_goals_realised(states, np.array([2]), g, np.array([1]), 2, THR)
    assert realised.tolist() == [[False]]
    realised, _ = M.plan_goals_realised(states, np.array([1]), g, np.array([1]), 2, THR)
    assert realised.tolist() == [[True]]


def test_goals_past_the_episode_end_are_censored_unless_reached():
    states = line(4)  # T = 4
    g = np.array([[[4.0, 0.0], [9.0, 0.0]]])  # plan at t=2: deadlines 2 + 4 = 6 and 8, both > T
    realised, evaluable = M.plan_goals_realised(states, np.array([2]), g, np.array([2]), 2, THR)
    assert realised.tolist() == [[True, False]]
    assert evaluable.tolist() == [[True, False]]  # goal 2 censored
    assert M.first_break(realised, evaluable, np.array([2])).tolist() == [M.CENSORED]


def test_thresholds_are_strict_and_per_dim():
    states = np.array([[0.0, 0.0], [1.0, 0.5], [0.5, 2.0]])
    thr = np.array([1.0, 0.6])
    g = np.array([[[0.0, 0.0]], [[0.4, 2.5]]])
    realised, _ = M.plan_goals_realised(states, np.array([0, 0]), g, np.array([1, 1]), 1, thr)
    # |1 - 0| = 1 is not < 1; (0.5, 2.0) vs (0.4, 2.5): 0.1 < 1 and 0.5 < 0.6
    assert realised.tolist() == [[False], [True]]


def test_padded_plans_and_blocks_agree_with_one_by_one():
    rng = np.random.default_rng(3)
    states = np.cumsum(rng.normal(0, 0.6, (60, 2)), axis=0)
    P, n = 40, 4
    times = rng.integers(0, 60, P)
    lengths = rng.integers(0, n + 1, P)
    G = states[np.clip(times[:, None] + rng.integers(1, 12, (P, n)), 0, 59)] + rng.normal(0, 0.5, (P, n, 2))
    G[np.arange(n)[None, :] >= lengths[:, None]] = np.nan
    r_all, e_all = M.plan_goals_realised(states, times, G, lengths, 3, THR)
    for p in range(P):
        for k in range(n):
            if k >= lengths[p]:
                assert not r_all[p, k] and not e_all[p, k]
                continue
            hi = min(times[p] + (k + 2) * 3, 59)
            hit = any(np.all(np.abs(states[j] - G[p, k]) < THR) for j in range(times[p] + 1, hi + 1))
            assert r_all[p, k] == hit
            assert e_all[p, k] == (hit or times[p] + (k + 2) * 3 <= 59)


def test_first_break():
    realised = np.array([[True, True], [True, False], [False, True], [True, False], [False, False]])
    evaluable = np.array([[True, True], [True, True], [True, True], [True, False], [False, False]])
    lengths = np.array([2, 2, 2, 2, 0])
    assert M.first_break(realised, evaluable, lengths).tolist() == [M.HELD, 2, 1, M.CENSORED, M.HELD]


# ----------------------------------------------------------------- stability


def test_goal_in_force():
    f = M.goal_in_force(np.array([0, 1, 2, 5, 6, 8, -1]), np.array([0, 2, 6]), np.array([0, 1, 2]), 8)
    assert f.tolist() == [0, 0, 1, 1, 2, -1, -1]


def test_consecutive_plan_distances_same_goal_and_goal_change():
    nan = np.nan
    G = np.array([
        [[0.0, 0.0], [2.0, 0.0]],
        [[0.5, 0.0], [2.0, 3.0]],  # same goal as the first: j1 0.5, j2 3
        [[2.0, 1.0], [nan, nan]],  # next goal: its j1 vs the previous j2: (2, 3) vs (2, 1) -> 2
        [[9.0, 9.0], [nan, nan]],  # two goals later: not compared
    ])
    same, same_rows, change, change_rows = M.consecutive_plan_distances(G, np.array([0, 0, 1, 3]), THR)
    assert same_rows.tolist() == [0] and same.tolist() == [[0.5, 3.0]]
    assert change_rows.tolist() == [1] and change.tolist() == [[2.0]]


def test_threshold_units_and_jumps():
    thr = np.array([0.5, 2.0])
    assert M.threshold_distance(np.array([1.0, 1.0]), np.array([0.0, 0.0]), thr) == 2.0
    states = np.array([[0.0, 0.0], [0.5, 0.0], [1.1, 0.0], [1.1, 4.5]])
    assert M.state_jumps(states, thr).tolist() == [False, True, True]


def test_reach_rate():
    assert M.reach_rate([True, False, True, True]) == 0.75 and M.reach_rate([]) is None


# ----------------------------------------------------------------- statistics


@pytest.mark.parametrize("p,df,expected", [
    (0.95, 1, 6.313752), (0.95, 4, 2.131847), (0.975, 10, 2.228139), (0.99, 30, 2.457262),
    (0.95, 100, 1.660234), (0.95, math.inf, 1.644854), (0.05, 4, -2.131847),
])
def test_t_quantiles_match_tables(p, df, expected):
    assert S.t_quantile(p, df) == pytest.approx(expected, abs=2e-6)


def test_t_cdf_inverts_quantile():
    for df in (1.5, 3, 17.2):
        for p in (0.6, 0.9, 0.999):
            assert S.t_cdf(S.t_quantile(p, df), df) == pytest.approx(p, abs=1e-10)


def test_mean_lower_bound():
    x = np.array([0.9] * 5 + [1.0] * 5)
    lb = S.mean_lower_bound(x.mean(), x.std(ddof=1), x.size, 0.95)
    assert lb == pytest.approx(0.95 - 1.833113 * x.std(ddof=1) / math.sqrt(10), abs=1e-6)
    assert S.mean_lower_bound(0.7, 0.0, 5, 0.95) == 0.7
    assert S.mean_lower_bound(0.7, None, 1, 0.95) is None


def test_welch_interval():
    a = S.describe([1.0, 2.0, 3.0, 4.0])
    b = S.describe([2.0, 4.0, 6.0])
    w = S.welch(a, b, 0.95)
    va, vb = np.var([1, 2, 3, 4], ddof=1) / 4, np.var([2, 4, 6], ddof=1) / 3
    df = (va + vb) ** 2 / (va**2 / 3 + vb**2 / 2)
    half = S.t_quantile(0.975, df) * math.sqrt(va + vb)
    assert w.diff == 1.5 and w.df == pytest.approx(df)
    assert (w.low, w.high) == (pytest.approx(1.5 - half), pytest.approx(1.5 + half))
    assert S.welch(S.describe([1.0]), b).low is None


def test_describe_histogram_slope():
    d = S.describe([1.0, 2.0, 3.0, 4.0])
    assert (d.q1, d.median, d.q3, d.std) == (1.75, 2.5, 3.25, pytest.approx(1.2909944))
    h = S.histogram([0.0, 0.1, 0.2, 0.3, 0.6, 0.7, 0.9, 1.0], 10)
    assert h.counts == (1, 1, 1, 1, 0, 0, 1, 1, 0, 2)
    assert h.edges[0] == 0.0 and h.edges[-1] == 1.0 and len(h.edges) == 11
    assert S.slope([3.0, 5.0, 7.0]) == 2.0 and S.slope([1.0]) is None
    assert S.describe([]).mean is None


def test_in_order_chain_on_hand_made_states():
    """s = 0, 1, 2, 3, 4 (1-d, threshold 0.5, H = 1); rewards -1 a step."""
    states = np.arange(5.0)[:, None]
    cum = -np.arange(5.0)
    goals = np.array([[[2.0], [1.0], [3.0]],   # goal 2 lies behind goal 1: out of order
                      [[1.0], [2.0], [3.0]]])  # in order, one step each
    rewards = np.array([[-5.0] * 3, [-1.0, -1.0, -0.5]])  # plan 2's goal 3 asks too much
    tau, tau_s = M.plan_goals_in_order(states, cum, np.array([0, 0]), goals, rewards,
                                             np.array([3, 3]), 1, np.array([0.5]))
    assert tau_s.tolist() == [[2, -1, -1], [1, 2, 3]]
    assert tau.tolist() == [[2, -1, -1], [1, 2, -1]]
    # a window is (t, t + (k+1) H]: goal 1 at s_2 is in time for H = 1 (deadline 2), not for
    # a plan made at t = 0 whose first goal only comes true at s_3
    late, _ = M.plan_goals_in_order(states, cum, np.array([0]), np.array([[[3.0]]]),
                                          np.array([[-9.0]]), np.array([1]), 1, np.array([0.5]))
    assert late.tolist() == [[-1]]
    ev = M.plan_goals_evaluated(np.array([0, 2, 4]), np.array([3, 3, 3]), 3, 1, 4, False)
    assert ev.tolist() == [[True, True, True], [True, False, False], [False, False, False]]
    assert M.plan_goals_evaluated(np.array([2]), np.array([3]), 3, 1, 4, True).all()
    # an episode of no steps
    empty = M.plan_goals_in_order(states[:1], cum[:1], np.array([0]), goals[:1], rewards[:1],
                                        np.array([3]), 1, np.array([0.5]))
    assert empty[0].tolist() == [[-1, -1, -1]]


def test_plan_chains_of_many_episodes_equal_each_on_its_own():
    """The batched chains (the report's fast path) are exactly the one-episode chains, on
    random episodes of different lengths (one of 0 steps), plan widths and reward demands,
    with states that come near the goals often enough for long chains."""
    rng = np.random.default_rng(5)
    thr = np.array([0.3, 0.2])
    H = 4
    episodes = []
    for T in (0, 1, 7, 30, 55, 12, 40, 80, 25, 64):
        walk = np.cumsum(rng.normal(0, 0.15, (T + 1, 2)), axis=0)
        cum = np.concatenate([[0.0], np.cumsum(rng.normal(0.1, 1.0, T))])
        P, n = int(rng.integers(0, 9)), int(rng.integers(1, 6))
        times = np.sort(rng.integers(0, T + 1, P))
        G = walk[np.clip(times[:, None] + H * np.arange(1, n + 1)[None, :], 0, T)] + rng.normal(0, 0.1, (P, n, 2))
        R = np.where(rng.random((P, n)) < 0.5, np.nan, rng.normal(0, 1.0, (P, n)))
        lengths = rng.integers(1, n + 1, P)
        episodes.append((walk, cum, times, G, R, lengths))
    many = M.plan_goals_in_order_many(episodes, H, thr)
    realised = 0
    for ep, (tau, tau_s) in zip(episodes, many):
        one, one_s = M.plan_goals_in_order(*ep, H, thr)
        np.testing.assert_array_equal(tau, one)
        np.testing.assert_array_equal(tau_s, one_s)
        realised += int((one_s[:, 1:] >= 0).sum()) if one_s.size else 0
    assert realised > 10  # chains past the first goal occur, so the comparison has teeth
    assert M.plan_goals_in_order_many([], H, thr) == []
