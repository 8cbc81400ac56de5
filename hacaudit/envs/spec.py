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

    def arrays(self) -> GoalSpace:
        """The goal box as numpy arrays, for the hot path."""
        if not self.complete:
            raise ConfigError(
                f"env {self.env_id!r}: the goal space is incomplete (goal dims, finite bounds and "
                "thresholds); hacaudit.envs.derive.complete_spec fills it in"
            )
        return GoalSpace(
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
class GoalSpace:
    """:class:`EnvSpec`'s goal box as arrays."""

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
        g = np.asarray(goal_states, dtype=np.float64)
        if self.rest_dims.size == 0:
            return np.zeros(g.shape[:-1], dtype=bool)
        r = self.rest_dims
        return np.all(np.abs(g[..., r]) < self.thresholds[r], axis=-1)

    def ends_episode(self, goal_states: np.ndarray) -> np.ndarray:
        """Per row of goal states: whether it lies in the env's terminal box."""
        g = np.asarray(goal_states, dtype=np.float64)
        if self.terminal_low is None or self.terminal_high is None:
            return np.zeros(g.shape[:-1], dtype=bool)
        return np.all((g >= self.terminal_low) & (g <= self.terminal_high), axis=-1)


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
    terminal_low=(0.45, -0.07),  # the flag: the episode ends at x >= 0.45
    terminal_high=(0.5, 0.07),
    rest_dims=(1,),  # the velocity
)

# LunarLander: the paper's thresholds, but a goal box around the states a flight visits
# (x beyond +-1 ends the episode; the heuristic teacher's states lie well inside, and 99% of
# a learning agent's). The paper's box, [-2,-5,-3,-3,-5,-5,0,0]..[2,5,3,3,5,5,1,1], is 3-6x
# wider in y and the velocities: a goal's y then has to be given to 1/50 of its range, which
# the top level does not learn (measured: y and vy were the dims its goals missed most).
LUNAR_LANDER = EnvSpec(
    env_id="LunarLander-v3",
    env_kwargs={"continuous": True},
    goal_dims=(0, 1, 2, 3, 4, 5, 6, 7),
    goal_low=(-1.0, -0.2, -2.0, -2.0, -1.5, -2.0, 0.0, 0.0),
    goal_high=(1.0, 1.6, 2.0, 1.0, 1.5, 2.0, 1.0, 1.0),
    thresholds=(0.2, 0.1, 0.2, 0.1, 0.3, 0.5, 1.0, 1.0),
    # Desired rewards for goals of H = 10 steps (config.ENV_DEFAULTS): the teacher's windows
    # collect -19..+36 (5-95%: -14..+36), a crash about -100 and a landing +100, so goals
    # ask for -200..+100. The paper's [-1000, 200] (for H = 40) left the top level asking
    # for up to +200 in 10 steps, and 27% of its goals missed on the reward alone.
    reward_low=-200.0,
    reward_high=100.0,
    reward_scale=0.01,
    solved_return=200.0,
    end_goal=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
    # landed: both legs down, low, slow and level (the env ends an episode once the lander
    # comes to rest)
    terminal_low=(-1.0, -0.2, -0.1, -0.1, -0.2, -0.5, 0.5, 0.5),
    terminal_high=(1.0, 0.2, 0.1, 0.1, 0.2, 0.5, 1.0, 1.0),
    rest_dims=(2, 3, 5),  # the velocities and the angular velocity
)

