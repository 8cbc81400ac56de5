"""Hand-computed transitions of small windows (Appendix A), and their outcomes as the trainer
gets them from its episode record."""

import numpy as np
import pytest
from event_samples import window_outcome

from hacaudit.algo.transitions import (
    Window,
    achieved_goal,
    bottom_transitions,
    hindsight_goal,
)

DIMS = np.array([0])
THR = np.array([0.1])


def window(terminated=False):
    # 1-D state walking right by 0.25 per step, reward -1 per step.
    states = np.array([[0.0], [0.25], [0.5], [0.75]])
    return Window(states, np.zeros((3, 1)), np.array([-1.0, -1.0, -1.0]), terminated)


def test_collected_is_reward_before_each_action():
    assert window().collected.tolist() == [0.0, -1.0, -2.0, -3.0]


def test_original_goal_reached_on_the_last_step():
    t = bottom_transitions(window(), DIMS, THR, np.array([0.75]), -5.0, gamma=0.9)
    assert t.rewards.tolist() == [-1.0, -1.0, 0.0]
    assert t.discounts.tolist() == [0.9, 0.9, 0.0]
    assert t.remaining.tolist() == [-5.0, -4.0, -3.0]
    assert t.next_remaining.tolist() == [-4.0, -3.0, -2.0]


def test_goal_state_reached_but_reward_not_met_is_a_miss():
    t = bottom_transitions(window(), DIMS, THR, np.array([0.75]), -2.5, gamma=0.9)
    assert t.rewards.tolist() == [-1.0, -1.0, -1.0]


def test_terminated_window_stops_the_bootstrap_on_its_last_step():
    t = bottom_transitions(window(terminated=True), DIMS, THR, np.array([9.0]), -5.0, gamma=0.9)
    assert t.discounts.tolist() == [0.9, 0.9, 0.0]
    assert t.rewards.tolist() == [-1.0, -1.0, -1.0]


def test_hindsight_goal_relabels_steps_up_to_k():
    w = window()
    g_state, g_reward = hindsight_goal(w, 1, DIMS, 0.5)
    assert g_state.tolist() == [0.5]
    assert g_reward == pytest.approx(-3.0)  # reduceReward(-2) = -2 - 1
    t = bottom_transitions(w, DIMS, THR, g_state, g_reward, gamma=0.9, upto=2)
    assert len(t.rewards) == 2
    assert t.rewards.tolist() == [-1.0, 0.0]
    assert t.discounts.tolist() == [0.9, 0.0]


def test_hindsight_action_is_final_state_and_reduced_reward():
    g_state, g_reward = achieved_goal(window(), DIMS, 0.5)
    assert g_state.tolist() == [0.75] and g_reward == pytest.approx(-4.5)


def test_a_windows_outcome_reports_dims_and_reward():
    out = window_outcome(window(), DIMS, THR, np.array([0.7]), -3.0)
    assert out.reached and out.reached_dims.tolist() == [True] and out.reward_met and out.reward_collected == -3.0
    out = window_outcome(window(), DIMS, THR, np.array([0.7]), -2.0)
    assert not out.reached and out.reached_dims.tolist() == [True] and not out.reward_met
