"""Filling in the goal space of an env that has no built-in spec.

A spec may leave out its goal dims (then every observation dim is one), its
bounds (then the observation space's bounds are used) and its thresholds. Where
a bound is still infinite, it comes from a short seeded rollout: the minimum and
maximum seen over ``steps`` env steps of uniform random actions (and as many
more of the teacher's, when there is one), each side widened by 10% of the
range. Thresholds default to 5% of each goal dim's range. The reward box is
widened, if needed, to cover every reward the rollout collected over H steps or
fewer, so that the teacher's goals stay reachable.

The result is a complete :class:`EnvSpec`: it is what goes into the run's
config, so the log's ``RunStarted.config_json`` records the derived values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from hacaudit.envs.goals import reduce_reward
from hacaudit.envs.spec import EnvSpec
from hacaudit.errors import ConfigError

ROLLOUT_STEPS = 2000
WIDEN = 0.10
THRESHOLD_FRACTION = 0.05


@dataclasses.dataclass(frozen=True)
class Derived:
    """A completed spec and what was derived (empty when the spec was complete)."""

    spec: EnvSpec
    derived: tuple[str, ...] = ()
    rollout: str = ""

    def warning(self) -> str | None:
        """One line for stderr, or None when nothing was derived."""
        if not self.derived:
            return None
        how = f" from {self.rollout}" if self.rollout else ""
        return (f"env {self.spec.env_id!r} has no full goal space in its config: derived "
                f"{', '.join(self.derived)}{how} (recorded in the log's config; set them under "
                "[env] to choose them)")


def complete_spec(
    spec: EnvSpec,
    make_env: Callable[[], object],
    *,
    H: int,
    seed: int = 0,
    teacher: Callable[[np.ndarray], np.ndarray] | None = None,
    reduce_fraction: float = 0.5,
    steps: int = ROLLOUT_STEPS,
) -> Derived:
    """``spec`` with its goal dims, bounds and thresholds filled in (see the module doc)."""
    if spec.complete:
        return Derived(spec)
    env = make_env()
    obs_space = env.observation_space
    n_obs = int(np.prod(obs_space.shape))
    derived: list[str] = []
    dims = tuple(spec.goal_dims)
    if not dims:
        dims = tuple(range(n_obs))
        derived.append("goal_dims (every observation dim)")
    if max(dims) >= n_obs:
        raise ConfigError(f"goal_dims {dims} do not fit the {n_obs}-dim observation")
    space_low = _short(np.asarray(obs_space.low).reshape(-1)[list(dims)])
    space_high = _short(np.asarray(obs_space.high).reshape(-1)[list(dims)])
    low = np.asarray(spec.goal_low, dtype=np.float64) if spec.goal_low else space_low.copy()
    high = np.asarray(spec.goal_high, dtype=np.float64) if spec.goal_high else space_high.copy()
    if not spec.goal_low or not spec.goal_high:
        finite = np.isfinite(low) & np.isfinite(high)
        if finite.any():
            derived.append("bounds of the bounded dims from the observation space")
    unbounded = ~(np.isfinite(low) & np.isfinite(high))
    reward_low, reward_high = spec.reward_low, spec.reward_high
    rollout = ""
    seen_low, seen_high, win_low, win_high, n_steps = _rollout(env, dims, H, seed, teacher, steps)
    if unbounded.any():
        width = np.maximum(seen_high - seen_low, 1e-6)
        pad = np.where(seen_high - seen_low > 0, WIDEN * width,
                       np.maximum(WIDEN * np.abs(seen_high), 0.05))
        out_low = np.array([_round(v, floor=True, digits=3) for v in seen_low - pad])
        out_high = np.array([_round(v, floor=False, digits=3) for v in seen_high + pad])
        low = np.where(np.isfinite(low), low, out_low)
        high = np.where(np.isfinite(high), high, out_high)
        idx = [int(dims[i]) for i in np.flatnonzero(unbounded)]
        derived.append(f"bounds of unbounded dims {idx}")
        rollout = (f"a seeded {n_steps:,}-step rollout ({'random and teacher' if teacher else 'random'} "
                   f"actions; min..max widened by {WIDEN:.0%})")
    if np.any(low >= high):
        bad = [int(dims[i]) for i in np.flatnonzero(low >= high)]
        raise ConfigError(f"env {spec.env_id!r}: goal_low must be below goal_high (dims {bad})")
    if spec.thresholds:
        thresholds = tuple(float(t) for t in spec.thresholds)
    else:
        thresholds = tuple(float(f"{t:.3g}") for t in THRESHOLD_FRACTION * (high - low))
        derived.append(f"thresholds ({THRESHOLD_FRACTION:.0%} of each range)")
    # Teacher goals ask for reduce_reward(collected), clipped into the reward box: the box
    # must hold every H-step reward, or the teacher's own goals would count as missed.
    need_low = min(reduce_reward(win_low, reduce_fraction), win_low)
    need_high = max(win_high, 0.0)
    if need_low < reward_low or need_high > reward_high:
        span = max(need_high - need_low, 1.0)
        new_low = min(reward_low, need_low - WIDEN * span)
        new_high = max(reward_high, need_high + WIDEN * span)
        reward_low, reward_high = _round(new_low, floor=True), _round(new_high, floor=False)
        derived.append(f"reward box [{reward_low:g}, {reward_high:g}] (widened to the H-step rewards)")
        rollout = rollout or f"a seeded {n_steps:,}-step rollout"
    close = getattr(env, "close", None)
    if close is not None:
        close()
    out = dataclasses.replace(
        spec, goal_dims=dims, goal_low=tuple(float(v) for v in low),
        goal_high=tuple(float(v) for v in high), thresholds=thresholds,
        reward_low=float(reward_low), reward_high=float(reward_high),
    )
    return Derived(out, tuple(derived), rollout)


def _round(x: float, floor: bool, digits: int = 2) -> float:
    """``x`` rounded outwards (down or up) to ``digits`` significant digits: a readable config value."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    mag = 10.0 ** (math.floor(math.log10(abs(x))) - digits + 1)
    return float(f"{(math.floor if floor else math.ceil)(x / mag) * mag:.{digits + 3}g}")


