"""The two-level goal-producing agent: what it sees, what it outputs, and its plans.

* Top policy (goal picker): state -> goal = (goal state, minimum reward), inside
  the env's goal box. It gets no end goal.
* Bottom policy (goal reacher): (state, goal state, reward still to collect) ->
  env action.

Networks work in normalised units: every input in about [-1, 1], every output in
[-1, 1]. This class owns the conversions, so the trainer and the planner deal
only in env units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hacaudit.agent.learner import Learner
from hacaudit.agent.plan_terms import GoalGeometry
from hacaudit.config import HACConfig
from hacaudit.envs.goals import plan_end, scaled_distance
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError
from hacaudit.events import PlanEnd, PlanStop


@dataclass(frozen=True)
class Goal:
    """A goal in env units."""

    state: np.ndarray
    reward: float


@dataclass(frozen=True)
class PlanResult:
    goal_states: np.ndarray  #: (n, goal dims)
    goal_rewards: np.ndarray  #: (n,)
    stop: PlanStop  #: STABILISED when the plan ended at a fixed point, else MAX_GOALS
    end: PlanEnd = PlanEnd.UNKNOWN  #: how the plan ended


def _finite_box(low: np.ndarray, high: np.ndarray, fallback_low, fallback_high):
    """Centre and half-width of a box, falling back where the space is unbounded."""
    low = np.where(np.isfinite(low), low, fallback_low)
    high = np.where(np.isfinite(high), high, fallback_high)
    centre = (high + low) / 2.0
    half = np.maximum((high - low) / 2.0, 1e-8)
    return centre, half


class HierarchicalAgent:
    """Both levels' learners plus the unit conversions between env and networks."""

    #: its goals carry a minimum reward to collect (the log's ``GoalSpace.reward_goals``)
    reward_goals = True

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
        self.spec = spec
        self.hac = hac
        gs = spec.arrays()
        self.goal = gs
        self.dims = gs.dims
        self.obs_low = np.asarray(obs_low, dtype=np.float64)
        self.obs_high = np.asarray(obs_high, dtype=np.float64)
        self.act_low = np.asarray(act_low, dtype=np.float64)
        self.act_high = np.asarray(act_high, dtype=np.float64)
        n_obs = len(self.obs_low)
        # Observation normalisation: the observation space where it is bounded,
        # the goal box for goal dims where it is not, else unit scale.
        fb_low = -np.ones(n_obs)
        fb_high = np.ones(n_obs)
        fb_low[gs.dims], fb_high[gs.dims] = gs.low, gs.high
        self.obs_centre, self.obs_half = _finite_box(self.obs_low, self.obs_high, fb_low, fb_high)
        if hac.state_half_width:
            if len(hac.state_half_width) != n_obs:
                raise ConfigError(
                    f"hac.state_half_width has {len(hac.state_half_width)} values, the observation has {n_obs} dims"
                )
            self.obs_half = np.asarray(hac.state_half_width, dtype=np.float64)
        self.goal_centre, self.goal_half = _finite_box(gs.low, gs.high, gs.low, gs.high)
        # The bottom level's unit of goal - state: the goal box, or k reach thresholds.
        k = hac.goal_offset_thresholds
        self.offset_unit = k * gs.thresholds if k > 0 else self.goal_half
        self.reward_centre = (gs.reward_high + gs.reward_low) / 2.0
        self.reward_half = (gs.reward_high - gs.reward_low) / 2.0
        self.act_centre = (self.act_high + self.act_low) / 2.0
        self.act_half = (self.act_high - self.act_low) / 2.0

        self._make_learners(n_obs, len(gs.dims), rng)

    def _make_learners(self, n_obs: int, n_goal: int, rng: np.random.Generator) -> None:
        """Both levels' learners; a goal is (goal state, minimum reward)."""
        hac = self.hac
        self.top_in = n_obs
        self.top_out = n_goal + 1
        self.bottom_in = n_obs + n_goal + 1
        self.bottom_out = len(self.act_low)
        noise = np.zeros(n_obs)  # the smoothness term's input noise: goal dims, in thresholds
        noise[self.dims] = hac.top.smooth_noise * self.goal.thresholds / self.obs_half[self.dims]
        rest = self.goal.rest_dims
        geometry = GoalGeometry.of(self.dims, *self._goal_map(), rest=rest,
                                   rest_zero=-self.obs_centre[self.dims][rest] / self.obs_half[self.dims][rest])
        self.top = Learner(self.top_in, self.top_out, hac.top, rng, input_noise=noise, geometry=geometry)
        self.bottom = Learner(
            self.bottom_in, self.bottom_out, hac.bottom, rng, q_low=-float(hac.H), q_high=0.0
        )

    # ---- unit conversions -------------------------------------------------

    def _goal_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(scale, shift, to_thr)``: a goal action's state part lies at ``a * scale + shift``
        in the normalised input's goal dims, and a normalised difference there is
        ``* to_thr`` reach thresholds."""
        d = self.dims
        return (self.goal_half / self.obs_half[d], (self.goal_centre - self.obs_centre[d]) / self.obs_half[d],
                self.obs_half[d] / self.goal.thresholds)

    def top_input(self, state: np.ndarray) -> np.ndarray:
        return (state - self.obs_centre) / self.obs_half

    def bottom_input(self, state: np.ndarray, goal_state: np.ndarray, remaining: float) -> np.ndarray:
        """Normalised state, goal offset from the state's goal dims, reward still to collect."""
        offset = (goal_state - state[self.dims]) / self.offset_unit
        rem = remaining / self.reward_half
        return np.concatenate([(state - self.obs_centre) / self.obs_half, offset, [rem]])

    def bottom_inputs(self, states: np.ndarray, goal_state: np.ndarray, remaining: np.ndarray) -> np.ndarray:
        """:meth:`bottom_input` for a batch of states sharing one goal state."""
        offset = (goal_state[None, :] - states[:, self.dims]) / self.offset_unit
        rem = (remaining / self.reward_half)[:, None]
        return np.concatenate([(states - self.obs_centre) / self.obs_half, offset, rem], axis=1)

    def goal_from_action(self, a: np.ndarray) -> Goal:
        a = np.clip(a, -1.0, 1.0)
        state = self.goal_centre + a[:-1] * self.goal_half
        reward = self.reward_centre + float(a[-1]) * self.reward_half
        return Goal(state, reward)

    def action_from_goal(self, goal_state: np.ndarray, goal_reward: float) -> np.ndarray:
        a = np.empty(self.top_out)
        a[:-1] = (goal_state - self.goal_centre) / self.goal_half
        a[-1] = (goal_reward - self.reward_centre) / self.reward_half
        return np.clip(a, -1.0, 1.0)

    def env_action(self, a: np.ndarray) -> np.ndarray:
        return self.act_centre + np.clip(a, -1.0, 1.0) * self.act_half

    def norm_env_action(self, action: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(action, dtype=np.float64) - self.act_centre) / self.act_half, -1, 1)

    def clip_goal(self, goal_state: np.ndarray, goal_reward: float) -> Goal:
        gs = self.goal
        return Goal(
            np.clip(goal_state, gs.low, gs.high),
            float(min(max(goal_reward, gs.reward_low), gs.reward_high)),
        )

    # ---- acting -----------------------------------------------------------

    def propose(self, state: np.ndarray, noise: float = 0.0, rng: np.random.Generator | None = None) -> Goal:
        """The top policy's goal from ``state``; exploring (see :meth:`Learner.explore`) when
        ``noise`` > 0 and an ``rng`` is given."""
        x = self.top_input(state)
        a = self.top.explore(x, noise, rng) if noise > 0 and rng is not None else self.top.act(x)
        return Goal(self.goal_centre + a[:-1] * self.goal_half, self.reward_centre + float(a[-1]) * self.reward_half)

    def act(
        self,
        state: np.ndarray,
        goal: Goal,
        remaining: float,
        noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """The bottom policy's normalised action (in [-1, 1])."""
        x = self.bottom_input(state, goal.state, remaining)
        return self.bottom.explore(x, noise, rng) if noise > 0 and rng is not None else self.bottom.act(x)

    def plan(self, state: np.ndarray, max_goals: int, stop_when_stable: bool = True) -> PlanResult:
        """The agent's intended future from ``state``, without touching the env.

        Query the top policy, assume its goal state is reached (goal dims of the
        state replaced, the others kept), query again, up to ``max_goals`` times.
        With ``stop_when_stable``, a plan ends early, keeping the goal that ends it:

        * at a goal in the env spec's terminal box (``terminal_low`` .. ``terminal_high``:
          the flag, landed), since the episode would end there (:attr:`PlanEnd.ENDS_EPISODE`);
        * at a real fixed point (Appendix E, :attr:`PlanEnd.FIXED_POINT`): the goal lies
          within the reach thresholds of the state it was asked from, *and* either the
          env spec says that goal is at rest (its ``rest_dims``, the velocities, within
          their thresholds of 0) or the next query, from that goal, gives a goal within
          its thresholds again. One goal near the last is not enough: a falling lander
          asks for "about here" for a step while it still moves.

        Without it, every plan has ``max_goals`` goals (:attr:`PlanEnd.FIXED_K`, as in
        the paper's figures).
        """
        return self.plan_batch(np.asarray(state, dtype=np.float64)[None, :], max_goals, stop_when_stable)[0]

    def _query(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.top.act(x), (len(x), self.top_out))

    def plan_batch(self, states: np.ndarray, max_goals: int, stop_when_stable: bool = True) -> list[PlanResult]:
        """:meth:`plan` from each row of ``states`` at once: one policy call per plan depth.

        An evaluation logs a plan at every step; planning a whole episode's states
        together costs about as much as planning one of them alone.
        """
        # The loop runs in the actor's normalised units: a goal action maps onto the
        # goal dims of the normalised state by ``a * scale + shift``, and a
        # normalised difference onto threshold units by ``* to_thr``.
        d = self.dims
        scale, shift, to_thr = self._goal_map()
        x = self.top_input(np.asarray(states, dtype=np.float64).reshape(-1, self.top_in))
        n = len(x)
        acts = np.zeros((max_goals, n, self.top_out))
        lengths = np.full(n, max_goals)
        ends = np.full(n, int(PlanEnd.MAX_GOALS if stop_when_stable else PlanEnd.FIXED_K))
        rows = np.arange(n)  # the plans still growing
        for k in range(max_goals):
            if len(rows) == 0:
                break
            xr = x[rows]
            a = self._query(xr)
            acts[k, rows] = a
            xg = a[:, :-1] * scale + shift
            if stop_when_stable:
                why = self._plan_end(xr, xg, a, d, to_thr, scale, shift)
                done = why > 0
                lengths[rows[done]] = k + 1
                ends[rows[done]] = why[done]
                rows, xg = rows[~done], xg[~done]
            x[np.ix_(rows, d)] = xg
        out = []
        for i in range(n):
            a = acts[: lengths[i], i]
            end = PlanEnd(int(ends[i]))
            out.append(PlanResult(
                self.goal_centre + a[:, :-1] * self.goal_half,
                self.reward_centre + a[:, -1] * self.reward_half,
                PlanStop.STABILISED if end == PlanEnd.FIXED_POINT else PlanStop.MAX_GOALS,
                end,
            ))
        return out

    def _plan_end(self, xr, xg, a, d, to_thr, scale, shift) -> np.ndarray:
        """Per plan: the :class:`PlanEnd` its newest goal ends it with, or 0 to go on."""
        goals = self.goal_centre + a[:, :-1] * self.goal_half
        near = scaled_distance(xg, xr[:, d], to_thr) < 1.0
        rest = self.goal.at_rest(goals)  # "stay here" where the spec says it is at rest
        repeats = np.zeros(len(xr), dtype=bool)
        check = near & ~rest
        if check.any():  # elsewhere a fixed point only if the next query repeats the goal too
            xn = xr[check].copy()
            xn[:, d] = xg[check]
            again = self._query(xn)[:, :-1] * scale + shift
            repeats[np.flatnonzero(check)] = scaled_distance(again, xg[check], to_thr) < 1.0
        return plan_end(near, rest, repeats, self.goal.ends_episode(goals))

    # ---- persistence ------------------------------------------------------

    def state_dict(self, training: bool = True) -> dict:
        """Both levels' :meth:`Learner.state_dict`."""
        return {"top": self.top.state_dict(training), "bottom": self.bottom.state_dict(training)}

    def load_state_dict(self, state: dict) -> None:
        self.top.load_state_dict(state["top"])
        self.bottom.load_state_dict(state["bottom"])
