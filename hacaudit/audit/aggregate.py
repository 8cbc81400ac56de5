"""Read a log once and build its :class:`~hacaudit.audit.report.Report`.

:func:`audit_log` streams ``LogReader.messages()`` (raw protobuf messages, no event
objects) through an :class:`Auditor`. The auditor keeps the events of the episodes
still open; when an episode's ``EpisodeSummary`` arrives it folds the episode into its
own running totals (reach, reward, hindsight, teacher, returns, plan lengths) and
hands one :class:`~hacaudit.audit.figures.base.EpisodeView` to every figure of
:data:`hacaudit.audit.figures.FIGURES` (goal lead, reward tightness, plan reliability,
plan horizon, stability), each a module with its own accumulator. An episode counts
only when its summary is in the log, so a truncated log gives a report of exactly its
complete episodes.

Complete episodes wait in a batch of at most :data:`BATCH_EPISODES` before the figures see
them, so that the plan chains of many episodes are computed in one call. Memory is one
batch of episodes' events plus a few bytes per episode, per goal and per plan
(the arrays whose quartiles the report gives). Sensitivity (Appendix D.2) is folded
from ``/probe`` messages by :class:`~hacaudit.audit.figures.sensitivity.Sensitivity`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Any

import numpy as np

from hacaudit.audit import metrics
from hacaudit.audit.figures import ALL_FIGURES, Context, EpisodeView
from hacaudit.audit.figures.base import plan_arrays
from hacaudit.audit.figures.sensitivity import (
    PROBE_TOPIC,
    SENSITIVITY_DEFINITION,
    Sensitivity,
    read_probe_log,
)
from hacaudit.audit.report import (
    EpisodeSeries,
    EvalSummary,
    Meta,
    Report,
    SensitivityReport,
)
from hacaudit.audit.summary import missed_bars_of, with_summary
from hacaudit.envs.goals import goal_distance
from hacaudit.errors import LogError
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Plan,
    RunStarted,
    SubgoalPenalty,
)
from hacaudit.recording import TOPICS, LogReader

#: Complete episodes are handed to the figures in batches of at most this many episodes
#: (or plans), so the plan chains of many short episodes cost one batched call; memory
#: stays bounded by one batch.
BATCH_EPISODES = 64
BATCH_PLANS = 20_000

_ENV = TOPICS[EnvStep]
_PLAN = TOPICS[Plan]
_PROPOSED = TOPICS[GoalProposed]
_OUTCOME = TOPICS[GoalOutcome]
_HS_ACTION = TOPICS[HindsightAction]
_HS_GOAL = TOPICS[HindsightGoal]
_PENALTY = TOPICS[SubgoalPenalty]
_SUMMARY = TOPICS[EpisodeSummary]
_EVAL = TOPICS[EvalResult]

#: The topics the report reads (TrainMetrics and RunStarted are not needed).
READ_TOPICS = (_ENV, _PLAN, _PROPOSED, _OUTCOME, _HS_ACTION, _HS_GOAL, _PENALTY, _SUMMARY, _EVAL)

def _proposer_name(v: int) -> str:
    try:
        return Actor(v).name.lower()
    except ValueError:
        return f"actor{v}"


class _Episode:
    """The events of one open episode."""

    __slots__ = ("first_state", "next_states", "rewards", "plans", "proposals", "outcomes",
                 "hindsight", "penalties", "hindsight_goals")

    def __init__(self) -> None:
        self.first_state: list[float] | None = None
        self.next_states: list[list[float]] = []
        self.rewards: list[float] = []
        self.plans: list[tuple] = []  # step, flat goals, n, stop, goal rewards
        self.proposals: list[tuple] = []  # goal index, step, proposer, test, lead
        self.outcomes: list[tuple] = []
        self.hindsight: list[tuple[int, float]] = []  # goal index, distance
        self.penalties = 0
        self.hindsight_goals = 0


class Auditor:
    """Streaming aggregator: feed it a log's messages in file order, then :meth:`finish`.

    :param run: the log's ``RunStarted`` (goal dims, thresholds, config with H).
    :param H: steps per goal for plan reliability; default: ``hac.H`` of the run's
        config, else the largest ``GoalOutcome.steps_used`` seen so far.
    :param confidence: level of the two-sided intervals the figures give.
    """

    def __init__(self, run: RunStarted, *, H: int | None = None, path: str = "",
                 schema_version: str = "", kind: str = "", confidence: float = 0.95) -> None:
        self.run = run
        self.path = path
        self.schema_version = schema_version or run.schema_version
        self.kind = kind or run.kind
        self.confidence = confidence
        self.dims = np.asarray(run.goal_dims, dtype=np.int64)
        self.thr = np.asarray(run.thresholds, dtype=np.float64)
        self.d = int(self.dims.size)
        self.H_source = "argument" if H is not None else "unknown"
        if H is None:
            H = _config_H(run.config_json)
            if H is not None:
                self.H_source = "config"
        self.H = H
        self.rest_dims = _config_rest_dims(run.config_json, self.d)
        self._max_used = 0
        self.open: dict[int, _Episode] = {}
        self._pending: list[EpisodeView] = []  # complete episodes not yet given to the figures
        self._pending_plans = 0
        self.figures = [cls() for cls in ALL_FIGURES]
        self.steps = self.episodes = 0
        self.abs_reward = 0.0
        self.eval_count = 0
        self.confirm_count = 0
        self.last_eval: Any = None
        self.sensitivity = Sensitivity()

    # ------------------------------------------------------------------ streaming
    def _buf(self, episode: int) -> _Episode:
        buf = self.open.get(episode)
        if buf is None:
            buf = self.open[episode] = _Episode()
        return buf

    def consume(self, messages) -> None:
        """Fold ``(topic, protobuf message)`` pairs (``LogReader.messages()``) in file order."""
        open_eps = self.open
        cur_id, cur = None, None
        for topic, m in messages:
            if topic == _ENV:
                ep = m.episode
                if ep != cur_id:
                    cur = open_eps.get(ep)
                    if cur is None:
                        cur = open_eps[ep] = _Episode()
                    cur_id = ep
                if cur.first_state is None:
                    cur.first_state = m.state[:]
                cur.next_states.append(m.next_state[:])
                cur.rewards.append(m.reward)
                continue
            if topic == _SUMMARY:
                buf = open_eps.pop(m.episode, None)
                cur_id, cur = None, None
                self._finish_episode(buf or _Episode(), m)
                continue
            if topic == _PLAN:
                buf = self._buf(m.episode)
                ok = m.goal_dims == self.d
                buf.plans.append((m.step, m.goal_states[:] if ok else [], len(m.goal_rewards),
                                  m.stop, m.goal_rewards[:], m.end))
                continue
            if topic == _HS_GOAL:
                self._buf(m.episode).hindsight_goals += 1
                continue
            self._other(topic, m)

    def _other(self, topic: str, m: Any) -> None:
        if topic == _EVAL:
            self.eval_count += 1
            self.confirm_count += bool(m.confirmation)
            self.last_eval = m
            return
        if topic == PROBE_TOPIC:
            self.sensitivity.add(m)
            return
        buf = self._buf(m.episode)
        if topic == _PROPOSED:
            buf.proposals.append((m.goal_index, m.step, m.proposer, m.subgoal_test, self._lead(m)))
        elif topic == _OUTCOME:
            buf.outcomes.append((m.goal_index, m.step, m.level, m.proposer, m.reached,
                                 m.reached_dims[:], m.reward_met,
                                 m.reward_collected - m.goal_reward, m.steps_used))
        elif topic == _HS_ACTION:
            buf.hindsight.append((m.goal_index, m.distance))
        elif topic == _PENALTY:
            buf.penalties += 1

    def _lead(self, m: Any) -> float:
        """Distance of a proposed goal from the state it was proposed from (threshold units)."""
        g, s = m.goal_state, m.state
        if len(g) != self.d or len(s) <= (int(self.dims.max()) if self.d else 0) or not self.d:
            return math.nan
        return goal_distance(np.asarray(g, dtype=np.float64), np.asarray(s, dtype=np.float64)[self.dims], self.thr)

    # ------------------------------------------------------------------ one episode
    def _finish_episode(self, buf: _Episode, s: Any) -> None:
        T = int(s.length)
        start = int(s.step) - T
        self.steps += T
        self.episodes += 1
        self.abs_reward += float(np.abs(np.asarray(buf.rewards)).sum()) if buf.rewards else 0.0
        for o in buf.outcomes:
            if o[8] > self._max_used:
                self._max_used = int(o[8])
        view = self._view(buf, start, T, s)
        self._pending.append(view)
        self._pending_plans += int(view.plan_times.size)
        if len(self._pending) >= BATCH_EPISODES or self._pending_plans >= BATCH_PLANS:
            self._flush()

    def _flush(self) -> None:
        """Hand the pending episodes to every figure, in log order, after computing their
        plan chains (the costliest figure input) in one batched call per ``H``."""
        by_H: dict[int, list[EpisodeView]] = {}
        for v in self._pending:
            if v.has_plans:
                by_H.setdefault(v.H, []).append(v)
        for H, views in by_H.items():
            chains = metrics.plan_goals_in_order_many(
                [(v.states, v.cum_rewards, v.plan_times, v.goal_states, v.goal_rewards, v.plan_lengths)
                 for v in views], H, self.thr)
            for v, (tau, tau_s) in zip(views, chains):
                v.set_taus(tau, tau_s)
        for v in self._pending:
            for fig in self.figures:
                fig.add(v)
        self._pending.clear()
        self._pending_plans = 0

    def _view(self, buf: _Episode, start: int, T: int, summary: Any) -> EpisodeView:
        H = self.H if self.H is not None else (self._max_used or None)
        if self.H is None and H is not None:
            self.H_source = "inferred"
        times, G, R, lengths, stops, ends, skipped = plan_arrays(buf.plans, self.d, start, T)
        states = cum = None
        if buf.first_state is not None and len(buf.next_states) == T and self.d:
            states = np.asarray([buf.first_state] + buf.next_states, dtype=np.float64)[:, self.dims]
            cum = np.concatenate([[0.0], np.cumsum(np.asarray(buf.rewards, dtype=np.float64))])
        proposals = [(gi, step - start, _proposer_name(p), test, lead)
                     for gi, step, p, test, lead in buf.proposals]
        outcomes = [(o[0], o[1] - start, o[2], _proposer_name(o[3])) + tuple(o[4:])
                    for o in buf.outcomes]
        return EpisodeView(T, bool(summary.terminated), states, cum, H, self.thr, times, G, R,
                           lengths, stops, skipped, proposals, outcomes, summary,
                           tuple(int(g) for g in self.dims), buf.hindsight, buf.penalties,
                           buf.hindsight_goals, [(p[2], p[3], p[5]) for p in buf.plans], ends,
                           self.rest_dims)

    # ------------------------------------------------------------------ the report
    def finish(self, *, truncated: bool = False, stop_reason: str | None = None) -> Report:
        """The report of every complete episode fed so far."""
        self._flush()
        steps = self.steps
        ctx = Context(H=self.H if self.H is not None else (self._max_used or None),
                      thresholds=self.thr, confidence=self.confidence,
                      reward_scale=self.abs_reward / steps if steps and self.abs_reward else None)
        fig = {f.name: f.result(ctx) for f in self.figures}
        by_name = {f.name: f for f in self.figures}
        returns, lengths = by_name["episodes"].arrays()
        series = EpisodeSeries(by_name["reach"].agent_rates().copy(), returns.copy(), lengths.copy(),
                               by_name["teacher"].end_steps().copy())
        report = Report(self._meta(ctx.H, steps, self.episodes, truncated, stop_reason), fig["reach"],
                        fig["reward"], fig["goal_lead"], fig["reward_tightness"], fig["reliability"],
                        fig["plan_horizon"], fig["stability"], fig["plan_length"],
                        self.sensitivity.report("log", where="the log"), fig["hindsight"], fig["teacher"],
                        fig["episodes"], self._evals(), series)
        return with_summary(report, self.run.config_json)

    def _meta(self, H: int | None, steps: int, episodes: int, truncated: bool,
              stop_reason: str | None) -> Meta:
        incomplete = sum(1 for b in self.open.values() if b.next_states or b.outcomes or b.plans)
        run = self.run
        return Meta(
            path=self.path, env_id=run.env_id, kind=self.kind, seed=int(run.seed),
            schema_version=self.schema_version, goal_dims=tuple(int(g) for g in run.goal_dims),
            thresholds=tuple(float(t) for t in self.thr), H=H,
            H_source=self.H_source if H is not None else "unknown",
            env_steps=steps, episodes=episodes, incomplete_episodes=incomplete,
            truncated=bool(truncated), stop_reason=stop_reason,
        )

    def _evals(self) -> EvalSummary:
        le = self.last_eval
        missed = None if le is None else missed_bars_of(le, self.run)
        return EvalSummary(
            results=self.eval_count,
            confirmations=self.confirm_count,
            last_mean_return=float(le.mean_return) if le is not None else None,
            last_mean_reach_rate=float(le.mean_reach_rate) if le is not None else None,
            last_solved=None if le is None else (bool(le.solved) if missed is None else not missed),
            last_missed=tuple(missed or ()),
            last_train_steps=int(le.train_steps) if le is not None else None,
            last_confirmation=bool(le.confirmation) if le is not None else None,
        )


def _config_H(config_json: str) -> int | None:
    try:
        h = json.loads(config_json)["hac"]["H"]
    except (ValueError, KeyError, TypeError):
        return None
    return int(h) if isinstance(h, (int, float)) and h >= 1 else None


def _config_rest_dims(config_json: str, n_goal_dims: int) -> tuple[int, ...]:
    """The env spec's rest dims (positions in the goal dims: the velocities) in the log's
    config; none where the config names none or names them wrongly."""
    try:
        dims = json.loads(config_json)["env"]["rest_dims"]
    except (ValueError, KeyError, TypeError):
        return ()
    if not isinstance(dims, list) or not all(isinstance(i, int) and 0 <= i < n_goal_dims for i in dims):
        return ()
    return tuple(dims)


def audit_log(path: str | os.PathLike[str], *, H: int | None = None,
              probe: str | os.PathLike[str] | None = None, companion: bool = False,
              episodes: frozenset[int] | None = None) -> Report:
    """Read the log at ``path`` once and return its report.

    Sensitivity figures come from, in this order: the probe log ``probe`` when given
    (the log's own ``/probe`` topic is then not read); else the log's own ``/probe``
    topic; else, with ``companion``, the companion probe log ``RUN.probe.mcap`` beside
    the log when it exists (one that cannot be used is said in
    ``report.sensitivity.problem`` instead of failing the report).

    Raises :class:`~hacaudit.errors.LogError` for a log (or a ``probe`` log) that
    cannot be read. A truncated log gives the report of its complete episodes, with
    ``report.meta.truncated`` set.

    ``episodes``: the report of these episodes only, read through the log's index
    (``LogReader.messages(episodes=...)``: evaluation results and training metrics,
    which belong to no episode, are left out; probes come from a probe log).
    """
    from hacaudit.audit.probe import companion_path

    reader = LogReader(path)
    auditor = Auditor(reader.metadata, H=H, path=str(path), schema_version=reader.schema_version,
                      kind=reader.kind)
    topics = READ_TOPICS if probe is not None or episodes is not None else READ_TOPICS + (PROBE_TOPIC,)
    auditor.consume(reader.messages(topics, episodes=episodes))
    report = auditor.finish(truncated=reader.truncated, stop_reason=reader.stop_reason)
    if probe is not None:
        sens = read_probe_log(probe, reader.metadata)
    elif report.sensitivity.available or not companion:
        return report
    else:
        cpath = companion_path(path)
        if not cpath.exists():
            sens = SensitivityReport(
                False, f"no probe data (no {PROBE_TOPIC} topic in the log and no {cpath}; "
                       f"write it with: hacaudit probe CHECKPOINT {path})")
        else:
            try:
                sens = read_probe_log(cpath, reader.metadata)
            except LogError as e:
                sens = SensitivityReport(False, f"no probe data (companion probe log not used: {e})",
                                         problem=str(e))
    return with_summary(dataclasses.replace(report, sensitivity=sens), reader.metadata.config_json)


__all__ = [
    "PROBE_TOPIC",
    "READ_TOPICS",
    "SENSITIVITY_DEFINITION",
    "Auditor",
    "Sensitivity",
    "audit_log",
    "read_probe_log",
]
