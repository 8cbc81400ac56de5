"""Read a log once and build its :class:`~hacaudit.audit.report.Report`.

:func:`audit_log` streams ``LogReader.messages()`` (raw protobuf messages, no event
objects) through an :class:`Auditor`. The auditor keeps

* the events of the episodes still open (their next states, plans, goals), and
  folds an episode into the running totals when its ``EpisodeSummary`` arrives;
  an episode counts only when its summary is in the log, so a truncated log gives
  a report of exactly its complete episodes;
* running counters and fixed-size histograms for everything pooled;
* compact arrays (8 bytes a value) of per-episode figures (reach rate, return,
  length, end step, teacher steps) and of two per-goal figures whose median the
  report gives (reward margin, hindsight distance).

So memory is one episode's events plus 8 bytes per episode and per goal: about
0.5 MB for a 1,000,000-step log with 20-step goals, whatever the length of the log
otherwise. Plan reliability and stability are computed per episode, vectorised,
in blocks of bounded size (:mod:`hacaudit.audit.metrics`).

Sensitivity (Appendix D.2) is summarised by :class:`Sensitivity` from ``/probe``
messages (:class:`~hacaudit.events.ProbeResult`, written by
:func:`hacaudit.audit.probe.probe`): in the log itself, or in a probe log read by
:func:`read_probe_log` (``audit_log(probe=...)``, or the companion ``RUN.probe.mcap``
with ``companion=True``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from array import array
from collections import Counter
from itertools import chain
from typing import Any

import numpy as np

from hacaudit.audit import metrics
from hacaudit.audit.report import (
    DimMiss,
    EpisodeSeries,
    EpisodesReport,
    EvalSummary,
    HindsightReport,
    Meta,
    PlanLengthReport,
    ReachReport,
    ReliabilityAtK,
    ReliabilityReport,
    Report,
    Revisions,
    RewardReport,
    SensitivityAtScale,
    SensitivityReport,
    Share,
    StabilityAtJ,
    StabilityReport,
    TeacherDecile,
    TeacherReport,
    Trend,
)
from hacaudit.audit.stats import describe, histogram, slope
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
    PlanStop,
    ProbeResult,
    RunStarted,
    SubgoalPenalty,
)
from hacaudit.recording import TOPICS, LogReader

#: Topic of the sensitivity probes (Appendix D.2) that ``hacaudit probe`` writes.
PROBE_TOPIC = TOPICS[ProbeResult]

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

_STABILISED = int(PlanStop.STABILISED)

RELIABILITY_DEFINITION = (
    "goal k of a plan made at step t is realised when a state visited at a step in "
    "(t, t + (k+1)*H] of the same episode is within the thresholds of its goal state; "
    "goals whose deadline is past the episode's end and not realised are censored"
)
STABILITY_DEFINITION = (
    "consecutive plans of an episode: goal j vs goal j while the same goal is in force, "
    "goal j+1 vs goal j across one goal change; distance = max over goal dims of "
    "|difference| / threshold; a state jump is a step moving more than 1 threshold in some dim"
)
SENSITIVITY_DEFINITION = (
    "hacaudit probe perturbs the goal dims of sampled logged states by Gaussian noise of std "
    "noise scale x threshold (other dims as logged) and re-queries the top policy; "
    "goal change = max over goal dims of |goal state change| / threshold; perturbation = the same "
    "for the state; per unit = goal change / perturbation (probes with perturbation 0 left out); "
    "plan change = max over the goals of both plans, up to the shorter length, and the goal dims; "
    "beyond the thresholds = a change >= 1"
)


class Sensitivity:
    """Running sensitivity figures, per noise scale, of ``ProbeResult`` messages or events.

    Memory: 24 bytes per probe (the per-unit, goal-change and plan-change values, for
    their medians) plus the set of probed sample indexes.
    """

    def __init__(self) -> None:
        self.scales: dict[float, list] = {}  # scale -> [per_unit, goal, plan, goal beyond, plan beyond]
        self.samples: set[int] = set()
        self.probes = 0

    def add(self, m: Any) -> None:
        """Fold one probe (a ``/probe`` protobuf message or a :class:`ProbeResult`)."""
        acc = self.scales.get(m.noise_scale)
        if acc is None:
            acc = self.scales[float(m.noise_scale)] = [array("d"), array("d"), array("d"), 0, 0]
        self.probes += 1
        self.samples.add(int(m.step))
        if m.perturbation > 0:
            acc[0].append(m.goal_change / m.perturbation)
        acc[1].append(m.goal_change)
        acc[2].append(m.plan_change)
        acc[3] += bool(m.beyond_threshold)
        acc[4] += bool(m.plan_change >= 1.0)

    def report(self, source: str, *, truncated: bool = False, where: str = "") -> SensitivityReport:
        """The figures, ``source`` being ``"log"`` or a probe log's path."""
        if not self.probes:
            return SensitivityReport(False, f"no probe data (no {PROBE_TOPIC} topic in {where or source})")

        def dist(a: array):
            return describe(np.frombuffer(a, dtype=np.float64) if a else np.zeros(0))

        per_scale = tuple(
            SensitivityAtScale(scale, len(acc[1]), dist(acc[0]), dist(acc[1]), dist(acc[2]),
                               Share.of(acc[3], len(acc[1])), Share.of(acc[4], len(acc[1])))
            for scale, acc in sorted(self.scales.items())
        )
        origin = f"the log's {PROBE_TOPIC} topic" if source == "log" else source
        note = (f"{self.probes:,} probes of {len(self.samples):,} logged states at "
                f"{len(per_scale)} noise scale(s), from {origin}")
        if truncated:
            note += " (the probe log is truncated: its complete chunks are used)"
        return SensitivityReport(True, note, source=source, samples=len(self.samples),
                                 probes=self.probes, per_scale=per_scale,
                                 definition=SENSITIVITY_DEFINITION)


