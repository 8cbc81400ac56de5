"""Record any goal-producing agent: the public recording API (version :data:`API_VERSION`).

A log that ``hacaudit report`` audits holds, for each episode, the env steps, the goals the
agent's top level set (each with the state it was set from), how each goal ended and,
optionally, the plan the agent would follow from each state. :class:`Recorder` takes the
user's calls and does the rest of the bookkeeping, by the rules of docs/log_format.md:

* ``start_episode(state)``, ``propose(goal_state, goal_reward)``, ``step(action, reward,
  next_state, terminated, truncated)``, ``end_episode()``, ``close()``;
* step stamping: ``GoalProposed``, ``Plan`` and ``EnvStep`` carry the step before the env
  step, ``GoalOutcome`` and ``EpisodeSummary`` the step after;
* goal windows: a goal ends when it is reached (every goal dim within its threshold and,
  where goals carry one, the minimum reward collected), after H env steps, at the episode's
  end, or when the next goal is proposed; :meth:`Recorder.step` says when;
* outcomes and summaries computed from the states and rewards (never taken from the caller),
  with :mod:`hacaudit.envs.goals`;
* plans, when a *picker* (``state -> goal``) is given: goal 1 is a fresh query from the
  state, goal k + 1 a query from the state whose goal dims are goal k; a plan ends at a
  fixed point or in the terminal box (Appendix E, :func:`hacaudit.envs.goals.plan_end`), or
  after ``plan_goals`` goals;
* an ``EvalResult`` at ``close()`` with the figures the evaluation gives.

:func:`record_evaluation` runs N evaluation episodes of an env with the user's ``propose`` and
``act`` callables in one call; :func:`goal_space` builds the :class:`GoalSpace` of an env.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hacaudit.envs.goals import at_rest, dims_reached, in_box, lead, plan_end, reward_met
from hacaudit.episode_record import EpisodeRecord, evaluation_result, plan_event, run_started
from hacaudit.errors import ConfigError
from hacaudit.events import Actor, EventSink, GoalSpace, Mode, Plan, PlanEnd, PlanStop

#: Version of this API. A minor version adds; a major version changes what a call means.
API_VERSION = "1.0"

#: A goal as a picker returns it: the goal state (goal dims), or (goal state, minimum reward).
GoalLike = Any


@dataclass(frozen=True)
class ActiveGoal:
    """The goal in force, as :func:`record_evaluation` hands it to ``act``."""

    state: np.ndarray  #: goal state (goal dims)
    reward: float  #: minimum reward to collect (NaN: none)
    collected: float  #: reward collected since the goal was set
    steps: int  #: env steps taken towards it

    @property
    def reward_left(self) -> float:
        """The minimum reward still to collect (NaN: none)."""
        return self.reward - self.collected


def goal_space(env: Any, goal_dims, thresholds, H: int, *, env_id: str = "", names=(), reward_goals: bool = False,
               rest_dims=(), terminal_low=(), terminal_high=()) -> GoalSpace:
    """The :class:`GoalSpace` of an agent on ``env`` (its observation box from
    ``env.observation_space``), checked: a :class:`~hacaudit.errors.ConfigError` says what to change.

    :param goal_dims: the observation dims a goal sets, in goal order.
    :param thresholds: per goal dim, env units: reached when ``|s_i - g_i| < threshold_i``.
    :param H: the most env steps one goal may take.
    :param reward_goals: goals carry a minimum reward to collect (HAC-General).
    :param rest_dims: positions in ``goal_dims`` that are 0 at rest (velocities).
    :param terminal_low: with ``terminal_high``, a box over the goal dims that ends the episode.
    """
    space = getattr(env, "observation_space", None)
    low = np.asarray(getattr(space, "low", ()), dtype=np.float64).ravel()
    high = np.asarray(getattr(space, "high", ()), dtype=np.float64).ravel()
    dims = tuple(int(d) for d in goal_dims)
    thr = np.asarray(thresholds, dtype=np.float64).ravel()
    if not dims or len(set(dims)) != len(dims) or min(dims) < 0 or (low.size and max(dims) >= low.size):
        raise ConfigError(f"goal_dims {dims} must be distinct observation dims (0 to {low.size - 1})")
    if thr.size != len(dims) or not np.all(np.isfinite(thr) & (thr > 0)):
        raise ConfigError(f"thresholds {thr.tolist()} must be one positive number per goal dim ({len(dims)})")
    if int(H) < 1:
        raise ConfigError(f"H must be at least 1 env step, not {H}")
    names = tuple(str(n) for n in names) or tuple(f"obs{d}" for d in dims)
    if len(names) != len(dims):
        raise ConfigError(f"names has {len(names)} entries for {len(dims)} goal dims")
    if any(not 0 <= int(i) < len(dims) for i in rest_dims):
        raise ConfigError(f"rest_dims {tuple(rest_dims)} must be positions in the goal dims (0 to {len(dims) - 1})")
    tl, th = np.asarray(terminal_low, dtype=np.float64), np.asarray(terminal_high, dtype=np.float64)
    if tl.size != th.size or (tl.size and tl.size != len(dims)):
        raise ConfigError("terminal_low and terminal_high need one value per goal dim each, or none")
    env_id = env_id or str(getattr(getattr(env, "spec", None), "id", "") or type(env).__name__)
    return GoalSpace(env_id, low, high, dims, names, thr, (int(H),), bool(reward_goals),
                     tuple(int(i) for i in rest_dims), tl, th)


class Recorder:
    """Writes one log of a goal-producing agent (see the module for the calls and the rules).

    :param path: the MCAP file to write (refused if it exists, unless ``overwrite``); or give
        ``sink``, any :class:`~hacaudit.events.EventSink` (a list in a test).
    :param space: the agent's :func:`goal_space`.
    :param picker: ``state -> goal`` (goal state, or goal state and minimum reward): with it, a
        plan of up to ``plan_goals`` goals is recorded from the state before each env step.
    :param config: any JSON-ready dict saved in the log (``RunStarted.config_json``).
    :param solved_return: the env's solved return: ``EvalResult.solved`` says whether the mean
        return reached it (None: never solved).
    """

    def __init__(self, path: str | os.PathLike[str] | None, space: GoalSpace, *, picker: Callable | None = None,
                 plan_goals: int = 3, kind: str = "eval", seed: int = 0, config: dict | None = None,
                 overwrite: bool = False, sink: EventSink | None = None, solved_return: float | None = None) -> None:
        if not isinstance(space, GoalSpace):
            raise ConfigError(f"space must be a GoalSpace (hacaudit.recording.api.goal_space), not {type(space).__name__}")
        if plan_goals < 1:
            raise ConfigError(f"plan_goals must be at least 1, not {plan_goals}")
        if sink is None:
            from hacaudit.recording.writer import McapRecorder

            if path is None:
                raise ConfigError("give the log's path (or a sink)")
            sink = McapRecorder(path, overwrite=overwrite)
        self.sink, self.space, self.picker, self.plan_goals = sink, space, picker, int(plan_goals)
        self.mode, self.seed = (Mode.EVAL if kind == "eval" else Mode.TRAIN), int(seed)
        self.solved_return, self.closed, self.result = solved_return, False, None
        self.dims = np.asarray(space.goal_dims, dtype=np.int64)
        self.H = int(space.H or 0)
        self.step_clock = 0
        self.episode = -1
        self.current: EpisodeRecord | None = None
        self.finished: list[EpisodeRecord] = []
        self.sink.emit(run_started(space, kind, seed, dict(config or {}, recorded_with=f"hacaudit.recording.api {API_VERSION}")))

    # ------------------------------------------------------------------ the calls
    def start_episode(self, state) -> None:
        """A new episode from ``state`` (the observation ``env.reset`` gave)."""
        if self.current is not None:
            raise ConfigError(f"episode {self.episode} has not ended: call end_episode() first")
        self.episode += 1
        self.current = EpisodeRecord(self.space, self.episode, self.step_clock, _state(state, self.space), self.mode)

    def propose(self, goal_state, goal_reward: float = math.nan, *, proposer: Actor = Actor.AGENT) -> None:
        """The top level sets a goal from the current state (a goal still in force ends here)."""
        ep = self._episode()
        g, r = self._goal(goal_state, goal_reward)
        self._emit(ep.close_goal())
        self.sink.emit(ep.open_goal(g, r, Actor(proposer)))

    def step(self, action, reward: float, next_state, terminated: bool, truncated: bool, *,
             actor: Actor = Actor.AGENT) -> bool:
        """One env step under the goal in force. True when that goal has ended (reached, H steps
        used, or the episode's end): propose the next one before the next step."""
        ep = self._episode()
        if ep.goal is None:
            raise ConfigError(f"episode {self.episode}: step() without a goal in force; call propose() first")
        if ep.done:
            raise ConfigError(f"episode {self.episode} has ended (terminated or truncated); call end_episode()")
        if self.picker is not None:
            goals, rewards, end = ask_plan(self.picker, ep.state, self.space, self.plan_goals)
            self.sink.emit(ep.plan(goals, rewards, plan_stop(end), end))
        self.sink.emit(ep.env_step(np.asarray(action, dtype=np.float64).ravel(), float(reward),
                                   _state(next_state, self.space), bool(terminated), bool(truncated), Actor(actor)))
        self.step_clock += 1
        if ep.goal_over(self.H):
            self._emit(ep.close_goal())
            return True
        return False

    def end_episode(self):
        """Ends the episode (a goal still in force ends here); returns its ``EpisodeSummary``."""
        ep = self._episode()
        self._emit(ep.close_goal())
        summary = ep.summary()
        self.sink.emit(summary)
        self.finished.append(ep.finish(self.H))
        self.current = None
        return summary

    def close(self):
        """Ends the log with an ``EvalResult`` of the finished episodes (an episode still open is
        left out: it has no summary); returns it."""
        if self.closed:
            return self.result
        self.current = None  # an episode not ended keeps its events, without a summary
        result = evaluation_result(self.finished, self.step_clock, self.plan_goals if self.picker else 0, self.seed)
        if result is not None:
            if self.solved_return is not None:
                result = dataclasses.replace(result, solved=bool(result.mean_return >= self.solved_return))
            self.sink.emit(result)
        self.sink.close()
        self.closed, self.result = True, result
        return result

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ plans
    def plan(self, state: np.ndarray, step: int, episode: int) -> Plan:
        """The plan from ``state`` (:func:`ask_plan`), as a ``Plan`` event."""
        goals, rewards, end = ask_plan(self.picker, state, self.space, self.plan_goals)
        return plan_event(step, episode, self.mode, np.array(state, dtype=np.float64), goals, rewards,
                          plan_stop(end), end)

    # ------------------------------------------------------------------ internals
    def _episode(self) -> EpisodeRecord:
        if self.current is None:
            raise ConfigError("no episode is open: call start_episode(state) first")
        return self.current

    def _emit(self, event) -> None:
        if event is not None:
            self.sink.emit(event)

    def _goal(self, goal_state, goal_reward: float = math.nan) -> tuple[np.ndarray, float]:
        return as_goal(goal_state, goal_reward, self.space)


def as_goal(goal_state, goal_reward: float, space: GoalSpace) -> tuple[np.ndarray, float]:
    """A goal, checked against ``space``: its state as float64 (one value per goal dim, finite)
    and its minimum reward (NaN for state-only goals; required for reward goals)."""
    g = np.asarray(goal_state, dtype=np.float64).ravel()
    if g.size != len(space.goal_dims):
        raise ConfigError(f"a goal has {g.size} values; the goal space has {len(space.goal_dims)} goal dims "
                          f"{tuple(space.goal_dims)}")
    if not np.all(np.isfinite(g)):
        raise ConfigError(f"a goal state must be finite, not {g.tolist()}")
    r = float(goal_reward) if goal_reward is not None else math.nan
    if not space.reward_goals:
        return g, math.nan  # state-only goals: no reward condition, whatever was passed
    if math.isnan(r):
        raise ConfigError("the goal space says goals carry a minimum reward (reward_goals): pass goal_reward")
    return g, r


def ask_plan(picker: Callable, state, space: GoalSpace, max_goals: int) -> tuple[np.ndarray, np.ndarray, PlanEnd]:
    """The plan a goal picker (``state -> goal``) would follow from ``state``: goal 1 a fresh
    query from it, goal k + 1 a query from it with its goal dims replaced by goal k, until
    Appendix E's rule ends it (:func:`hacaudit.envs.goals.plan_end`: a goal within the thresholds
    of the state it was asked from that is at rest or repeated by the next query; a goal in the
    terminal box) or ``max_goals`` goals. Returns ``(goal states (n, d), minimum rewards (n,), end)``."""
    dims, thr = np.asarray(space.goal_dims, dtype=np.int64), space.thresholds
    rest_dims = np.asarray(space.rest_dims, dtype=np.int64)
    x = np.array(state, dtype=np.float64)
    goals, rewards = [], []
    g, r = as_goal(*split_goal(picker(x.copy())), space)
    end = PlanEnd.MAX_GOALS
    while True:
        near = bool(lead(g, x[dims], thr) < 1.0)
        rest = bool(at_rest(g[None], rest_dims, thr)[0])
        goals.append(g)
        rewards.append(r)
        if len(goals) < max_goals or near:  # the rule needs the next query: from this goal
            x[dims] = g
            g_next, r_next = as_goal(*split_goal(picker(x.copy())), space) if not (near and rest) else (g, r)
        why = int(plan_end(np.array([near]), np.array([rest]), np.array([near and lead(g_next, g, thr) < 1.0]),
                           in_box(g[None], space.terminal_low, space.terminal_high))[0])
        if why:
            end = PlanEnd(why)
            break
        if len(goals) == max_goals:
            break
        g, r = g_next, r_next
    return np.asarray(goals).reshape(len(goals), len(dims)), np.asarray(rewards, dtype=np.float64), end


def plan_stop(end: PlanEnd) -> PlanStop:
    """A plan's ``stop`` as its ``end`` implies: stabilised at a fixed point, else the goal count."""
    return PlanStop.STABILISED if end == PlanEnd.FIXED_POINT else PlanStop.MAX_GOALS


def split_goal(goal: GoalLike) -> tuple[Any, float]:
    """A picker's answer as (goal state, minimum reward)."""
    if isinstance(goal, tuple) and len(goal) == 2 and np.ndim(goal[1]) == 0:
        return goal[0], float(goal[1])
    return goal, math.nan


def _state(state, space: GoalSpace) -> np.ndarray:
    s = np.asarray(state, dtype=np.float64).ravel()
    n = space.observation_low.size
    if n and s.size != n:
        raise ConfigError(f"a state has {s.size} values; the goal space's observation has {n}")
    return s


def record_evaluation(env: Any, propose: Callable, act: Callable, episodes: int, space: GoalSpace,
                      path: str | os.PathLike[str], *, seed: int = 0, plans: bool = True, plan_goals: int = 3,
                      overwrite: bool = False, config: dict | None = None, solved_return: float | None = None):
    """Run ``episodes`` evaluation episodes of ``env`` and record them at ``path``; the ``EvalResult``.

    Episode ``i`` resets the env with seed ``seed + i``. ``propose(state)`` gives a goal (goal
    state, or goal state and minimum reward); ``act(state, goal)`` an env action towards the
    :class:`ActiveGoal` ``goal``. With ``plans``, ``propose`` is also the plan picker.
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be at least 1, not {episodes}")
    rec = Recorder(path, space, picker=propose if plans else None, plan_goals=plan_goals, seed=seed,
                   config=config, overwrite=overwrite, solved_return=solved_return)
    try:
        for i in range(episodes):
            state, _ = env.reset(seed=seed + i)
            rec.start_episode(state)
            done = False
            while not done:
                g, r = split_goal(propose(np.asarray(state, dtype=np.float64)))
                rec.propose(g, r)
                goal = rec.current.goal
                over = False
                while not (over or done):
                    ep = rec.current
                    action = act(np.asarray(state, dtype=np.float64),
                                 ActiveGoal(goal.state, goal.reward, ep.collected, ep.used))
                    state, reward, terminated, truncated, _ = env.step(action)
                    over = rec.step(action, reward, state, terminated, truncated)
                    done = bool(terminated or truncated)
            rec.end_episode()
    finally:
        result = rec.close()
    return result


__all__ = ["API_VERSION", "ActiveGoal", "GoalSpace", "Recorder", "as_goal", "ask_plan", "split_goal", "dims_reached", "goal_space",
           "record_evaluation", "reward_met"]
