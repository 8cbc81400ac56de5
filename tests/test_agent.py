import numpy as np
import pytest
import torch

from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.agent.networks import Actor, NumpyActor
from hacaudit.config import HACConfig
from hacaudit.envs.mountain_car import MOUNTAIN_CAR
from hacaudit.events import PlanEnd, PlanStop


def make_agent(seed=0):
    torch.manual_seed(seed)
    return HierarchicalAgent(
        MOUNTAIN_CAR, HACConfig(), np.array([-1.2, -0.07]), np.array([0.6, 0.07]),
        np.array([-1.0]), np.array([1.0]), np.random.default_rng(seed),
    )


def test_numpy_actor_matches_torch():
    torch.manual_seed(0)
    actor = Actor(5, 2, (16, 16))
    x = np.random.default_rng(0).normal(size=5)
    with torch.no_grad():
        want = actor(torch.tensor(x, dtype=torch.float32)).numpy()
    assert np.allclose(NumpyActor(actor)(x), want, atol=1e-5)


def test_goal_action_round_trip():
    agent = make_agent()
    a = np.array([0.3, -0.5, 0.25])
    g = agent.goal_from_action(a)
    assert np.allclose(agent.action_from_goal(g.state, g.reward), a)
    # the box corners map to the goal bounds
    corner = agent.goal_from_action(np.ones(3))
    assert np.allclose(corner.state, [0.5, 0.07]) and corner.reward == pytest.approx(10.0)


def test_proposed_goals_stay_in_the_box():
    agent = make_agent()
    rng = np.random.default_rng(1)
    for _ in range(50):
        g = agent.propose(np.array([rng.uniform(-1.2, 0.6), rng.uniform(-0.07, 0.07)]), noise=2.0, rng=rng)
        assert np.all(g.state >= [-1.2, -0.07]) and np.all(g.state <= [0.5, 0.07])
        assert -10.0 <= g.reward <= 10.0


