"""Small stand-in agents for the recording and contract tests: a one-dim env and a two-level
agent of two callables, with or without the reward half of HAC-General's goals."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from hacaudit.recording.api import goal_space, record_evaluation


class Drift1D(gym.Env):
    """A point on a line that moves by the action (clipped to +-1) plus a push of 0.3; a
    reward of -|x - 5| / 10 per step; the episode ends at x >= 5, or after 60 steps."""

    observation_space = gym.spaces.Box(-50.0, 50.0, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float64)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.n = float(self.np_random.uniform(-2, 0)), 0
        return np.array([self.x, 0.0]), {}

    def step(self, action):
        v = float(np.clip(action[0], -1, 1)) + 0.3
        self.x += v
        self.n += 1
        obs = np.array([self.x, v])
        return obs, -abs(self.x - 5.0) / 10.0, self.x >= 5.0, self.n >= 60, {}


def two_level(reward_half: bool):
    """A top level that asks for 1.2 or 1.5 ahead (and, with the reward half, at least -1.0 of
    reward), and a bottom level that goes for it at 0.6 a step: 1.2 ahead is reached in two
    steps, 1.5 ahead never (0.3 off either way); far from x = 5 the reward half is missed."""
    def propose(state):
        g = np.array([state[0] + (1.2 if int(math.floor(2 * state[0])) % 2 == 0 else 1.5)])
        return (g, -1.0) if reward_half else g

    def act(state, goal):
        return np.array([0.3 if goal.state[0] - state[0] > 0 else -1.0])
    return propose, act


def drift_space(reward_half: bool = True, H: int = 4):
    return goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.25,), H=H, env_id="Drift1D", reward_goals=reward_half,
                      names=("x",), terminal_low=(5.0,), terminal_high=(50.0,))


def drift_log(path: Path, reward_half: bool = True, episodes: int = 6) -> Path:
    """An evaluation log of the stand-in agent on Drift1D, with plans, written by the public API."""
    propose, act = two_level(reward_half)
    record_evaluation(Drift1D(), propose, act, episodes=episodes, space=drift_space(reward_half), path=path,
                      overwrite=True)
    return path
