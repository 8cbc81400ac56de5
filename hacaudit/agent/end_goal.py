"""The agent of the original HAC baseline: state-only goals, a top level given the end goal.

It differs from :class:`HierarchicalAgent` (HAC-General) in what the levels see
and output:

* Top policy: (state, end goal) -> goal state. No minimum reward: every goal this
  agent makes has ``reward = NaN``, which the goal arithmetic
  (:func:`hacaudit.envs.goals.reward_met`) and the audits read as *no reward
  condition*.
* Bottom policy: (state, goal state) -> env action; it never sees a reward.

Both levels' Q values lie in [-H, 0] (reward -1 per decision, 0 on reaching the
goal), as in the original HAC. Unit conversions are inherited.
"""

from __future__ import annotations

import math

import numpy as np

from hacaudit.agent.hierarchy import Goal, HierarchicalAgent, PlanResult
from hacaudit.agent.learner import Learner
from hacaudit.config import HACConfig
from hacaudit.envs.goals import threshold_distance
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError
from hacaudit.events import PlanStop

NO_REWARD = math.nan  #: the goal reward of a state-only goal


class EndGoalAgent(HierarchicalAgent):
    """Both levels of the HAC baseline; the top level is conditioned on ``spec.end_goal``."""

    reward_goals = False  #: state-only goals (NaN minimum reward)

    def __init__(
        self,
        spec: EnvSpec,
        hac: HACConfig,
        obs_low: np.ndarray,
        obs_high: np.ndarray,
        act_low: np.ndarray,
        act_high: np.ndarray,
        rng: np.random.Generator,
    ):
        if spec.end_goal is None:
            raise ConfigError(
                f"env {spec.env_id!r} has no end goal; the HAC baseline needs one: "
                "set env.end_goal (its goal dims only), e.g. env.end_goal = [0.48, 0.04]"
            )
        if len(spec.end_goal) != len(spec.goal_dims):
            raise ConfigError(
                f"env.end_goal has {len(spec.end_goal)} values; goal_dims has {len(spec.goal_dims)}"
            )
        self.end_goal = np.asarray(spec.end_goal, dtype=np.float64)
        super().__init__(spec, hac, obs_low, obs_high, act_low, act_high, rng)

    def _make_learners(self, n_obs: int, n_goal: int, rng: np.random.Generator) -> None:
        H = float(self.hac.H)
        self.top_in = n_obs + n_goal
        self.top_out = n_goal
        self.bottom_in = n_obs + n_goal
        self.bottom_out = len(self.act_low)
        self.top = Learner(self.top_in, self.top_out, self.hac.top, rng, q_low=-H, q_high=0.0)
        self.bottom = Learner(self.bottom_in, self.bottom_out, self.hac.bottom, rng, q_low=-H, q_high=0.0)

    # ---- unit conversions -------------------------------------------------

    def _with_goal(self, states: np.ndarray, goal_state: np.ndarray) -> np.ndarray:
        """Normalised states (one or a batch) and the goal's offset from their goal dims."""
        s = np.asarray(states, dtype=np.float64)
        offset = (goal_state - s[..., self.dims]) / self.goal_half
        return np.concatenate([(s - self.obs_centre) / self.obs_half, offset], axis=-1)

    def top_input(self, state: np.ndarray, end_goal: np.ndarray | None = None) -> np.ndarray:
        """The top level's input: the state and the end goal (or a hindsight one)."""
        return self._with_goal(state, self.end_goal if end_goal is None else end_goal)

    def bottom_input(self, state: np.ndarray, goal_state: np.ndarray, remaining: float = NO_REWARD) -> np.ndarray:
        """The bottom level's input: the state and the goal state (``remaining`` is unused)."""
        return self._with_goal(state, goal_state)

    def bottom_inputs(self, states: np.ndarray, goal_state: np.ndarray, remaining=None) -> np.ndarray:
        return self._with_goal(states, goal_state)

    def goal_from_action(self, a: np.ndarray) -> Goal:
        return Goal(self.goal_centre + np.clip(a, -1.0, 1.0) * self.goal_half, NO_REWARD)

    def action_from_goal(self, goal_state: np.ndarray, goal_reward: float = NO_REWARD) -> np.ndarray:
        return np.clip((goal_state - self.goal_centre) / self.goal_half, -1.0, 1.0)

    def clip_goal(self, goal_state: np.ndarray, goal_reward: float = NO_REWARD) -> Goal:
        return Goal(np.clip(goal_state, self.goal.low, self.goal.high), NO_REWARD)

    # ---- acting -----------------------------------------------------------

    def propose(self, state: np.ndarray, noise: float = 0.0, rng: np.random.Generator | None = None) -> Goal:
        x = self.top_input(state)
        a = self.top.explore(x, noise, rng) if noise > 0 and rng is not None else self.top.act(x)
        return Goal(self.goal_centre + a * self.goal_half, NO_REWARD)

    def plan_batch(self, states: np.ndarray, max_goals: int, stop_when_stable: bool = True) -> list[PlanResult]:
        """Plans as in :meth:`HierarchicalAgent.plan_batch`; every goal reward is NaN."""
        d, thr = self.dims, self.goal.thresholds
        s = np.array(states, dtype=np.float64).reshape(-1, len(self.obs_low))
        n = len(s)
        goals = np.zeros((max_goals, n, len(d)))
        lengths = np.full(n, max_goals)
        stable = np.zeros(n, dtype=bool)
        rows = np.arange(n)  # the plans still growing
        for k in range(max_goals):
            if len(rows) == 0:
                break
            a = np.atleast_2d(self.top.act(self.top_input(s[rows])))
            g = self.goal_centre + a * self.goal_half
            goals[k, rows] = g
            if stop_when_stable:
                done = threshold_distance(g, s[rows][:, d], thr) < 1.0
                lengths[rows[done]] = k + 1
                stable[rows[done]] = True
                rows, g = rows[~done], g[~done]
            s[np.ix_(rows, d)] = g  # assume the goal is reached
        return [
            PlanResult(goals[: lengths[i], i].copy(), np.full(lengths[i], NO_REWARD),
                       PlanStop.STABILISED if stable[i] else PlanStop.MAX_GOALS)
            for i in range(n)
        ]