def _proposer_name(v: int) -> str:
    try:
        return Actor(v).name.lower()
    except ValueError:
        return f"actor{v}"


class _Episode:
    """The events of one open episode."""

    __slots__ = ("first_state", "next_states", "plans", "proposals", "outcomes", "hindsight",
                 "penalties", "hindsight_goals")

    def __init__(self) -> None:
        self.first_state: list[float] | None = None
        self.next_states: list[list[float]] = []
        self.plans: list[tuple[int, list[float], int, int]] = []  # step, flat goals, n, stop
        self.proposals: list[tuple[int, int, int, bool]] = []  # goal index, step, proposer, test
        self.outcomes: list[tuple] = []
        self.hindsight: list[tuple[int, float]] = []  # goal index, distance
        self.penalties = 0
        self.hindsight_goals = 0


class _Stab:
    """Running sums for distances per goal position j."""

    def __init__(self) -> None:
        self.n = np.zeros(0, dtype=np.int64)
        self.sum = np.zeros(0)
        self.beyond = np.zeros(0, dtype=np.int64)
        self.max = np.zeros(0)

    def add(self, dist: np.ndarray) -> None:
        """``dist``: (pairs, J) distances, NaN where not compared."""
        if dist.size == 0:
            return
        J = dist.shape[1]
        if J > self.n.size:
            grow = J - self.n.size
            self.n = np.concatenate([self.n, np.zeros(grow, dtype=np.int64)])
            self.sum = np.concatenate([self.sum, np.zeros(grow)])
            self.beyond = np.concatenate([self.beyond, np.zeros(grow, dtype=np.int64)])
            self.max = np.concatenate([self.max, np.full(grow, -np.inf)])
        valid = ~np.isnan(dist)
        self.n[:J] += valid.sum(axis=0)
        self.sum[:J] += np.where(valid, dist, 0.0).sum(axis=0)
        self.beyond[:J] += (dist >= 1.0).sum(axis=0)
        self.max[:J] = np.maximum(self.max[:J], np.where(valid, dist, -np.inf).max(axis=0))

    def report(self) -> tuple[StabilityAtJ, ...]:
        out = []
        for j in range(self.n.size):
            n = int(self.n[j])
            if n == 0:
                continue
            out.append(StabilityAtJ(j + 1, n, float(self.sum[j] / n), float(self.beyond[j] / n),
                                    float(self.max[j])))
        return tuple(out)


