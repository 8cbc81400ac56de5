"""Gather a log's events into flat columns (numpy arrays), ready to send as Rerun columns.

This module does not import rerun. :class:`Collector` takes protobuf messages (the fast
path of :meth:`hacaudit.recording.reader.LogReader.messages`) or typed events (a live
run): both have the same field names, and the collector reads only plain fields, so
one code path serves both. :meth:`Collector.take` turns what was gathered into a
:class:`~hacaudit.viz.columns.Columns` of arrays sorted by step, and starts afresh.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

import numpy as np

from hacaudit.errors import ConfigError
from hacaudit.events import (
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    Plan,
    SubgoalPenalty,
)
from hacaudit.recording.schema import TOPICS
from hacaudit.viz.columns import Columns, next_states, sort_tables

#: Topics the viewer reads; every other topic of a log is skipped unparsed.
VIEW_TOPICS: tuple[str, ...] = tuple(
    TOPICS[t] for t in (EnvStep, GoalProposed, GoalOutcome, SubgoalPenalty, Plan,
                        EpisodeSummary, EvalResult)
)


def parse_episodes(spec: str | None) -> frozenset[int] | None:
    """Episode numbers of a selection like ``"0-4,9"`` (ranges inclusive); ``None`` = all.

    >>> sorted(parse_episodes("0-2,9"))
    [0, 1, 2, 9]
    """
    if spec is None:
        return None
    if not spec.strip():
        raise ConfigError("--episodes is empty: give episode numbers or ranges, e.g. 0-4,9")
    out: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if not m:
            raise ConfigError(
                f"--episodes {spec!r}: {part!r} is not an episode number or a range like 0-4"
            )
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise ConfigError(f"episodes {spec!r}: range {part!r} runs backwards")
        if hi >= 2**63:  # a log numbers its episodes in 64 bits
            raise ConfigError(f"episodes {spec!r}: {hi} is larger than any episode number")
        if hi - lo > 10_000_000:
            raise ConfigError(f"episodes {spec!r}: range {part!r} is too large")
        out.update(range(lo, hi + 1))
    return frozenset(out)


def _f(values: list, cols: int | None = None) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if cols is not None:
        a = a.reshape(-1, cols)
    return a


def _i(values: list) -> np.ndarray:
    return np.asarray(values, dtype=np.int64)


def _b(values: list) -> np.ndarray:
    return np.asarray(values, dtype=bool)


def _flat(values: Any) -> Any:
    """A plan's goal states: a repeated field (message) or a 2-D array (event)."""
    return values.ravel() if isinstance(values, np.ndarray) else values


