"""Synthetic hacaudit logs from hand-made episodes, for the audit tests.

``golden_episodes()`` are three small episodes whose every audit figure is worked
out by hand in tests/test_audit_report.py. ``write_log`` writes episodes with the
project's McapRecorder, in the order evaluation writes them (``order="eval"``) or
with teacher windows announced after their steps, as training does (``"train"``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Mode,
    Plan,
    PlanEnd,
    PlanStop,
    RunStarted,
    SubgoalPenalty,
)
from hacaudit.recording import McapRecorder

# Goal dims are state dims 0 and 2; dim 1 is noise the audit must ignore.
GOAL_DIMS = (0, 2)
THRESHOLDS = (1.0, 1.0)
H = 2


@dataclass
class G:
    """One goal window: steps [t0, t1) of the episode."""

    t0: int
    t1: int
    goal: tuple[float, float]
    desired: float
    collected: float
    reached_dims: tuple[bool, bool]
    proposer: Actor = Actor.AGENT
    test: bool = False
    hindsight: float | None = None  # HindsightAction.distance, for a missed goal

    @property
    def reached(self) -> bool:
        return all(self.reached_dims) and self.collected >= self.desired


@dataclass
class Ep:
    states: list[tuple[float, float]]  # s_0 .. s_T, goal dims
    rewards: list[float]  # per step
    goals: list[G]
    plans: list[tuple] = field(default_factory=list)  # (t, goal states, stop[, rewards[, end]])
    terminated: bool = False


def _full(s: tuple[float, float], t: int) -> np.ndarray:
    return np.array([s[0], 100.0 + 7.0 * t, s[1]])  # dim 1 jumps every step, ignored


def golden_episodes() -> list[Ep]:
    ep0 = Ep(
        states=[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0), (6, 3), (7, 3), (8, 3)],
        rewards=[-0.25, -0.25, -0.5, -0.5, -0.5, -0.5, -0.5, -0.5],
        goals=[
            G(0, 2, (2, 0), -1.0, -0.5, (True, True)),
            G(2, 4, (4, 2), 0.0, -1.0, (True, False), test=True, hindsight=2.0),
            G(4, 6, (6, 0), -2.0, -1.0, (True, False), hindsight=3.0),
            G(6, 8, (8.5, 3), -1.0, -1.0, (True, True), proposer=Actor.TEACHER),
        ],
        plans=[
            (0, [(2, 0), (4, 0), (6, 3)], PlanStop.MAX_GOALS),
            (1, [(2, 0), (4, 0), (20, 20)], PlanStop.MAX_GOALS),
            (2, [(3, 0), (9, 9)], PlanStop.STABILISED),
            (3, [(3, 2), (5, 0)], PlanStop.STABILISED),
            (4, [(5, 0), (7, 3)], PlanStop.STABILISED),
            (6, [(7, 3)], PlanStop.STABILISED),
            (8, [(8, 3)], PlanStop.STABILISED),
        ],
    )
    ep1 = Ep(
        states=[(0, 0), (0.5, 0.5), (1, 1), (1.5, 1), (2, 1)],
        rewards=[-0.1, -0.1, -0.1, -0.1],
        goals=[
            G(0, 2, (1, 1), -1.0, -0.2, (True, True)),
            G(2, 4, (2, 1), -1.0, -0.2, (True, True), test=True),
        ],
        plans=[(0, [(1, 1), (2, 1)], PlanStop.STABILISED)],
    )
    ep2 = Ep(
        states=[(0, 0), (1, 0), (2, 0)],
        rewards=[-1.0, -1.0],
        goals=[G(0, 2, (10, 10), 1.0, -2.0, (False, False), hindsight=8.0)],
        terminated=True,
    )
    return [ep0, ep1, ep2]


def simple_episodes(rates: list[list[bool]], returns: list[float] | None = None) -> list[Ep]:
    """Episodes of one-step goals with the given reached / missed pattern (no plans)."""
    eps = []
    for i, pattern in enumerate(rates):
        T = len(pattern)
        per_step = (returns[i] / T) if returns else -1.0
        states = [(float(t), 0.0) for t in range(T + 1)]
        goals = [
            G(t, t + 1, (float(t + 1), 0.0 if ok else 5.0), -10.0, per_step, (True, ok),
              hindsight=None if ok else 5.0)
            for t, ok in enumerate(pattern)
        ]
        eps.append(Ep(states, [per_step] * T, goals))
    return eps


def settled(ep: Ep) -> Ep:
    """``ep`` with each goal's end state moved to agree with its claimed reached dims (on the
    goal where reached, three thresholds off where missed) and each window's rewards summing
    to its claimed reward: an episode whose claims the audit's recomputation confirms."""
    states = [tuple(s) for s in ep.states]
    rewards = list(ep.rewards)
    for g in ep.goals:
        states[g.t1] = tuple(float(g.goal[d]) if ok else float(g.goal[d]) + 3.0 * THRESHOLDS[d]
                             for d, ok in enumerate(g.reached_dims))
        n = g.t1 - g.t0
        rewards[g.t0:g.t1] = [g.collected / n] * n
    return Ep(states, rewards, ep.goals, ep.plans, ep.terminated)


