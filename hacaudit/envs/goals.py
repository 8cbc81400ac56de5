"""The paper's goal arithmetic as pure functions.

A goal is a pair (goal state, minimum reward). It is reached when every goal
dim is within its threshold of the goal state and the reward collected since
the goal was set is at least the minimum.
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
    return bool(reward_met(reward_collected, goal_reward) and np.all(np.abs(achieved - goal) < thresholds))


def goal_distance(a: np.ndarray, b: np.ndarray, thresholds: np.ndarray) -> float:
    """Largest per-dim distance between two goal states, in units of the thresholds.

    Below 1 means ``a`` would count as reaching ``b``.
    """
    return float(np.max(np.abs(a - b) / thresholds))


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
