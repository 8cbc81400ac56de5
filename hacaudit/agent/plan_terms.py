"""Extra terms of the goal-picker's actor loss that ask for goals worth explaining.

Both work on a replay batch of top-level transitions ``(s, a, r, s', d)``: ``s`` where a
goal was picked, ``a`` the goal the level is credited with (the goal proposed when it was
reached, else the one achieved: hindsight action), ``s'`` where its window ended. They
measure goals in reach thresholds, so one weight means the same on every env.

* **Plan consistency** (``LearnerConfig.consistency_weight``). A plan assumes its goal
  is reached exactly and asks the goal-picker again from the goal state; the agent asks
  from the state it really reached, somewhere within the thresholds. Where a window
  reached its goal, the term pulls the goal picked from ``s'`` towards the goal picked
  from the planned state (held fixed), so that the plan's next goal is the goal the
  agent will pursue.
* **Goals that lie ahead** (``LearnerConfig.lead_weight``, ``min_lead``). Where a
  "stay here" goal cannot be meant, a goal within ``min_lead`` thresholds of ``s`` says
  nothing: the term is the squared shortfall of its lead. Where it can, such goals stay
  free. ``LearnerConfig.lead_free`` says where that is: ``"still"``, where the world
  itself stood still during the window (``s'`` within ``min_lead`` thresholds of ``s``);
  ``"at_rest"``, where ``s`` is at rest by the env spec (its ``rest_dims``, the
  velocities, within their thresholds of 0); ``"none"``, nowhere, for envs where staying
  put is never the task (a hover is charged too). A goal reached at once ends its window
  after one step, in which the world barely moves, so ``"still"`` never charges a moving
  agent's "here, as I am" goals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class GoalGeometry:
    """How the top level's actions map onto its normalised input, per goal dim.

    A goal action's state part ``a[:, :-1]`` lies at ``a * scale + shift`` in the
    normalised input's goal dims ``dims``; a normalised difference there is
    ``* to_thr`` reach thresholds.
    """

    dims: torch.Tensor  #: (goal dims,) long: the goal dims' columns of the input
    scale: torch.Tensor
    shift: torch.Tensor
    to_thr: torch.Tensor
    rest: torch.Tensor  #: (rest dims,) long: positions in the goal dims of the env's rest dims
    rest_zero: torch.Tensor  #: (rest dims,) where 0 lies in the normalised input of each

    @classmethod
    def of(cls, dims, scale, shift, to_thr, rest=(), rest_zero=()) -> GoalGeometry:
        def f32(v):
            return torch.as_tensor(np.asarray(v, dtype=np.float32))
        def i64(v):
            return torch.as_tensor(np.asarray(v, dtype=np.int64).reshape(-1))
        return cls(i64(dims), f32(scale), f32(shift), f32(to_thr), i64(rest), f32(rest_zero).reshape(-1))

    def goal_input(self, action: torch.Tensor) -> torch.Tensor:
        """The goal dims of the normalised input at which ``action``'s goal state lies."""
        return action[:, :-1] * self.scale + self.shift

    def lead(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Per row: the largest distance in thresholds between two goal-dim inputs."""
        return ((x - y).abs() * self.to_thr).amax(dim=1)

    def at_rest(self, x: torch.Tensor) -> torch.Tensor:
        """Per row of goal-dim inputs: every rest dim within its threshold of 0 (never, for
        an env spec without rest dims)."""
        if self.rest.numel() == 0:
            return torch.zeros(x.shape[0], dtype=torch.bool)
        return ((x[:, self.rest] - self.rest_zero).abs() * self.to_thr[self.rest] < 1.0).all(dim=1)


def consistency(actor, geo: GoalGeometry, obs: torch.Tensor, act: torch.Tensor,
                nobs: torch.Tensor) -> torch.Tensor:
    """Mean squared gap, in thresholds (and normalised units for the desired reward),
    between the goal picked from the state reached and the goal picked from the planned
    state, over the batch's windows that reached their goal (0 if none did)."""
    planned = obs.clone()
    planned[:, geo.dims] = geo.goal_input(act)
    reached = geo.lead(nobs[:, geo.dims], planned[:, geo.dims]) < 1.0
    if not bool(reached.any()):
        return obs.new_zeros(())
    with torch.no_grad():
        target = actor(planned[reached])
    gap = actor(nobs[reached]) - target
    per_dim = torch.cat([gap[:, :-1] * geo.scale * geo.to_thr, gap[:, -1:]], dim=1)
    return per_dim.pow(2).sum(dim=1).mean()


def lead_shortfall(actor, geo: GoalGeometry, obs: torch.Tensor, nobs: torch.Tensor,
                   min_lead: float, free: str = "still") -> torch.Tensor:
    """Mean squared shortfall (thresholds) of the picked goal's lead below ``min_lead``,
    over the batch's rows where a "stay here" goal is not free (0 if there are none):
    ``free="still"``, rows whose world moved at least ``min_lead`` during the window;
    ``free="at_rest"``, rows whose state is not at rest (:meth:`GoalGeometry.at_rest`);
    ``free="none"``, every row."""
    here = obs[:, geo.dims]
    if free == "none":
        charged = torch.ones(len(here), dtype=torch.bool, device=here.device)
    elif free == "at_rest":
        charged = ~geo.at_rest(here)
    else:
        charged = geo.lead(nobs[:, geo.dims], here) >= min_lead
    if not bool(charged.any()):
        return obs.new_zeros(())
    goal = geo.goal_input(actor(obs[charged]))
    return torch.relu(min_lead - geo.lead(goal, here[charged])).pow(2).mean()
