"""When a plan's goals come true: the in-order chain and which goals count, as pure functions.

A plan made at episode time ``i`` lists goals ``g_1 .. g_n``. The two definitions here
are the report's plan reliability (Appendix D.1, :mod:`hacaudit.audit.engine.figures.plan_reliability`)
and the evaluation's bars on it (``eval.min_reliability_k2``, ``eval.min_reliability_k3``),
so that training stops on the very figure that ``hacaudit report`` prints:

* :func:`plan_goals_in_order`: when each goal came true, in order and in time;
* :func:`plan_goals_evaluated`: which goals count, whatever became of them;
* :func:`reliability_counts`: the two combined into counts per goal position.

Conventions are those of :mod:`hacaudit.audit.engine.metrics`: ``T + 1`` states ``s_0 .. s_T``
(goal dims), episode-relative times, distances in threshold units.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

#: Upper bound on the elements of one (plans, goals, dims, window) block, to keep the
# per-episode working memory small (16 MB of float64).
BLOCK_ELEMENTS = 2_000_000


def plan_goals_in_order(
    states: np.ndarray,
    cum_rewards: np.ndarray,
    plan_times: np.ndarray,
    goal_states: np.ndarray,
    goal_rewards: np.ndarray,
    lengths: np.ndarray,
    H: int,
    thresholds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """When each plan goal came true **in order and in time**, for one episode.

    **Definition.** Let ``tau_0 = i``, the episode time the plan was made. Goal ``k``
    (1-based) comes true at the first time ``tau_k`` with ``tau_{k-1} < tau_k <=
    i + (k + 1) * H`` at which ``s_{tau_k}`` is within the thresholds of the goal state
    and the reward collected over ``(tau_{k-1}, tau_k]`` is at least the goal's minimum
    reward (a NaN minimum sets no condition). A goal whose predecessor did not come
    true does not come true. The earliest match is taken, which never hurts a later
    goal: every later window starts after it. The *state-only* chain is the same
    without the reward condition. Both chains share one pass over the states.

    Whether a goal is *evaluated* is not decided here (see :func:`plan_goals_evaluated`):
    this function says only what happened.

    :param states: ``(T + 1, d)`` states ``s_0 .. s_T`` (goal dims).
    :param cum_rewards: ``(T + 1,)`` reward collected up to each time (``cum[0] = 0``).
    :param goal_rewards: ``(P, n)`` minimum reward of each plan goal.
    :returns: ``(tau, tau_state)``, both ``(P, n)`` int64: ``tau_k`` (episode time) with
        and without the reward condition, ``-1`` where the goal did not come true (or
        lies past the plan's length).
    """
    states = np.asarray(states, dtype=np.float64)
    times = np.asarray(plan_times, dtype=np.int64)
    g = np.asarray(goal_states, dtype=np.float64)
    P, n, d = g.shape
    tau = np.full((P, n), -1, dtype=np.int64)
    tau_s = tau.copy()
    T = states.shape[0] - 1
    window = min((n + 1) * H, T)
    if P == 0 or n == 0 or window == 0:  # (an episode of 0 steps: nothing can come true)
        return tau, tau_s
    cum = np.asarray(cum_rewards, dtype=np.float64)
    fut = np.concatenate([states[1:], np.full((window, d), np.nan)], axis=0)
    win = sliding_window_view(fut, window, axis=0)  # win[i, :, j] = s_{i + 1 + j}
    cfut = sliding_window_view(np.concatenate([cum[1:], np.full(window, np.nan)]), window)
    lengths = np.asarray(lengths, dtype=np.int64)
    need_all = np.asarray(goal_rewards, dtype=np.float64)
    block = max(1, BLOCK_ELEMENTS // (d * max(window, 1)))
    for lo in range(0, P, block):
        hi = min(P, lo + block)
        t = times[lo:hi]
        w, cw = win[t], cfut[t]
        j = np.arange(window)
        prev = np.stack([t, t])  # tau_{k-1} of the two chains: [0] state only, [1] reward met too
        alive = np.ones((2, hi - lo), dtype=bool)
        for k in range(int(lengths[lo:hi].max())):
            if not alive.any():
                break  # every chain of the block broke: the rest stays -1
            span = min((k + 2) * H, window)
            near = np.abs(w[:, 0, :span] - g[lo:hi, k, 0, None]) < thresholds[0]
            for dim in range(1, d):
                near &= np.abs(w[:, dim, :span] - g[lo:hi, k, dim, None]) < thresholds[dim]
            need = need_all[lo:hi, k]
            hit = near & (j[:span] > (prev - t - 1)[:, :, None])  # (2, B, span)
            with np.errstate(invalid="ignore"):
                hit[1] &= np.isnan(need)[:, None] | (cw[:, :span] - cum[prev[1]][:, None] >= need[:, None])
            alive &= hit.any(axis=2) & (k < lengths[lo:hi])
            first = t + 1 + hit.argmax(axis=2)
            tau_s[lo:hi, k] = np.where(alive[0], first[0], -1)
            tau[lo:hi, k] = np.where(alive[1], first[1], -1)
            prev = np.where(alive, first, prev)
    return tau, tau_s


def plan_goals_evaluated(
    plan_times: np.ndarray, lengths: np.ndarray, n: int, H: int, T: int, terminated: bool
) -> np.ndarray:
    """Which plan goals count for reliability, whatever became of them.

    Goal ``k`` of a plan made at ``i < T`` is evaluated when its window
    ``(i, i + (k + 1) * H]`` fits in the episode (``i + (k + 1) * H <= T``), or when the
    episode ended by termination (a goal the episode ended before has failed there).
    A plan made at ``T`` (after the last step) explains no future and counts nowhere.
    Nothing here looks at an outcome, so no figure can flatter by leaving failures out.

    :returns: ``(P, n)`` bool.
    """
    times = np.asarray(plan_times, dtype=np.int64)[:, None]
    k = np.arange(1, n + 1)[None, :]
    in_plan = k <= np.asarray(lengths, dtype=np.int64)[:, None]
    fits = (times + (k + 1) * H <= T) | bool(terminated)
    return in_plan & fits & (times < T)


def reliability_counts(tau: np.ndarray, evaluated: np.ndarray, positions: int) -> tuple[np.ndarray, np.ndarray]:
    """Plan goals ``1 .. positions`` of some plans: how many count, how many came true.

    ``tau`` is :func:`plan_goals_in_order`'s chain with the reward condition and
    ``evaluated`` :func:`plan_goals_evaluated`'s mask, both ``(P, n)``. A goal counts when
    it is evaluated, and is realised when it also came true. Reliability at ``k`` is
    ``realised[k - 1] / evaluated[k - 1]``, pooled over episodes by summing the counts, as
    the report pools them.

    :returns: ``(evaluated, realised)``, both ``(positions,)`` int64 (0 past ``n``).
    """
    ev = np.asarray(evaluated, dtype=bool)
    m = min(ev.shape[1], positions)
    counted = np.zeros(positions, dtype=np.int64)
    realised = np.zeros(positions, dtype=np.int64)
    counted[:m] = ev[:, :m].sum(axis=0)
    realised[:m] = (ev[:, :m] & (np.asarray(tau)[:, :m] >= 0)).sum(axis=0)
    return counted, realised


__all__ = ["plan_goals_evaluated", "plan_goals_in_order", "reliability_counts"]
