"""The paper's audit figures for one episode, as pure functions on numpy arrays.

Shared conventions (the streaming aggregator in :mod:`hacaudit.audit.engine.aggregate`
feeds these from the log):

* An episode of ``T`` env steps has ``T + 1`` states ``s_0 .. s_T`` (goal dims only):
  ``s_0`` is the first ``EnvStep.state``, ``s_j`` (``j >= 1``) the ``next_state`` of
  its ``j``-th step. Times are episode-relative: log step minus the episode's first
  log step.
* A plan made at episode time ``i`` was made from ``s_i`` (a ``Plan`` at log step ``t``
  is made from the state of the ``EnvStep`` at log step ``t``), so ``0 <= i <= T``.
* Distances are in **threshold units**: ``max_d |a_d - b_d| / threshold_d``. A state
  ``s`` reaches a goal state ``g`` when every ``|s_d - g_d| < threshold_d``, i.e. when
  the distance is below 1. Plan goals are judged on their goal state only; the
  minimum reward of a plan goal is not checked (the log cannot say which reward
  would have been collected "for" a hypothetical goal).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

# The in-order chain and the outcome-free inclusion rule are shared with the evaluation's
# solved bars, which may not import the audit: they live with the goal arithmetic.
from hacaudit.envs.goals import threshold_distance, within
from hacaudit.envs.plan_goals import BLOCK_ELEMENTS, plan_goals_evaluated, plan_goals_in_order

#: Plan-goal status codes of :func:`first_break`.
HELD, CENSORED = 0, -1


def reach_rate(reached: np.ndarray | list[bool]) -> float | None:
    """Share of an episode's goals that were reached; ``None`` for an episode without goals."""
    r = np.asarray(reached, dtype=bool)
    return float(r.mean()) if r.size else None