class _Rev:
    def __init__(self) -> None:
        self.n = 0
        self.sum = 0.0
        self.beyond = 0

    def add(self, d: np.ndarray) -> None:
        d = d[~np.isnan(d)]
        self.n += int(d.size)
        self.sum += float(d.sum())
        self.beyond += int((d >= 1.0).sum())

    def report(self) -> Revisions:
        if self.n == 0:
            return Revisions(0, None, None)
        return Revisions(self.n, self.sum / self.n, self.beyond / self.n)


class Auditor:
    """Streaming aggregator: feed it a log's messages in file order, then :meth:`finish`.

    :param run: the log's ``RunStarted`` (goal dims, thresholds, config with H).
    :param H: steps per goal for plan reliability; default: ``hac.H`` of the run's
        config, else the largest ``GoalOutcome.steps_used`` seen so far.
    """

    def __init__(self, run: RunStarted, *, H: int | None = None, path: str = "",
                 schema_version: str = "", kind: str = "") -> None:
        self.run = run
        self.path = path
        self.schema_version = schema_version or run.schema_version
        self.kind = kind or run.kind
        self.dims = np.asarray(run.goal_dims, dtype=np.int64)
        self.thr = np.asarray(run.thresholds, dtype=np.float64)
        self.d = int(self.dims.size)
        self.H_source = "argument" if H is not None else "unknown"
        if H is None:
            H = _config_H(run.config_json)
            if H is not None:
                self.H_source = "config"
        self.H = H
        self._max_used = 0
        self.open: dict[int, _Episode] = {}
        # per-episode arrays
        self.rates = array("d")
        self.returns = array("d")
        self.lengths = array("d")
        self.end_steps = array("q")
        self.teacher_steps = array("q")
        self.no_goal_episodes = 0
        self.agent_steps = 0
        self.random_steps = 0
        self.terminated = 0
        self.truncated_eps = 0
        # goals
        self.goals = 0
        self.reached = 0
        self.by_proposer: dict[str, list[int]] = {}
        self.by_level: dict[int, list[int]] = {}
        self.dim_missed = np.zeros(self.d, dtype=np.int64)
        self.reward_met = 0
        self.reward_goals = 0  # goals with a reward condition (a NaN minimum has none)
        self.margins = array("d")
        # hindsight and subgoal tests
        self.replaced_by: dict[str, int] = {}
        self.hs_distances = array("d")
        self.hindsight_goals = 0
        self.tested = 0
        self.test_failures = 0
        # plans
        self.plans_seen = 0
        self.plans_analysed = 0
        self.plans_skipped = 0
        self.stops = Counter()
        self.plan_lengths = Counter()
        self.k_eval = np.zeros(0, dtype=np.int64)
        self.k_real = np.zeros(0, dtype=np.int64)
        self.k_cens = np.zeros(0, dtype=np.int64)
        self.breaks = Counter()
        self.stab_same = _Stab()
        self.stab_change = _Stab()
        self.rev_missed = _Rev()
        self.rev_reached = _Rev()
        self.rev_jump = _Rev()
        self.rev_steady = _Rev()
        # evals
        self.eval_count = 0
        self.last_eval: Any = None
        self.sensitivity = Sensitivity()

    # ------------------------------------------------------------------ streaming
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
                continue
            if topic == _SUMMARY:
                buf = open_eps.pop(m.episode, None)
                cur_id, cur = None, None
                self._finish_episode(buf or _Episode(), m)
                continue
            if topic == _PLAN:
                ep = m.episode
                buf = open_eps.get(ep)
                if buf is None:
                    buf = open_eps[ep] = _Episode()
                gd = m.goal_dims
                n = len(m.goal_rewards)
                buf.plans.append((m.step, m.goal_states[:] if gd == self.d else [], n, m.stop))
                continue
            if topic == _HS_GOAL:
                buf = open_eps.get(m.episode)
                if buf is None:
                    buf = open_eps[m.episode] = _Episode()
                buf.hindsight_goals += 1
                continue
            self._other(topic, m)

    def _other(self, topic: str, m: Any) -> None:
        if topic == _EVAL:
            self.eval_count += 1
            self.last_eval = m
            return
        if topic == PROBE_TOPIC:
            self.sensitivity.add(m)
            return
        buf = self.open.get(m.episode)
        if buf is None:
            buf = self.open[m.episode] = _Episode()
        if topic == _PROPOSED:
            buf.proposals.append((m.goal_index, m.step, m.proposer, m.subgoal_test))
        elif topic == _OUTCOME:
            buf.outcomes.append((m.goal_index, m.step, m.level, m.proposer, m.reached,
                                 m.reached_dims[:], m.reward_met,
                                 m.reward_collected - m.goal_reward, m.steps_used))
        elif topic == _HS_ACTION:
            buf.hindsight.append((m.goal_index, m.distance))
        elif topic == _PENALTY:
            buf.penalties += 1

    # ------------------------------------------------------------------ one episode
    def _finish_episode(self, buf: _Episode, s: Any) -> None:
        T = int(s.length)
        start = int(s.step) - T
        self.returns.append(s.episode_return)
        self.lengths.append(T)
        self.end_steps.append(s.step)
        self.teacher_steps.append(s.teacher_steps)
        self.agent_steps += s.agent_steps
        self.random_steps += s.random_steps
        self.terminated += bool(s.terminated)
        self.truncated_eps += bool(s.truncated)

        proposer_of = {gi: p for gi, _, p, _ in buf.proposals}
        self.tested += sum(1 for p in buf.proposals if p[3])
        self.test_failures += buf.penalties
        self.hindsight_goals += buf.hindsight_goals

        # goals
        reached_of: dict[int, bool] = {}
        n_reached = 0
        for gi, _step, level, proposer, reached, rdims, met, margin, used in buf.outcomes:
            name = _proposer_name(proposer)
            reached_of[gi] = bool(reached)
            n_reached += bool(reached)
            bp = self.by_proposer.setdefault(name, [0, 0])
            bp[0] += bool(reached)
            bp[1] += 1
            bl = self.by_level.setdefault(int(level), [0, 0])
            bl[0] += bool(reached)
            bl[1] += 1
            if len(rdims) == self.d:
                self.dim_missed += ~np.asarray(rdims, dtype=bool)
            if margin == margin:  # NaN: a state-only goal (the HAC baseline), no reward condition
                self.reward_goals += 1
                self.reward_met += bool(met)
                self.margins.append(margin)
            if used > self._max_used:
                self._max_used = int(used)
        n_goals = len(buf.outcomes)
        self.goals += n_goals
        self.reached += n_reached
        if n_goals:
            self.rates.append(n_reached / n_goals)
        else:
            self.no_goal_episodes += 1
        for gi, dist in buf.hindsight:
            name = _proposer_name(proposer_of.get(gi, Actor.AGENT))
            self.replaced_by[name] = self.replaced_by.get(name, 0) + 1
            self.hs_distances.append(dist)

        # plans
        if buf.plans:
            self._plans(buf, start, T, reached_of)

    def _plans(self, buf: _Episode, start: int, T: int, reached_of: dict[int, bool]) -> None:
        plans = buf.plans
        self.plans_seen += len(plans)
        for _step, _flat, n, stop in plans:
            self.plan_lengths[n] += 1
            self.stops[stop] += 1
        H = self.H if self.H is not None else (self._max_used or None)
        if self.H is None and H is not None:
            self.H_source = "inferred"
        d = self.d
        ok_states = buf.first_state is not None and len(buf.next_states) == T
        times = np.fromiter((p[0] for p in plans), dtype=np.int64, count=len(plans)) - start
        lengths = np.fromiter((p[2] for p in plans), dtype=np.int64, count=len(plans))
        good = (times >= 0) & (times <= T) & np.fromiter(
            (len(p[1]) == p[2] * d for p in plans), dtype=bool, count=len(plans))
        if not ok_states or H is None or d == 0:
            self.plans_skipped += len(plans)
            return
        self.plans_skipped += int((~good).sum())
        idx = np.flatnonzero(good)
        if idx.size == 0:
            return
        order = idx[np.argsort(times[idx], kind="stable")]
        times, lengths = times[order], lengths[order]
        n_max = int(lengths.max())
        G = np.full((order.size, n_max, d), np.nan)
        total = int(lengths.sum())
        if total:  # scatter every plan's flat goal list into its NaN-padded row at once
            flat = np.fromiter(chain.from_iterable(plans[p][1] for p in order), dtype=np.float64,
                               count=total * d)
            rows = np.repeat(np.arange(order.size), lengths)
            first = np.repeat(np.cumsum(lengths) - lengths, lengths)
            G[rows, np.arange(total) - first] = flat.reshape(total, d)
        states = np.asarray([buf.first_state] + buf.next_states, dtype=np.float64)[:, self.dims]
        self.plans_analysed += int(order.size)

        # reliability
        realised, evaluable = metrics.plan_goals_realised(states, times, G, lengths, H, self.thr)
        n = G.shape[1]
        if n > self.k_eval.size:
            grow = n - self.k_eval.size
            self.k_eval = np.concatenate([self.k_eval, np.zeros(grow, dtype=np.int64)])
            self.k_real = np.concatenate([self.k_real, np.zeros(grow, dtype=np.int64)])
            self.k_cens = np.concatenate([self.k_cens, np.zeros(grow, dtype=np.int64)])
        in_plan = np.arange(n)[None, :] < lengths[:, None]
        self.k_eval[:n] += evaluable.sum(axis=0)
        self.k_real[:n] += realised.sum(axis=0)
        self.k_cens[:n] += (in_plan & ~evaluable).sum(axis=0)
        self.breaks.update(metrics.first_break(realised, evaluable, lengths).tolist())

        # stability
        starts = np.fromiter((p[1] for p in buf.proposals), dtype=np.int64,
                             count=len(buf.proposals)) - start
        gidx = np.fromiter((p[0] for p in buf.proposals), dtype=np.int64, count=len(buf.proposals))
        force = metrics.goal_in_force(times, starts, gidx, T)
        same, same_rows, change, change_rows = metrics.consecutive_plan_distances(G, force, self.thr)
        self.stab_same.add(same)
        self.stab_change.add(change)
        jumps = metrics.state_jumps(states, self.thr)
        jc = np.concatenate([[0], np.cumsum(jumps)])

        def jumped(rows: np.ndarray) -> np.ndarray:
            return (jc[times[rows + 1]] - jc[times[rows]]) > 0

        if same.size:
            j = jumped(same_rows)
            self.rev_steady.add(same[~j, 0])
            self.rev_jump.add(same[j, 0])
        if change.size and change.shape[1]:
            j = jumped(change_rows)
            ended = force[change_rows]
            missed = np.array([reached_of.get(int(g)) is False for g in ended], dtype=bool)
            hit = np.array([reached_of.get(int(g)) is True for g in ended], dtype=bool)
            self.rev_missed.add(change[missed, 0])
            self.rev_reached.add(change[hit, 0])
            self.rev_jump.add(change[j, 0])

    # ------------------------------------------------------------------ the report
    def finish(self, *, truncated: bool = False, stop_reason: str | None = None) -> Report:
        """The report of every complete episode fed so far."""
        incomplete = sum(1 for b in self.open.values() if b.next_states or b.outcomes or b.plans)
        rates = np.frombuffer(self.rates, dtype=np.float64) if self.rates else np.zeros(0)
        returns = np.frombuffer(self.returns, dtype=np.float64) if self.returns else np.zeros(0)
        lengths = np.frombuffer(self.lengths, dtype=np.float64) if self.lengths else np.zeros(0)
        ends = np.frombuffer(self.end_steps, dtype=np.int64) if self.end_steps else np.zeros(0, np.int64)
        teach = (np.frombuffer(self.teacher_steps, dtype=np.int64) if self.teacher_steps
                 else np.zeros(0, np.int64))
        run = self.run
        meta = Meta(
            path=self.path, env_id=run.env_id, kind=self.kind, seed=int(run.seed),
            schema_version=self.schema_version, goal_dims=tuple(int(g) for g in run.goal_dims),
            thresholds=tuple(float(t) for t in self.thr),
            H=self.H if self.H is not None else (self._max_used or None),
            H_source=self.H_source if (self.H is not None or self._max_used) else "unknown",
            env_steps=int(lengths.sum()), episodes=int(returns.size),
            incomplete_episodes=incomplete, truncated=bool(truncated), stop_reason=stop_reason,
        )
        reach = ReachReport(
            per_episode=describe(rates),
            histogram=histogram(rates, 10, 0.0, 1.0),
            episodes_without_goals=self.no_goal_episodes,
            goals=Share.of(self.reached, self.goals),
            by_proposer={k: Share.of(*v) for k, v in sorted(self.by_proposer.items())},
            by_level={k: Share.of(*v) for k, v in sorted(self.by_level.items())},
            dims_missed=tuple(DimMiss(int(dim), Share.of(int(c), self.goals))
                              for dim, c in zip(self.dims, self.dim_missed)),
            trend=_trend(rates),
        )
        reward = RewardReport(met=Share.of(self.reward_met, self.reward_goals),
                              margin=describe(np.frombuffer(self.margins, dtype=np.float64)
                                              if self.margins else np.zeros(0)))
        per_k = tuple(
            ReliabilityAtK(k + 1, int(self.k_eval[k]), int(self.k_real[k]), int(self.k_cens[k]),
                           float(self.k_real[k] / self.k_eval[k]) if self.k_eval[k] else None)
            for k in range(self.k_eval.size)
        )
        reliability = ReliabilityReport(
            plans=self.plans_analysed, plans_skipped=self.plans_skipped, per_k=per_k,
            first_break={int(k): int(v) for k, v in sorted(self.breaks.items()) if k > 0},
            held=int(self.breaks.get(metrics.HELD, 0)),
            censored=int(self.breaks.get(metrics.CENSORED, 0)),
            definition=RELIABILITY_DEFINITION,
        )
        stability = StabilityReport(
            same_goal=self.stab_same.report(), goal_change=self.stab_change.report(),
            after_missed_goal=self.rev_missed.report(), after_reached_goal=self.rev_reached.report(),
            after_state_jump=self.rev_jump.report(), steady=self.rev_steady.report(),
            definition=STABILITY_DEFINITION,
        )
        n_plans = sum(self.plan_lengths.values())
        plan_length = PlanLengthReport(
            plans=n_plans,
            stabilised=int(self.stops.get(_STABILISED, 0)),
            max_goals=n_plans - int(self.stops.get(_STABILISED, 0)),
            lengths={int(k): int(v) for k, v in sorted(self.plan_lengths.items())},
            mean=(sum(k * v for k, v in self.plan_lengths.items()) / n_plans) if n_plans else None,
        )
        sensitivity = self.sensitivity.report("log", where="the log")
        hindsight = HindsightReport(
            replaced=Share.of(sum(self.replaced_by.values()), self.goals),
            replaced_by_proposer={k: Share.of(self.replaced_by.get(k, 0), v[1])
                                  for k, v in sorted(self.by_proposer.items())},
            distance=describe(np.frombuffer(self.hs_distances, dtype=np.float64)
                              if self.hs_distances else np.zeros(0)),
            hindsight_goals=self.hindsight_goals,
            subgoal_test_failures=Share.of(self.test_failures, self.tested),
        )
        teacher = TeacherReport(
            teacher=Share.of(int(teach.sum()), int(lengths.sum())),
            agent_steps=self.agent_steps, random_steps=self.random_steps,
            deciles=_deciles(ends, lengths.astype(np.int64), teach),
        )
        episodes = EpisodesReport(
            returns=describe(returns), return_trend=_trend(returns),
            lengths=describe(lengths), length_trend=_trend(lengths),
            terminated=self.terminated, truncated=self.truncated_eps,
        )
        le = self.last_eval
        evals = EvalSummary(
            results=self.eval_count,
            last_mean_return=float(le.mean_return) if le is not None else None,
            last_mean_reach_rate=float(le.mean_reach_rate) if le is not None else None,
            last_solved=bool(le.solved) if le is not None else None,
            last_train_steps=int(le.train_steps) if le is not None else None,
        )
        series = EpisodeSeries(rates.copy(), returns.copy(), lengths.copy(), ends.copy())
        return Report(meta, reach, reward, reliability, stability, plan_length, sensitivity,
                      hindsight, teacher, episodes, evals, series)


