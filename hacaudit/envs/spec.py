"""What hacaudit must know about an environment to set goals in it.

An :class:`EnvSpec` is configuration, not code: a new env with Box spaces needs
a new spec (which observation dims form a goal, their bounds and reach
thresholds, the desired-reward box, the reward scale), nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hacaudit.envs.goals import at_rest, in_box
from hacaudit.errors import ConfigError


@dataclass(frozen=True)
class EnvSpec:
    """Goal space and scales of one gymnasium env."""

    env_id: str
    """Registered gymnasium id, or any name for an env made by ``entry_point``."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for ``gymnasium.make`` (or for the ``entry_point`` factory)."""
    goal_dims: tuple[int, ...] = ()
    """Observation indices that form a goal state (empty: every observation dim)."""
    goal_low: tuple[float, ...] = ()
    """Lower bound of each goal dim, the top policy's output box (empty or inf: derived)."""
    goal_high: tuple[float, ...] = ()
    """Upper bound of each goal dim (empty or inf: derived)."""
    thresholds: tuple[float, ...] = ()
    """A goal dim is reached when ``|s_i - g_i| < threshold_i`` (empty: 5% of each range)."""
    reward_low: float = -10.0
    """Lowest desired reward a goal may ask for, in env reward units."""
    reward_high: float = 10.0
    """Highest desired reward a goal may ask for, in env reward units."""
    reward_scale: float = 1.0
    """Env rewards are multiplied by this before they reach a critic."""
    solved_return: float = math.inf
    """Mean evaluation return at which the env counts as solved."""
    end_goal: tuple[float, ...] | None = None
    """End-goal state for the original HAC baseline (goal dims only)."""
    terminal_low: tuple[float, ...] = ()
    """With ``terminal_high``: a box over the goal dims whose states end the episode (the
    flag in MountainCar, landed in LunarLander). A plan ends at a goal inside it: the
    agent's intended future stops where its episode would (empty: no such region)."""
    terminal_high: tuple[float, ...] = ()
    """Upper corner of the terminal box (see ``terminal_low``)."""
    rest_dims: tuple[int, ...] = ()
    """Positions in the goal (0-based, into ``goal_dims``) that are zero when the state is at
    rest (velocities). A goal within the thresholds of the state it was asked from, with
    these within their thresholds of 0, is a fixed point (Appendix E) (empty: none)."""
    entry_point: str = ""
    """``module:factory`` that makes the env, called with ``env_kwargs`` instead of
    ``gymnasium.make`` (empty: ``env_id`` is a registered gymnasium id)."""

    def __post_init__(self) -> None:
        if not self.env_id:
            raise ConfigError("env.env_id must not be empty")
        if self.entry_point and ":" not in self.entry_point:
            raise ConfigError(f"env.entry_point {self.entry_point!r} must look like module:factory")
        if len(set(self.goal_dims)) != len(self.goal_dims) or any(d < 0 for d in self.goal_dims):
            raise ConfigError(f"env {self.env_id!r}: goal_dims must be distinct non-negative indices")
        n = len(self.goal_dims)
        for name in ("goal_low", "goal_high", "thresholds"):
            k = len(getattr(self, name))
            if k and (k != n or n == 0):
                raise ConfigError(f"env {self.env_id!r}: {name} has {k} values, goal_dims has {n}")
        if len(self.terminal_low) != len(self.terminal_high) or (
            self.terminal_low and len(self.terminal_low) != n
        ):
            raise ConfigError(f"env {self.env_id!r}: terminal_low and terminal_high need one value "
                              f"per goal dim ({n}), or none")
        if any(not 0 <= i < n for i in self.rest_dims) or len(set(self.rest_dims)) != len(self.rest_dims):
            raise ConfigError(f"env {self.env_id!r}: rest_dims must be distinct positions in goal_dims")
        if any(lo > hi for lo, hi in zip(self.terminal_low, self.terminal_high)):
            raise ConfigError(f"env {self.env_id!r}: every terminal_low must be <= terminal_high")
        if self.goal_low and self.goal_high and any(
            lo >= hi for lo, hi in zip(self.goal_low, self.goal_high)
        ):
            raise ConfigError(f"env {self.env_id!r}: every goal_low must be below goal_high")
        if any(not t > 0 or math.isinf(t) for t in self.thresholds):
            raise ConfigError(f"env {self.env_id!r}: thresholds must be positive and finite")
        if self.reward_low >= self.reward_high:
            raise ConfigError(f"env {self.env_id!r}: reward_low must be below reward_high")
        if self.reward_scale <= 0:
            raise ConfigError(f"env {self.env_id!r}: reward_scale must be positive")

    @property
    def n_goal_dims(self) -> int:
        return len(self.goal_dims)

    @property
    def complete(self) -> bool:
        """Every goal dim has finite bounds and a threshold (nothing is left to derive)."""
        n = len(self.goal_dims)
        return (
            n > 0 and len(self.goal_low) == len(self.goal_high) == len(self.thresholds) == n
            and all(math.isfinite(v) for v in self.goal_low + self.goal_high)
        )

    def arrays(self) -> GoalBox:
        """The goal box as numpy arrays, for the hot path (:class:`GoalBox`)."""
        if not self.complete:
            raise ConfigError(
                f"env {self.env_id!r}: the goal space is incomplete (goal dims, finite bounds and "
                "thresholds); hacaudit.envs.derive.complete_spec fills it in"
            )
        return GoalBox(
            dims=np.asarray(self.goal_dims, dtype=np.int64),
            low=np.asarray(self.goal_low, dtype=np.float64),
            high=np.asarray(self.goal_high, dtype=np.float64),
            thresholds=np.asarray(self.thresholds, dtype=np.float64),
            reward_low=float(self.reward_low),
            reward_high=float(self.reward_high),
            terminal_low=np.asarray(self.terminal_low, dtype=np.float64) if self.terminal_low else None,
            terminal_high=np.asarray(self.terminal_high, dtype=np.float64) if self.terminal_high else None,
            rest_dims=np.asarray(self.rest_dims, dtype=np.int64),
        )


@dataclass(frozen=True)
class GoalBox:
    """:class:`EnvSpec`'s goal box as arrays: the goal dims, the box the top level's goals lie in
    and their reward range, the reach thresholds, the terminal box and the rest dims.

    What the agent sets goals in; not the log's :class:`hacaudit.goal_space.GoalSpace` (what a
    goal is in a log, for the audit), which is built from the config."""

    dims: np.ndarray
    low: np.ndarray
    high: np.ndarray
    thresholds: np.ndarray
    reward_low: float
    reward_high: float
    terminal_low: np.ndarray | None = None
    terminal_high: np.ndarray | None = None
    rest_dims: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def at_rest(self, goal_states: np.ndarray) -> np.ndarray:
        """Per row of goal states: whether its rest dims are within their thresholds of 0."""
        return at_rest(goal_states, self.rest_dims, self.thresholds)

    def ends_episode(self, goal_states: np.ndarray) -> np.ndarray:
        """Per row of goal states: whether it lies in the env's terminal box."""
        return in_box(goal_states, self.terminal_low, self.terminal_high)


def with_overrides(spec: EnvSpec, **changes: Any) -> EnvSpec:
    """A copy of ``spec`` with fields replaced (validated again)."""
    return replace(spec, **changes)
