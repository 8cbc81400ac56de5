"""The synthetic episodes of tests/synth_logs.py agree with themselves."""

import numpy as np
from synth_logs import THRESHOLDS, golden_episodes


def test_golden_episodes_are_consistent():
    for ep in golden_episodes():
        T = len(ep.rewards)
        assert len(ep.states) == T + 1
        assert ep.goals[0].t0 == 0 and ep.goals[-1].t1 == T
        for g in ep.goals:
            assert abs(sum(ep.rewards[g.t0:g.t1]) - g.collected) < 1e-12
            reached = np.abs(np.array(ep.states[g.t1]) - g.goal) < THRESHOLDS
            assert tuple(reached) == g.reached_dims
