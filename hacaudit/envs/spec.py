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

from hacaudit.errors import ConfigError


@dataclass(frozen=True)
class EnvSpec:
    """Goal space and scales of one gymnasium env."""

    env_id: str
    """Registered gymnasium id."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for ``gymnasium.make``."""
    goal_dims: tuple[int, ...] = ()
    """Observation indices that form a goal state."""
    goal_low: tuple[float, ...] = ()
    """Lower bound of each goal dim (the top policy's output box)."""
    goal_high: tuple[float, ...] = ()
    """Upper bound of each goal dim."""
    thresholds: tuple[float, ...] = ()
    """A goal dim is reached when ``|s_i - g_i| < threshold_i``."""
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

    def __post_init__(self) -> None:
        n = len(self.goal_dims)
        if n == 0:
            raise ConfigError(f"env {self.env_id!r}: goal_dims is empty")
        for name in ("goal_low", "goal_high", "thresholds"):
            if len(getattr(self, name)) != n:
                raise ConfigError(
                    f"env {self.env_id!r}: {name} has {len(getattr(self, name))} values, "
                    f"goal_dims has {n}"
                )
        if any(lo >= hi for lo, hi in zip(self.goal_low, self.goal_high)):
            raise ConfigError(f"env {self.env_id!r}: every goal_low must be below goal_high")
        if any(t <= 0 for t in self.thresholds):
            raise ConfigError(f"env {self.env_id!r}: thresholds must be positive")
        if self.reward_low >= self.reward_high:
            raise ConfigError(f"env {self.env_id!r}: reward_low must be below reward_high")
        if self.reward_scale <= 0:
            raise ConfigError(f"env {self.env_id!r}: reward_scale must be positive")

    @property
    def n_goal_dims(self) -> int:
        return len(self.goal_dims)

    def arrays(self) -> GoalSpace:
        """The goal box as numpy arrays, for the hot path."""
        return GoalSpace(
            dims=np.asarray(self.goal_dims, dtype=np.int64),
            low=np.asarray(self.goal_low, dtype=np.float64),
            high=np.asarray(self.goal_high, dtype=np.float64),
            thresholds=np.asarray(self.thresholds, dtype=np.float64),
            reward_low=float(self.reward_low),
            reward_high=float(self.reward_high),
        )


@dataclass(frozen=True)
class GoalSpace:
    """:class:`EnvSpec`'s goal box as arrays."""

    dims: np.ndarray
    low: np.ndarray
    high: np.ndarray
    thresholds: np.ndarray
    reward_low: float
    reward_high: float


# The flag is at x = 0.45 and the episode ends there, so a goal further right could
# never be reached; 0.5 (one threshold past the flag) is reached by arriving at it.
MOUNTAIN_CAR = EnvSpec(
    env_id="MountainCarContinuous-v0",
    goal_dims=(0, 1),
    goal_low=(-1.2, -0.07),
    goal_high=(0.5, 0.07),
    thresholds=(0.05, 0.05),
    reward_low=-10.0,
    reward_high=10.0,
    reward_scale=1.0,
    solved_return=90.0,
    end_goal=(0.48, 0.04),
)

LUNAR_LANDER = EnvSpec(
    env_id="LunarLander-v3",
    env_kwargs={"continuous": True},
    goal_dims=(0, 1, 2, 3, 4, 5, 6, 7),
    goal_low=(-2.0, -5.0, -3.0, -3.0, -5.0, -5.0, 0.0, 0.0),
    goal_high=(2.0, 5.0, 3.0, 3.0, 5.0, 5.0, 1.0, 1.0),
    thresholds=(0.2, 0.1, 0.2, 0.1, 0.3, 0.5, 1.0, 1.0),
    reward_low=-1000.0,
    reward_high=200.0,
    reward_scale=0.01,
    solved_return=200.0,
    end_goal=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
)

BUILTIN: dict[str, EnvSpec] = {s.env_id: s for s in (MOUNTAIN_CAR, LUNAR_LANDER)}
ALIASES = {"LunarLanderContinuous-v3": "LunarLander-v3"}


def builtin_spec(env_id: str) -> EnvSpec:
    """The built-in spec of ``env_id``, or a ConfigError that lists the known ones."""
    env_id = ALIASES.get(env_id, env_id)
    try:
        return BUILTIN[env_id]
    except KeyError:
        known = ", ".join(sorted(BUILTIN))
        raise ConfigError(f"unknown env {env_id!r}: built-in envs are {known}") from None


def with_overrides(spec: EnvSpec, **changes: Any) -> EnvSpec:
    """A copy of ``spec`` with fields replaced (validated again)."""
    return replace(spec, **changes)