def _config_H(config_json: str) -> int | None:
    try:
        h = json.loads(config_json)["hac"]["H"]
    except (ValueError, KeyError, TypeError):
        return None
    return int(h) if isinstance(h, (int, float)) and h >= 1 else None


def _trend(values: np.ndarray) -> Trend:
    n = int(values.size)
    if n == 0:
        return Trend(0, None, None, None)
    tenth = max(1, math.ceil(n / 10))
    return Trend(tenth, float(values[:tenth].mean()), float(values[-tenth:].mean()), slope(values))


def _deciles(ends: np.ndarray, lengths: np.ndarray, teacher: np.ndarray) -> tuple[TeacherDecile, ...]:
    if ends.size == 0:
        return ()
    starts = ends - lengths
    lo, hi = int(starts.min()), int(ends.max())
    span = max(hi - lo, 1)
    mid = (starts + ends) / 2.0
    idx = np.clip(((mid - lo) / span * 10).astype(np.int64), 0, 9)
    steps = np.bincount(idx, weights=lengths, minlength=10)
    teach = np.bincount(idx, weights=teacher, minlength=10)
    edges = [lo + round(span * i / 10) for i in range(11)]
    return tuple(
        TeacherDecile(i, edges[i], edges[i + 1], Share.of(int(teach[i]), int(steps[i])))
        for i in range(10)
    )


