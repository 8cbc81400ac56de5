"""Built-in teachers that need no training."""

from __future__ import annotations

import numpy as np


class MountainCarPump:
    """Energy pumping: push in the direction of the velocity, left when at rest.

    Pushing left at rest matters: starting with a push to the right the car
    needs an extra swing and scores below the solved return.
    """

    def __init__(self, force: float = 1.0):
        self.force = float(force)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.array([self.force if obs[1] > 0 else -self.force])


class LunarLanderHeuristic:
    """gymnasium's own LunarLander heuristic, in its continuous-action form."""

    def __init__(self, env):
        from gymnasium.envs.box2d.lunar_lander import heuristic

        self._heuristic = heuristic
        self._env = env.unwrapped

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._heuristic(self._env, obs), dtype=np.float64)
