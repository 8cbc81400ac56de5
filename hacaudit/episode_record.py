"""One episode's events, stamped and computed from its states and rewards: the one writer of
the per-episode part of the log format (``GoalProposed``, ``Plan``, ``EnvStep``,
``GoalOutcome``, ``EpisodeSummary``), used by the public :class:`~hacaudit.recording.api.Recorder`,
by hacaudit's own evaluation (:mod:`hacaudit.algo.evaluate`) and by its trainers
(:mod:`hacaudit.algo.hac_general`, :mod:`hacaudit.algo.hac`); and the evaluation figures of
many episodes.

It builds events and does no I/O (the algorithm's rooms may use it): whoever holds it hands
the events to a sink, in the order it chooses (docs/log_format.md, Event order).

The rules are docs/log_format.md's: ``GoalProposed``, ``Plan`` and ``EnvStep`` carry the
step before the env step, ``GoalOutcome`` and ``EpisodeSummary`` the step after; a goal's
outcome is decided from the state its window ended in and the reward collected in it
(:mod:`hacaudit.envs.goals`), never taken from the caller. What training adds:

* who acted at each step (agent, teacher, random), counted in the summary;
* a goal's subgoal-test flag (``open_goal(..., subgoal_test=True)``);
* a teacher's window, whose goal is known only at its end (where the teacher got to):
  :meth:`EpisodeRecord.open_window` opens it unnamed, its ``EnvStep`` events are held, and
  :meth:`EpisodeRecord.name_goal` returns its ``GoalProposed`` (stamped at the window's first
  step, from its first state) followed by them;
* a goal under which no env step was taken (a run stopped before its window's first step)
  ends without an outcome: :meth:`EpisodeRecord.drop_goal`;
* ``numpy_window_sums``: ``GoalOutcome.reward_collected`` is the window's rewards summed as
  numpy sums an array (pairwise), the reward hacaudit's trainer credits its top level with;
  otherwise (evaluation, the recording API) they are summed in step order, the running sum the
  reach test uses. The two can differ in the last bits (by at most 7e-15 of the sum in the
  golden training logs), never in what is reached: the reach test always uses the running sum.

The learning events (``HindsightAction``, ``HindsightGoal``, ``SubgoalPenalty``,
``TrainMetrics``) and the run's own (``RunStarted`` aside: :func:`run_started`; ``EvalResult``:
:func:`evaluation_result`; ``RunEnded``) are not per-episode records: the trainer builds them.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import numpy as np

from hacaudit import __version__
from hacaudit import events as ev
from hacaudit.envs.goals import dims_reached, goal_reached, lead, reward_met
from hacaudit.envs.plan_goals import plan_goals_evaluated, plan_goals_in_order, reliability_counts
from hacaudit.events import Actor, GoalSpace, Mode, Plan, PlanEnd, PlanStop


@dataclass
class OpenGoal:
    """The goal in force: its index in the episode, goal state, minimum reward, who set it and
    the episode time it was set at."""

    index: int
    state: np.ndarray | None  #: None while a teacher's window has not named it
    reward: float
    proposer: Actor
    t0: int
    nontrivial: bool  #: not satisfied at proposal (lead >= 1)
    subgoal_test: bool = False


class EpisodeRecord:
    """The running state of one episode: ``start`` is the log step of its first env step."""

    def __init__(self, space: GoalSpace, episode: int, start: int, state: np.ndarray, mode: Mode = Mode.EVAL,
                 *, events: bool = True, numpy_window_sums: bool = False):
        self.space, self.episode, self.start, self.mode = space, episode, start, mode
        self.events = events  #: build the events (False: keep the counts only, for a screen without a log)
        self.numpy_window_sums = numpy_window_sums  #: reward_collected summed pairwise (the module's rule)
        self.dims = np.asarray(space.goal_dims, dtype=np.int64)
        self.thr = np.asarray(space.thresholds, dtype=np.float64)
        self.states: list[np.ndarray] = [state]
        self.rewards: list[float] = []
        self.actors: list[int] = []
        self.plans: list[tuple[int, np.ndarray, np.ndarray]] = []  # episode time, goal states, rewards
        self.goal: OpenGoal | None = None
        self.held: list[tuple[np.ndarray, bool, bool]] = []  # an unnamed goal's steps: action, flags
        self.collected = 0.0  #: reward collected since the goal in force was set, in step order
        self.ret = 0.0  #: the episode's return so far, in step order
        self.used = 0
        self.proposed = 0
        self.goals = self.reached = self.nontrivial = self.nontrivial_reached = 0
        self.terminated = self.truncated = False

    @property
    def T(self) -> int:
        return len(self.rewards)

    @property
    def state(self) -> np.ndarray:
        return self.states[-1]

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    def open_goal(self, goal_state: np.ndarray, goal_reward: float, proposer: Actor, *,
                  subgoal_test: bool = False) -> ev.GoalProposed | None:
        """The top level sets a goal from the current state; its ``GoalProposed``."""
        self.goal = OpenGoal(self.proposed, goal_state, goal_reward, proposer, self.T, False, subgoal_test)
        self.proposed += 1
        self.collected, self.used = 0.0, 0
        return self._proposed()

    def open_window(self, proposer: Actor = Actor.TEACHER) -> None:
        """A window whose goal is named only at its end (:meth:`name_goal`): a teacher's."""
        self.goal = OpenGoal(self.proposed, None, math.nan, proposer, self.T, False)
        self.proposed += 1
        self.collected, self.used = 0.0, 0

    def name_goal(self, goal_state: np.ndarray, goal_reward: float) -> list:
        """Names the goal of an :meth:`open_window` window; its ``GoalProposed`` (stamped at the
        window's first step, from its first state), then the ``EnvStep`` events held since."""
        g = self.goal
        g.state, g.reward = goal_state, goal_reward
        first = self._proposed()
        held, self.held = self.held, []
        if not self.events:
            return []
        return [first, *(self._step_event(g.t0 + i, *h) for i, h in enumerate(held))]

    def _proposed(self) -> ev.GoalProposed | None:
        g = self.goal
        s = self.states[g.t0]
        g.nontrivial = bool(self.dims.size and lead(g.state, s[self.dims], self.thr) >= 1.0)
        if not self.events:
            return None
        return ev.GoalProposed(step=self.start + g.t0, episode=self.episode, goal_index=g.index, level=1,
                               state=s.copy(), goal_state=g.state.copy(), goal_reward=g.reward,
                               proposer=g.proposer, subgoal_test=g.subgoal_test)

    def plan(self, goal_states: np.ndarray, goal_rewards: np.ndarray, stop: PlanStop, end: PlanEnd,
             t: int | None = None) -> Plan:
        """The ``Plan`` made from the state before the episode's env step ``t`` (default: the
        current state), stamped with that step; kept for :meth:`finish`'s counts."""
        t = self.T if t is None else int(t)
        self.plans.append((t, goal_states, goal_rewards))
        return plan_event(self.start + t, self.episode, self.mode, self.states[t], goal_states, goal_rewards, stop, end)

    def env_step(self, action: np.ndarray, reward: float, next_state: np.ndarray, terminated: bool,
                 truncated: bool, actor: Actor) -> ev.EnvStep | None:
        """One env step under the goal in force; its ``EnvStep`` (None while the goal is unnamed:
        held for :meth:`name_goal`)."""
        self.states.append(next_state)
        self.rewards.append(reward)
        self.actors.append(int(actor))
        self.collected += reward
        self.ret += reward
        self.used += 1
        self.terminated, self.truncated = terminated, truncated
        if self.goal.state is None:
            self.held.append((action, terminated, truncated))
            return None
        return self._step_event(self.T - 1, action, terminated, truncated, actor) if self.events else None

    def _step_event(self, t: int, action: np.ndarray, terminated: bool, truncated: bool,
                    actor: Actor | None = None) -> ev.EnvStep:
        g = self.goal
        return ev.EnvStep(step=self.start + t, episode=self.episode, t=t, state=self.states[t], action=action,
                          reward=self.rewards[t], next_state=self.states[t + 1], terminated=terminated,
                          truncated=truncated, actor=Actor(self.actors[t]) if actor is None else actor,
                          goal_index=g.index, goal_state=g.state, goal_reward=g.reward)

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """The goal in force's window: its states (n + 1, from the one it was set in) and rewards (n)."""
        t0 = self.goal.t0
        return np.array(self.states[t0:]), np.array(self.rewards[t0:])

    def goal_over(self, H: int) -> bool:
        """Whether the goal in force has ended: reached, ``H`` steps used, or the episode's end."""
        g = self.goal
        return (self.done or (H > 0 and self.used >= H)
                or goal_reached(self.state[self.dims], g.state, self.thr, self.collected, g.reward))

    def close_goal(self) -> ev.GoalOutcome | None:
        """The outcome of the goal in force, from the state its window ended in; None without one."""
        g = self.goal
        if g is None:
            return None
        at = self.state[self.dims]
        per_dim = dims_reached(at, g.state, self.thr)
        met = bool(reward_met(self.collected, g.reward))
        reached = bool(per_dim.all() and met)
        collected = (float(np.asarray(self.rewards[g.t0:], dtype=np.float64).sum()) if self.numpy_window_sums
                     else self.collected)
        self.goals += 1
        self.reached += reached
        self.nontrivial += g.nontrivial
        self.nontrivial_reached += g.nontrivial and reached
        self.goal = None
        self.last_reached = reached
        if not self.events:
            return None
        return ev.GoalOutcome(step=self.start + self.T, episode=self.episode, goal_index=g.index, level=1,
                           proposer=g.proposer, goal_state=g.state, goal_reward=g.reward, reached=reached,
                           reached_dims=per_dim, reward_met=met, state_reached=at.copy(),
                           reward_collected=collected, steps_used=self.T - g.t0)

    def drop_goal(self) -> None:
        """Ends the goal in force without an outcome: no env step was taken under it (a run
        stopped before its window's first step). Its ``GoalProposed`` stays unanswered."""
        self.goal, self.held = None, []

    def summary(self) -> ev.EpisodeSummary:
        counts = np.bincount(np.asarray(self.actors, dtype=np.int64), minlength=3)
        return ev.EpisodeSummary(step=self.start + self.T, episode=self.episode, mode=self.mode,
                              episode_return=self.ret, length=self.T, goals=self.goals,
                              goals_reached=self.reached, agent_steps=int(counts[0]), teacher_steps=int(counts[1]),
                              random_steps=int(counts[2:].sum()), terminated=bool(self.terminated),
                              truncated=bool(self.truncated or not self.terminated))

    def finish(self, H: int) -> EpisodeRecord:
        """Counts its plan goals by position (the report's reliability rule); keeps only figures."""
        self.plan_counts = None
        if self.plans and H > 0:
            n = max(len(p[1]) for p in self.plans)
            d = len(self.dims)
            P = len(self.plans)
            G, R = np.full((P, n, d), np.nan), np.full((P, n), np.nan)
            lengths = np.array([len(p[1]) for p in self.plans], dtype=np.int64)
            for i, (_, gs, rs) in enumerate(self.plans):
                G[i, :lengths[i]], R[i, :lengths[i]] = gs, rs
            times = np.array([p[0] for p in self.plans], dtype=np.int64)
            states = np.asarray(self.states)[:, self.dims]
            cum = np.concatenate([[0.0], np.cumsum(self.rewards)])
            tau, _ = plan_goals_in_order(states, cum, times, G, R, lengths, H, self.thr)
            self.plan_counts = (tau, plan_goals_evaluated(times, lengths, n, H, self.T, self.terminated))
        self.episode_return = self.ret
        self.states, self.plans = [], []
        return self