class FixedTop:
    """Stands in for the top learner: always proposes one normalised action."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float64)

    def act(self, x):
        return self.action


def test_plan_stops_when_goal_equals_the_assumed_state():
    agent = make_agent()
    agent.top = FixedTop(agent.action_from_goal(np.array([0.0, 0.0]), 1.0))
    plan = agent.plan(np.array([-0.5, 0.0]), max_goals=10)
    # first goal moves the car to 0.0; the second is the same state, and so is the next
    # query from it: a real fixed point, stop
    assert plan.stop == PlanStop.STABILISED and plan.end == PlanEnd.FIXED_POINT
    assert len(plan.goal_states) == 2
    assert np.allclose(plan.goal_states[0], [0.0, 0.0])


def test_plan_ends_at_a_goal_that_ends_the_episode():
    agent = make_agent()
    agent.top = FixedTop(agent.action_from_goal(np.array([0.5, 0.0]), 1.0))
    plan = agent.plan(np.array([-0.5, 0.0]), max_goals=10)
    # the first goal is past the flag (x >= 0.45): the episode would end there
    assert plan.end == PlanEnd.ENDS_EPISODE and len(plan.goal_states) == 1
    assert plan.stop == PlanStop.MAX_GOALS


class StepThenJump:
    """Near the start, a goal one small step ahead; from there, a goal far away (then stay)."""

    def __init__(self, agent):
        self.agent = agent

    def act(self, x):
        x = np.atleast_2d(x)
        s = self.agent.obs_centre + x * self.agent.obs_half
        step = s[:, 0] < -0.47
        pos, vel = np.where(step, s[:, 0] + 0.04, 0.0), np.where(step, 0.06, 0.0)  # moving, then at rest
        a = (np.column_stack([pos, vel]) - self.agent.goal_centre) / self.agent.goal_half
        return np.column_stack([a, np.zeros(len(s))])


def test_one_goal_near_the_last_is_not_a_fixed_point():
    """Appendix E's rule alone stopped after g1 (-0.46, within 0.05 of -0.5); the next query
    moves on to 0.0, so the plan goes on and ends where the goals really stay put."""
    agent = make_agent()
    agent.top = StepThenJump(agent)
    plan = agent.plan(np.array([-0.5, 0.06]), max_goals=10)
    assert plan.end == PlanEnd.FIXED_POINT
    np.testing.assert_allclose(plan.goal_states[:, 0], [-0.46, 0.0, 0.0], atol=1e-9)


def test_plan_without_stop_rule_produces_max_goals():
    agent = make_agent()
    agent.top = FixedTop(agent.action_from_goal(np.array([0.5, 0.0]), 1.0))
    plan = agent.plan(np.array([-0.5, 0.0]), max_goals=4, stop_when_stable=False)
    assert plan.stop == PlanStop.MAX_GOALS and plan.goal_states.shape == (4, 2)
    assert plan.end == PlanEnd.FIXED_K


def test_plan_does_not_touch_the_state_passed_in():
    agent = make_agent()
    s = np.array([-0.5, 0.01])
    agent.plan(s, max_goals=5)
    assert s.tolist() == [-0.5, 0.01]


def test_a_batch_of_plans_equals_plans_made_one_by_one():
    agent = make_agent(3)
    rng = np.random.default_rng(4)
    states = np.column_stack([rng.uniform(-1.2, 0.5, 40), rng.uniform(-0.07, 0.07, 40)])
    batch = agent.plan_batch(states, max_goals=6)
    for s, b in zip(states, batch):
        one = agent.plan(s, max_goals=6)
        assert one.stop == b.stop and one.end == b.end
        assert np.allclose(one.goal_states, b.goal_states) and np.allclose(one.goal_rewards, b.goal_rewards)


class TowardsHalf:
    """A top policy whose goal is halfway from the state to x = 0.5: plans stop at different depths."""

    def __init__(self, agent):
        self.agent = agent

    def act(self, x):
        x = np.atleast_2d(x)
        s = self.agent.obs_centre + x * self.agent.obs_half
        g = np.column_stack([(s[:, 0] + 0.5) / 2, np.zeros(len(s))])
        a = (g - self.agent.goal_centre) / self.agent.goal_half
        return np.column_stack([a, np.zeros(len(s))])


def test_plan_batch_stops_each_row_at_its_own_depth():
    agent = make_agent()
    agent.top = TowardsHalf(agent)
    states = np.array([[0.45, 0.0], [-1.0, 0.0]])
    near, far = agent.plan_batch(states, max_goals=10)
    # both head for x = 0.5, past the flag: each ends at its first goal with x >= 0.45
    assert near.end == PlanEnd.ENDS_EPISODE and len(near.goal_rewards) == 1
    assert far.end == PlanEnd.ENDS_EPISODE and len(far.goal_rewards) == 5
    assert far.goal_states[-1, 0] >= 0.45 > far.goal_states[-2, 0]
    assert np.allclose(far.goal_states[0], [-0.25, 0.0])
    for s, b in zip(states, (near, far)):
        one = agent.plan(s, max_goals=10)
        assert np.allclose(one.goal_states, b.goal_states)


class StayButMove:
    """A goal within the thresholds of the state it was asked from, but the next query moves on."""

    def __init__(self, agent, velocity):
        self.agent, self.velocity, self.calls = agent, velocity, 0

    def act(self, x):
        x = np.atleast_2d(x)
        s = self.agent.obs_centre + x * self.agent.obs_half
        pos = np.where(s[:, 0] < -0.495, s[:, 0] + 0.01, s[:, 0] + 0.3)
        g = np.column_stack([pos, np.full(len(s), self.velocity)])
        return np.column_stack([(g - self.agent.goal_centre) / self.agent.goal_half, np.zeros(len(s))])


def test_a_goal_at_rest_is_a_fixed_point_by_the_env_spec():
    """MountainCar's rest dim is the velocity: "stay here" at velocity ~0 ends the plan at once;
    at a velocity one threshold from 0, the car is not at rest and the plan goes on."""
    agent = make_agent()
    agent.top = StayButMove(agent, 0.0)
    plan = agent.plan(np.array([-0.5, 0.0]), max_goals=10)
    assert plan.end == PlanEnd.FIXED_POINT and len(plan.goal_states) == 1
    agent = make_agent()
    agent.top = StayButMove(agent, 0.06)
    plan = agent.plan(np.array([-0.5, 0.06]), max_goals=10)
    assert len(plan.goal_states) > 1