def plan_goals_realised(
    states: np.ndarray,
    plan_times: np.ndarray,
    goal_states: np.ndarray,
    lengths: np.ndarray,
    H: int,
    thresholds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Which plan goals the agent later actually reached (Appendix D.1), for one episode.

    **Definition.** Goal ``k`` (1-based) of a plan made at episode time ``i`` is
    *realised* when some state visited after the plan was made, within ``(k + 1) * H``
    steps of it, reaches the goal state: ``s_j`` reaches ``g_k`` for some
    ``i < j <= min(i + (k + 1) * H, T)``. The plan assumes each goal takes at most H
    steps, so ``g_k`` is due by ``i + k * H``; the extra H is the window of the goal
    already in force when the plan was made (a plan is made mid-window, and the
    agent finishes its current goal before it proposes the next). Goals are checked
    each on its own, not in order.

    A goal that is not realised is *failed* when its whole deadline lies inside the
    episode (``i + (k + 1) * H <= T``), and *censored* otherwise: the episode ended
    (terminated or timed out) before the agent had the time the plan allows.
    Censored goals are left out of reliability shares.

    :param states: ``(T + 1, d)`` states ``s_0 .. s_T`` of the episode (goal dims).
    :param plan_times: ``(P,)`` episode time ``i`` of each plan, ``0 <= i <= T``.
    :param goal_states: ``(P, n, d)`` plan goal states, NaN-padded past each plan's length.
    :param lengths: ``(P,)`` number of goals of each plan.
    :returns: ``(realised, evaluable)``, both ``(P, n)`` bool; ``evaluable`` is realised
        or failed (so censored = within the plan's length and not evaluable). Both
        are False past a plan's length.
    """
    states = np.asarray(states, dtype=np.float64)
    plan_times = np.asarray(plan_times, dtype=np.int64)
    goal_states = np.asarray(goal_states, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.int64)
    thresholds = np.asarray(thresholds, dtype=np.float64)
    P, n, d = goal_states.shape
    realised = np.zeros((P, n), dtype=bool)
    if P == 0 or n == 0:
        return realised, realised.copy()
    T = states.shape[0] - 1
    window = (n + 1) * H
    future = states[1:]  # future[j] = s_{j+1}; the window of a plan at i is future[i : i + window]
    padded = np.concatenate([future, np.full((window, d), np.nan)], axis=0)
    windows = sliding_window_view(padded, window, axis=0)  # (T + 1, d, window)
    deadline = (np.arange(1, n + 1) + 1) * H  # (n,)
    block = max(1, BLOCK_ELEMENTS // (d * window))
    for lo in range(0, P, block):
        hi = min(P, lo + block)
        w = windows[plan_times[lo:hi]]  # (B, d, window)
        longest = int(lengths[lo:hi].max())
        for k in range(longest):  # goal k + 1 looks at its own deadline only
            span = int(deadline[k])
            hit = np.ones((hi - lo, span), dtype=bool)
            for dim in range(d):
                diff = w[:, dim, :span] - goal_states[lo:hi, k, dim, None]
                np.abs(diff, out=diff)
                hit &= diff < thresholds[dim]
            realised[lo:hi, k] = hit.any(axis=1)
    in_plan = np.arange(n)[None, :] < lengths[:, None]
    realised &= in_plan
    evaluable = realised | (in_plan & (plan_times[:, None] + deadline[None, :] <= T))
    return realised, evaluable


def plan_goals_in_order_many(episodes: list[tuple], H: int,
                             thresholds: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`plan_goals_in_order` of several episodes in one pass (same ``H`` and thresholds).

    ``episodes`` are ``(states, cum_rewards, plan_times, goal_states, goal_rewards, lengths)``
    as the single-episode function takes them; the result is its ``(tau, tau_state)`` for
    each, exactly as if each episode were computed on its own. The episodes are laid end to
    end with a gap of NaN states (and NaN rewards) as long as the longest window, so no
    window reaches into the next episode and a NaN is never within a threshold. One call
    over many short episodes costs a few numpy calls per goal position instead of a few
    per goal position *and episode*.
    """
    if not episodes:
        return []
    d = np.asarray(episodes[0][0]).shape[1]
    n_max = max(np.asarray(e[3]).shape[1] for e in episodes)
    gap = (n_max + 1) * H
    states, cums, times, G, R, lengths, offsets = [], [], [], [], [], [], []
    nan_states, nan_cum = np.full((gap, d), np.nan), np.full(gap, np.nan)
    offset = 0
    for s, c, t, g, r, n in episodes:
        s = np.asarray(s, dtype=np.float64)
        g, r = np.asarray(g, dtype=np.float64), np.asarray(r, dtype=np.float64)
        n_e = g.shape[1]
        states += [s, nan_states]
        cums += [np.asarray(c, dtype=np.float64), nan_cum]
        times.append(np.asarray(t, dtype=np.int64) + offset)
        G.append(np.pad(g, ((0, 0), (0, n_max - n_e), (0, 0)), constant_values=np.nan))
        R.append(np.pad(r, ((0, 0), (0, n_max - n_e)), constant_values=np.nan))
        lengths.append(np.asarray(n, dtype=np.int64))
        offsets.append(offset)
        offset += s.shape[0] + gap
    tau, tau_s = plan_goals_in_order(np.concatenate(states), np.concatenate(cums), np.concatenate(times),
                                     np.concatenate(G), np.concatenate(R), np.concatenate(lengths), H,
                                     thresholds)
    out, row = [], 0
    for (_, _, _, g, _, _), o in zip(episodes, offsets):
        P, n_e = np.asarray(g).shape[:2]
        a, b = tau[row:row + P, :n_e], tau_s[row:row + P, :n_e]
        out.append((np.where(a >= 0, a - o, -1), np.where(b >= 0, b - o, -1)))
        row += P
    return out


def first_break(realised: np.ndarray, evaluable: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Where each plan breaks: the first goal ``k`` (1-based) that failed, for each plan.

    Goals are taken in plan order. A plan whose goals were all realised *held*
    (:data:`HELD`, 0); a plan whose first goal that was not realised is censored is
    :data:`CENSORED` (-1): the episode ended before it could break.
    """
    realised = np.asarray(realised, dtype=bool)
    P, n = realised.shape
    if n == 0:
        return np.zeros(P, dtype=np.int64)
    in_plan = np.arange(n)[None, :] < np.asarray(lengths)[:, None]
    not_realised = in_plan & ~realised
    has = not_realised.any(axis=1)
    first = not_realised.argmax(axis=1)
    failed = np.asarray(evaluable, dtype=bool)[np.arange(P), first]
    return np.where(~has, HELD, np.where(failed, first + 1, CENSORED)).astype(np.int64)


def goal_in_force(
    times: np.ndarray, goal_starts: np.ndarray, goal_indices: np.ndarray, T: int
) -> np.ndarray:
    """The goal index in force at each episode time (``-1`` for none).

    Goal ``goal_indices[j]`` is in force from episode time ``goal_starts[j]`` (its
    ``GoalProposed`` step) until the next goal starts; nothing is in force at time
    ``T`` (the episode is over) or before the first goal.
    """
    times = np.asarray(times, dtype=np.int64)
    starts = np.asarray(goal_starts, dtype=np.int64)
    order = np.argsort(starts, kind="stable")
    starts, idx = starts[order], np.asarray(goal_indices, dtype=np.int64)[order]
    pos = np.searchsorted(starts, times, side="right") - 1
    out = np.where(pos >= 0, idx[np.clip(pos, 0, None)] if idx.size else -1, -1)
    return np.where((times >= T) | (times < 0), -1, out).astype(np.int64)


def state_jumps(states: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Per step ``j`` (``0 <= j < T``): whether ``s_j -> s_{j+1}`` moved more than a threshold in some dim.

    Such a step is a *surprise* for plan stability: the agent landed somewhere its
    last plan did not start from.
    """
    states = np.asarray(states, dtype=np.float64)
    if states.shape[0] < 2:
        return np.zeros(0, dtype=bool)
    return threshold_distance(states[1:], states[:-1], thresholds) > 1.0


def consecutive_plan_distances(
    goal_states: np.ndarray, in_force: np.ndarray, thresholds: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Distances between consecutive plans' goals meant for the same future (plan stability).

    Plans (in time order, one episode) are compared pairwise, each with the next:

    * **same goal in force** at both plans: goal ``j`` of the earlier plan against goal
      ``j`` of the later one (both mean "the j-th goal from here");
    * **goal change**: the later plan was made under the next goal (index + 1): goal
      ``j + 1`` of the earlier plan against goal ``j`` of the later one (the earlier
      plan's first goal is the goal that has just ended).

    Other pairs (no goal in force, or more than one goal change between them) are
    not compared.

    :param goal_states: ``(P, n, d)``, NaN-padded past each plan's length.
    :param in_force: ``(P,)`` goal index in force at each plan (see :func:`goal_in_force`).
    :returns: ``(same, same_pair, change, change_pair)``: ``same`` is ``(pairs, n)``
        distances in threshold units (NaN where a goal is missing in either plan),
        ``same_pair`` the index of the earlier plan of each row; ``change`` is
        ``(pairs, n - 1)`` likewise.
    """
    g = np.asarray(goal_states, dtype=np.float64)
    f = np.asarray(in_force, dtype=np.int64)
    P, n, _ = g.shape
    a = np.arange(max(P - 1, 0))
    ok = (f[a] >= 0) & (f[a + 1] >= 0)
    same_rows = a[ok & (f[a + 1] == f[a])]
    change_rows = a[ok & (f[a + 1] == f[a] + 1)]
    with np.errstate(invalid="ignore"):
        same = threshold_distance(g[same_rows], g[same_rows + 1], thresholds)
        change = threshold_distance(g[change_rows, 1:], g[change_rows + 1, : n - 1], thresholds)
    return same, same_rows, change.reshape(len(change_rows), max(n - 1, 0)), change_rows


#: Outcome codes of :func:`plan_end_outcomes`, for the plans that ended at a stable goal.
END_NOT_FORETOLD, END_CAME_TRUE, END_BROKE, END_ELSEWHERE, END_LATE, END_CUT = range(6)
#: The report's name of each outcome code (``END_NOT_FORETOLD`` is never counted).
END_OUTCOMES = {
    END_CAME_TRUE: "came_true",  # the episode ended at the plan's last goal, or stayed there
    END_BROKE: "broke",  # a goal of the plan did not come true in order and in time
    END_ELSEWHERE: "ended_elsewhere",  # held; the episode terminated outside the last goal
    END_LATE: "ended_there_late",  # held; terminated within it, after t + (n+2)*H
    END_CUT: "cut_off",  # held; a time limit ended the episode, after the states left it
}


def plan_end_outcomes(
    states: np.ndarray,
    terminated: bool,
    plan_times: np.ndarray,
    goal_states: np.ndarray,
    lengths: np.ndarray,
    foretells_end: np.ndarray,
    tau: np.ndarray,
    H: int,
    thresholds: np.ndarray,
) -> np.ndarray:
    """Per plan: whether it foretold where its episode ends, and how that turned out.

    **Definition.** A plan whose planner stopped at a stable goal (``foretells_end``:
    ``PlanEnd.FIXED_POINT``, Appendix E's "stay here", or ``PlanEnd.ENDS_EPISODE``, a
    goal in the env's terminal region) says more than its goals: that the agent stays,
    and the episode ends, at its last goal ``g_n``. That came true
    (:data:`END_CAME_TRUE`) when every goal came true in order and in time (``tau_n >= 0``,
    :func:`plan_goals_in_order`) and then either

    * the episode *terminated* by ``i + (n + 2) * H`` (the deadline a goal ``n + 1`` would
      have) with its last state ``s_T`` within the thresholds of ``g_n``; the states
      between ``tau_n`` and ``T`` are free, as they are between any two goals (a lander
      may bounce out of its landing goal before it comes to rest); or
    * every state from ``s_{tau_n}`` to ``s_T`` is within the thresholds of ``g_n``,
      however the episode ended (a pendulum held up until the time limit).

    Otherwise, in this order: a goal broke (:data:`END_BROKE`); the episode terminated
    with ``s_T`` outside ``g_n`` (:data:`END_ELSEWHERE`); it terminated within ``g_n``
    after the deadline (:data:`END_LATE`); or a time limit ended it after the states had
    left ``g_n`` (:data:`END_CUT`). A plan that foretold nothing is
    :data:`END_NOT_FORETOLD`.

    :param foretells_end: ``(P,)`` bool, the plans that ended at a stable goal.
    :param tau: ``(P, n)`` from :func:`plan_goals_in_order` (``-1``: did not come true).
    :returns: ``(P,)`` int64 outcome codes.
    """
    states = np.asarray(states, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.int64)
    goal_states = np.asarray(goal_states, dtype=np.float64)
    P = lengths.size
    foretold = np.asarray(foretells_end, dtype=bool)
    out = np.full(P, END_NOT_FORETOLD, dtype=np.int64)
    if P == 0:
        return out
    if goal_states.shape[1] == 0:
        out[foretold] = END_BROKE  # a plan without goals foretells nothing that came true
        return out
    T = states.shape[0] - 1
    rows = np.arange(P)
    last = np.clip(lengths - 1, 0, None)
    n_max = int(lengths.max())
    tau = np.asarray(tau)[:, :n_max]
    held = (lengths > 0) & ((tau >= 0) | (np.arange(n_max)[None, :] >= lengths[:, None])).all(axis=1)
    goal, tau_n = goal_states[rows, last], tau[rows, last]
    with np.errstate(invalid="ignore"):
        ends_there = threshold_distance(states[T], goal, thresholds) < 1.0
        # every state from tau_n on is within the goal's box iff the largest and the smallest
        # of them are: suffix maxima and minima (NaN propagates, and is never within)
        hi = np.maximum.accumulate(states[::-1], axis=0)[::-1][tau_n]
        lo = np.minimum.accumulate(states[::-1], axis=0)[::-1][tau_n]
        stayed = ((hi - goal < thresholds) & (goal - lo < thresholds)).all(axis=1)
    in_time = T <= np.asarray(plan_times, dtype=np.int64) + (lengths + 2) * H
    came_true = (bool(terminated) & in_time & ends_there) | stayed
    if terminated:
        failed = np.where(ends_there, END_LATE, END_ELSEWHERE)
    else:
        failed = np.full(P, END_CUT, dtype=np.int64)
    code = np.where(~held, END_BROKE, np.where(came_true, END_CAME_TRUE, failed))
    return np.where(foretold, code, END_NOT_FORETOLD).astype(np.int64)


__all__ = [
    "CENSORED",
    "END_OUTCOMES",
    "HELD",
    "consecutive_plan_distances",
    "first_break",
    "goal_in_force",
    "plan_end_outcomes",
    "plan_goals_evaluated",
    "plan_goals_in_order",
    "plan_goals_in_order_many",
    "plan_goals_realised",
    "reach_rate",
    "state_jumps",
    "threshold_distance",
    "within",
]