def run_started(kind: str = "eval", H_steps: int | None = H) -> RunStarted:
    config = {"hac": {"H": H_steps}} if H_steps is not None else {}
    return RunStarted(step=0, kind=kind, config_json=json.dumps(config), seed=7, versions={},
                      wall_time_unix=0.0, env_id="Synthetic-v0", goal_dims=GOAL_DIMS,
                      thresholds=np.array(THRESHOLDS))


def emit_episode(rec, ep: Ep, index: int, start: int, order: str = "eval", summary: bool = True,
                 mode: Mode = Mode.EVAL) -> int:
    """Write one episode starting at log step ``start``; returns the step after it."""
    T = len(ep.rewards)
    assert len(ep.states) == T + 1
    # a plan is (t, goal states, stop[, goal rewards[, end]]); rewards -1 and end unknown by default
    plans = {p[0]: (p[1], p[2], p[3] if len(p) > 3 else [-1.0] * len(p[1]),
                    p[4] if len(p) > 4 else PlanEnd.UNKNOWN) for p in ep.plans}

    def plan_at(t: int) -> None:
        if t in plans:
            gs, stop, rewards, end = plans[t]
            rec.emit(Plan(step=start + t, episode=index, mode=mode, state=_full(ep.states[t], t),
                          goal_states=np.array(gs, dtype=float).reshape(len(gs), 2),
                          goal_rewards=np.asarray(rewards, dtype=float), stop=stop, end=end))

    for gi, g in enumerate(ep.goals):
        proposed = GoalProposed(step=start + g.t0, episode=index, goal_index=gi, level=1,
                                state=_full(ep.states[g.t0], g.t0), goal_state=np.array(g.goal),
                                goal_reward=g.desired, proposer=g.proposer, subgoal_test=g.test)
        late = order == "train" and g.proposer == Actor.TEACHER
        if not late:
            rec.emit(proposed)
        steps = []
        for t in range(g.t0, g.t1):
            plan_at(t)
            steps.append(EnvStep(step=start + t, episode=index, t=t, state=_full(ep.states[t], t),
                                 action=np.zeros(1), reward=ep.rewards[t],
                                 next_state=_full(ep.states[t + 1], t + 1),
                                 terminated=ep.terminated and t == T - 1, truncated=False,
                                 actor=g.proposer, goal_index=gi, goal_state=np.array(g.goal),
                                 goal_reward=g.desired))
            if not late:
                rec.emit(steps[-1])
        if late:  # training announces a teacher window after the teacher acted
            rec.emit(proposed)
            for s in steps:
                rec.emit(s)
        rec.emit(GoalOutcome(step=start + g.t1, episode=index, goal_index=gi, level=1,
                             proposer=g.proposer, goal_state=np.array(g.goal), goal_reward=g.desired,
                             reached=g.reached, reached_dims=np.array(g.reached_dims),
                             reward_met=g.collected >= g.desired,
                             state_reached=np.array(ep.states[g.t1], dtype=float),
                             reward_collected=g.collected, steps_used=g.t1 - g.t0))
        if order == "train":
            rec.emit(HindsightGoal(step=start + g.t1, episode=index, goal_index=gi, k=0,
                                   goal_state=np.array(ep.states[g.t0 + 1], dtype=float),
                                   goal_reward=-1.0, transitions=1))
        if g.test and not g.reached:
            rec.emit(SubgoalPenalty(step=start + g.t1, episode=index, goal_index=gi,
                                    goal_state=np.array(g.goal), goal_reward=g.desired, penalty=-20.0))
        if g.hindsight is not None:
            rec.emit(HindsightAction(step=start + g.t1, episode=index, goal_index=gi,
                                     original_state=np.array(g.goal), original_reward=g.desired,
                                     hindsight_state=np.array(ep.states[g.t1], dtype=float),
                                     hindsight_reward=g.collected, distance=g.hindsight))
    plan_at(T)
    if summary:
        teacher = sum(g.t1 - g.t0 for g in ep.goals if g.proposer == Actor.TEACHER)
        rec.emit(EpisodeSummary(step=start + T, episode=index, mode=mode,
                                episode_return=float(sum(ep.rewards)), length=T,
                                goals=len(ep.goals), goals_reached=sum(g.reached for g in ep.goals),
                                agent_steps=T - teacher, teacher_steps=teacher, random_steps=0,
                                terminated=ep.terminated, truncated=not ep.terminated))
    return start + T


def write_log(path: Path, episodes: list[Ep], order: str = "eval", H_steps: int | None = H) -> Path:
    with McapRecorder(path, overwrite=True) as rec:
        rec.emit(run_started("train" if order == "train" else "eval", H_steps))
        step = 0
        for i, ep in enumerate(episodes):
            step = emit_episode(rec, ep, i, step, order)
    return path


def write_truncated_log(path: Path, episodes: list[Ep], partial: Ep) -> Path:
    """``episodes``, then ``partial`` without its summary, then a cut record: a killed writer."""
    rec = McapRecorder(path.with_suffix(".full"), overwrite=True)
    rec.emit(run_started())
    step = 0
    for i, ep in enumerate(episodes):
        step = emit_episode(rec, ep, i, step)
    emit_episode(rec, partial, len(episodes), step, summary=False)
    rec.flush()  # the partial episode's events reach the file, as a chunk
    data = path.with_suffix(".full").read_bytes()
    rec.close()
    path.write_bytes(data + b"\x06\x40\x00\x00\x00\x00\x00\x00\x00partial")  # a cut chunk record
    return path

