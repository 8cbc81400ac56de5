"""benchmarks/trivial_floor.py's share of futures within the thresholds, on episodes whose
answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from script_modules import load_script


def load_floor():
    return load_script("benchmarks/trivial_floor.py")


def test_the_share_counts_every_step_and_cuts_windows_at_the_episode_end():
    floor = load_floor()
    # one goal dim moving 0.3 thresholds a step (s_t = 0.3 t, t = 0..9), and a second dim
    # that never moves: only the first decides
    states = np.stack([0.3 * np.arange(10), np.zeros(10)], axis=1)
    dims, thr = np.array([0, 1]), np.array([1.0, 1.0])
    # lag 2: every future is 0.6 away or less (the last two cut at s_9): all within
    assert floor.still_shares([states], dims, thr, 2) == (1.0, 1.0, 8)
    # lag 4: a full window moves 1.2 (none of the 6 within); the 4 cut at s_9 move 0.9, 0.6, 0.3, 0
    capped, fitting, n = floor.still_shares([states], dims, thr, 4)
    assert (capped, fitting, n) == (pytest.approx(0.4), 0.0, 6)
    # a dim outside the goal dims is not looked at, and episodes pool step by step
    wide = np.stack([np.zeros(10), 5.0 * np.arange(10)], axis=1)
    assert floor.still_shares([wide, states], np.array([0]), np.array([1.0]), 4)[0] == pytest.approx(14 / 20)
