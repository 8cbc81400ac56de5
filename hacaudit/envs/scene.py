"""The 2D pictures of an env for the viewer, as plain data (numpy only, no rerun).

A built-in env may carry a :class:`Scene`: a list of :class:`Plane`, flat pictures in
which states and goals are drawn as points and rectangles, each with its fixed
decorations (:class:`Lines`, :class:`Box`: the ground, a flag, a bounding box) and
optionally a :class:`Body` outline drawn at every state (a lander at its angle).
Colors are named by role ("ground", "pad", "guide"); the viewer owns the palette.

Every plane keeps the log's own units in its data (so a point of the recording reads
as the logged state); the on-screen proportions and the y axis pointing up come from
one display transform (``Plane.scale``) on the plane's ``world`` entity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Lines:
    """Fixed line strips at ``path`` (a full entity path)."""

    path: str
    strips: tuple[np.ndarray, ...]  #: each (k, 2), in the plane's data units
    colors: tuple[str, ...]  #: one role for all strips, or one per strip
    radius: float  #: in ui points
    draw_order: float | None = None
    label: str | None = None  #: a label kept for hovering, not shown


@dataclass(frozen=True)
class Box:
    """A fixed rectangle outline at ``path``."""

    path: str
    min: tuple[float, float]
    size: tuple[float, float]
    color: str
    radius: float


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid outline drawn at every state: polylines in the body frame (world units),
    turned by the state's angle, then put into observation units.

    Each part is drawn at ``{path}/{name}``, its polylines (all of one length) as that
    many strips per step.
    """

    path: str
    state_cols: tuple[int, int, int]  #: observation indices of x, y and the angle (radians)
    parts: tuple[tuple[str, np.ndarray], ...]  #: (name, polylines as (lines, points, 2))
    half: tuple[float, float]  #: world units per observation unit along x and y
    radius: float
    draw_order: float

    def outlines(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Per part, its polylines at each row of ``state`` (observation units):
        ``(n, lines, points, 2)``."""
        x, y, angle = (state[:, c] for c in self.state_cols)
        c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
        out = {}
        for name, shape in self.parts:
            wx = c * shape[None, ..., 0] - s * shape[None, ..., 1]
            wy = s * shape[None, ..., 0] + c * shape[None, ..., 1]
            pts = np.empty((len(x), *shape.shape))
            pts[..., 0] = x[:, None, None] + wx / self.half[0]
            pts[..., 1] = y[:, None, None] + wy / self.half[1]
            out[name] = pts
        return out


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
    """The pictures of one env (``planes`` empty: time series only). They draw the
    goal dims of the env's built-in spec."""

    name: str  #: "mountain_car", "lunar_lander", ..., or "none"
    planes: tuple[Plane, ...]
    dim_names: tuple[str, ...]  #: a name per goal dim (entity-path safe)
    decorations: tuple[Lines | Box, ...] = ()  #: fixed parts, drawn once
    bodies: tuple[Body, ...] = ()  #: outlines drawn at every state
