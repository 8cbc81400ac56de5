"""Which 2D picture an env gets, and its geometry (numpy only; nothing here imports rerun).

A :class:`Scene` is a list of :class:`Plane`: flat pictures in which states and goals
are drawn as points and rectangles. MountainCar has two: the hill with the car on it,
and the phase plane (position, velocity), where a goal is exactly its threshold
rectangle. LunarLander has one: the (x, y) plane with the ground, the pad and the
lander at its angle. Any other env has none; its goal dims are drawn as time series
only (they are for every env).

Every plane keeps the log's own units in its data (so a point of the recording reads
as the logged state); the on-screen proportions and the y axis pointing up come from
one display transform (``Plane.scale``) on the plane's ``world`` entity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# --------------------------------------------------------------------------- MountainCar
MC_ID = "MountainCarContinuous-v0"
MC_FLAG_X = 0.45
MC_X = (-1.2, 0.6)


def hill(x: np.ndarray | float) -> np.ndarray:
    """Height of MountainCar's hill at position ``x``: ``sin(3x) * 0.45 + 0.55``."""
    return np.sin(3.0 * np.asarray(x, dtype=np.float64)) * 0.45 + 0.55


# --------------------------------------------------------------------------- LunarLander
LL_ID = "LunarLander-v3"
# gymnasium's LunarLander, in its pixel units: SCALE px per world unit, a viewport of
# 600 x 400 px. Observation x = (pos.x - W/2) / (W/2); y = (pos.y - pad_y - 18/SCALE) / (H/2).
_LL_SCALE = 30.0
_LL_HALF_W = 600.0 / _LL_SCALE / 2  # world units per observation unit along x (10)
_LL_HALF_H = 400.0 / _LL_SCALE / 2  # ... along y (6.667)
#: Observation y of the pad surface (and of the flat ground drawn: the log holds no terrain).
LL_GROUND_Y = -(18.0 / _LL_SCALE) / _LL_HALF_H
#: Observation x of the pad's ends.
LL_PAD_X = (-0.2, 0.2)
# The lander's hull (px, body frame, y up), then its two legs as segments.
_LL_HULL = np.array([(-14, 17), (-17, 0), (-17, -10), (17, -10), (17, 0), (14, 17), (-14, 17)],
                    dtype=np.float64)
_LL_LEGS = (np.array([(-12, -8), (-20, -18)], dtype=np.float64),
            np.array([(12, -8), (20, -18)], dtype=np.float64))


def lander_outlines(x: np.ndarray, y: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Hull and legs of the lander at each state, in observation units.

    Returns an array ``(n, 11, 2)``: points 0-6 the closed hull, 7-8 the left leg,
    9-10 the right leg. The shape is rotated by ``angle`` (radians, counter-clockwise)
    in world units, then converted to observation units.
    """
    shape = np.concatenate([_LL_HULL, *_LL_LEGS]) / _LL_SCALE  # world units, body frame
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    wx = c * shape[None, :, 0] - s * shape[None, :, 1]
    wy = s * shape[None, :, 0] + c * shape[None, :, 1]
    out = np.empty((len(x), len(shape), 2))
    out[..., 0] = x[:, None] + wx / _LL_HALF_W
    out[..., 1] = y[:, None] + wy / _LL_HALF_H
    return out


# --------------------------------------------------------------------------- planes
@dataclass(frozen=True)
class Plane:
    """One flat picture. States and goals are given in goal-dim space (the goal dims
    of the state, in the log's order)."""

    path: str  #: entity root; the drawn things are under ``{path}/world``
    title: str
    x_col: int  #: goal-vector column drawn along x
    y_col: int | None  #: column drawn along y; None: y = ``y_of_x(x)``
    half_cols: tuple[int, int]  #: goal-vector columns whose thresholds size a goal rectangle
    scale: tuple[float, float]  #: display scale of ``{path}/world`` (y < 0: y up)
    x_range: tuple[float, float]  #: visible bounds, in display units
    y_range: tuple[float, float]
    agent: str  #: name of the entity that marks the current state ("car", "lander", ...)
    y_of_x: Callable[[np.ndarray], np.ndarray] | None = None
    labels: bool = True  #: label the current goal with its proposer and desired reward

    @property
    def world(self) -> str:
        return f"{self.path}/world"

    def xy(self, v: np.ndarray) -> np.ndarray:
        """(n, 2) plane coordinates of goal-dim vectors ``v`` (n, goal dims)."""
        v = np.asarray(v, dtype=np.float64).reshape(len(v), -1)
        x = v[:, self.x_col]
        y = self.y_of_x(x) if self.y_col is None else v[:, self.y_col]
        return np.column_stack([x, y])

    def half_size(self, thresholds: np.ndarray) -> np.ndarray:
        """Half sizes of a goal rectangle: the thresholds of ``half_cols``."""
        t = np.asarray(thresholds, dtype=np.float64)
        return t[list(self.half_cols)]


@dataclass(frozen=True)
class Scene:
    """The pictures of one env (``planes`` empty: time series only)."""

    name: str  #: "mountain_car", "lunar_lander" or "none"
    planes: tuple[Plane, ...]
    dim_names: tuple[str, ...]  #: a name per goal dim (entity-path safe)


_MC_PLANES = (
    Plane(path="/hill", title="hill (car on the hill; goals at their position)", x_col=0,
          y_col=None, half_cols=(0, 0), scale=(1.0, -1.0), x_range=(-1.25, 0.65),
          y_range=(-1.08, 0.06), agent="car", y_of_x=hill),
    Plane(path="/phase", title="phase plane: position × velocity (velocity × 10)", x_col=0,
          y_col=1, half_cols=(0, 1), scale=(1.0, -10.0), x_range=(-1.25, 0.65),
          y_range=(-0.8, 0.8), agent="state", labels=False),
)
_LL_PLANES = (
    Plane(path="/scene", title="lander (x, y)", x_col=0, y_col=1, half_cols=(0, 1),
          scale=(_LL_HALF_W, -_LL_HALF_H), x_range=(-11.0, 11.0), y_range=(-10.5, 1.5),
          agent="lander"),
)

MOUNTAIN_CAR = Scene("mountain_car", _MC_PLANES, ("position", "velocity"))
LUNAR_LANDER = Scene("lunar_lander", _LL_PLANES, (
    "x", "y", "vx", "vy", "angle", "angular_velocity", "left_leg", "right_leg"))
_ALIASES = {"LunarLanderContinuous-v3": LL_ID}
_BUILTIN = {MC_ID: (MOUNTAIN_CAR, (0, 1)), LL_ID: (LUNAR_LANDER, tuple(range(8)))}


def scene_for(env_id: str, goal_dims: tuple[int, ...]) -> tuple[Scene, str | None]:
    """The scene of an env and, when it gets no 2D picture, a one-line reason why."""
    names = tuple(f"s{d}" for d in goal_dims)
    known = _BUILTIN.get(_ALIASES.get(env_id, env_id))
    if known is None:
        return (Scene("none", (), names),
                f"no 2D picture for env {env_id!r}: its goal dims are shown as time series")
    scene, dims = known
    if tuple(goal_dims) != dims:
        return (Scene("none", (), names),
                f"the log's goal dims {list(goal_dims)} are not the {env_id} picture's "
                f"{list(dims)}: goal dims are shown as time series only")
    return scene, None
