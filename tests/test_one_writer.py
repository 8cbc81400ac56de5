"""One writer of the format: hacaudit's own evaluation and the public recorder, driven by the
same agent in the same env with the same seeds, write the same episode events, field for field
(both build them with hacaudit.episode_record.EpisodeRecord); hacaudit's trainers build theirs
with it too, and what they write is checked against an independent count from their env steps.
No other writer builds a per-episode event."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from event_samples import goal_space as sample_space

from hacaudit.agent.hierarchy import Goal
from hacaudit.algo.evaluate import episode_space, evaluate
from hacaudit.algo.registry import trainer_class, with_algorithm
from hacaudit.config import EvalConfig, PlanConfig, TrainConfig, config_for_env
from hacaudit.envs.goals import goal_reached
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.episode_record import EpisodeRecord
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    GoalOutcome,
    GoalProposed,
    ListSink,
    Mode,
    Plan,
)
from hacaudit.recording.api import Recorder
from hacaudit.runs.setup import build_agent, goal_space, make_env, prepare

COMPARED = (GoalProposed, EnvStep, GoalOutcome, EpisodeSummary)


def same(a, b) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64), equal_nan=True):
                return False
        elif x != y and not (x != x and y != y):  # NaN minimum rewards are equal
            return False
    return True


@pytest.mark.parametrize("algo, thresholds", [("hac-general", (0.05, 0.05)), ("hac", (0.3, 0.05))])
def test_the_evaluator_and_the_public_recorder_write_the_same_events(algo, thresholds):
    """Untrained weights, H = 8: HAC-General's goals (with a minimum reward) all missed; the HAC
    baseline's (state-only) at wide thresholds mostly reached. Both paths of an outcome are met."""
    episodes = 3
    cfg = with_algorithm(config_for_env(MOUNTAIN_CAR), algo)
    cfg = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, H=8),
                              env=dataclasses.replace(cfg.env, thresholds=thresholds))
    env = make_env(cfg)
    agent = build_agent(cfg, env)
    ours = ListSink()
    evaluate(agent, env, cfg, episodes, sink=ours)
    theirs = ListSink()
    rec = Recorder(None, goal_space(cfg, env), sink=theirs)
    for ep in range(episodes):
        obs, _ = env.reset(seed=cfg.eval.seed_offset + ep)
        state = np.asarray(obs, dtype=np.float64)
        rec.start_episode(state)
        done = False
        while not done:
            goal = agent.propose(state)
            rec.propose(goal.state, goal.reward)
            over = False
            while not (over or done):
                left = goal.reward - rec.current.collected
                action = agent.env_action(agent.act(state, Goal(goal.state, goal.reward), left))
                obs, r, terminated, truncated, _ = env.step(action.astype(np.float32))
                state = np.asarray(obs, dtype=np.float64)
                over = rec.step(action, float(r), state, terminated, truncated)
                done = bool(terminated or truncated)
        rec.end_episode()
    rec.close()
    a = [e for e in ours.events if isinstance(e, COMPARED)]
    b = [e for e in theirs.events if isinstance(e, COMPARED)]
    assert len(a) == len(b) and len(a) > 100
    bad = [(i, type(x).__name__) for i, (x, y) in enumerate(zip(a, b)) if type(x) is not type(y) or not same(x, y)]
    assert not bad, bad[:5]
    outcomes = [e for e in a if isinstance(e, GoalOutcome)]
    reached = sum(o.reached for o in outcomes)
    assert (reached == 0) if algo == "hac-general" else (0 < reached < len(outcomes))


EPISODE_EVENTS = ("GoalProposed", "Plan", "EnvStep", "GoalOutcome", "EpisodeSummary")
HACAUDIT = Path(__file__).resolve().parents[1] / "hacaudit"


def test_only_the_record_builds_per_episode_events():
    """The trainers, the evaluator, the runs and the public recorder build no per-episode event
    themselves (the audit's checked copies and the decoder aside): episode_record.py does."""
    writers = [*sorted((HACAUDIT / "algo").glob("*.py")), *sorted((HACAUDIT / "runs").glob("*.py")),
               HACAUDIT / "recording" / "api.py", HACAUDIT / "episode_record.py"]
    built: dict[str, list[str]] = {}
    for path in writers:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                if name in EPISODE_EVENTS:
                    built.setdefault(path.name, []).append(name)
    assert set(built) == {"episode_record.py"}, built
    assert set(built["episode_record.py"]) == set(EPISODE_EVENTS)


