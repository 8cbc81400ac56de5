import numpy as np
import pytest

from hacaudit.envs.goals import clip_goal, dims_reached, goal_distance, goal_reached, reduce_reward


@pytest.mark.parametrize("r, expected", [(10.0, 5.0), (-2.0, -3.0), (0.0, 0.0), (99.0, 49.5)])
def test_reduce_reward_is_r_minus_half_abs_r(r, expected):
    assert reduce_reward(r) == expected


def test_reduce_reward_is_never_above_the_reward():
    for r in np.linspace(-50, 50, 101):
        assert reduce_reward(r) <= r


def test_goal_reached_needs_every_dim_and_the_reward():
    thr = np.array([0.05, 0.05])
    g = np.array([0.5, 0.0])
    assert goal_reached(np.array([0.52, 0.01]), g, thr, reward_collected=-1.0, goal_reward=-2.0)
    assert not goal_reached(np.array([0.56, 0.01]), g, thr, -1.0, -2.0)  # position off
    assert not goal_reached(np.array([0.52, 0.06]), g, thr, -1.0, -2.0)  # velocity off
    assert not goal_reached(np.array([0.52, 0.01]), g, thr, -2.5, -2.0)  # too little reward
    # the threshold is strict: exactly at the threshold is not reached
    assert not goal_reached(np.array([0.5, 0.05]), np.zeros(2) + [0.5, 0.0], thr, 0.0, 0.0)


def test_dims_reached_reports_each_dim():
    got = dims_reached(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.5, 2.01]), np.array([0.1, 0.1, 0.1]))
    assert got.tolist() == [True, False, True]


def test_goal_distance_is_in_threshold_units():
    assert goal_distance(np.array([0.0, 0.0]), np.array([0.1, 0.02]), np.array([0.05, 0.05])) == pytest.approx(2.0)


def test_clip_goal_moves_goal_into_box():
    s, r = clip_goal(np.array([2.0, -1.0]), 50.0, np.array([-1.0, -0.5]), np.array([1.0, 0.5]), -10, 10)
    assert s.tolist() == [1.0, -0.5] and r == 10.0
