"""A plan that foretells the end of its episode explains the rest of it only when that came true.

The planner stops a plan at a stable goal: Appendix E's fixed point (``PlanEnd.FIXED_POINT``)
or a goal in the env's terminal region (``PlanEnd.ENDS_EPISODE``: landed, the flag). Such a
plan says the agent stays, and the episode ends, there. The plan horizon counts the
steps after its last goal only when every goal came true in order and in time, the episode
terminated by ``t + (n + 2) H`` and its last state lies within that goal's thresholds, or
every state from that goal's coming true to the episode's last stayed within them
(:func:`hacaudit.audit.engine.metrics.plan_end_outcomes`). Each case below is built so that the
answer is known; the last test draws the outcome at random and checks the estimate and
its interval against the probability it was drawn with.
"""

from __future__ import annotations

import numpy as np
import pytest
from synth_logs import Ep, G
from test_audit_truth import _cover, _unbiased, audit, write_log

from hacaudit.audit.engine import metrics
from hacaudit.events import PlanEnd, PlanStop

H = 4
THR = np.array([1.0, 1.0])
G1, LAND = (10.0, 0.0), (20.0, 0.0)
FAR = (-500.0, 0.0)


def _states(T: int, final=LAND, bounce: bool = True) -> list[tuple[float, float]]:
    """Goal 1 visited at 4, the landing goal at 8; then out of it (a bounce) and ``final`` at T."""
    s = [(-100.0 - t, 0.0) for t in range(T + 1)]
    s[4], s[8] = G1, LAND
    for t in range(9, T):
        s[t] = (LAND[0] + (3.0 if bounce else 0.2), 0.0)
    s[T] = final
    return s


def _episode(T: int = 14, final=LAND, terminated: bool = True, end=PlanEnd.ENDS_EPISODE,
             goals=(G1, LAND), plan_times=(0,), bounce: bool = True) -> Ep:
    windows = [G(t, min(t + H, T), (0.0, 0.0), -100.0, -1.0, (True, True)) for t in range(0, T, H)]
    plans = [(t, list(goals), PlanStop.MAX_GOALS, [-100.0] * len(goals), end) for t in plan_times]
    return Ep(_states(T, final, bounce), [-1.0] * T, windows, plans, terminated=terminated)


@pytest.mark.parametrize("case, episode, explained, outcome", [
    ("ended at the landing goal after a bounce", _episode(), 14, "came_true"),
    ("ended elsewhere (a crash)", _episode(final=FAR), 8, "ended_elsewhere"),
    ("cut by the time limit", _episode(terminated=False), 8, "cut_off"),
    ("no end foretold (the max goals)", _episode(end=PlanEnd.MAX_GOALS), 8, None),
    ("a fixed point, ended there", _episode(end=PlanEnd.FIXED_POINT), 14, "came_true"),
    ("a fixed point, ended elsewhere", _episode(end=PlanEnd.FIXED_POINT, final=FAR), 8, "ended_elsewhere"),
    ("a log from before plan ends", _episode(end=PlanEnd.UNKNOWN), 8, None),
    ("ended after t + (n + 2) H = 16", _episode(T=17), 8, "ended_there_late"),
    ("ended after t + (n + 2) H = 16, staying all along", _episode(T=17, bounce=False), 17, "came_true"),
    ("cut by the time limit, staying all along", _episode(terminated=False, bounce=False), 14, "came_true"),
    ("a fixed point held to the time limit", _episode(terminated=False, bounce=False,
                                                      end=PlanEnd.FIXED_POINT), 14, "came_true"),
    ("the max goals, staying all along", _episode(bounce=False, end=PlanEnd.MAX_GOALS), 8, None),
    ("ended at t + (n + 2) H = 16", _episode(T=16), 16, "came_true"),
    ("goal 2 never came true", _episode(goals=(G1, (60.0, 0.0))), 4, "broke"),
])
def test_steps_explained_by_a_plan_that_foretells_the_end(tmp_path, case, episode, explained, outcome):
    r, _ = audit(write_log(tmp_path / "e.mcap", [episode] * 3))
    h = r.plan_horizon
    assert h.plans == 3, case
    assert h.steps.median == explained, case
    to_goal = 8 if explained != 4 else 4
    assert h.to_last_goal.median == to_goal, case  # the steps to the last goal never change
    foretold = episode.plans[0][4] in (PlanEnd.ENDS_EPISODE, PlanEnd.FIXED_POINT)
    assert h.end_came_true.n == (3 if foretold else 0), case
    if foretold:
        assert h.end_came_true.total == (3 if explained > 8 else 0), case
    # how each foretold end turned out: the three plans in one row, the others at 0
    assert h.end_outcomes == {k: (3 if k == outcome else 0) for k in metrics.END_OUTCOMES.values()}, case
    # and the same counts under the kind of stable goal the plans ended at (the synthetic
    # log's config names no rest dims, so a fixed point is not split by rest)
    kind = {PlanEnd.FIXED_POINT: "fixed_point", PlanEnd.ENDS_EPISODE: "ends_episode"}.get(episode.plans[0][4])
    assert h.end_outcomes_by_end == ({kind: h.end_outcomes} if kind else {}), case
    # where an episode ended elsewhere, the dim that was off (the crash is off in x alone)
    assert h.elsewhere_off_in == ({"s[0]": 3, "s[2]": 0} if outcome == "ended_elsewhere" else {}), case


