"""PointTarget-v0: a point that heads for a square, as a built-in env module.

This file is not part of hacaudit: tests/test_one_file_env.py copies the installed
package, drops this file into its ``hacaudit/envs/`` and adds one line to the
registry, which is all a new built-in env takes. It holds everything hacaudit knows
about the env: its gymnasium registration, spec, training defaults, heuristic
teacher and picture.
"""

from __future__ import annotations

import fake_envs
import gymnasium as gym
import numpy as np

from hacaudit.envs.builtin import BuiltinEnv
from hacaudit.envs.scene import Box, Lines, Plane, Scene
from hacaudit.envs.spec import EnvSpec

# The gymnasium env is tests/fake_envs.py's PointMass: a point that must reach the square
# of half-width 0.2 around (1, 1), moving 0.1 per step; -0.1 per step, +10 on arrival.
if "PointTarget-v0" not in gym.registry:
    gym.register("PointTarget-v0", entry_point="fake_envs:make_env", kwargs={"max_steps": 50})

POINT_TARGET = EnvSpec(
    env_id="PointTarget-v0",
    goal_dims=(0, 1),
    goal_low=(-1.5, -1.5),
    goal_high=(1.5, 1.5),
    thresholds=(0.1, 0.1),
    reward_low=-5.0,
    reward_high=10.0,
    solved_return=5.0,
    end_goal=(1.0, 1.0),
    terminal_low=(0.8, 0.8),
    terminal_high=(1.2, 1.2),
)

#: A few hundred steps, small batches, a two-episode final evaluation.
DEFAULTS = {
    "max_env_steps": 400,
    "hac": {"H": 10, "warmup_steps": 100, "top": {"batch_size": 32}, "bottom": {"batch_size": 32}},
    "eval": {"episodes": 2, "every_episodes": 1000},
    "plan": {"every_train_steps": 50},
}


def head_for_target(env) -> object:
    """The heuristic teacher: straight for the target."""
    return fake_envs.teacher


SCENE = Scene(
    "point_target",
    (Plane(path="/plane", title="the point and its target", x_col=0, y_col=1, half_cols=(0, 1),
           scale=(1.0, -1.0), x_range=(-1.6, 1.6), y_range=(-1.6, 1.6), agent="point"),),
    ("x", "y"),
    decorations=(
        Box("/plane/world/target", (0.8, 0.8), (0.4, 0.4), "pad", 1.5),
        Lines("/plane/world/bounds", (np.array([[-1.5, -1.5], [1.5, -1.5], [1.5, 1.5],
                                                [-1.5, 1.5], [-1.5, -1.5]]),), ("guide",), 1.0),
    ),
)

ENV = BuiltinEnv(spec=POINT_TARGET, aliases=("PointTargetAlias-v0",), defaults=DEFAULTS,
                 teacher=head_for_target, scene=SCENE)
