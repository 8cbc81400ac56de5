"""The paper's goal arithmetic as pure functions: the one home of every goal rule.

A goal is a pair (goal state, minimum reward). It is reached when every goal
dim is within its threshold of the goal state and the reward collected since
the goal was set is at least the minimum (a NaN minimum: no reward condition).
Distances between goal states are in threshold units: ``max_i |a_i - b_i| / threshold_i``,
below 1 exactly when ``a`` would reach ``b``. The trainer, the evaluation, the plan
builder, the recorder and the audit all call these functions, and an agent written
outside hacaudit can call them too: they are public (``__all__``).
"""

from __future__ import annotations

import numpy as np


def reduce_reward(reward: float, fraction: float = 0.5) -> float:
    """A reward a little below ``reward``: ``r - fraction * |r|``.

    Hindsight actions and teacher goals ask for this much instead of the reward
    actually collected, so that the goal was met with a margin.

    >>> reduce_reward(10.0), reduce_reward(-2.0)
    (5.0, -3.0)
    """
    return reward - fraction * abs(reward)


def dims_reached(achieved: np.ndarray, goal: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Per goal dim: ``|achieved_i - goal_i| < threshold_i``."""
    return np.abs(achieved - goal) < thresholds


def at_rest(goal_states: np.ndarray, rest_dims: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Per row of goal states: every rest dim (positions in the goal dims: the velocities)
    within its threshold of 0; never, without rest dims (NaN is never within)."""
    g = np.asarray(goal_states, dtype=np.float64)
    r = np.asarray(rest_dims, dtype=np.int64)
    if r.size == 0:
        return np.zeros(g.shape[:-1], dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.all(np.abs(g[..., r]) < np.asarray(thresholds)[r], axis=-1)


def reward_met(reward_collected, goal_reward: float):
    """Whether the collected reward meets the goal's minimum (elementwise for arrays).

    A goal reward of NaN means *no reward condition* (the goals of the original HAC
    baseline are states only): it is always met.

    >>> reward_met(1.0, 2.0), reward_met(1.0, float("nan"))
    (False, True)
    """
    # a float (Python's or numpy's) is one minimum, the common case: no np.ndim call for it
    if not isinstance(goal_reward, float) and np.ndim(goal_reward):  # one minimum per goal: elementwise, NaN always met
        g = np.asarray(goal_reward, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            return np.isnan(g) | (np.asarray(reward_collected, dtype=np.float64) >= g)
    if goal_reward != goal_reward:  # NaN
        return np.ones_like(reward_collected, dtype=bool) if np.ndim(reward_collected) else True
    return reward_collected >= goal_reward


def goal_reached(
    achieved: np.ndarray,
    goal: np.ndarray,
    thresholds: np.ndarray,
    reward_collected: float,
    goal_reward: float,
) -> bool:
    """Whether the goal (state and minimum reward; NaN: none) was reached."""
    return bool(reward_met(reward_collected, goal_reward) and (np.abs(achieved - goal) < thresholds).all())


def goal_distance(a: np.ndarray, b: np.ndarray, thresholds: np.ndarray) -> float:
    """Largest per-dim distance between two goal states, in units of the thresholds.

    Below 1 means ``a`` would count as reaching ``b``. This is a goal's *lead* when ``b`` is
    the state it was proposed from (goal dims): below 1, it was satisfied at proposal.
    """
    return float(np.max(np.abs(a - b) / thresholds))


def threshold_distance(a: np.ndarray, b: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """:func:`goal_distance` over the last axis of arrays of goal states (NaN where a or b is NaN)."""
    return (np.abs(np.asarray(a, dtype=np.float64) - b) / thresholds).max(axis=-1)


def within(states: np.ndarray, goal: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Per state (last axis = goal dims): whether it reaches ``goal`` (all dims within)."""
    return np.all(np.abs(np.asarray(states, dtype=np.float64) - goal) < thresholds, axis=-1)


def lead(goal_state: np.ndarray, state: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """A goal's *lead*: its distance (threshold units, :func:`threshold_distance`) from the goal
    dims of the state it was proposed from. Below 1 the goal was satisfied at proposal (a
    trivial goal); the report's non-trivial reach counts goals of lead >= 1.

    >>> float(lead(np.array([0.5, 0.0]), np.array([0.25, 0.0]), np.array([0.125, 0.125])))
    2.0
    """
    return threshold_distance(goal_state, state, thresholds)


def scaled_distance(a: np.ndarray, b: np.ndarray, per_threshold: np.ndarray) -> np.ndarray:
    """:func:`threshold_distance` for goal states in other units (a network's): ``per_threshold``
    converts a difference in those units into threshold units (multiplied, not divided)."""
    return (np.abs(a - b) * per_threshold).max(axis=-1)


def in_box(goal_states: np.ndarray, low: np.ndarray | None, high: np.ndarray | None) -> np.ndarray:
    """Per row of goal states: inside the box ``low .. high`` (both ends included); never
    without a box. The plan-end rule's terminal region."""
    g = np.asarray(goal_states, dtype=np.float64)
    if low is None or high is None or np.size(low) == 0:
        return np.zeros(g.shape[:-1], dtype=bool)
    return np.all((g >= low) & (g <= high), axis=-1)


#: :func:`plan_end` codes, the values of :class:`hacaudit.events.PlanEnd`.
GO_ON, FIXED_POINT, ENDS_EPISODE = 0, 2, 3


def plan_end(near: np.ndarray, rest: np.ndarray, repeats: np.ndarray, ends_episode: np.ndarray) -> np.ndarray:
    """Appendix E's rule for the newest goal of each growing plan: why it ends the plan.

    A plan asks the top policy again from each goal it produced (goal dims replaced by the
    goal). Its newest goal ends the plan

    * at a *fixed point* (``FIXED_POINT``) when it is ``near`` (lead below 1: within the
      thresholds of the state it was asked from) and either at ``rest`` (every rest dim within
      its threshold of 0) or the next query from it ``repeats`` it (lead below 1 again);
    * where its episode would end (``ENDS_EPISODE``: ``ends_episode``, the terminal box),
      whatever else holds;

    and otherwise the plan goes on (``GO_ON``). ``repeats`` needs a query only where ``near``
    and not ``rest``; elsewhere its value is not read.

    >>> plan_end(np.array([True, True, False, False]), np.array([True, False, False, False]),
    ...          np.array([False, True, True, False]), np.array([False, False, False, True])).tolist()
    [2, 2, 0, 3]
    """
    near = np.asarray(near, dtype=bool)
    why = np.zeros(near.shape, dtype=np.int64)
    why[near & (np.asarray(rest, dtype=bool) | np.asarray(repeats, dtype=bool))] = FIXED_POINT
    why[np.asarray(ends_episode, dtype=bool)] = ENDS_EPISODE
    return why


def clip_goal(
    goal_state: np.ndarray,
    goal_reward: float,
    low: np.ndarray,
    high: np.ndarray,
    reward_low: float,
    reward_high: float,
) -> tuple[np.ndarray, float]:
    """A goal moved into the goal box."""
    return np.clip(goal_state, low, high), float(min(max(goal_reward, reward_low), reward_high))


__all__ = [
    "ENDS_EPISODE",
    "FIXED_POINT",
    "GO_ON",
    "at_rest",
    "clip_goal",
    "dims_reached",
    "goal_distance",
    "goal_reached",
    "in_box",
    "lead",
    "plan_end",
    "reduce_reward",
    "reward_met",
    "scaled_distance",
    "threshold_distance",
    "within",
]
