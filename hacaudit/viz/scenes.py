"""Which 2D picture a log's env gets: the scene its built-in env declares
(:attr:`hacaudit.envs.builtin.BuiltinEnv.scene`, plain data), when the log's goal dims
are the ones that scene draws. Any other env whose log gives a goal space with a bounded
observation on its first two goal dims gets a generic picture (:func:`generic_scene`):
those two dims as a plane, the state, the goal in force as its threshold box, the plan and
the outcomes drawn as for a built-in env. Every env's goal dims are also drawn as time series,
each with the goal's band, named by the goal space.
"""

from __future__ import annotations

import re

import numpy as np

from hacaudit.envs.registry import builtin
from hacaudit.envs.scene import Box, Plane, Scene

#: Share of a generic plane's range left free around the observation box.
PAD = 0.05


def dim_names(goal_dims: tuple[int, ...], goal_space=None) -> tuple[str, ...]:
    """A name per goal dim, safe in an entity path: the goal space's names, else ``s<dim>``."""
    names = tuple(getattr(goal_space, "goal_dim_names", ()) or ())
    if len(names) != len(goal_dims):
        return tuple(f"s{d}" for d in goal_dims)
    safe = [re.sub(r"[^A-Za-z0-9_]+", "_", n).strip("_") or f"s{d}" for n, d in zip(names, goal_dims)]
    return tuple(n if safe.count(n) == 1 else f"{n}_{d}" for n, d in zip(safe, goal_dims))


def generic_scene(goal_space, names: tuple[str, ...]) -> Scene | None:
    """The plane of the first two goal dims of ``goal_space`` (a
    :class:`~hacaudit.events.GoalSpace`), scaled so that its observation box fills the view;
    None where it has fewer than two goal dims or that box is unbounded there."""
    if goal_space is None or len(goal_space.goal_dims) < 2:
        return None
    low, high = np.asarray(goal_space.observation_low), np.asarray(goal_space.observation_high)
    d0, d1 = goal_space.goal_dims[:2]
    if low.size <= max(d0, d1) or high.size != low.size:
        return None
    lo, hi = low[[d0, d1]], high[[d0, d1]]
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        return None
    sx, sy = 1.0 / float(hi[0] - lo[0]), 1.0 / float(hi[1] - lo[1])
    plane = Plane(path="/goals", title=f"goal space: {names[0]} × {names[1]} (the observation box)", x_col=0,
                  y_col=1, half_cols=(0, 1), scale=(sx, -sy),
                  x_range=(float(lo[0]) * sx - PAD, float(hi[0]) * sx + PAD),
                  y_range=(-float(hi[1]) * sy - PAD, -float(lo[1]) * sy + PAD), agent="state")
    bounds = Box("/goals/world/bounds", (float(lo[0]), float(lo[1])), (float(hi[0] - lo[0]), float(hi[1] - lo[1])),
                 "guide", 1.0)
    return Scene("generic", (plane,), names, decorations=(bounds,))


def scene_for(env_id: str, goal_dims: tuple[int, ...], goal_space=None) -> tuple[Scene, str | None]:
    """The scene of an env and, when it gets no built-in picture, a one-line reason why."""
    names = dim_names(tuple(goal_dims), goal_space)
    known = builtin(env_id)
    if known is not None and known.scene is not None and tuple(goal_dims) == known.spec.goal_dims:
        return known.scene, None
    generic = generic_scene(goal_space, names)
    if known is None or known.scene is None:
        if generic is not None:
            return generic, (f"no built-in picture for env {env_id!r}: its first two goal dims are drawn as a "
                             "plane, every goal dim as a time series")
        return (Scene("none", (), names),
                f"no 2D picture for env {env_id!r}: its goal dims are shown as time series")
    return (generic or Scene("none", (), names),
            f"the log's goal dims {list(goal_dims)} are not the {env_id} picture's "
            f"{list(known.spec.goal_dims)}: goal dims are shown as time series only")
