"""The viewer's flat columns (numpy arrays, one table per event type) and their order.

:class:`Columns` is what :class:`~hacaudit.viz.collect.Collector` gathers from a log and
:class:`~hacaudit.viz.send.Sender` draws. No rerun here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Columns:
    """Everything the viewer draws, as arrays. Each table is sorted by step.

    ``steps_*``: one row per :class:`EnvStep`; ``goal_*``: per :class:`GoalProposed`;
    ``out_*``: per :class:`GoalOutcome`; ``pen_*``: per :class:`SubgoalPenalty`;
    ``plan_*``: per :class:`Plan` (``plan_goals`` / ``plan_rewards`` hold the goals of
    all plans back to back, ``plan_len`` how many each has); ``ep_*``: per
    :class:`EpisodeSummary`; ``evals``: ``(step, mean_return, mean_reach_rate,
    episodes, solved)`` per :class:`EvalResult`.
    """

    step: np.ndarray
    episode: np.ndarray
    t: np.ndarray
    state: np.ndarray  # (n, obs dims)
    next_state: np.ndarray  # (n, obs dims)
    reward: np.ndarray
    actor: np.ndarray
    goal_index: np.ndarray
    goal_state: np.ndarray  # (n, goal dims): the goal in force
    goal_reward: np.ndarray

    goal_step: np.ndarray
    goal_episode: np.ndarray
    goal_idx: np.ndarray
    goal_goal: np.ndarray  # (g, goal dims)
    goal_min_reward: np.ndarray
    goal_proposer: np.ndarray
    goal_test: np.ndarray

    out_step: np.ndarray
    out_episode: np.ndarray
    out_idx: np.ndarray
    out_proposer: np.ndarray
    out_goal: np.ndarray  # (o, goal dims)
    out_min_reward: np.ndarray
    out_reached: np.ndarray
    out_reward_met: np.ndarray
    out_state: np.ndarray  # (o, goal dims): where the window ended
    out_collected: np.ndarray
    out_steps_used: np.ndarray

    pen_step: np.ndarray
    pen_episode: np.ndarray
    pen_idx: np.ndarray
    pen_penalty: np.ndarray

    plan_step: np.ndarray
    plan_episode: np.ndarray
    plan_len: np.ndarray
    plan_goals: np.ndarray  # (sum(plan_len), goal dims)
    plan_rewards: np.ndarray  # (sum(plan_len),)

    ep_step: np.ndarray
    ep_episode: np.ndarray
    ep_return: np.ndarray
    ep_length: np.ndarray
    ep_goals: np.ndarray
    ep_reached: np.ndarray
    ep_teacher_steps: np.ndarray

    evals: list[tuple[int, float, float, int, bool]]

    @property
    def n_steps(self) -> int:
        return len(self.step)

    def episodes(self) -> np.ndarray:
        """The episode numbers present (in env steps or summaries), sorted."""
        return np.union1d(np.unique(self.episode), np.unique(self.ep_episode))

    def is_empty(self) -> bool:
        return not (len(self.step) or len(self.goal_step) or len(self.out_step)
                    or len(self.plan_step) or len(self.ep_step) or self.evals)


def next_states(c: Columns, ends: dict[int, list]) -> np.ndarray:
    """The state after each env step: the next row's state within an episode, else
    the logged next_state of an episode's last step (``ends``: step -> next_state)."""
    state = c.state
    nxt = state.copy()
    if len(state) == 0:
        return nxt
    follows = (c.episode[1:] == c.episode[:-1]) & (c.step[1:] == c.step[:-1] + 1)
    nxt[:-1][follows] = state[1:][follows]
    for row in np.flatnonzero(~np.append(follows, False)):
        ns = ends.get(int(c.step[row]))
        if ns is not None:
            nxt[row] = ns
    return nxt


def _order(step: np.ndarray, episode: np.ndarray) -> np.ndarray | None:
    """A stable order by (episode, step), or None when the rows are in that order already."""
    if len(step) < 2:
        return None
    if np.all(np.diff(step) >= 0) and np.all(np.diff(episode) >= 0):
        return None
    return np.lexsort((step, episode))


_TABLES = {
    "": ("step", "episode", "t", "state", "reward", "actor", "goal_index",
         "goal_state", "goal_reward"),
    "goal_": ("goal_step", "goal_episode", "goal_idx", "goal_goal", "goal_min_reward",
              "goal_proposer", "goal_test"),
    "out_": ("out_step", "out_episode", "out_idx", "out_proposer", "out_goal", "out_min_reward",
             "out_reached", "out_reward_met", "out_state", "out_collected", "out_steps_used"),
    "pen_": ("pen_step", "pen_episode", "pen_idx", "pen_penalty"),
    "ep_": ("ep_step", "ep_episode", "ep_return", "ep_length", "ep_goals", "ep_reached",
            "ep_teacher_steps"),
}


def sort_tables(c: Columns) -> None:
    """Sort every table by (episode, step), in place (training logs write teacher steps late)."""
    for prefix, names in _TABLES.items():
        order = _order(getattr(c, f"{prefix}step"), getattr(c, f"{prefix}episode"))
        if order is not None:
            for name in names:
                setattr(c, name, getattr(c, name)[order])
    order = _order(c.plan_step, c.plan_episode)
    if order is not None:
        starts = np.concatenate([[0], np.cumsum(c.plan_len)[:-1]])
        rows = ragged_indices(starts[order], c.plan_len[order])
        c.plan_goals = c.plan_goals[rows]
        c.plan_rewards = c.plan_rewards[rows]
        c.plan_step = c.plan_step[order]
        c.plan_episode = c.plan_episode[order]
        c.plan_len = c.plan_len[order]


def ragged_indices(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + n) for s, n in zip(starts, lengths)])``, vectorised."""
    lengths = np.asarray(lengths, dtype=np.int64)
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.cumsum(lengths) - lengths
    return np.repeat(np.asarray(starts, dtype=np.int64) - offsets, lengths) + np.arange(total)
