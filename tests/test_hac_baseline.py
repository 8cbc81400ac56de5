"""The original HAC baseline: state-only goals (reward NaN), an end goal, top-level HER."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from event_samples import window_outcome

from hacaudit import runs
from hacaudit.agent.end_goal import EndGoalAgent
from hacaudit.algo.hac import HAC, hindsight_indices, top_reward
from hacaudit.algo.hac_general import HACGeneral
from hacaudit.algo.registry import algorithm_name, trainer_class, with_algorithm
from hacaudit.algo.transitions import Window, bottom_transitions
from hacaudit.config import EvalConfig, PlanConfig, TrainConfig
from hacaudit.envs.goals import goal_reached, reward_met
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.envs.pendulum import PENDULUM
from hacaudit.errors import ConfigError
from hacaudit.events import (
    EvalResult,
    GoalOutcome,
    GoalProposed,
    HindsightGoal,
    ListSink,
    Plan,
    RunEnded,
)
from hacaudit.recording import LogReader

NAN = math.nan


def test_a_nan_goal_reward_is_no_reward_condition():
    assert reward_met(-5.0, NAN) and not reward_met(-5.0, -4.0)
    assert reward_met(np.array([-1.0, 3.0]), NAN).tolist() == [True, True]
    assert reward_met(np.array([-1.0, 3.0]), 0.0).tolist() == [False, True]
    g, thr = np.array([0.0, 0.0]), np.array([0.1, 0.1])
    assert goal_reached(np.array([0.05, 0.0]), g, thr, -100.0, NAN)
    assert not goal_reached(np.array([0.15, 0.0]), g, thr, 100.0, NAN)
    assert not goal_reached(np.array([0.05, 0.0]), g, thr, -100.0, 0.0)


def test_bottom_transitions_of_a_state_only_goal_ignore_the_reward():
    # states 0 -> 1 -> 2 -> 3 on one dim, negative rewards; the goal (2,) is reached after action 1
    w = Window(np.array([[0.0], [1.0], [2.0], [3.0]]), np.zeros((3, 1)), np.array([-5.0, -5.0, -5.0]), False)
    dims, thr = np.array([0]), np.array([0.5])
    t = bottom_transitions(w, dims, thr, np.array([2.0]), NAN, 0.9)
    assert t.rewards.tolist() == [-1.0, 0.0, -1.0]
    assert t.discounts.tolist() == [0.9, 0.0, 0.9]
    with_min = bottom_transitions(w, dims, thr, np.array([2.0]), 0.0, 0.9)
    assert with_min.rewards.tolist() == [-1.0, -1.0, -1.0]  # the reward condition fails
    out = window_outcome(w, dims, thr, np.array([3.0]), NAN)  # the outcome: no reward condition
    assert out.reached and out.reached_dims.tolist() == [True] and out.reward_met


def test_top_reward_and_hindsight_indices():
    thr = np.array([0.05, 0.05])
    assert top_reward(np.array([0.47, 0.02]), np.array([0.48, 0.04]), thr, 0.98) == (0.0, 0.0)
    assert top_reward(np.array([0.40, 0.02]), np.array([0.48, 0.04]), thr, 0.98) == (-1.0, 0.98)
    rng = np.random.default_rng(0)
    for i in range(5):
        js = hindsight_indices(5, i, 3, True, rng)
        assert len(js) == 4 and js[-1] == 4 and all(i <= j < 5 for j in js)
    assert hindsight_indices(5, 2, 0, False, rng) == []


def _agent(spec=MOUNTAIN_CAR):
    cfg = TrainConfig(env=spec, algo="hac", teacher="none")
    env = runs.make_env(cfg)
    return runs.build_agent(cfg, env), cfg


def test_the_end_goal_agent_sees_the_end_goal_and_makes_state_only_goals():
    agent, cfg = _agent()
    assert isinstance(agent, EndGoalAgent)
    assert (agent.top_in, agent.top_out, agent.bottom_in) == (4, 2, 4)
    s = np.array([-0.5, 0.01])
    x = agent.top_input(s)
    assert np.allclose(x[2:], (np.array([0.48, 0.04]) - s) / agent.goal_half)
    other = agent.top_input(s, np.array([-1.0, 0.0]))
    assert np.allclose(other[:2], x[:2]) and not np.allclose(other[2:], x[2:])
    g = agent.propose(s)
    assert math.isnan(g.reward) and g.state.shape == (2,)
    assert np.all(g.state >= agent.goal.low) and np.all(g.state <= agent.goal.high)
    # the bottom input does not depend on the reward still to collect
    assert np.array_equal(agent.bottom_input(s, g.state, 5.0), agent.bottom_input(s, g.state, -5.0))


def test_batched_plans_match_one_state_at_a_time():
    agent, _ = _agent()
    states = np.array([[-0.5, 0.0], [-1.0, 0.05], [0.3, -0.02]])
    batch = agent.plan_batch(states, 6, stop_when_stable=True)
    for s, plan in zip(states, batch):
        # the same loop by hand: query, assume the goal reached, query again
        cur, goals = s.copy(), []
        for _ in range(6):
            g = agent.propose(cur).state
            goals.append(g)
            if np.max(np.abs(g - cur) / agent.goal.thresholds) < 1.0:
                break
            cur = g.copy()
        assert np.allclose(plan.goal_states, np.array(goals))
        assert np.all(np.isnan(plan.goal_rewards))


def test_config_refuses_a_teacher_or_a_missing_end_goal():
    with pytest.raises(ConfigError, match="without a teacher"):
        TrainConfig(algo="hac", teacher="heuristic")
    with pytest.raises(ConfigError, match="end goal"):
        TrainConfig(env=PENDULUM, algo="hac", teacher="none")
    with pytest.raises(ConfigError, match="end_goal has 1 values"):
        TrainConfig(env=dataclasses.replace(MOUNTAIN_CAR, end_goal=(0.4,)), algo="hac", teacher="none")
    with pytest.raises(ConfigError, match="algo must be one of"):
        TrainConfig(algo="sac")
    assert TrainConfig.from_json(TrainConfig(algo="hac", teacher="none").to_json()).algo == "hac"


def test_algorithm_names():
    base = TrainConfig()
    assert algorithm_name(base) == "hac-general-teacher"
    assert algorithm_name(with_algorithm(base, "hac-general")) == "hac-general"
    hac = with_algorithm(base, "hac")
    assert (hac.algo, hac.teacher, algorithm_name(hac)) == ("hac", "none", "hac")
    assert algorithm_name(with_algorithm(hac, "hac-general-teacher")) == "hac-general-teacher"
    with pytest.raises(ConfigError, match="unknown algorithm"):
        with_algorithm(base, "ppo")
    assert trainer_class(hac) is HAC and trainer_class(base) is HACGeneral


@pytest.fixture(scope="module")
def hac_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("hac")
    cfg = with_algorithm(TrainConfig(seed=1, max_env_steps=2500, eval=EvalConfig(episodes=2, every_episodes=1),
                                     plan=PlanConfig(every_train_steps=100)), "hac")
    cfg = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, warmup_steps=500))
    outcome = runs.train(cfg, out, overwrite=True, warn=None)
    return outcome, out


@pytest.mark.slow
def test_hac_trains_and_logs_to_the_same_topics(hac_run):
    outcome, out = hac_run
    assert outcome.progress.env_steps == 2500
    events = list(LogReader(out / "train.mcap").events())
    assert json.loads(events[0].config_json)["algo"] == "hac"
    proposed = [e for e in events if isinstance(e, GoalProposed)]
    outcomes = [e for e in events if isinstance(e, GoalOutcome)]
    assert proposed and len(proposed) == len(outcomes)
    assert all(math.isnan(e.goal_reward) for e in proposed + outcomes)
    assert all(e.reward_met for e in outcomes)  # no reward condition: always met
    assert all(math.isnan(e.goal_reward) for e in events if isinstance(e, HindsightGoal))
    assert any(isinstance(e, Plan) for e in events) and any(isinstance(e, EvalResult) for e in events)
    assert isinstance(events[-1], RunEnded)
    # the evaluation return is the env's: MountainCar's returns are not -1 per step
    ev = [e for e in LogReader(out / "eval.mcap").events() if isinstance(e, EvalResult)][0]
    assert ev.episodes == 2 and ev.mean_return > -1000


def test_hac_buffers_hold_top_level_hindsight_goals(tmp_path):
    cfg = with_algorithm(TrainConfig(seed=0, max_env_steps=999, eval=EvalConfig(every_episodes=1000)), "hac")
    env = runs.make_env(cfg)
    agent = runs.build_agent(cfg, env)
    sink = ListSink()
    trainer = HAC(cfg, agent, env, runs.make_env(cfg), None, sink)
    trainer._episode()
    goals = len(sink.of(GoalOutcome))
    per_goal = 1 + cfg.hac.hindsight_goals + int(cfg.hac.final_hindsight_goal)
    tests_missed = len([e for e in sink.events if type(e).__name__ == "SubgoalPenalty"])
    assert len(agent.top.buffer) == goals * per_goal + tests_missed
    rewards = agent.top.buffer.reward[: len(agent.top.buffer)]
    assert set(np.unique(rewards)) <= {0.0, -1.0, -float(cfg.hac.H)}
    assert (rewards == 0.0).sum() >= goals  # the final-state relabelling of the last window at least


def test_report_and_explain_treat_state_only_goals(hac_run):
    from hacaudit_cli.main import app
    from typer.testing import CliRunner

    _, out = hac_run
    r = CliRunner().invoke(app, ["report", str(out / "eval.mcap"), "--format", "json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert doc["reward"]["met"]["total"] == 0 and doc["reach"]["goals"]["total"] > 0
    r = CliRunner().invoke(app, ["explain", str(out / "checkpoint.pt"), "--state", "-0.5,0", "--json"])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert plan["goals"] and all(g["min_reward"] is None for g in plan["goals"])


def test_train_refuses_an_unknown_algorithm_in_one_line(tmp_path):
    from hacaudit_cli.main import app
    from typer.testing import CliRunner

    r = CliRunner().invoke(app, ["train", "--algo", "ppo", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert r.output.strip().count("\n") == 0 and "unknown algorithm 'ppo'" in r.output
    r = CliRunner().invoke(app, ["train", "--algo", "hac", "--env", "Pendulum-v1", "--out", str(tmp_path / "y")])
    assert r.exit_code == 2 and "end goal" in r.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_the_user_can_give_the_end_goal():
    from hacaudit.config import with_settings

    cfg = with_settings(with_algorithm(TrainConfig(), "hac"), ["env.end_goal=[0.3, 0.0]"])
    agent = runs.build_agent(cfg, runs.make_env(cfg))
    assert agent.end_goal.tolist() == [0.3, 0.0]
    s = np.array([-0.5, 0.0])
    assert np.allclose(agent.top_input(s)[2:], (np.array([0.3, 0.0]) - s) / agent.goal_half)
