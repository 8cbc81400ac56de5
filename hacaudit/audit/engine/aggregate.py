"""Read a log once and build its :class:`~hacaudit.audit.engine.report.Report`.

:func:`audit_log` streams ``LogReader.messages()`` (raw protobuf messages, no event
objects) through an :class:`Auditor`. The auditor keeps the events of the episodes
still open; when an episode's ``EpisodeSummary`` arrives it folds the episode into its
own running totals (reach, reward, hindsight, teacher, returns, plan lengths) and
hands one :class:`~hacaudit.audit.engine.figures.base.EpisodeView` to every figure of
:data:`hacaudit.audit.engine.figures.FIGURES` (goal lead, reward tightness, plan reliability,
plan horizon, stability), each a module with its own accumulator. An episode counts
only when its summary is in the log, so a truncated log gives a report of exactly its
complete episodes.

Complete episodes wait in a batch of at most :data:`BATCH_EPISODES` before the figures see
them, so that the plan chains of many episodes are computed in one call. Memory is one
batch of episodes' events plus a few bytes per episode, per goal and per plan
(the arrays whose quartiles the report gives). Sensitivity (Appendix D.2) is folded
from ``/probe`` messages by :class:`~hacaudit.audit.engine.figures.sensitivity.Sensitivity`.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from hacaudit.audit.engine import metrics
from hacaudit.audit.engine.figures import ALL_FIGURES, Context, EpisodeView
from hacaudit.audit.engine.figures.base import Outcome, Proposal, plan_arrays
from hacaudit.audit.engine.figures.sensitivity import (
    PROBE_TOPIC,
    SENSITIVITY_DEFINITION,
    Sensitivity,
    companion_path,
    read_probe_log,
)
from hacaudit.audit.engine.report import (
    EpisodeSeries,
    EvalSummary,
    Meta,
    Report,
    SensitivityReport,
)
from hacaudit.audit.engine.space import audit_space, infer_H
from hacaudit.audit.engine.summary import missed_bars_of, with_summary
from hacaudit.audit.engine.verify import (
    CheckedEpisode,
    Corrections,
    EpisodeEvents,
    verify_episode,
)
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


#: The topics that carry an ``episode`` field, checked against the closed episodes.
_EPISODE_TOPICS = frozenset({_ENV, _PLAN, _PROPOSED, _OUTCOME, _HS_ACTION, _HS_GOAL, _PENALTY, _SUMMARY})


class Auditor:
    """Streaming aggregator: feed it a log's messages in file order, then :meth:`finish`.

    Each complete episode is lined up and its claims recomputed
    (:func:`~hacaudit.audit.engine.verify.verify_episode`) before a figure sees it.

    :param run: the log's ``RunStarted`` (its goal space, else goal dims, thresholds and
        the config with H).
    :param H: steps per goal for plan reliability; default: the goal space's, else ``hac.H``
        of the run's config; :func:`audit_log` infers it once over the whole log otherwise.
    :param confidence: level of the two-sided intervals the figures give.
    """

    def __init__(self, run: RunStarted, *, H: int | None = None, path: str = "",
                 schema_version: str = "", kind: str = "", confidence: float = 0.95,
                 H_inferred: bool = False) -> None:
        self.run = run
        self.path = path
        self.schema_version = schema_version or run.schema_version
        self.kind = kind or run.kind
        self.confidence = confidence
        self.space = audit_space(run, path or "log", H)
        if H_inferred and H is not None:
            self.space = dataclasses.replace(self.space, H_source="inferred")
        self.dims = np.asarray(self.space.goal_dims, dtype=np.int64)
        self.thr = self.space.thresholds
        self.d = int(self.dims.size)
        self.H_source = self.space.H_source
        self.H = self.space.H
        self.rest_dims = self.space.rest_dims
        self.fix = Corrections()
        self._end = (-1, 0)  # the last episode with steps, and the step after its last
        self.open: dict[int, EpisodeEvents] = {}
        self.closed: set[int] = set()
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
    def _buf(self, topic: str, m: Any) -> EpisodeEvents:
        ep = m.episode
        buf = self.open.get(ep)
        if buf is None:
            if ep in self.closed:
                self._after_summary(topic, m)
            buf = self.open[ep] = EpisodeEvents()
        return buf

    def _after_summary(self, topic: str, m: Any) -> None:
        raise LogError(f"{self.path or 'log'}: {topic} at step {m.step} belongs to episode {m.episode}, "
                       "whose EpisodeSummary came before it (an episode's events end with its summary)")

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
                        cur = self._buf(topic, m)
                    cur_id = ep
                if cur.first_state is None:
                    cur.first_state = m.state[:]
                cur.steps.append(m.step)
                cur.actors.append(m.actor)
                cur.next_states.append(m.next_state[:])
                cur.rewards.append(m.reward)
                cur.last = m
                continue
            if topic == _SUMMARY:
                buf = open_eps.pop(m.episode, None)
                if buf is None and m.episode in self.closed:
                    self._after_summary(topic, m)
                cur_id, cur = None, None
                self.closed.add(m.episode)
                self._finish_episode(buf or EpisodeEvents(), m)
                continue
            if topic == _PLAN:
                buf = self._buf(topic, m)
                ok = m.goal_dims == self.d
                buf.plans.append((m.step, m.goal_states[:] if ok else [], len(m.goal_rewards),
                                  m.stop, m.goal_rewards[:], m.end, m.state[:]))
                continue
            if topic == _HS_GOAL:
                self._buf(topic, m).hindsight_goals += 1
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
        buf = self._buf(topic, m)
        if topic == _PROPOSED:
            buf.proposals.append((m.goal_index, m.step, m.proposer, m.subgoal_test, m.state[:],
                                  m.goal_state[:], m.goal_reward))
        elif topic == _OUTCOME:
            buf.outcomes.append((m.goal_index, m.step, m.level, m.proposer, m.reached,
                                 m.reached_dims[:], m.reward_met, m.goal_state[:], m.goal_reward,
                                 m.state_reached[:], m.reward_collected, m.steps_used))
        elif topic == _HS_ACTION:
            buf.hindsight.append((m.goal_index, m.distance))
        elif topic == _PENALTY:
            buf.penalties += 1

    # ------------------------------------------------------------------ one episode
    def _finish_episode(self, buf: EpisodeEvents, s: Any) -> None:
        checked = verify_episode(buf, s, self.space, self.fix, self.path or "log")
        if checked.T and checked.start < self._end[1]:
            raise LogError(f"{self.path or 'log'}: episode {int(s.episode)}'s first EnvStep, at step {checked.start}, "
                           f"comes before the end of episode {self._end[0]} at step {self._end[1]} "
                           "(a step counted twice: the step clock runs on across episodes)")
        if checked.T:
            self._end = (int(s.episode), checked.start + checked.T)
        self.steps += checked.T
        self.episodes += 1
        self.abs_reward += float(np.abs(np.asarray(buf.rewards)).sum()) if buf.rewards else 0.0
        view = self._view(buf, checked)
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

    def _view(self, buf: EpisodeEvents, c: CheckedEpisode) -> EpisodeView:
        T = c.T
        times, G, R, lengths, stops, ends, skipped = plan_arrays(buf.plans, self.d, c.start, T)
        if not self.space.reward_goals:
            R = np.full_like(R, np.nan)  # state-only goals: no reward condition, whatever a plan says
        proposals = [Proposal(gi, t, _proposer_name(p), test, lead) for gi, t, p, test, lead in c.proposals]
        outcomes = [Outcome(gi, t, level, _proposer_name(p), reached, dims, met, margin, used)
                    for gi, t, level, p, reached, dims, met, margin, used in c.outcomes]
        return EpisodeView(T, bool(c.summary.terminated), c.states, c.cum_rewards, self.H, self.thr, times,
                           G, R, lengths, stops, skipped, proposals, outcomes, c.summary,
                           tuple(int(g) for g in self.dims), buf.hindsight, buf.penalties,
                           buf.hindsight_goals, [(p[2], p[3], p[5]) for p in buf.plans], ends,
                           self.rest_dims)

    # ------------------------------------------------------------------ the report
    def finish(self, *, truncated: bool = False, stop_reason: str | None = None) -> Report:
        """The report of every complete episode fed so far."""
        self._flush()
        steps = self.steps
        ctx = Context(H=self.H,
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
        incomplete = sum(1 for b in self.open.values() if b.has_events())
        run = self.run
        return Meta(
            path=self.path, env_id=run.env_id, kind=self.kind, seed=int(run.seed),
            schema_version=self.schema_version, goal_dims=tuple(int(g) for g in self.space.goal_dims),
            thresholds=tuple(float(t) for t in self.thr), H=H,
            H_source=self.H_source if H is not None else "unknown",
            env_steps=steps, episodes=episodes, incomplete_episodes=incomplete,
            truncated=bool(truncated), stop_reason=stop_reason,
            goal_space=self.space.describe(),
            corrections=tuple(dataclasses.asdict(c) for c in self.fix.result()),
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
    reader = LogReader(path)
    inferred = False
    if H is None and audit_space(reader.metadata, str(path)).H is None:
        # no goal space and no H in the config: inferred once over the whole log, before the pass
        H = infer_H(reader.messages((_PROPOSED, _OUTCOME), episodes=episodes))
        inferred = H is not None
    auditor = Auditor(reader.metadata, H=H, path=str(path), schema_version=reader.schema_version,
                      kind=reader.kind, H_inferred=inferred)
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
