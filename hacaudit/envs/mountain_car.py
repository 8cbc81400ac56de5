"""MountainCarContinuous-v0: its goal space, its heuristic teacher and its pictures.

TrainConfig's defaults were measured on it; DEFAULTS below are the two settings it adds.
"""

from __future__ import annotations

import numpy as np

from hacaudit.envs import ids
from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.scene import Box, Lines, Plane, Scene
from hacaudit.envs.spec import EnvSpec

# The flag is at x = 0.45 and the episode ends there, so a goal further right could
# never be reached; 0.5 (one threshold past the flag) is reached by arriving at it.
MOUNTAIN_CAR = EnvSpec(
    env_id=ids.MOUNTAIN_CAR,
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

# Its defaults add to TrainConfig's (measured on 5 seeds with held-out episodes,
# docs/ablation.md):
# - top smooth_weight 100: the goal-picker's loss gains the change of its goal when its
#   input moves by 0.25 thresholds. Each seed's plans then come true on held-out episodes
#   (goal 2 73.1-95.8% of the time, goal 3 54.0-96.0%); without it two seeds' goal 2 came
#   true 59% and 57% of the time, goal 3 36% and 28%. Each seed solved within 11,365 to
#   23,430 env steps (14,375 to 20,175 without), return unchanged. The first goal moves
#   under a quarter-threshold probe as often as without (57%): MountainCar's own future
#   does (benchmarks/sensitivity_floor.py). Without the teacher the term costs
#   exploration: hac-general then solved 3 of 5 seeds within 100,000 env steps (5 of 5
#   without; docs/results.md has the rows of these defaults).
# - the plan bars (eval.min_reliability_k2 0.7, k3 0.5): solved also needs goal 2 of the
#   plans to come true 70% of the time and goal 3 50%. With the term every seed clears
#   them when it first solves, so they change none of these runs; they keep a run that
#   does not from counting as solved.
DEFAULTS = {
    "hac": {"top": {"smooth_weight": 100.0}},
    "eval": {"min_reliability_k2": 0.7, "min_reliability_k3": 0.5},
}

# The paper's setting (H = 20, C = 0.4, no cloning) is the defaults' but for the
# smoothness term, which the paper does not have. reliable-plans is the defaults' own (the
# plan bars above), as on LunarLander.
PRESETS = {
    "paper": {"hac": {"top": {"smooth_weight": 0.0}}},
    "reliable-plans": {},
}

ENV = BuiltinEnv(spec=MOUNTAIN_CAR, defaults=DEFAULTS, presets=PRESETS, teacher=lambda env: MountainCarPump(), scene=SCENE,
                 dim_names=("x", "vx"))
