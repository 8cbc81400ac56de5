"""SAC as a learner option (``hac.top.algo`` / ``hac.bottom.algo`` = "sac"): its policy's
log-density, its numpy copy, that it learns, and that a run with it stays deterministic."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from hacaudit import runs
from hacaudit.agent.learner import Learner
from hacaudit.agent.networks import LOG_STD_MAX, LOG_STD_MIN, GaussianActor, NumpyActor
from hacaudit.config import LearnerConfig, TrainConfig, with_settings
from hacaudit.errors import ConfigError
from hacaudit.recording.compare import event_stream, first_difference


def test_log_density_is_that_of_a_tanh_squashed_gaussian():
    torch.manual_seed(0)
    actor = GaussianActor(4, 3, (16,))
    x = torch.randn(256, 4)
    a, logp, mean = actor.sample(x, torch.Generator().manual_seed(1))
    log_std = actor.net(x)[:, 3:].clamp(LOG_STD_MIN, LOG_STD_MAX)
    dist = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    ok = a.abs().max(dim=1).values < 0.999  # away from saturation, where atanh is ill-conditioned
    want = dist.log_prob(a).sum(dim=1)
    assert ok.sum() > 200
    assert torch.allclose(logp[ok], want[ok], atol=1e-3), (logp[ok] - want[ok]).abs().max()
    assert torch.equal(actor(x), torch.tanh(mean))


def test_numpy_copy_acts_and_samples_as_the_torch_policy():
    torch.manual_seed(0)
    actor = GaussianActor(5, 2, (16, 16))
    x = np.random.default_rng(0).normal(size=(7, 5))
    policy = NumpyActor(actor)
    with torch.no_grad():
        out = actor.net(torch.tensor(x, dtype=torch.float32)).numpy().astype(np.float64)
    assert np.allclose(policy(x), np.tanh(out[:, :2]), atol=1e-5)
    eps = np.random.default_rng(3).standard_normal((7, 2))
    std = np.exp(np.clip(out[:, 2:], LOG_STD_MIN, LOG_STD_MAX))
    assert np.allclose(policy.sample(x, np.random.default_rng(3)), np.tanh(out[:, :2] + std * eps), atol=1e-5)


@pytest.mark.slow
def test_sac_learns_a_one_step_bandit():
    """Reward -(a - 0.5)^2 for any input, no bootstrap: the policy's mean action goes to 0.5."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    learner = Learner(1, 1, LearnerConfig(algo="sac", hidden=(32, 32), batch_size=64, lr_actor=3e-3,
                                          lr_critic=3e-3, sac_alpha=0.001), rng)
    obs = np.zeros((2000, 1))
    acts = rng.uniform(-1, 1, size=(2000, 1))
    learner.buffer.add_batch(obs, acts, -(acts[:, 0] - 0.5) ** 2, obs, np.zeros(2000))
    start = float(learner.act(np.zeros(1))[0])
    learner.train(1500)
    end = float(learner.act(np.zeros(1))[0])
    assert abs(end - 0.5) < 0.1 and abs(end - 0.5) < abs(start - 0.5), (start, end)
    samples = np.array([learner.explore(np.zeros(1), 0.0, rng)[0] for _ in range(200)])
    assert samples.std() > 0.01 and np.all(np.abs(samples) <= 1.0)  # it explores by sampling


def test_td3_explores_with_gaussian_noise_as_before():
    rng = np.random.default_rng(0)
    learner = Learner(3, 2, LearnerConfig(), rng)
    x = np.ones(3)
    want = np.clip(learner.act(x) + np.random.default_rng(5).normal(0.0, 0.2, size=2), -1, 1)
    assert np.array_equal(learner.explore(x, 0.2, np.random.default_rng(5)), want)


def test_sac_is_refused_with_a_bad_temperature():
    with pytest.raises(ConfigError, match="sac_alpha"):
        LearnerConfig(algo="sac", sac_alpha=-1.0)
    with pytest.raises(ConfigError, match="'sac'"):
        LearnerConfig(algo="ppo")


@pytest.mark.slow
def test_a_run_with_sac_at_both_levels_is_deterministic(tmp_path):
    cfg = with_settings(TrainConfig(seed=4, max_env_steps=1500),
                        ["hac.top.algo=sac", "hac.bottom.algo=sac", "eval.episodes=2"])
    for name in ("a", "b"):
        out = runs.train(cfg, tmp_path / name, final_eval=True, warn=None)
        assert out.progress.env_steps == 1500 and out.final_eval is not None
    for log in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(tmp_path / "a" / log), event_stream(tmp_path / "b" / log)) is None
