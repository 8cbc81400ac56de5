"""Small helpers shared by the tests (pytest puts this folder on sys.path)."""

from __future__ import annotations

import numpy as np


def episode_return(env, policy, seed: int) -> float:
    """Return of one episode of ``policy`` (observation -> action) from ``env.reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, _ = env.step(np.asarray(policy(obs), dtype=np.float32))
        total += r
        done = term or trunc
    return total