def test_only_the_record_builds_run_started():
    """No module of hacaudit builds a log's first event itself (the probe did once): every log
    starts with episode_record.run_started's, so each carries its goal space the same way."""
    built = []
    for path in sorted(HACAUDIT.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                f = node.func
                if (f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else "") == "RunStarted":
                    built.append(str(path.relative_to(HACAUDIT)))
    assert built == ["episode_record.py"], built


def _train(algo: str, steps: int, stop_at_propose: int | None = None):
    cfg = with_algorithm(TrainConfig(seed=3, max_env_steps=steps, eval=EvalConfig(every_episodes=1000),
                                     plan=PlanConfig(every_train_steps=25)), algo)
    cfg = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, H=12, warmup_steps=10**9))  # no updates
    cfg, env, eval_env, teacher = prepare(cfg)
    sink = ListSink()
    trainer = trainer_class(cfg)(cfg, build_agent(cfg, env), env, eval_env, teacher, sink)
    if stop_at_propose is not None:  # a stop asked for between a goal and its window's first step
        propose, calls = trainer.agent.propose, []

        def stopping(*args, **kwargs):
            calls.append(1)
            if len(calls) == stop_at_propose:
                trainer.stop_requested = True
            return propose(*args, **kwargs)

        trainer.agent.propose = stopping
    trainer.train()
    return cfg, sink.events


@pytest.mark.parametrize("algo", ["hac-general-teacher", "hac"])
def test_the_trainers_log_equals_a_count_from_its_env_steps(algo):
    """Every goal, outcome, plan and summary of a training log against its env steps: stamps,
    windows, reach (hacaudit.envs.goals), window sums (numpy's, what the top level is credited
    with), returns (in step order), actor counts; a teacher's goal before its window's steps."""
    cfg, events = _train(algo, 2100)
    dims, thr, H = np.asarray(cfg.env.goal_dims), np.asarray(cfg.env.thresholds), cfg.hac.H
    steps = [e for e in events if isinstance(e, EnvStep)]
    assert [e.step for e in steps] == list(range(2100))
    position = {id(e): i for i, e in enumerate(events)}
    summaries = [e for e in events if isinstance(e, EpisodeSummary)]
    assert [s.episode for s in summaries] == list(range(len(summaries))) and sum(s.length for s in summaries) == 2100
    assert len(summaries) >= 3 and summaries[-1].truncated  # the last one cut by the budget
    pairwise_differs = 0
    for s in summaries:
        mine = [e for e in steps if e.episode == s.episode]
        assert s.step == mine[-1].step + 1 == mine[0].step + s.length and s.mode == Mode.TRAIN
        ret = 0.0
        for e in mine:
            ret += e.reward
        assert s.episode_return == ret  # in step order, bit for bit
        counts = [sum(e.actor == a for e in mine) for a in (Actor.AGENT, Actor.TEACHER, Actor.RANDOM)]
        assert (s.agent_steps, s.teacher_steps, s.random_steps) == tuple(counts)
        assert s.terminated == mine[-1].terminated and s.truncated == (not mine[-1].terminated)
        proposed = [e for e in events if isinstance(e, GoalProposed) and e.episode == s.episode]
        outcomes = [e for e in events if isinstance(e, GoalOutcome) and e.episode == s.episode]
        assert [p.goal_index for p in proposed] == [o.goal_index for o in outcomes] == list(range(len(proposed)))
        assert (s.goals, s.goals_reached) == (len(outcomes), sum(o.reached for o in outcomes))
        for p, o in zip(proposed, outcomes):
            w = [e for e in mine if e.goal_index == p.goal_index]
            assert 1 <= len(w) <= H and [e.step for e in w] == list(range(p.step, p.step + len(w)))
            assert np.array_equal(p.state, w[0].state) and position[id(p)] < position[id(w[0])]
            assert all(np.array_equal(e.goal_state, p.goal_state) for e in w)
            assert all((e.actor == Actor.TEACHER) == (p.proposer == Actor.TEACHER) for e in w)
            rewards = [e.reward for e in w]
            running = 0.0
            for r in rewards:
                running += r
            assert o.step == w[-1].step + 1 and o.steps_used == len(w) and o.proposer == p.proposer
            assert o.reward_collected == float(np.sum(np.array(rewards)))
            pairwise_differs += o.reward_collected != running
            end = w[-1].next_state[dims]
            assert np.array_equal(o.state_reached, end)
            assert o.reached == goal_reached(end, p.goal_state, thr, running, p.goal_reward)
            assert np.array_equal(o.reached_dims, np.abs(end - p.goal_state) < thr)
    plans = [e for e in events if isinstance(e, Plan)]
    after = {e.step + 1: e.next_state for e in steps}
    assert plans and all(p.step % 25 == 0 and np.array_equal(p.state, after[p.step]) for p in plans)
    proposed = [e for e in events if isinstance(e, GoalProposed)]
    assert any(p.subgoal_test for p in proposed) and not all(p.subgoal_test for p in proposed)
    assert pairwise_differs  # the two summation orders met: the check above tells them apart
    if algo == "hac":
        assert any(e.actor == Actor.RANDOM for e in steps) and all(math.isnan(p.goal_reward) for p in proposed)
    else:
        assert any(p.proposer == Actor.TEACHER for p in proposed) and any(p.proposer == Actor.AGENT for p in proposed)