def _short(values: np.ndarray) -> np.ndarray:
    """Space bounds as float64, written as briefly as their own dtype allows (float32 pi: 3.1415927)."""
    if values.dtype == np.float32:
        return np.array([float(str(v)) if np.isfinite(v) else float(v) for v in values], dtype=np.float64)
    return values.astype(np.float64)


def _rollout(env, dims, H, seed, teacher, steps):
    """Per goal dim min and max, and the min and max reward over windows of at most H steps."""
    rng = np.random.default_rng(seed)
    act = env.action_space
    a_low = np.where(np.isfinite(act.low), act.low, -1.0).astype(np.float64)
    a_high = np.where(np.isfinite(act.high), act.high, 1.0).astype(np.float64)
    actors = [lambda obs: rng.uniform(a_low, a_high)]
    if teacher is not None:
        actors.append(teacher)
    lo = np.full(len(dims), np.inf)
    hi = np.full(len(dims), -np.inf)
    win_low, win_high = math.inf, -math.inf
    total = 0
    for k, actor in enumerate(actors):
        n, episode = 0, 0
        while n < steps:
            obs, _ = env.reset(seed=seed + 7919 * k + episode)
            episode += 1
            rewards = []
            done = False
            while not done and n < steps:
                g = np.asarray(obs, dtype=np.float64).reshape(-1)[list(dims)]
                lo, hi = np.minimum(lo, g), np.maximum(hi, g)
                a = np.clip(np.asarray(actor(np.asarray(obs, dtype=np.float64)), dtype=np.float64),
                            act.low, act.high)
                obs, r, term, trunc, _ = env.step(a.astype(act.dtype).reshape(act.shape))
                rewards.append(float(r))
                done = bool(term or trunc)
                n += 1
            g = np.asarray(obs, dtype=np.float64).reshape(-1)[list(dims)]
            lo, hi = np.minimum(lo, g), np.maximum(hi, g)
            wl, wh = _window_extremes(np.asarray(rewards), H)
            win_low, win_high = min(win_low, wl), max(win_high, wh)
        total += n
    return lo, hi, win_low, win_high, total


def _window_extremes(rewards: np.ndarray, H: int) -> tuple[float, float]:
    """Min and max sum over every run of 1..H consecutive rewards."""
    if rewards.size == 0:
        return 0.0, 0.0
    c = np.concatenate([[0.0], np.cumsum(rewards)])
    lo, hi = math.inf, -math.inf
    for length in range(1, min(H, rewards.size) + 1):
        sums = c[length:] - c[:-length]
        lo, hi = min(lo, float(sums.min())), max(hi, float(sums.max()))
    return lo, hi