@pytest.mark.parametrize("rest_dims, kind", [([1], "fixed_point_at_rest"), ([0], "fixed_point_moving"),
                                             ([], "fixed_point")])
def test_a_fixed_point_end_is_split_by_whether_its_goal_is_at_rest(tmp_path, rest_dims, kind):
    """The landing goal (20, 0) is at rest when dim 1 is the env's velocity, in motion when
    dim 0 is; a log whose config names no rest dims keeps the fixed points whole. The
    outcomes are the same either way (ended there; ended elsewhere)."""
    import dataclasses
    import json

    from hacaudit.audit.engine.aggregate import READ_TOPICS, Auditor
    from hacaudit.recording import LogReader

    for final, outcome in ((LAND, "came_true"), (FAR, "ended_elsewhere")):
        path = write_log(tmp_path / f"{kind}-{outcome}.mcap", [_episode(end=PlanEnd.FIXED_POINT, final=final)] * 3)
        reader = LogReader(path)
        config = {**json.loads(reader.metadata.config_json), "env": {"rest_dims": rest_dims}}
        a = Auditor(dataclasses.replace(reader.metadata, config_json=json.dumps(config)), path=str(path))
        a.consume(reader.messages(READ_TOPICS))
        h = a.finish().plan_horizon
        assert h.end_outcomes_by_end == {kind: {k: (3 if k == outcome else 0) for k in metrics.END_OUTCOMES.values()}}


def test_the_pure_function_on_one_episode():
    s = np.asarray(_states(14))
    times = np.array([0, 1, 2])
    goals = np.asarray([[G1, LAND]] * 3)
    lengths = np.array([2, 2, 1])
    tau = np.array([[4, 8], [4, 8], [4, -1]])
    foretold = np.array([True, False, True])

    def outcomes(states, terminated, tau=tau, times=times, goals=goals, lengths=lengths, foretold=foretold):
        return metrics.plan_end_outcomes(states, terminated, times, goals, lengths, foretold, tau, H,
                                         THR).tolist()

    # plan 0 holds and ends; plan 1 foretells nothing; plan 2's one goal (G1) is not where it ended
    assert outcomes(s, True) == [metrics.END_CAME_TRUE, metrics.END_NOT_FORETOLD, metrics.END_ELSEWHERE]
    # cut by a time limit: only a plan whose states stayed within its last goal to the end
    assert outcomes(s, False) == [metrics.END_CUT, metrics.END_NOT_FORETOLD, metrics.END_CUT]
    still = np.asarray(_states(14, bounce=False))
    assert outcomes(still, False) == [metrics.END_CAME_TRUE, metrics.END_NOT_FORETOLD, metrics.END_CUT]
    # a goal of plan 0 broke; plan 2 has one goal, which came true
    broke = np.array([[4, -1], [4, 8], [4, -1]])
    assert outcomes(s, True, tau=broke) == [metrics.END_BROKE, metrics.END_NOT_FORETOLD, metrics.END_ELSEWHERE]
    assert outcomes(s, True, tau=tau[:0], times=times[:0], goals=goals[:0], lengths=lengths[:0],
                    foretold=foretold[:0]) == []


PE = 0.7  # the probability that an episode ends at the landing goal its plans foretold


def test_the_share_of_ends_that_came_true_and_the_mean_horizon_recover_the_truth(tmp_path):
    """Four plans per episode (t = 0..3), all foretelling the end; the episode ends at the
    landing goal with probability PE, so the true share is PE and the true mean horizon
    PE * (T - mean t) + (1 - PE) * (8 - mean t). The four plans of an episode share one
    outcome: the interval must treat the episode as the unit, or it covers too rarely."""
    T, t_mean = 14, 1.5
    truth_h = PE * (T - t_mean) + (1 - PE) * (8 - t_mean)
    cov_share = cov_h = 0
    shares, horizons = [], []
    for seed in range(20):
        rng = np.random.default_rng(300 + seed)
        eps = [_episode(final=LAND if rng.random() < PE else FAR, plan_times=(0, 1, 2, 3))
               for _ in range(80)]
        r, _ = audit(write_log(tmp_path / f"s{seed}.mcap", eps))
        e, m = r.plan_horizon.end_came_true, r.plan_horizon.mean_steps
        assert e.n == 320 and e.episodes == 80
        assert e.high - e.low < 0.4
        cov_share += _cover(e, PE)
        cov_h += _cover(m, truth_h)
        shares.append(e.value)
        horizons.append(m.value)
    assert cov_share >= 16 and cov_h >= 16, (cov_share, cov_h)
    assert _unbiased(shares, PE) and _unbiased(horizons, truth_h)
