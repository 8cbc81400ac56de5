"""The goal space of a log (schema 1.6): what a goal is, as a typed part of ``RunStarted``.

:class:`GoalSpace` is re-exported by :mod:`hacaudit.events` and by the public recording API
(:mod:`hacaudit.recording.api`). docs/log_format.md gives its fields for writers of logs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True, eq=False)
class GoalSpace:
    """What a goal is in a log (schema 1.6): a typed part of :class:`RunStarted`.

    The audit takes the reach test, H, the rest dims and the terminal region from here
    (docs/log_format.md). Arrays are in the env's own units.
    """

    env_id: str
    observation_low: np.ndarray  #: one value per observation dim (-inf where unbounded)
    observation_high: np.ndarray  #: (+inf where unbounded)
    goal_dims: tuple[int, ...]  #: observation dims that make up a goal state, in goal order
    goal_dim_names: tuple[str, ...]  #: a name per goal dim (may be empty)
    thresholds: np.ndarray  #: per goal dim: reached when |s_i - g_i| < threshold_i
    horizons: tuple[int, ...]  #: per goal-setting level, top first: env steps a goal may take (H)
    reward_goals: bool  #: goals carry a minimum reward; False: state-only goals
    rest_dims: tuple[int, ...] = ()  #: positions in goal_dims that are 0 at rest (velocities)
    terminal_low: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: terminal box (empty: none)
    terminal_high: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def H(self) -> int | None:
        """Env steps a top-level goal may take (``horizons[0]``), or None when not given."""
        return int(self.horizons[0]) if self.horizons else None

    def differences(self, other: GoalSpace) -> tuple[str, ...]:
        """The fields that decide what a figure means and that differ from ``other``'s: env id,
        goal dims, thresholds, horizons (H), reward goals, in that order (empty: one goal space).

        >>> a = GoalSpace("E", np.zeros(2), np.ones(2), (0, 1), (), np.array([0.05, 0.05]), (20,), True)
        >>> a.differences(dataclasses.replace(a, thresholds=np.array([0.01, 0.02]), horizons=(10,)))
        ('thresholds', 'horizons')
        """
        out = []
        for name in COMPARED_FIELDS:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                same = np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
            else:
                same = tuple(a) == tuple(b) if isinstance(a, tuple) else a == b
            if not same:
                out.append(name)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GoalSpace):
            return NotImplemented
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if np.shape(a) != np.shape(b) or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]  # holds arrays: compared by value, not hashed


#: The :class:`GoalSpace` fields that make two logs' figures comparable (``compare``,
#: ``check --baseline``): two logs whose spaces differ in any of them measure different things.
COMPARED_FIELDS = ("env_id", "goal_dims", "thresholds", "horizons", "reward_goals")


__all__ = ["COMPARED_FIELDS", "GoalSpace"]
