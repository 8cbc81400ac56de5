"""One writer of the format: hacaudit's own evaluation and the public recorder, driven by the
same agent in the same env with the same seeds, write the same episode events, field for field
(both build them with hacaudit.episode_record.EpisodeRecord)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hacaudit.agent.hierarchy import Goal
from hacaudit.algo.evaluate import evaluate
from hacaudit.algo.registry import with_algorithm
from hacaudit.config import config_for_env
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.events import EnvStep, EpisodeSummary, GoalOutcome, GoalProposed, ListSink
from hacaudit.recording.api import Recorder
from hacaudit.runs.setup import build_agent, goal_space, make_env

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