# Pendulum: no end goal and no terminal state; every episode is 200 steps. A goal is a
# full observation (cos, sin, angular velocity): the angle needs both cos and sin, and a
# swing-up is planned through speeds as much as through angles. Per-step rewards are in
# [-16.3, 0], so a 20-step window collects at least -326: reward_low = -400 covers H <= 24.
# The goal box of cos and sin is [-1.5, 1.5], wider than the [-1, 1] they can take: the
# top policy's tanh output would otherwise have to saturate to ask for the upright state
# (cos = 1), and the actor's pre-activation penalty keeps it from doing so. With [-1, 1]
# (seed 0, 60k steps) the cos of only 14.9% of the goals was reached (sin: 96.7%, speed:
# 99.2%), and reach was 12.5%; with [-1.5, 1.5] it was 99.6%
# (both with bc_weight 5 at the top and 1 at the bottom, 30 evaluation episodes).
# Goals beyond +-1.15 could never be reached; the top level clones the teacher's goals
# (config.ENV_DEFAULTS), which lie inside [-1, 1].
# Solved return -200: gymnasium gives none (its reward_threshold is None). The heuristic
# teacher scores about -160 over evaluation seeds 1,000,000.. and a random policy about
# -1200; -200 takes a swing-up within a few seconds that then balances,
# in the mean over the evaluation episodes.
PENDULUM = EnvSpec(
    env_id="Pendulum-v1",
    goal_dims=(0, 1, 2),
    goal_low=(-1.5, -1.5, -8.0),
    goal_high=(1.5, 1.5, 8.0),
    thresholds=(0.15, 0.15, 1.0),
    reward_low=-400.0,
    reward_high=0.0,
    reward_scale=0.1,
    solved_return=-200.0,
    end_goal=None,
)

BUILTIN: dict[str, EnvSpec] = {s.env_id: s for s in (MOUNTAIN_CAR, LUNAR_LANDER, PENDULUM)}
ALIASES = {"LunarLanderContinuous-v3": "LunarLander-v3"}


def builtin_spec(env_id: str) -> EnvSpec:
    """The built-in spec of ``env_id``, or a ConfigError that lists the known ones."""
    env_id = ALIASES.get(env_id, env_id)
    try:
        return BUILTIN[env_id]
    except KeyError:
        known = ", ".join(sorted(BUILTIN))
        raise ConfigError(f"unknown env {env_id!r}: built-in envs are {known}") from None


def spec_for(env_id: str) -> EnvSpec:
    """The built-in spec of ``env_id``, else a spec whose goal space is derived when the env is made."""
    env_id = ALIASES.get(env_id, env_id)
    if env_id in BUILTIN:
        return BUILTIN[env_id]
    return EnvSpec(env_id=env_id)


def with_overrides(spec: EnvSpec, **changes: Any) -> EnvSpec:
    """A copy of ``spec`` with fields replaced (validated again)."""
    return replace(spec, **changes)


def spec_from_arg(arg: str) -> EnvSpec:
    """The spec an ``--env`` argument names: an env id, or a ``module:factory`` of your own.

    ``module:Name-v0`` is also how gymnasium names an env that ``module`` registers on
    import, so a string with a colon is read two ways, in this order: gymnasium's
    registry (import ``module``, then look ``Name-v0`` up), then a factory (the
    attribute ``factory`` of ``module``, called as an env's ``entry_point``). When
    neither reading works, the :class:`ConfigError` says why for both.
    """
    arg = arg.strip()
    module_name, sep, rest = arg.partition(":")
    if not sep:
        return spec_for(arg)
    registry_why = _registered(module_name, rest)
    if registry_why is None:
        return EnvSpec(env_id=arg)
    from hacaudit.envs.entry_points import load_object

    try:
        factory = load_object(arg, "env factory")
    except ConfigError as e:
        factory_why = str(e)
    else:
        if callable(factory):
            return EnvSpec(env_id=arg, entry_point=arg)
        factory_why = f"env factory {arg!r} is not callable"
    raise ConfigError(f"--env {arg!r} is neither a gymnasium env ({registry_why}) "
                      f"nor a module:factory ({factory_why})")


def _registered(module_name: str, env_id: str) -> str | None:
    """``None`` when importing ``module_name`` registers ``env_id`` with gymnasium, else why not."""
    import importlib

    import gymnasium

    if not module_name or not env_id:
        return "an id looks like module:Name-v0"
    try:
        importlib.import_module(module_name)
    except Exception as e:  # ImportError, or the module raised while importing
        return f"cannot import module {module_name!r}: {type(e).__name__}"
    try:
        gymnasium.spec(env_id)
    except gymnasium.error.Error:
        return f"module {module_name!r} registers no env {env_id!r}"
    return None
