"""A user's own env and teachers, defined only here: hacaudit knows nothing about them.

The tests give them to hacaudit as ``fake_envs:make_env`` and ``fake_envs:teacher``
(pytest puts this folder on ``sys.path``, as it has no ``__init__.py``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

TARGET = np.array([1.0, 1.0])


class PointMass(gym.Env):
    """A point in the plane that must reach the square of half-width ``radius`` around (1, 1).

    Observation: the position (an unbounded Box, so hacaudit must derive the goal
    bounds). Action: a velocity in [-1, 1]^2, moving ``speed`` per step. Reward:
    -0.1 per step, +10 on arrival, which ends the episode.
    """

    metadata = {"render_modes": []}

    def __init__(self, max_steps: int = 50, speed: float = 0.1, radius: float = 0.2):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.max_steps, self.speed, self.radius = max_steps, speed, radius
        self.pos = np.zeros(2)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-0.1, 0.1, size=2)
        self.t = 0
        return self.pos.copy(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.pos = self.pos + self.speed * a
        self.t += 1
        arrived = bool(np.all(np.abs(self.pos - TARGET) < self.radius))
        reward = 10.0 if arrived else -0.1
        return self.pos.copy(), reward, arrived, self.t >= self.max_steps, {}


def make_env(**kwargs) -> PointMass:
    """The factory hacaudit calls with the config's ``env_kwargs``."""
    return PointMass(**kwargs)


def teacher(obs: np.ndarray) -> np.ndarray:
    """Head straight for the target."""
    return np.clip(5.0 * (TARGET - np.asarray(obs)[:2]), -1.0, 1.0)


class Expert:
    """The same teacher as an object with ``__call__(obs)``."""

    def __init__(self, gain: float = 5.0):
        self.gain = gain

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.gain * (TARGET - np.asarray(obs)[:2]), -1.0, 1.0)


expert = Expert()


def wrong_size_teacher(obs: np.ndarray) -> np.ndarray:
    return np.zeros(3)


def broken_teacher(obs: np.ndarray) -> np.ndarray:
    raise RuntimeError("the expert is offline")


def discrete_env() -> gym.Env:
    return gym.make("CartPole-v1")


def broken_env(**kwargs):
    raise ValueError("no simulator licence")


class BrokenSensor(PointMass):
    """PointMass whose observation turns NaN at episode step ``nan_at`` (a failing sensor)."""

    def __init__(self, nan_at: int = 30, **kwargs):
        super().__init__(**kwargs)
        self.nan_at = nan_at

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self.t >= self.nan_at:
            obs = np.full_like(obs, np.nan)
        return obs, reward, terminated, truncated, info


def make_broken_env(**kwargs) -> BrokenSensor:
    return BrokenSensor(**kwargs)
