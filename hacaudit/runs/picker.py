"""A goal picker of any agent, given as ``module:callable``, for ``probe`` and ``explain``.

The callable is a factory: called with no arguments, it returns ``propose(state)``, which gives a
goal for the full observation ``state``: the goal state (goal dims), or a pair of goal state and
minimum reward. The goal space is the log's (``RunStarted.goal_space``; for an older log, its
goal dims, thresholds and H). :class:`PickerAgent` offers the part of hacaudit's agent that
the probe asks for: ``propose``, ``plan`` (Appendix E, :func:`hacaudit.recording.api.ask_plan`),
the goal dims and the observation box, so an outside agent's sensitivity and plans are measured
exactly as a checkpoint's are.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from hacaudit.envs.entry_points import load_object
from hacaudit.errors import ConfigError
from hacaudit.events import EnvStep, GoalSpace, PlanEnd, RunStarted
from hacaudit.recording.api import as_goal, ask_plan, split_goal

#: Plan goals asked for when none is given (the probe compares plans of at most this many).
DEFAULT_PLAN_GOALS = 10


def space_of_run(run: RunStarted, n_obs: int) -> GoalSpace:
    """The log's goal space; for a log without one, its goal dims and thresholds, H from its config
    (else none), state-only goals unless its config says otherwise, an unbounded observation."""
    if run.goal_space is not None:
        return run.goal_space
    try:
        h = int(json.loads(run.config_json)["hac"]["H"])
    except (ValueError, KeyError, TypeError):
        h = 0
    return GoalSpace(run.env_id, np.full(n_obs, -np.inf), np.full(n_obs, np.inf), tuple(int(d) for d in run.goal_dims),
                     (), np.asarray(run.thresholds, dtype=np.float64), (h,) if h >= 1 else (), True)


@dataclass
class PickerAgent:
    """An outside agent's goal picker, seen as the probe sees hacaudit's agent."""

    spec: str
    propose_fn: Any
    space: GoalSpace

    def __post_init__(self) -> None:
        self.dims = np.asarray(self.space.goal_dims, dtype=np.int64)
        self.obs_low = np.asarray(self.space.observation_low, dtype=np.float64)
        self.obs_high = np.asarray(self.space.observation_high, dtype=np.float64)
        self.goal = SimpleNamespace(thresholds=np.asarray(self.space.thresholds, dtype=np.float64))

    def _ask(self, state: np.ndarray) -> Any:
        try:
            return self.propose_fn(np.array(state, dtype=np.float64))
        except Exception as e:  # the user's code: any failure is named, in one line
            raise ConfigError(f"picker {self.spec!r} failed on a state: {type(e).__name__}: "
                              f"{str(e).strip().splitlines()[0] if str(e).strip() else ''}") from None

    def propose(self, state: np.ndarray) -> SimpleNamespace:
        g, r = as_goal(*split_goal(self._ask(state)), self.space)
        return SimpleNamespace(state=g, reward=r)

    def plan(self, state: np.ndarray, max_goals: int, stop_when_stable: bool = True) -> SimpleNamespace:
        if not stop_when_stable:  # a fixed number of goals: each a query from the one before
            x, goals, rewards = np.array(state, dtype=np.float64), [], []
            for _ in range(max_goals):
                g = self.propose(x)
                goals.append(g.state)
                rewards.append(g.reward)
                x[self.dims] = g.state
            return SimpleNamespace(goal_states=np.asarray(goals), goal_rewards=np.asarray(rewards),
                                   end=PlanEnd.FIXED_K)
        goals, rewards, end = ask_plan(self._ask, state, self.space, max_goals)
        return SimpleNamespace(goal_states=goals, goal_rewards=rewards, end=end)


def load_picker(spec: str, space: GoalSpace) -> PickerAgent:
    """The picker that ``spec`` (``module:factory``) names, checked on nothing yet: a
    :class:`~hacaudit.errors.ConfigError` says what to change."""
    factory = load_object(spec, "picker")
    if not callable(factory):
        raise ConfigError(f"picker {spec!r} is not callable: give a factory that returns propose(state)")
    try:
        propose = factory()
    except Exception as e:
        raise ConfigError(f"picker {spec!r}: calling the factory failed: {type(e).__name__}: {e}") from None
    if not callable(propose):
        raise ConfigError(f"picker {spec!r} returned {type(propose).__name__}, not a propose(state) callable")
    return PickerAgent(spec, propose, space)


def picker_for_log(spec: str, log_path: str | Path) -> tuple[PickerAgent, Any]:
    """The picker of ``spec`` on the goal space of the log at ``log_path``, and a config-like
    object with the plan settings the probe reads (``plan.max_goals``, ``plan.stop_when_stable``)."""
    from hacaudit.recording import LogReader

    reader = LogReader(log_path)
    first = next(iter(reader.events(EnvStep)), None)
    n_obs = int(np.asarray(first.state).size) if first is not None else 0
    agent = load_picker(spec, space_of_run(reader.metadata, n_obs))
    cfg = SimpleNamespace(plan=SimpleNamespace(max_goals=DEFAULT_PLAN_GOALS, stop_when_stable=True),
                          env=SimpleNamespace(env_id=agent.space.env_id, goal_dims=tuple(agent.space.goal_dims)),
                          to_json=lambda: json.dumps({"picker": spec, "plan": {"max_goals": DEFAULT_PLAN_GOALS}}))
    return agent, cfg


__all__ = ["DEFAULT_PLAN_GOALS", "PickerAgent", "load_picker", "picker_for_log", "space_of_run"]
