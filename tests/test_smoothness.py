"""The goal-picker's smoothness term (LearnerConfig.smooth_weight)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from hacaudit.agent.learner import Learner
from hacaudit.config import HACConfig, LearnerConfig
from hacaudit.errors import ConfigError


def trained(weight: float, noise: np.ndarray) -> Learner:
    torch.manual_seed(0)
    cfg = LearnerConfig(batch_size=64, smooth_weight=weight, policy_delay=1)
    rng = np.random.default_rng(0)
    learner = Learner(2, 2, cfg, rng, input_noise=noise)
    data = np.random.default_rng(1)
    for _ in range(512):
        s = data.uniform(-1, 1, 2)
        a = data.uniform(-1, 1, 2)
        # a reward that changes fast with the state: a greedy actor follows it closely
        r = float(np.sin(8 * s[0]) * a[0] + np.cos(8 * s[1]) * a[1])
        learner.buffer.add(s, a, r, data.uniform(-1, 1, 2), 0.0)
    learner.train(300)
    return learner


def sensitivity(learner: Learner, noise: np.ndarray) -> float:
    x = np.random.default_rng(2).uniform(-1, 1, (500, 2))
    z = np.random.default_rng(3).standard_normal((500, 2)) * noise
    a0 = np.array([learner.act(v) for v in x])
    a1 = np.array([learner.act(v) for v in x + z])
    return float(np.mean(np.sum((a1 - a0) ** 2, axis=1)))


def test_the_term_makes_the_actor_less_sensitive_to_small_input_changes():
    noise = np.array([0.05, 0.05])
    plain, smooth = trained(0.0, noise), trained(50.0, noise)
    s_plain, s_smooth = sensitivity(plain, noise), sensitivity(smooth, noise)
    assert s_smooth < 0.5 * s_plain, (s_plain, s_smooth)


def test_without_noise_the_term_is_zero():
    learner = trained(0.0, np.zeros(2))
    obs = torch.from_numpy(np.random.default_rng(4).uniform(-1, 1, (32, 2)).astype(np.float32))
    assert float(learner._smoothness(obs).detach()) == 0.0


def test_the_settings_are_checked():
    with pytest.raises(ConfigError, match="smooth_weight"):
        LearnerConfig(smooth_weight=-1.0)
    with pytest.raises(ConfigError, match="smooth_noise"):
        LearnerConfig(smooth_noise=float("nan"))
    with pytest.raises(ConfigError, match="top level"):
        HACConfig(bottom=dataclasses.replace(HACConfig().bottom, smooth_weight=1.0))