def test_a_goal_stopped_before_its_first_step_has_no_outcome():
    """A stop asked for between a goal and its window's first step (Ctrl-C): the goal is
    written, no outcome, and the summary counts only the goals that had a window."""
    _, events = _train("hac", 2100, stop_at_propose=5)
    proposed, outcomes = [e for e in events if isinstance(e, GoalProposed)], [e for e in events if isinstance(e, GoalOutcome)]
    (summary,) = [e for e in events if isinstance(e, EpisodeSummary)]
    assert len(proposed) == 5 and len(outcomes) == 4 and summary.goals == 4
    assert summary.truncated and summary.step == proposed[-1].step


def test_a_teachers_window_is_named_at_its_end():
    """open_window holds the steps; name_goal gives the GoalProposed stamped at the window's first
    step, from its first state, then the held steps under the goal; the outcome follows."""
    space = sample_space()
    s0, s1, s2 = np.array([-0.5, 0.0]), np.array([-0.45, 0.01]), np.array([-0.4, 0.02])
    rec = EpisodeRecord(space, 4, 100, s0, Mode.TRAIN)
    assert rec.open_window(Actor.TEACHER) is None
    assert rec.env_step(np.array([1.0]), -0.1, s1, False, False, Actor.TEACHER) is None
    assert rec.env_step(np.array([1.0]), -0.2, s2, False, False, Actor.TEACHER) is None
    first, *held = rec.name_goal(s2.copy(), -0.45)  # the reward collected, reduced
    assert isinstance(first, GoalProposed) and (first.step, first.episode, first.goal_index) == (100, 4, 0)
    assert np.array_equal(first.state, s0) and first.proposer == Actor.TEACHER and not first.subgoal_test
    assert [(e.step, e.t, e.reward) for e in held] == [(100, 0, -0.1), (101, 1, -0.2)]
    assert all(np.array_equal(e.goal_state, s2) and e.goal_reward == -0.45 for e in held)
    assert np.array_equal(held[1].state, s1) and np.array_equal(held[1].next_state, s2)
    out = rec.close_goal()
    assert (out.step, out.steps_used, out.reached) == (102, 2, True) and rec.nontrivial == 1  # lead 2 from s0
    assert rec.open_goal(s2.copy(), 0.0, Actor.AGENT, subgoal_test=True).subgoal_test
    rec.drop_goal()
    summary = rec.summary()
    assert (summary.goals, summary.teacher_steps, summary.length, summary.step) == (1, 2, 2, 102)


@pytest.mark.parametrize("numpy_sums", [False, True])
def test_a_windows_reward_is_summed_in_the_order_asked_for(numpy_sums):
    """Ten rewards of 0.1: in step order 0.9999999999999999, as numpy sums them 1.0; the reach
    test always uses the running sum (here just short of a minimum of 1.0)."""
    rewards = [0.1] * 10
    running = 0.0
    for r in rewards:
        running += r
    pairwise = float(np.sum(np.array(rewards)))
    assert running != pairwise  # the input tells the two apart
    space = sample_space(thresholds=np.array([10.0, 10.0]))
    rec = EpisodeRecord(space, 0, 0, np.zeros(2), Mode.TRAIN, numpy_window_sums=numpy_sums)
    rec.open_goal(np.zeros(2), 1.0, Actor.AGENT)
    for _ in rewards:
        rec.env_step(np.zeros(1), 0.1, np.zeros(2), False, False, Actor.AGENT)
    out = rec.close_goal()
    assert out.reward_collected == (pairwise if numpy_sums else running)
    assert out.reward_met is bool(running >= 1.0) and rec.ret == running == rec.summary().episode_return


def test_the_trainer_and_the_evaluator_decide_in_one_goal_space():
    cfg = with_algorithm(config_for_env(MOUNTAIN_CAR), "hac")
    env = make_env(cfg)
    agent = build_agent(cfg, env)
    space = episode_space(agent, cfg)
    assert space.goal_dims == tuple(cfg.env.goal_dims) and space.thresholds.tolist() == list(cfg.env.thresholds)
    assert space.H == cfg.hac.H and space.reward_goals is False
