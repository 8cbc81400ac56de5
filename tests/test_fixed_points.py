"""benchmarks/fixed_points.py sorts fixed-point plan ends by the two tests of the planner,
on a goal-picker whose answers are known by construction."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from script_modules import load_script

from hacaudit.envs.spec import GoalBox


def test_each_fixed_point_is_sorted_by_rest_and_by_the_next_query():
    fp = load_script("benchmarks/fixed_points.py")
    # two goal dims: a position and a speed (the rest dim), thresholds of 1; the state
    # has a third dim outside the goals, which the plan keeps
    goal = GoalBox(dims=np.array([0, 1]), low=-np.full(2, 50.0), high=np.full(2, 50.0),
                     thresholds=np.ones(2), reward_low=-1.0, reward_high=1.0, rest_dims=np.array([1]))

    def act(x):  # repeats its goal dims, but moves a goal at position 20 or more by 3
        return np.concatenate([x[:2] + (3.0 if x[0] >= 20 else 0.0) * np.array([1.0, 0.0]), [0.0]])

    agent = SimpleNamespace(goal=goal, dims=np.array([0, 1]), top_input=lambda s: s,
                            top=SimpleNamespace(act=act), goal_centre=np.zeros(2), goal_half=np.ones(2))
    states = np.zeros((5, 3))
    last_goals = np.array([
        [0.0, 0.2],   # at rest, repeated
        [1.0, -0.5],  # at rest, repeated
        [5.0, 4.0],   # moving (a speed of 4 thresholds), repeated: a fixed point in mid-flight
        [25.0, 0.0],  # at rest, the next query moves on
        [30.0, 2.0],  # moving, the next query moves on
    ])
    counts = fp.sort_fixed_points(agent, states, last_goals)
    assert counts == {"at rest yes, next query repeats yes": 2, "at rest yes, next query repeats no": 1,
                      "at rest no, next query repeats yes": 1, "at rest no, next query repeats no": 1}
