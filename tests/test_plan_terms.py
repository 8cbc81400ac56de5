"""The goal-picker's plan terms (hacaudit/agent/plan_terms.py): plan consistency and goals
that lie ahead. Each is checked on values worked out by hand, then shown to move a trained
actor the way it claims, against the same training without it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from hacaudit.agent.learner import Learner
from hacaudit.agent.plan_terms import GoalGeometry, consistency, lead_shortfall
from hacaudit.config import HACConfig, LearnerConfig
from hacaudit.errors import ConfigError

# Two goal dims that are the input's two dims (scale 1, shift 0), thresholds of 0.1.
GEO = GoalGeometry.of([0, 1], [1.0, 1.0], [0.0, 0.0], [10.0, 10.0])


def echo(offset=(0.0, 0.0, 0.0)):
    """An actor whose goal is its input state plus ``offset`` (desired reward: the offset's last)."""
    off = torch.tensor(offset)

    def actor(x):
        return torch.cat([x, torch.zeros(len(x), 1)], dim=1) + off
    return actor


def t(rows):
    return torch.tensor(rows, dtype=torch.float32)


def test_consistency_is_the_gap_in_thresholds_over_the_windows_that_reached_their_goal():
    obs = t([[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]])
    act = t([[0.3, 0.0, 0.0], [0.3, 0.0, 0.0], [0.9, 0.9, 0.0]])  # the goals (state, reward)
    # row 0 ended 0.05 from its goal in dim 0 (half a threshold): reached;
    # row 1 ended 0.5 away: missed (a tested goal's penalty keeps the goal it missed);
    # row 2 ended 0.02 and 0.04 away: reached.
    nobs = t([[0.35, 0.0], [0.8, 0.0], [0.92, 0.86]])
    got = float(consistency(echo(), GEO, obs, act, nobs))
    # the echo actor's gap is the state's distance from the goal: (0.5)^2, then 0.2^2 + 0.4^2
    assert got == pytest.approx(((0.5 ** 2) + (0.2 ** 2 + 0.4 ** 2)) / 2, rel=1e-5)


def test_consistency_is_zero_when_no_window_reached_its_goal_or_the_actor_is_constant():
    obs = t([[0.0, 0.0]])
    act = t([[0.3, 0.0, 0.0]])
    assert float(consistency(echo(), GEO, obs, act, t([[0.9, 0.9]]))) == 0.0
    assert float(consistency(echo(), GEO, obs, act, t([[0.31, 0.0]]))) > 0.0
    constant = echo((0.2, 0.2, 0.1))
    assert float(consistency(lambda x: constant(x * 0), GEO, obs, act, t([[0.31, 0.0]]))) == 0.0


def test_lead_shortfall_is_charged_only_where_the_world_moved():
    obs = t([[0.0, 0.0], [0.0, 0.0]])
    nobs = t([[0.3, 0.0], [0.05, 0.0]])  # row 0 moved 3 thresholds, row 1 half of one
    # "stay here" (lead 0) falls short of 1.5 by 1.5 on row 0; row 1 stood still: free
    assert float(lead_shortfall(echo(), GEO, obs, nobs, 1.5)) == pytest.approx(1.5 ** 2)
    # a goal 1 threshold ahead falls short by 0.5; 2 thresholds ahead, not at all
    assert float(lead_shortfall(echo((0.1, 0.0, 0.0)), GEO, obs, nobs, 1.5)) == pytest.approx(0.25, rel=1e-5)
    assert float(lead_shortfall(echo((0.0, -0.2, 0.0)), GEO, obs, nobs, 1.5)) == 0.0
    assert float(lead_shortfall(echo(), GEO, obs, t([[0.0, 0.0], [0.0, 0.1]]), 1.5)) == 0.0


# Dim 1 is a velocity: at rest within a threshold (0.1) of 0, which lies at input 0.2.
REST_GEO = GoalGeometry.of([0, 1], [1.0, 1.0], [0.0, 0.0], [10.0, 10.0], rest=[1], rest_zero=[0.2])


def test_at_rest_a_stay_here_goal_is_free_and_moving_it_is_charged_however_short_the_window():
    obs = t([[0.0, 0.25], [0.0, 0.5], [0.0, 0.31]])  # speed -0.05: at rest; 0.3 and 0.11: moving
    nobs = obs.clone()  # one-step windows: the world did not move
    # "still" leaves all three free; "at_rest" charges the two that move, 1.5^2 each
    assert float(lead_shortfall(echo(), REST_GEO, obs, nobs, 1.5)) == 0.0
    assert float(lead_shortfall(echo(), REST_GEO, obs, nobs, 1.5, "at_rest")) == pytest.approx(1.5 ** 2)
    # a goal 1 threshold ahead falls short by 0.5 on each moving row
    ahead = echo((0.1, 0.0, 0.0))
    assert float(lead_shortfall(ahead, REST_GEO, obs, nobs, 1.5, "at_rest")) == pytest.approx(0.25, rel=1e-5)
    assert float(lead_shortfall(echo(), REST_GEO, obs[:1], nobs[:1], 1.5, "at_rest")) == 0.0
    # without rest dims no state is at rest: every stay-here goal is charged
    assert float(lead_shortfall(echo(), GEO, obs, nobs, 1.5, "at_rest")) == pytest.approx(1.5 ** 2)


def test_with_none_free_every_stay_here_goal_is_charged_at_rest_or_still():
    obs = t([[0.0, 0.25], [0.0, 0.5], [0.0, 0.31]])  # at rest, moving, moving
    nobs = obs.clone()
    assert float(lead_shortfall(echo(), REST_GEO, obs[:1], nobs[:1], 1.5, "none")) == pytest.approx(1.5 ** 2)
    assert float(lead_shortfall(echo(), REST_GEO, obs, nobs, 1.5, "none")) == pytest.approx(1.5 ** 2)

    def ahead_by_row(x):  # row 0: 1 threshold ahead (short by 0.5); rows 1 and 2: 2 (not short)
        return torch.cat([x, torch.zeros(len(x), 1)], dim=1) + t([[0.1, 0, 0], [0.2, 0, 0], [0.2, 0, 0]])
    assert float(lead_shortfall(ahead_by_row, REST_GEO, obs, nobs, 1.5, "none")) == pytest.approx(0.25 / 3, rel=1e-5)


def test_the_geometry_is_the_planners():
    """The agent's geometry puts a goal action where its plan puts the goal state."""
    from hacaudit.agent.hierarchy import HierarchicalAgent
    from hacaudit.envs.registry import spec_for

    spec = spec_for("LunarLander-v3")
    n = len(spec.goal_dims)
    agent = HierarchicalAgent(spec, HACConfig(), -np.ones(n) * 2, np.ones(n) * 2, -np.ones(2), np.ones(2),
                              np.random.default_rng(0))
    geo = agent.top._geometry
    a = np.random.default_rng(1).uniform(-1, 1, (5, agent.top_out))
    goal_states = np.array([agent.goal_from_action(v).state for v in a])
    got = geo.goal_input(torch.from_numpy(a.astype(np.float32))).numpy()
    want = agent.top_input(goal_states)  # all 8 dims are goal dims here
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    one_thr = agent.top_input(goal_states[0] + spec.arrays().thresholds) - agent.top_input(goal_states[0])
    np.testing.assert_allclose(one_thr * geo.to_thr.numpy(), np.ones(n), rtol=1e-5)
    # at rest by the geometry exactly where the env spec says a goal state is at rest
    states = np.random.default_rng(2).uniform(-0.3, 0.3, (400, n))
    want_rest = spec.arrays().at_rest(states)
    assert 0 < want_rest.sum() < len(states)
    got_rest = geo.at_rest(torch.from_numpy(agent.top_input(states).astype(np.float32))).numpy()
    np.testing.assert_array_equal(got_rest, want_rest)


# ---- trained actors ------------------------------------------------------------------------


def _wiggly(s, a):
    """A reward that changes fast with the state: a greedy goal-picker follows it closely."""
    return float(np.sin(20 * s[0]) * a[0] + np.cos(20 * s[1]) * a[1])


def _stay(s, a):
    """A reward that asks for "stay here" goals."""
    return -float((a[:2] - s).dot(a[:2] - s))


def _fill(learner: Learner, next_state, reward) -> None:
    """512 top transitions on [-1, 1]^2 with random goals."""
    data = np.random.default_rng(1)
    for _ in range(512):
        s = data.uniform(-1, 1, 2)
        a = data.uniform(-1, 1, 3)
        learner.buffer.add(s, a, reward(s, a), next_state(s, a, data), 0.0)


def _learner(**weights) -> Learner:
    torch.manual_seed(0)
    cfg = LearnerConfig(batch_size=64, policy_delay=1, **weights)
    return Learner(2, 3, cfg, np.random.default_rng(0), geometry=GEO)


def _reached(s, a, data):  # the window ended within the thresholds of its goal
    return np.clip(a[:2] + data.uniform(-0.09, 0.09, 2), -1, 1)


def _gap(learner: Learner) -> float:
    """Mean squared consistency gap, in thresholds, on fresh goals reached."""
    data = np.random.default_rng(7)
    s = data.uniform(-1, 1, (400, 2)).astype(np.float32)
    g = np.array([learner.act(v)[:2] for v in s])
    reached = np.clip(g + data.uniform(-0.09, 0.09, g.shape), -1, 1)
    a_plan = np.array([learner.act(v) for v in g])
    a_real = np.array([learner.act(v) for v in reached])
    return float(np.mean(np.sum(((a_real - a_plan)[:, :2] * 10) ** 2, axis=1)))


def test_the_consistency_term_brings_the_next_goal_closer_to_the_plans():
    plain, term = _learner(), _learner(consistency_weight=1.0)
    for lr in (plain, term):
        _fill(lr, _reached, _wiggly)
        lr.train(400)
    g_plain, g_term = _gap(plain), _gap(term)
    assert g_term < 0.5 * g_plain, (g_plain, g_term)


def _share_ahead(learner: Learner, min_lead: float) -> float:
    s = np.random.default_rng(8).uniform(-0.8, 0.8, (400, 2))
    g = np.array([learner.act(v)[:2] for v in s])
    return float(np.mean(np.abs(g - s).max(axis=1) * 10 >= min_lead))


def test_the_lead_term_moves_goals_off_the_current_state():
    """The reward asks for "stay here" goals, but the world moved in every window: the
    term takes goals out of the thresholds of the state they are picked from."""
    def moved(s, a, data):
        return np.clip(s + 0.5, -1, 1)
    plain, term = _learner(), _learner(lead_weight=5.0, min_lead=1.5)
    for lr in (plain, term):
        _fill(lr, moved, _stay)
        lr.train(1000)
    outside_plain, outside_term = _share_ahead(plain, 1.0), _share_ahead(term, 1.0)
    assert outside_plain < 0.4 and outside_term > 0.9, (outside_plain, outside_term)


def test_the_lead_term_at_rest_moves_a_moving_agents_goals_off_its_state():
    """One-step windows (the world barely moved), "stay here" rewarded: judged by the
    window ("still") the term leaves the goals where they are; judged by rest ("at_rest",
    dim 1 a speed, at rest only near input 0.2) it moves the moving states' goals off."""
    def one_step(s, a, data):
        return s.copy()
    plain, term = _learner(lead_weight=5.0, min_lead=1.5), _learner(lead_weight=5.0, min_lead=1.5,
                                                                      lead_free="at_rest")
    for lr in (plain, term):
        lr._geometry = REST_GEO
        _fill(lr, one_step, _stay)
        lr.train(1000)
    s = np.random.default_rng(8).uniform(-0.8, 0.8, (400, 2))
    moving = np.abs(s[:, 1] - 0.2) * 10 >= 1.0
    def ahead(learner):
        g = np.array([learner.act(v)[:2] for v in s])
        return np.abs(g - s).max(axis=1) * 10 >= 1.0
    a_plain, a_term = ahead(plain), ahead(term)
    assert a_plain[moving].mean() < 0.4 and a_term[moving].mean() > 0.9, (a_plain[moving].mean(),
                                                                            a_term[moving].mean())


def test_the_settings_are_checked():
    for name in ("consistency_weight", "lead_weight", "min_lead"):
        with pytest.raises(ConfigError, match=name):
            LearnerConfig(**{name: -1.0})
        with pytest.raises(ConfigError, match=name):
            LearnerConfig(**{name: float("nan")})
    with pytest.raises(ConfigError, match="lead_free must be 'still', 'at_rest' or 'none'"):
        LearnerConfig(lead_free="moving")
    for name in ("consistency_weight", "lead_weight"):
        with pytest.raises(ConfigError, match="top level"):
            HACConfig(bottom=dataclasses.replace(HACConfig().bottom, **{name: 1.0}))


def test_the_hac_baseline_refuses_plan_terms_it_would_ignore():
    from hacaudit.algo.registry import with_algorithm
    from hacaudit.config import TrainConfig

    base = with_algorithm(TrainConfig(), "hac")
    for name in ("smooth_weight", "consistency_weight", "lead_weight"):
        top = dataclasses.replace(base.hac.top, **{name: 1.0})
        with pytest.raises(ConfigError, match=f"algo 'hac' has no plan terms: hac.top.{name}"):
            dataclasses.replace(base, hac=dataclasses.replace(base.hac, top=top))


def test_choosing_the_hac_baseline_drops_the_plan_terms_a_config_had():
    from hacaudit.algo.registry import with_algorithm
    from hacaudit.config import TrainConfig

    cfg = TrainConfig()
    top = dataclasses.replace(cfg.hac.top, smooth_weight=100.0, consistency_weight=0.5, lead_weight=1.0)
    cfg = dataclasses.replace(cfg, hac=dataclasses.replace(cfg.hac, top=top))
    baseline = with_algorithm(cfg, "hac")
    assert (baseline.hac.top.smooth_weight, baseline.hac.top.consistency_weight, baseline.hac.top.lead_weight) == (0, 0, 0)
    assert baseline.hac.top.smooth_noise == cfg.hac.top.smooth_noise
    for name in ("hac-general-teacher", "hac-general"):
        kept = with_algorithm(cfg, name).hac.top
        assert (kept.smooth_weight, kept.consistency_weight, kept.lead_weight) == (100.0, 0.5, 1.0)


def test_a_training_with_both_terms_runs_and_logs_them(tmp_path):
    import json

    from hacaudit import runs
    from hacaudit.config import EvalConfig, TrainConfig
    from hacaudit.events import RunStarted
    from hacaudit.recording import LogReader

    base = TrainConfig()
    env = dataclasses.replace(base.env, env_kwargs={"max_episode_steps": 150})
    top = dataclasses.replace(base.hac.top, consistency_weight=1.0, lead_weight=1.0, batch_size=32)
    cfg = dataclasses.replace(base, env=env, seed=0, max_env_steps=600,
                              hac=dataclasses.replace(base.hac, top=top, warmup_steps=0),
                              eval=EvalConfig(episodes=1, every_episodes=1, screen_episodes=1))
    outcome = runs.train(cfg, tmp_path / "run", warn=None)
    assert outcome.final_eval is not None
    started = next(iter(LogReader(tmp_path / "run" / runs.TRAIN_LOG).events(RunStarted)))
    logged = json.loads(started.config_json)["hac"]["top"]
    assert (logged["consistency_weight"], logged["lead_weight"], logged["min_lead"]) == (1.0, 1.0, 1.5)