def plan_event(step: int, episode: int, mode: Mode, state: np.ndarray, goal_states: np.ndarray,
               goal_rewards: np.ndarray, stop: PlanStop, end: PlanEnd) -> Plan:
    """A ``Plan`` event: the plan made from ``state``, the state before env step ``step``."""
    return Plan(step=step, episode=episode, mode=mode, state=state, goal_states=goal_states,
                goal_rewards=goal_rewards, stop=stop, end=end)


def evaluation_result(episodes: list[EpisodeRecord], step: int, positions: int, first_seed: int = 0) -> ev.EvalResult | None:
    """The ``EvalResult`` of finished episodes (None: none); plan goals 1 .. ``positions`` counted."""
    if not episodes:
        return None
    rets = np.array([e.episode_return for e in episodes])
    evaluated = np.zeros(positions, dtype=np.int64)
    realised = np.zeros(positions, dtype=np.int64)
    for e in episodes:
        if positions and e.plan_counts is not None:
            counted, came_true = reliability_counts(e.plan_counts[0], e.plan_counts[1], positions)
            evaluated += counted
            realised += came_true
    return ev.EvalResult(step=step, episodes=len(episodes), mean_return=float(rets.mean()), std_return=float(rets.std()),
                      mean_reach_rate=float(np.mean([e.reached / max(e.goals, 1) for e in episodes])),
                      solved=False, returns=rets, goals=sum(e.goals for e in episodes),
                      nontrivial_goals=sum(e.nontrivial for e in episodes),
                      nontrivial_reached=sum(e.nontrivial_reached for e in episodes),
                      plan_goals_evaluated=tuple(int(v) for v in evaluated),
                      plan_goals_realised=tuple(int(v) for v in realised), first_seed=int(first_seed))


def run_started(space: GoalSpace, kind: str, seed: int, config: dict | None, *, config_json: str | None = None,
                versions: dict[str, str] | None = None) -> ev.RunStarted:
    """The first event of a log of ``space``: the config as given (JSON), the goal space typed.

    The one builder of ``RunStarted``: hacaudit's own runs (:func:`hacaudit.runs.setup.run_started`)
    pass their typed config already as JSON (``config_json``) and their package versions.
    """
    if config_json is None:
        try:
            config_json = json.dumps(config or {}, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as e:
            from hacaudit.errors import ConfigError

            raise ConfigError(f"config must be JSON-ready data (numbers, strings, lists, dicts): {e}") from None
    return ev.RunStarted(step=0, kind=kind, config_json=config_json, seed=int(seed),
                         versions=versions or {"hacaudit": __version__, "numpy": np.__version__},
                         wall_time_unix=time.time(), env_id=space.env_id, goal_dims=tuple(space.goal_dims),
                         thresholds=np.asarray(space.thresholds, dtype=np.float64), goal_space=space)


__all__ = ["EpisodeRecord", "OpenGoal", "evaluation_result", "plan_event", "run_started"]
