"""The original HAC (Levy et al.) with two levels, the paper's baseline, as a HACGeneral variant.

What changes against HAC-General (:mod:`hacaudit.algo.hac_general`):

* Goals are states only. Their reward is NaN, meaning *no reward condition*:
  a goal is reached when every goal dim is within its threshold.
* The top level is conditioned on an **end goal** (``env.end_goal``, e.g.
  MountainCar's (0.48, 0.04)). Its reward is -1 per decision and 0 (discount 0)
  when the window ends within the thresholds of the goal it is conditioned on.
  The env reward is never used for learning; it is still logged, and the
  evaluation return is still the env's, so learning curves compare like with like.
* Top-level hindsight goals (HER): at the end of each episode every top-level
  transition is stored again with goals the episode did reach later:
  ``hac.hindsight_goals`` random later windows' end states, plus the final one
  when ``hac.final_hindsight_goal``.
* A tested subgoal that is missed is stored with penalty -H (the lower bound of
  the top level's Q), not ``hac.subgoal_penalty``.
* No teacher (the config refuses one).

The env's own termination does not stop bootstrapping at the top level, as in the
original HAC: only reaching the goal does.

Everything else (the windows, the bottom level with its hindsight goals, the
hindsight action, subgoal testing, updates, evaluation and stopping) is
HACGeneral's, and so are the events (the per-episode ones written by the same
:class:`~hacaudit.episode_record.EpisodeRecord`; only the top level's storing,
:meth:`HAC._store_top`, is this module's): top-level hindsight goals are not logged
as events (``HindsightGoal`` describes bottom-level relabellings only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hacaudit.agent.end_goal import NO_REWARD, EndGoalAgent
from hacaudit.agent.hierarchy import Goal
from hacaudit.algo.hac_general import HACGeneral
from hacaudit.algo.transitions import Window
from hacaudit.config import TrainConfig
from hacaudit.envs.goals import dims_reached, goal_distance
from hacaudit.events import GoalOutcome, HindsightAction, SubgoalPenalty


@dataclass(frozen=True)
class TopStep:
    """One top-level decision of an episode, kept for hindsight goals at its end."""

    state: np.ndarray  #: state when the goal was set
    action: np.ndarray  #: the (hindsight) action stored, normalised
    next_state: np.ndarray  #: state where the window ended


def top_reward(achieved: np.ndarray, goal: np.ndarray, thresholds: np.ndarray, gamma: float) -> tuple[float, float]:
    """The top level's (reward, discount) for ending a window at ``achieved`` under ``goal``.

    >>> top_reward(np.array([0.46]), np.array([0.48]), np.array([0.05]), 0.98)
    (0.0, 0.0)
    >>> top_reward(np.array([0.2]), np.array([0.48]), np.array([0.05]), 0.98)
    (-1.0, 0.98)
    """
    if dims_reached(achieved, goal, thresholds).all():
        return 0.0, 0.0
    return -1.0, gamma


def hindsight_indices(n: int, i: int, k: int, final: bool, rng: np.random.Generator) -> list[int]:
    """Windows whose end states relabel top-level transition ``i`` of an ``n``-window episode.

    ``k`` random windows in ``i .. n-1`` ("future" goals: reached at or after ``i``),
    then ``n - 1`` when ``final``. Window ``i`` itself is allowed: its own end state is
    a goal transition ``i`` reached (reward 0).
    """
    out = [int(j) for j in rng.integers(i, n, size=k)] if k else []
    if final:
        out.append(n - 1)
    return out


class HAC(HACGeneral):
    """Trainer of an :class:`~hacaudit.agent.end_goal.EndGoalAgent` with the original HAC."""

    agent: EndGoalAgent
    agent_class = EndGoalAgent

    def __init__(self, cfg: TrainConfig, agent: EndGoalAgent, env, eval_env, teacher, sink, clock=None):
        super().__init__(cfg, agent, env, eval_env, None, sink, clock)
        self.end_goal = agent.end_goal
        self.penalty = -float(cfg.hac.H)
        self._top_steps: list[TopStep] = []

    def _episode(self) -> None:
        self._top_steps = []
        super()._episode()
        self._store_top_hindsight()

    def _store_top(self, w: Window, goal: Goal, test: bool, outcome: GoalOutcome, demo: bool) -> None:
        """Top level: subgoal testing, then the hindsight action, both under the end goal."""
        hac, agent, p = self.hac, self.agent, self.progress
        achieved = outcome.state_reached
        s0, s1 = w.states[0], w.states[-1]
        x0, x1 = agent.top_input(s0), agent.top_input(s1)
        if test and not outcome.reached:
            agent.top.buffer.add(x0, agent.action_from_goal(goal.state, NO_REWARD), self.penalty, x1, 0.0)
            self.sink.emit(
                SubgoalPenalty(step=p.env_steps, episode=p.episodes, goal_index=outcome.goal_index,
                               goal_state=goal.state, goal_reward=goal.reward, penalty=self.penalty)
            )
        credited = goal
        if not outcome.reached:
            credited = agent.clip_goal(achieved, NO_REWARD)
            self.sink.emit(
                HindsightAction(step=p.env_steps, episode=p.episodes, goal_index=outcome.goal_index,
                                original_state=goal.state, original_reward=goal.reward,
                                hindsight_state=credited.state, hindsight_reward=credited.reward,
                                distance=goal_distance(goal.state, credited.state, self.thr))
            )
        action = agent.action_from_goal(credited.state, NO_REWARD)
        r, discount = top_reward(achieved, self.end_goal, self.thr, hac.top.gamma)
        agent.top.buffer.add(x0, action, r, x1, discount)
        self._top_steps.append(TopStep(s0, action, s1))

    def _store_top_hindsight(self) -> None:
        """HER at the top level: each decision again, under goals reached later in the episode."""
        steps, agent, hac = self._top_steps, self.agent, self.hac
        n = len(steps)
        for i, st in enumerate(steps):
            for j in hindsight_indices(n, i, hac.hindsight_goals, hac.final_hindsight_goal, self.rng):
                g = steps[j].next_state[self.dims]
                r, discount = top_reward(st.next_state[self.dims], g, self.thr, hac.top.gamma)
                agent.top.buffer.add(agent.top_input(st.state, g), st.action, r,
                                     agent.top_input(st.next_state, g), discount)