class Collector:
    """Accumulates the viewer's fields of messages or events (see the module docstring).

    :param goal_dims: the log's goal dims (indices into the state).
    :param episodes: keep only these episodes (``None``: all).
    """

    def __init__(self, goal_dims: Iterable[int], episodes: frozenset[int] | None = None) -> None:
        self.goal_dims = tuple(int(d) for d in goal_dims)
        self.n_goal = len(self.goal_dims)
        self.selected = episodes
        self.obs_dims: int | None = None
        #: topic -> the function that takes one message (or event) of that topic
        self.handlers = {
            TOPICS[EnvStep]: self._env_step,
            TOPICS[GoalProposed]: self._goal_proposed,
            TOPICS[GoalOutcome]: self._goal_outcome,
            TOPICS[SubgoalPenalty]: self._penalty,
            TOPICS[Plan]: self._plan,
            TOPICS[EpisodeSummary]: self._episode,
            TOPICS[EvalResult]: self._eval,
        }
        self._reset()

    def _reset(self) -> None:
        self._s: dict[str, list] = {k: [] for k in (
            "step", "episode", "t", "state", "reward", "actor", "goal_index", "goal_state",
            "goal_reward")}
        # next_state is kept only where the next EnvStep does not give it: episode ends.
        self._ends: dict[int, list] = {}  # row -> next_state
        self._last: Any = None  # the last EnvStep seen (its next_state closes a cut log)
        self._g: dict[str, list] = {k: [] for k in (
            "step", "episode", "idx", "goal", "min_reward", "proposer", "test")}
        self._o: dict[str, list] = {k: [] for k in (
            "step", "episode", "idx", "proposer", "goal", "min_reward", "reached", "reward_met",
            "state", "collected", "steps_used")}
        self._p: dict[str, list] = {k: [] for k in ("step", "episode", "idx", "penalty")}
        self._pl: dict[str, list] = {k: [] for k in ("step", "episode", "len", "goals", "rewards")}
        self._e: dict[str, list] = {k: [] for k in (
            "step", "episode", "return", "length", "goals", "reached", "teacher")}
        self._evals: list[tuple[int, float, float, int, bool]] = []
        self.count = 0

    # ------------------------------------------------------------------ input
    def add(self, topic: str, m: Any) -> None:
        """One message (or event) of ``topic``; topics the viewer does not draw are ignored."""
        h = self.handlers.get(topic)
        if h is not None:
            h(m)

    def add_event(self, event: Any) -> None:
        """One typed event (live runs)."""
        t = TOPICS.get(type(event))
        if t is not None:
            self.add(t, event)

    def _keep(self, episode: int) -> bool:
        return self.selected is None or episode in self.selected

    def _env_step(self, m: Any) -> None:
        if self.selected is not None and m.episode not in self.selected:
            return
        s = self._s
        state = m.state
        if self.obs_dims is None:
            self.obs_dims = len(state)
        s["step"].append(m.step)
        s["episode"].append(m.episode)
        s["t"].append(m.t)
        s["state"].extend(state)
        s["reward"].append(m.reward)
        s["actor"].append(int(m.actor))
        s["goal_index"].append(m.goal_index)
        s["goal_state"].extend(m.goal_state)
        s["goal_reward"].append(m.goal_reward)
        if m.terminated or m.truncated:
            self._ends[len(s["step"]) - 1] = list(m.next_state)
        self._last = m
        self.count += 1

    def _goal_proposed(self, m: Any) -> None:
        if not self._keep(m.episode):
            return
        g = self._g
        g["step"].append(m.step)
        g["episode"].append(m.episode)
        g["idx"].append(m.goal_index)
        g["goal"].extend(m.goal_state)
        g["min_reward"].append(m.goal_reward)
        g["proposer"].append(int(m.proposer))
        g["test"].append(bool(m.subgoal_test))

    def _goal_outcome(self, m: Any) -> None:
        if not self._keep(m.episode):
            return
        o = self._o
        o["step"].append(m.step)
        o["episode"].append(m.episode)
        o["idx"].append(m.goal_index)
        o["proposer"].append(int(m.proposer))
        o["goal"].extend(m.goal_state)
        o["min_reward"].append(m.goal_reward)
        o["reached"].append(bool(m.reached))
        o["reward_met"].append(bool(m.reward_met))
        o["state"].extend(m.state_reached)
        o["collected"].append(m.reward_collected)
        o["steps_used"].append(m.steps_used)

    def _penalty(self, m: Any) -> None:
        if not self._keep(m.episode):
            return
        p = self._p
        p["step"].append(m.step)
        p["episode"].append(m.episode)
        p["idx"].append(m.goal_index)
        p["penalty"].append(m.penalty)

    def _plan(self, m: Any) -> None:
        if not self._keep(m.episode):
            return
        p = self._pl
        rewards = m.goal_rewards
        p["step"].append(m.step)
        p["episode"].append(m.episode)
        p["len"].append(len(rewards))
        p["goals"].extend(_flat(m.goal_states))
        p["rewards"].extend(rewards)

    def _episode(self, m: Any) -> None:
        if not self._keep(m.episode):
            return
        e = self._e
        e["step"].append(m.step)
        e["episode"].append(m.episode)
        e["return"].append(m.episode_return)
        e["length"].append(m.length)
        e["goals"].append(m.goals)
        e["reached"].append(m.goals_reached)
        e["teacher"].append(m.teacher_steps)

    def _eval(self, m: Any) -> None:
        self._evals.append((int(m.step), float(m.mean_return), float(m.mean_reach_rate),
                            int(m.episodes), bool(m.solved)))

    # ------------------------------------------------------------------ output
    def take(self) -> Columns:
        """The gathered columns (sorted by step); the collector starts empty again."""
        n_obs = self.obs_dims or 0
        ng = self.n_goal
        s, g, o, p, pl, e = self._s, self._g, self._o, self._p, self._pl, self._e
        step = _i(s["step"])
        state = _f(s["state"], n_obs) if n_obs else np.zeros((0, 0))
        # Rows -> next_state where the next EnvStep does not give it (see _next_states).
        ends = {int(step[row]): ns for row, ns in self._ends.items()}
        if self._last is not None:
            ends.setdefault(int(self._last.step), list(self._last.next_state))
        cols = Columns(
            step=step,
            episode=_i(s["episode"]),
            t=_i(s["t"]),
            state=state,
            next_state=state,  # set below, once the rows are sorted
            reward=_f(s["reward"]),
            actor=_i(s["actor"]),
            goal_index=_i(s["goal_index"]),
            goal_state=_f(s["goal_state"], ng),
            goal_reward=_f(s["goal_reward"]),
            goal_step=_i(g["step"]),
            goal_episode=_i(g["episode"]),
            goal_idx=_i(g["idx"]),
            goal_goal=_f(g["goal"], ng),
            goal_min_reward=_f(g["min_reward"]),
            goal_proposer=_i(g["proposer"]),
            goal_test=_b(g["test"]),
            out_step=_i(o["step"]),
            out_episode=_i(o["episode"]),
            out_idx=_i(o["idx"]),
            out_proposer=_i(o["proposer"]),
            out_goal=_f(o["goal"], ng),
            out_min_reward=_f(o["min_reward"]),
            out_reached=_b(o["reached"]),
            out_reward_met=_b(o["reward_met"]),
            out_state=_f(o["state"], ng),
            out_collected=_f(o["collected"]),
            out_steps_used=_i(o["steps_used"]),
            pen_step=_i(p["step"]),
            pen_episode=_i(p["episode"]),
            pen_idx=_i(p["idx"]),
            pen_penalty=_f(p["penalty"]),
            plan_step=_i(pl["step"]),
            plan_episode=_i(pl["episode"]),
            plan_len=_i(pl["len"]),
            plan_goals=_f(pl["goals"], ng),
            plan_rewards=_f(pl["rewards"]),
            ep_step=_i(e["step"]),
            ep_episode=_i(e["episode"]),
            ep_return=_f(e["return"]),
            ep_length=_i(e["length"]),
            ep_goals=_i(e["goals"]),
            ep_reached=_i(e["reached"]),
            ep_teacher_steps=_i(e["teacher"]),
            evals=sorted(self._evals),
        )
        self._reset()
        sort_tables(cols)
        cols.next_state = next_states(cols, ends)
        return cols
