"""A plan from a given state, straight from a checkpoint: the paper's central promise."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.config import TrainConfig
from hacaudit.errors import ConfigError
from hacaudit.events import PlanEnd
from hacaudit.persist.checkpoint import load_checkpoint


@dataclass(frozen=True)
class Explanation:
    state: list[float]
    goal_states: list[list[float]]
    goal_rewards: list[float]
    stop: str  #: why the plan ended


def parse_state(text: str) -> np.ndarray:
    """``"-0.5, 0.0"`` -> array; a ConfigError naming the bad part otherwise."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise ConfigError(f"a state must be comma-separated numbers, not {text!r}") from None
    if not values or not np.all(np.isfinite(values)):
        raise ConfigError(f"a state must be finite numbers, not {text!r}")
    return np.array(values)


#: The most goals a plan from ``explain`` may have (a plan is far shorter: it stops when it
#: stabilises, or at the env's terminal region).
MAX_GOALS = 10_000


def _check_in_box(state: np.ndarray, low: np.ndarray, high: np.ndarray, env_id: str) -> None:
    """A :class:`ConfigError` naming the first value of ``state`` outside the observation box:
    the agent never saw such a state, so its plan from there explains nothing."""
    outside = np.flatnonzero((state < low) | (state > high))
    if outside.size:
        i = int(outside[0])
        raise ConfigError(f"the state is outside {env_id}'s observation box: value {i} is {state[i]:g}, "
                          f"the box is [{low[i]:g}, {high[i]:g}] there")


_END_TEXT = {
    PlanEnd.FIXED_POINT: "stopped: a fixed point, the agent means to stay there (Appendix E)",
    PlanEnd.ENDS_EPISODE: "stopped: the last goal ends the episode (the env's terminal region)",
    PlanEnd.FIXED_K: "stopped: the number of goals asked for",
    PlanEnd.MAX_GOALS: "stopped: goal limit",
}


def explain_state(
    checkpoint: Path, state: np.ndarray, max_goals: int, stop_when_stable: bool = True
) -> tuple[Explanation, TrainConfig]:
    """Load the agent of ``checkpoint`` and plan from ``state``. No env step is taken."""
    from hacaudit.runs.setup import new_agent

    if not 0 < max_goals <= MAX_GOALS:
        raise ConfigError(f"the number of goals (--goals) must be from 1 to {MAX_GOALS:,}, not {max_goals}")
    cfg, ckpt = load_checkpoint(checkpoint)
    shapes = ckpt["shapes"]
    if len(state) != len(shapes["obs_low"]):
        raise ConfigError(f"the state has {len(state)} values; {cfg.env.env_id} observations have {len(shapes['obs_low'])}")
    _check_in_box(state, np.asarray(shapes["obs_low"], float), np.asarray(shapes["obs_high"], float),
                  cfg.env.env_id)
    agent = new_agent(cfg, shapes["obs_low"], shapes["obs_high"], shapes["act_low"], shapes["act_high"],
                       np.random.default_rng(0))
    agent.load_state_dict(ckpt["agent"])
    plan = agent.plan(state, max_goals, stop_when_stable)
    stop = _END_TEXT.get(plan.end, "stopped: goal limit")
    return Explanation(state.tolist(), plan.goal_states.tolist(), plan.goal_rewards.tolist(), stop), cfg


def explain_with_picker(spec: str, log_path: Path, state: np.ndarray, max_goals: int,
                        stop_when_stable: bool = True):
    """``hacaudit explain LOG --picker module:factory``: the plan of an outside agent's goal picker
    from ``state``, in the log's goal space (:mod:`hacaudit.runs.picker`); the same
    :class:`Explanation` as a checkpoint's, and a config-like object (``env.env_id``, ``env.goal_dims``)."""
    from hacaudit.runs.picker import picker_for_log

    if max_goals <= 0:
        raise ConfigError(f"the number of goals must be positive, not {max_goals}")
    agent, cfg = picker_for_log(spec, log_path)
    n = agent.obs_low.size
    if n and len(state) != n:
        raise ConfigError(f"the state has {len(state)} values; the log's observations have {n}")
    plan = agent.plan(np.asarray(state, dtype=np.float64), max_goals, stop_when_stable)
    stop = _END_TEXT.get(plan.end, "stopped: goal limit")
    return Explanation(np.asarray(state, dtype=np.float64).tolist(), plan.goal_states.tolist(),
                       plan.goal_rewards.tolist(), stop), cfg
