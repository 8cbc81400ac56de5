"""The transitions of HAC-General (Appendix A) as pure functions of one window.

A *window* is what happened while one goal was in force: the bottom level (or
the teacher) acted ``n`` times. Index arithmetic, with ``n = 3``::

    states[0] --a[0], r[0]--> states[1] --a[1], r[1]--> states[2] --a[2], r[2]--> states[3]

``collected[j]`` is the reward collected before action ``j``
(``collected[0] = 0``, ``collected[3] = r[0] + r[1] + r[2]``), so the bottom
level's input before action ``j`` holds ``remaining = goal_reward - collected[j]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hacaudit.envs.goals import reduce_reward, reward_met, within


@dataclass(frozen=True)
class Window:
    """One goal's worth of env steps, in env units."""

    states: np.ndarray  #: (n + 1, obs dim): the state before each action, then the last state
    actions: np.ndarray  #: (n, action dim), normalised to [-1, 1]
    rewards: np.ndarray  #: (n,) env rewards
    terminated: bool  #: the episode terminated on the last step

    @property
    def n(self) -> int:
        return len(self.rewards)

    @property
    def collected(self) -> np.ndarray:
        """(n + 1,) reward collected before each action, and at the end."""
        return np.concatenate([[0.0], np.cumsum(self.rewards)])


@dataclass(frozen=True)
class BottomTransitions:
    """Bottom-level transitions of a window for one goal, in env units."""

    states: np.ndarray  #: (m, obs dim)
    remaining: np.ndarray  #: (m,) reward still to collect before the action
    actions: np.ndarray  #: (m, action dim)
    rewards: np.ndarray  #: (m,) 0 where the goal was reached after the action, else -1
    next_states: np.ndarray
    next_remaining: np.ndarray
    discounts: np.ndarray  #: (m,) 0 where reached or terminated, else gamma
    goal_state: np.ndarray
    goal_reward: float


def bottom_transitions(
    w: Window,
    dims: np.ndarray,
    thresholds: np.ndarray,
    goal_state: np.ndarray,
    goal_reward: float,
    gamma: float,
    upto: int | None = None,
    terminal_reward: float = -1.0,
) -> BottomTransitions:
    """Transitions ``0..upto-1`` of ``w`` relabelled with the goal ``(goal_state, goal_reward)``.

    The goal counts as reached after action ``j`` when ``states[j + 1]`` is within
    the thresholds and ``collected[j + 1] >= goal_reward`` (always, for a NaN goal
    reward: no reward condition); that transition gets
    reward 0 and discount 0. Every other one gets -1 and bootstraps, except the
    last of a terminated episode: it gets discount 0 and, if it missed the goal,
    ``terminal_reward`` (-1 counts the end as one missed step; -H as missing the
    goal for good, so that ending the episode early, e.g. by crashing, is no
    shortcut out of the -1 per step).
    """
    m = w.n if upto is None else upto
    collected = w.collected
    nxt = w.states[1 : m + 1]
    close = within(nxt[:, dims], goal_state, thresholds)
    reached = close & reward_met(collected[1 : m + 1], goal_reward)
    rewards = np.where(reached, 0.0, -1.0)
    discounts = np.where(reached, 0.0, gamma)
    if w.terminated and m == w.n:
        discounts[-1] = 0.0
        if not reached[-1]:
            rewards[-1] = terminal_reward
    return BottomTransitions(
        states=w.states[:m],
        remaining=goal_reward - collected[:m],
        actions=w.actions[:m],
        rewards=rewards,
        next_states=nxt,
        next_remaining=goal_reward - collected[1 : m + 1],
        discounts=discounts,
        goal_state=goal_state,
        goal_reward=goal_reward,
    )


def hindsight_goal(w: Window, k: int, dims: np.ndarray, fraction: float) -> tuple[np.ndarray, float]:
    """The goal a window achieved at step ``k``: ``(states[k + 1], reduceReward(collected[k + 1]))``."""
    return w.states[k + 1][dims].copy(), reduce_reward(float(w.collected[k + 1]), fraction)


def achieved_goal(w: Window, dims: np.ndarray, fraction: float) -> tuple[np.ndarray, float]:
    """The hindsight action of a window: its final state and reduced total reward.

    This is also the goal the top level is credited with when the teacher acted.
    """
    return hindsight_goal(w, w.n - 1, dims, fraction)