def read_probe_log(path: str | os.PathLike[str], run: RunStarted | None = None) -> SensitivityReport:
    """The sensitivity figures of the ``/probe`` topic of the log at ``path``.

    With ``run`` (the audited log's ``RunStarted``), a probe log of another env, goal
    dims or thresholds is refused. Raises :class:`~hacaudit.errors.LogError`.
    """
    reader = LogReader(path)
    meta = reader.metadata
    if run is not None and (
        meta.env_id != run.env_id
        or tuple(meta.goal_dims) != tuple(run.goal_dims)
        or np.shape(meta.thresholds) != np.shape(run.thresholds)
        or not np.allclose(meta.thresholds, run.thresholds)
    ):
        raise LogError(
            f"{path} probes {meta.env_id} (goal dims {tuple(meta.goal_dims)}, thresholds "
            f"{tuple(float(t) for t in meta.thresholds)}), not the audited log's {run.env_id} "
            f"(goal dims {tuple(run.goal_dims)}, thresholds {tuple(float(t) for t in run.thresholds)})"
        )
    acc = Sensitivity()
    for _topic, m in reader.messages(PROBE_TOPIC):
        acc.add(m)
    return acc.report(str(path), truncated=reader.truncated)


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
    return dataclasses.replace(report, sensitivity=sens)


__all__ = [
    "PROBE_TOPIC",
    "READ_TOPICS",
    "SENSITIVITY_DEFINITION",
    "Auditor",
    "Sensitivity",
    "audit_log",
    "read_probe_log",
]
