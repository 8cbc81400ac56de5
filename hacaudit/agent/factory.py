"""The agent an algorithm trains: one place that maps ``cfg.algo`` to an agent class."""

from __future__ import annotations

import numpy as np

from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.config import TrainConfig


def make_agent(cfg: TrainConfig, obs_low, obs_high, act_low, act_high, rng: np.random.Generator) -> HierarchicalAgent:
    """A fresh agent for ``cfg``: :class:`EndGoalAgent` for the HAC baseline, else HAC-General's."""
    cls = HierarchicalAgent
    if cfg.algo == "hac":
        from hacaudit.agent.end_goal import EndGoalAgent

        cls = EndGoalAgent
    return cls(cfg.env, cfg.hac, np.asarray(obs_low), np.asarray(obs_high), np.asarray(act_low),
               np.asarray(act_high), rng)
