"""MountainCarContinuous-v0: its goal space, its heuristic teacher and its pictures.

Its training defaults are TrainConfig's own (the defaults were measured on it).
"""

from __future__ import annotations

import numpy as np

from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.scene import Box, Lines, Plane, Scene
from hacaudit.envs.spec import EnvSpec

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


class MountainCarPump:
    """Energy pumping: push in the direction of the velocity, left when at rest.

    Pushing left at rest matters: starting with a push to the right the car
    needs an extra swing and scores below the solved return.
    """

    def __init__(self, force: float = 1.0):
        self.force = float(force)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.array([self.force if obs[1] > 0 else -self.force])


# --------------------------------------------------------------------------- pictures
FLAG_X = 0.45
X_RANGE = (-1.2, 0.6)


def hill(x: np.ndarray | float) -> np.ndarray:
    """Height of the hill at position ``x``: ``sin(3x) * 0.45 + 0.55``."""
    return np.sin(3.0 * np.asarray(x, dtype=np.float64)) * 0.45 + 0.55


def _decorations() -> tuple[Lines | Box, ...]:
    lo, hi = X_RANGE
    x = np.linspace(lo, hi, 200)
    top = float(hill(FLAG_X))
    return (
        Lines("/hill/world/ground", (np.column_stack([x, hill(x)]),), ("ground",), 2.5,
              draw_order=5.0),
        Lines("/hill/world/flag", (
            np.array([[FLAG_X, top], [FLAG_X, top + 0.12]]),
            np.array([[FLAG_X, top + 0.12], [FLAG_X + 0.06, top + 0.10], [FLAG_X, top + 0.08]]),
        ), ("pad",), 1.5),
        Box("/phase/world/bounds", (lo, -0.07), (hi - lo, 0.14), "guide", 1.0),
        Lines("/phase/world/axes", (np.array([[lo, 0.0], [hi, 0.0]]),
                                    np.array([[FLAG_X, -0.07], [FLAG_X, 0.07]])),
              ("guide", "pad"), 0.8),
    )


SCENE = Scene(
    "mountain_car",
    (
        Plane(path="/hill", title="hill (car on the hill; goals at their position)", x_col=0,
              y_col=None, half_cols=(0, 0), scale=(1.0, -1.0), x_range=(-1.25, 0.65),
              y_range=(-1.08, 0.06), agent="car", y_of_x=hill),
        Plane(path="/phase", title="phase plane: position × velocity (velocity × 10)", x_col=0,
              y_col=1, half_cols=(0, 1), scale=(1.0, -10.0), x_range=(-1.25, 0.65),
              y_range=(-0.8, 0.8), agent="state", labels=False),
    ),
    ("position", "velocity"),
    decorations=_decorations(),
)

# The paper's setting is the defaults' own (H = 20, C = 0.4, no cloning): the preset
# changes nothing, so that --preset paper names the same thing on both of the paper's envs.
# No defaults of its own either: the goal-picker's smoothness term (hac.top.smooth_weight
# 100) makes every seed's plans come true (goal 2 at least 77% of the time, goal 3 at
# least 57%) with the teacher, but without it only 3 of 5 seeds solved within 100,000 env
# steps, where all 5 did without the term (docs/ablation.md).
#
# reliable-plans: solved also needs goal 2 of the plans to come true at least 70% of the
# time and goal 3 50% (eval.min_reliability_k2 / k3), with twice the budget. Measured on 5
# seeds (docs/ablation.md): seeds 0, 3 and 4 clear the bars when they first solve and are
# the same runs; seeds 1 and 2 train on, from 14,375 to 22,971 and from 15,311 to 32,663
# env steps, and on held-out episodes goal 2 then comes true 78.6% and 72.2% of the time
# (59.2% and 56.5% without the bars). Not the default: seed 2 passes the 30,000 env steps
# in which MountainCar's defaults must solve.
PRESETS = {
    "paper": {},
    "reliable-plans": {"max_env_steps": 60_000, "eval": {"min_reliability_k2": 0.7, "min_reliability_k3": 0.5}},
}

ENV = BuiltinEnv(spec=MOUNTAIN_CAR, presets=PRESETS, teacher=lambda env: MountainCarPump(), scene=SCENE)
