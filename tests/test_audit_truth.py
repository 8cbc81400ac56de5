"""Ground truth: the report recovers values known by construction, within its intervals.

Synthetic agents, written with the project's own recorder (tests/synth_logs.py):

* :func:`plan_episodes`: each episode is a run of plan blocks. A plan of ``n`` goals is
  made at a block's start ``i``; goal ``k`` comes true (its state visited at
  ``i + k H``, inside its window) with probability ``p_k`` given that goal ``k - 1``
  did, and its reward condition holds with probability ``q``. So the true reliability
  at ``k`` is ``prod_{j <= k} p_j q_j`` (state only: ``prod p_j``) and the true mean plan
  horizon ``H sum_k prod_{j <= k} p_j q_j``. Out of order, a goal after the chain broke
  is still visited with probability ``p_k``: it must not count. The last block of every
  episode is cut by the time limit at a random step: its goals whose window passes the
  end are not evaluated, whatever happened to them.
* :func:`goal_episodes`: each goal is satisfied at proposal with probability ``pi`` and
  reached with probability ``r_trivial`` or ``r_hard``.

Each figure is checked on 20 seeds, two ways: the two-sided 95 % interval covers the
truth on at least 16 of them (a binomial test of nominal coverage at the 1 % level: 15
or fewer happens with probability 0.003 when coverage is 95 %) and is narrow enough to
mean something; and the mean estimate over the seeds is within 3 standard errors of
the truth (so a bias of a point or two fails). The old reliability estimator (``hacaudit.report/1``, kept as
:func:`hacaudit.audit.engine.metrics.plan_goals_realised`) is shown to miss the truth on the
same logs.
"""

from __future__ import annotations

import numpy as np
import pytest
from synth_logs import Ep, G, golden_episodes, settled
from synth_logs import write_log as _write_log

from hacaudit.audit import Auditor
from hacaudit.audit.engine.aggregate import READ_TOPICS
from hacaudit.audit.engine.figures.legacy import OldReliability
from hacaudit.audit.engine.figures.sensitivity import Sensitivity
from hacaudit.audit.engine.intervals import ClusterSums
from hacaudit.events import Actor, PlanStop, ProbeResult
from hacaudit.recording import LogReader

H = 4
N_GOALS = 3
SEEDS = range(20)
P = (0.8, 0.7, 0.6)
Q = 0.9


def _cover(est, truth: float) -> bool:
    return est.enough and est.low <= truth <= est.high


def _unbiased(values: list[float], truth: float) -> bool:
    v = np.asarray(values, dtype=float)
    return abs(v.mean() - truth) < 3 * v.std(ddof=1) / np.sqrt(v.size)


def _windows(T: int) -> list[G]:
    """Executed goals covering the episode (every step belongs to one), all reached."""
    return [G(t, min(t + H, T), (0.0, 0.0), -100.0, -1.0, (True, True)) for t in range(0, T, H)]


def plan_episodes(rng: np.random.Generator, episodes: int = 30, blocks: int = 3,
                  in_order: bool = True) -> list[Ep]:
    L = (N_GOALS + 1) * H
    out = []
    for e in range(episodes):
        T = blocks * L + int(rng.integers(1, L))  # the last block is cut by the time limit
        states = [(-1000.0 - t, -1000.0 - 3 * e) for t in range(T + 1)]  # far from every goal
        plans = []
        for b in range(blocks + 1):
            i = b * L
            goals = [(1000.0 * e + 100.0 * b + 10.0 * k, 50.0) for k in range(1, N_GOALS + 1)]
            rewards, alive = [], True
            for k in range(1, N_GOALS + 1):
                met = rng.random() < Q
                rewards.append(-H if met else -H + 0.5)  # collected is -H (reward -1 a step)
                visit = rng.random() < P[k - 1]
                if (alive or not in_order) and visit and i + k * H <= T:
                    states[i + k * H] = goals[k - 1]
                alive = alive and visit
            plans.append((i, goals, PlanStop.MAX_GOALS, rewards))
        out.append(Ep(states, [-1.0] * T, _windows(T), plans))
    return out


def audit(path, extra=()):
    reader = LogReader(path)
    a = Auditor(reader.metadata, path=str(path))
    a.figures += list(extra)
    a.consume(reader.messages(READ_TOPICS))
    return a.finish(), a


def write_log(path, episodes, order="eval"):
    return _write_log(path, episodes, order=order, H_steps=H)


def _truth(k: int, reward: bool) -> float:
    return float(np.prod([p * (Q if reward else 1.0) for p in P[:k]]))


@pytest.fixture(scope="module")
def plan_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("truth")
    out = {}
    for order in ("in_order", "out_of_order"):
        for seed in SEEDS:
            rng = np.random.default_rng(1000 * (order == "in_order") + seed)
            eps = plan_episodes(rng, in_order=order == "in_order")
            out[order, seed] = audit(write_log(d / f"{order}{seed}.mcap", eps))
    return out


@pytest.mark.parametrize("order", ["in_order", "out_of_order"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_reliability_recovers_the_true_value(plan_logs, order, k):
    full = state = 0
    values, values_s = [], []
    for seed in SEEDS:
        r, _ = plan_logs[order, seed]
        x = r.reliability.per_k[k - 1]
        assert x.realised.high - x.realised.low < 0.25
        full += _cover(x.realised, _truth(k, True))
        state += _cover(x.state_only, _truth(k, False))
        values.append(x.realised.value)
        values_s.append(x.state_only.value)
    assert full >= 16 and state >= 16, (full, state)
    assert _unbiased(values, _truth(k, True)) and _unbiased(values_s, _truth(k, False))


def test_goals_past_a_time_limit_end_are_not_evaluated(plan_logs):
    r, _ = plan_logs["in_order", 0]
    per_k = r.reliability.per_k
    assert all(x.not_evaluated > 0 for x in per_k)  # every episode's last block is cut
    assert [x.realised.n for x in per_k] == sorted((x.realised.n for x in per_k), reverse=True)


def test_plan_horizon_recovers_the_true_mean():
    """The mean plan horizon H * sum_k prod_{j<=k} p_j q_j, over plans fully evaluated."""
    truth = H * sum(_truth(k, True) for k in range(1, N_GOALS + 1))
    covered, values = 0, []
    for seed in SEEDS:
        rng = np.random.default_rng(5000 + seed)
        r, _ = audit(write_log(_tmp() / f"h{seed}.mcap", plan_episodes(rng)))
        m = r.plan_horizon.mean_steps
        assert m.enough and m.high - m.low < 4.0  # truth about 5.9 steps
        covered += _cover(m, truth)
        values.append(m.value)
    assert covered >= 16 and _unbiased(values, truth), (covered, np.mean(values), truth)


@pytest.mark.slow
def test_the_old_reliability_estimator_is_biased():
    """Documentation: report/1 counted a goal reached out of order, or reached before a
    time-limit end cut its window, and left out the unreached goals of such windows.
    On short episodes (one whole plan block, then a cut one: the MountainCar case), its
    mean over 20 seeds lies more than 3 standard errors above its own (state-only)
    truth at k = 2 and 3, while the new state-only figure on the same logs does not."""
    for in_order, at_least in ((True, 0.03), (False, 0.15)):
        old: dict[int, list] = {2: [], 3: []}
        new: dict[int, list] = {2: [], 3: []}
        for seed in SEEDS:
            eps = plan_episodes(np.random.default_rng(7000 + seed), episodes=100, blocks=1,
                                in_order=in_order)
            r, a = audit(write_log(_tmp() / f"old{in_order}{seed}.mcap", eps), [OldReliability()])
            for k in (2, 3):
                old[k].append(a.figures[-1].result(None)[k - 1].share)
                new[k].append(r.reliability.per_k[k - 1].state_only.value)
        for k in (2, 3):
            truth = _truth(k, False)
            assert not _unbiased(old[k], truth) and np.mean(old[k]) - truth > at_least, (
                in_order, k, np.mean(old[k]), truth)
            assert _unbiased(new[k], truth), (in_order, k, np.mean(new[k]), truth)


# ----------------------------------------------------------------- trivial goals

PI, R_TRIVIAL, R_HARD = 0.4, 0.95, 0.6


def goal_episodes(rng: np.random.Generator, episodes: int = 40, goals: int = 10) -> list[Ep]:
    out = []
    for _ in range(episodes):
        T = goals * H
        states = [(float(t), 0.0) for t in range(T + 1)]
        gs = []
        for j in range(goals):
            t0 = j * H
            trivial = rng.random() < PI
            hit = rng.random() < (R_TRIVIAL if trivial else R_HARD)
            goal = states[t0] if trivial else (states[t0][0] + 3.0, 0.0)
            gs.append(G(t0, t0 + H, goal, -100.0, -1.0, (hit, True)))
            ep = settled(Ep(states, [-0.25] * T, gs))  # the states agree with the claims
            states = ep.states
        out.append(ep)
    return out


def test_trivial_goals_and_the_reach_of_the_rest():
    cov_triv = cov_hard = 0
    triv, hard = [], []
    for seed in SEEDS:
        rng = np.random.default_rng(9000 + seed)
        r, _ = audit(write_log(_tmp() / f"g{seed}.mcap", goal_episodes(rng)))
        a = r.goal_lead.by_proposer["agent"]
        assert a.goals == 400 and a.steps_trivial.median == H
        cov_triv += _cover(a.trivial, PI)
        cov_hard += _cover(a.reach_nontrivial, R_HARD)
        # the pooled rate mixes both kinds: it is above the non-trivial rate
        assert a.reach_all.value > a.reach_nontrivial.value
        triv.append(a.trivial.value)
        hard.append(a.reach_nontrivial.value)
    assert cov_triv >= 16 and cov_hard >= 16, (cov_triv, cov_hard)
    assert _unbiased(triv, PI) and _unbiased(hard, R_HARD)


def test_pooled_reach_shares_recover_the_true_share():
    """The pooled shares of the reach section (all goals, per proposer, per level) carry an
    interval with episodes as clusters; it covers the true pooled share
    PI * R_TRIVIAL + (1 - PI) * R_HARD on at least 16 of 20 seeds."""
    truth = PI * R_TRIVIAL + (1 - PI) * R_HARD
    covered, values = 0, []
    for seed in SEEDS:
        rng = np.random.default_rng(9000 + seed)
        r, _ = audit(write_log(_tmp() / f"p{seed}.mcap", goal_episodes(rng)))
        ci = r.reach.goals_ci
        assert ci.n == r.reach.goals.total == 400 and ci.value == pytest.approx(r.reach.goals.share)
        assert r.reach.by_proposer_ci["agent"] == ci and set(r.reach.by_level_ci) == set(r.reach.by_level)
        covered += _cover(ci, truth)
        values.append(ci.value)
    assert covered >= 16, covered
    assert _unbiased(values, truth)


def test_teacher_goals_are_kept_out_of_the_headline(tmp_path):
    """Per episode: 2 agent goals (1 reached) and 2 teacher goals (both reached)."""
    eps = []
    for _ in range(5):
        T = 4 * H
        states = [(float(t), 0.0) for t in range(T + 1)]
        gs = [G(j * H, (j + 1) * H, (j * H + 3.0, 0.0), -100.0, -1.0, (j != 1, True),
                proposer=Actor.TEACHER if j >= 2 else Actor.AGENT) for j in range(4)]
        eps.append(settled(Ep(states, [-0.25] * T, gs)))
    r, _ = audit(write_log(tmp_path / "train.mcap", eps, order="train"))
    assert r.reach.per_episode.mean == 0.5
    assert r.reach.per_episode_teacher.mean == 1.0
    assert r.reach.per_episode_pooled.mean == 0.75


# ----------------------------------------------------------------- termination


def _one_plan_episode(terminated: bool) -> Ep:
    """T = 10, H = 4; a plan at t=0 of 3 goals: goal 1 reached at 4, goals 2-3 never.

    Goal 2's window (0, 12] and goal 3's (0, 16] pass the end: evaluated (failed) only
    when the episode terminated.
    """
    T = 10
    states = [(-100.0 - t, 0.0) for t in range(T + 1)]
    states[4] = (10.0, 0.0)
    return Ep(states, [-1.0] * T, _windows(T),
              [(0, [(10.0, 0.0), (20.0, 0.0), (30.0, 0.0)], PlanStop.MAX_GOALS, [-100.0] * 3)],
              terminated=terminated)


@pytest.mark.parametrize("terminated", [True, False])
def test_a_plan_past_a_terminal_end_has_failed_there(tmp_path, terminated):
    r, _ = audit(write_log(tmp_path / "t.mcap", [_one_plan_episode(terminated)] * 3))
    per_k = r.reliability.per_k
    assert [x.realised.total for x in per_k] == [3, 0, 0]
    assert [x.realised.n for x in per_k] == ([3, 3, 3] if terminated else [3, 0, 0])
    assert [x.not_evaluated for x in per_k] == ([0, 0, 0] if terminated else [0, 3, 3])
    assert r.reliability.fully_evaluated == (3 if terminated else 0)
    if terminated:
        assert r.reliability.first_break == {2: 3}
        assert r.plan_horizon.steps.median == 4.0
        assert r.plan_horizon.steps_left.median == 10.0  # made at t = 0 of T = 10: all 10 steps left


# ----------------------------------------------------------------- sensitivity


def test_a_missing_goal_is_a_plan_change():
    """Probes with plan lengths (schema 1.2): the same common goals but another length is a
    plan change; the reward change is summarised beside it."""
    acc = Sensitivity()
    z = np.zeros(2)
    for i, (n_a, n_b, pc, rc) in enumerate([(3, 3, 0.2, 1.0), (3, 1, 0.2, 5.0), (2, 4, 0.0, 3.0),
                                            (2, 2, 1.5, 0.0)]):
        acc.add(ProbeResult(step=i, source_step=i, episode=0, noise_scale=0.5, state=np.zeros(3),
                            perturbed_state=np.zeros(3), goal_state=z, goal_reward=-1.0,
                            perturbed_goal_state=z, perturbed_goal_reward=-1.0, goal_change=0.1,
                            plan_goals=min(n_a, n_b), plan_change=pc, beyond_threshold=False,
                            perturbation=0.5, plan_goals_original=n_a, plan_goals_perturbed=n_b,
                            plan_reward_change=rc))
    (x,) = acc.report("log").per_scale
    assert (x.plan_beyond.count, x.plan_beyond.total) == (3, 4)  # two by length, one by distance
    assert (x.length_changed.count, x.length_changed.total) == (2, 4)
    assert x.reward_change.median == 2.0 and x.reward_change.max == 5.0


# ----------------------------------------------------------------- intervals


def wilson_text(k: int, n: int, z: float = 1.959964) -> str:
    """The 95% Wilson score interval of k of n, by the textbook formula, as the report prints it."""
    p = k / n
    centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return f"[{100 * (centre - half) / (1 + z * z / n):.1f}, {100 * (centre + half) / (1 + z * z / n):.1f}]"



def test_counts_print_with_their_wilson_interval():
    from hacaudit.audit.engine.report import Share
    from hacaudit.audit.engine.tables import share_ci

    for k, n in ((1, 4), (2, 4), (1, 2), (88, 94)):
        assert share_ci(Share.of(k, n)) == f"{100 * k / n:.1f}% {wilson_text(k, n)} ({k}/{n})"


def test_a_share_of_everything_still_has_a_lower_bound_and_few_items_say_so():
    c = ClusterSums()
    for _ in range(10):
        c.add(5, 5)
    e = c.share()
    assert e.value == 1.0 and 0.9 < e.low < 1.0 and e.high == 1.0
    few = ClusterSums()
    few.add(5, 5)
    few.add(5, 5)
    assert not few.share().enough and few.share().value is None


def test_correlated_items_widen_the_interval():
    """Items that all agree within an episode carry about one episode's information."""
    iid, clustered = ClusterSums(), ClusterSums()
    for e in range(40):
        iid.add(10, 5)  # half of every episode
        clustered.add(10, 10 if e % 2 else 0)  # whole episodes
    a, b = iid.share(), clustered.share()
    assert a.value == b.value == 0.5
    assert (b.high - b.low) > 2.5 * (a.high - a.low)


_TMP: list = []


def _tmp():
    import tempfile
    from pathlib import Path

    if not _TMP:
        _TMP.append(Path(tempfile.mkdtemp(prefix="hacaudit-truth-")))
    return _TMP[0]


def test_the_other_shares_carry_n_and_an_interval_too(tmp_path):
    """Hindsight replacements, goals missed per dim, the teacher's share: clustered estimates."""
    from synth_logs import simple_episodes

    good = [[True] * 9 + [False]] * 5 + [[True] * 10] * 5  # 5 misses in 100 goals, 10 episodes
    r, _ = audit(write_log(tmp_path / "s.mcap", simple_episodes(good)))
    rep = r.hindsight.replaced_estimate
    assert rep.enough and rep.value == 0.05 and (rep.n, rep.episodes) == (100, 10)
    assert rep.low < 0.05 < rep.high
    dim2 = r.reach.dims_missed[1].estimate
    assert dim2.value == 0.05 and dim2.n == 100
    assert r.teacher.estimate.value == 0.0 and r.teacher.estimate.n == 100
    golden, _ = audit(write_log(tmp_path / "g.mcap", golden_episodes()))
    assert not golden.hindsight.replaced_estimate.enough  # 7 goals in 3 episodes


def test_stability_shares_recover_the_true_share_with_correlated_pairs():
    """Pairs of plans within an episode share that episode's chance of a move beyond the
    thresholds (drawn around P_MOVE): the share's interval, with episodes as clusters,
    still covers P_MOVE on at least 16 of 20 seeds, and its estimate is unbiased."""
    from hacaudit.audit.engine.figures.stability import _Stab

    p_move, estimates, covered = 0.3, [], 0
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        stab = _Stab()
        for _ in range(40):
            p_e = rng.beta(3 * p_move / (1 - p_move), 3)  # mean p_move, strongly varying by episode
            pairs = int(rng.integers(5, 60))
            moved = rng.random(pairs) < p_e
            dist = np.where(moved, rng.uniform(1.0, 5.0, pairs), rng.uniform(0.0, 0.99, pairs))
            stab.add(dist[:, None])
        (at1,) = stab.report(0.95)
        estimates.append(at1.beyond_ci.value)
        covered += _cover(at1.beyond_ci, p_move)
    assert covered >= 16, covered
    assert _unbiased(estimates, p_move)


def test_compare_gives_intervals_for_the_estimated_figures():
    """``compare``'s difference of two independent estimates: b - a with the normal interval
    of their standard errors; it covers the true difference of two synthetic reliabilities
    (plans whose goal 1 comes true with probability 0.8 and 0.6) on at least 16 of 20 seeds."""
    from hacaudit.audit.engine.intervals import Estimate
    from hacaudit.audit.gate.checks import estimate_difference

    a = Estimate(0.5, 400, 40, 0.45, 0.55, 0.95, True, kind="share", n_eff=100.0)
    b = Estimate(0.7, 400, 40, 0.65, 0.75, 0.95, True, kind="share", n_eff=100.0)
    diff, low, high = estimate_difference(a, b, 0.95)
    half = 1.959964 * np.hypot(np.sqrt(0.25 / 100), np.sqrt(0.21 / 100))
    assert diff == pytest.approx(0.2) and low == pytest.approx(0.2 - half) and high == pytest.approx(0.2 + half)
    assert estimate_difference(a, Estimate(None, 3, 1, None, None, 0.95, False), 0.95) == (None, None, None)
    covered = 0
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        ests = []
        for p in (0.8, 0.6):
            sums = ClusterSums()
            for _ in range(40):
                p_e = np.clip(rng.normal(p, 0.1), 0, 1)  # episodes differ
                n = int(rng.integers(5, 30))
                sums.add(n, int((rng.random(n) < p_e).sum()))
            ests.append(sums.share(0.95))
        _, low, high = estimate_difference(ests[0], ests[1], 0.95)
        covered += low <= -0.2 <= high
    assert covered >= 16, covered


# ----------------------------------------------------------------- the headline share's interval


def _reach_logs(p: float, logs: int, seed: int, episodes: int = 8, spread: float = 0.0):
    """``logs`` synthetic logs of ``episodes`` episodes each, every episode 3 to 8 one-step goals
    reached independently with the episode's own chance (``p``; with ``spread``, drawn per
    episode from a Beta of mean ``p``): the true mean per-episode reach rate is ``p`` by
    construction. Yields each log's report."""
    from synth_logs import simple_episodes

    rng = np.random.default_rng(seed)
    for i in range(logs):
        chances = rng.beta(p * spread, (1 - p) * spread, episodes) if spread else np.full(episodes, p)
        rates = [list(rng.random(int(rng.integers(3, 9))) < c) for c in chances]
        yield audit(write_log(_tmp() / f"share{seed}-{i}.mcap", simple_episodes(rates)))[0]


@pytest.mark.parametrize("p, spread", [(0.9, 0.0), (0.7, 4.0)])
def test_the_headline_share_covers_the_truth_at_the_nominal_rate(p, spread):
    """The headline (the mean per-episode reach rate) as a share with a bounded interval: over
    120 logs of 8 episodes whose true share is ``p`` by construction (independent goals, or a
    chance that varies by episode), the two-sided 95% interval covers ``p`` at about the nominal
    rate (at least 108 of 120: 90%; 95% nominal makes fewer than 1 in 100 such runs fail), is
    never of zero width, and its estimate is unbiased."""
    reports = list(_reach_logs(p, 120, seed=31 if spread else 30, spread=spread))
    ests = [r.reach.per_episode_ci for r in reports]
    assert all(e.enough and e.kind == "share" and e.n == 8 for e in ests)
    assert all(e.high - e.low > 0 for e in ests)
    covered = sum(_cover(e, p) for e in ests)
    assert 108 <= covered <= 120, covered
    assert _unbiased([e.value for e in ests], p)
    # and the gate and the summary read this very interval
    r = reports[0]
    from hacaudit.audit.engine.report import to_json_dict

    doc = to_json_dict(r)
    reach = next(v for v in doc["summary"]["verdicts"] if v["figure"] == "reach")
    assert (reach["low"], reach["high"]) == (ests[0].low, ests[0].high)


def test_a_share_of_every_goal_has_an_interval_of_positive_width():
    """Every goal of every episode reached (a true share of 1): the t-interval of per-episode
    rates that never vary would be "100.0% [100.0, 100.0]"; the binomial floor gives a lower
    bound below 1 that still covers 1, and the verdict and the gate use it."""
    for r in _reach_logs(1.0, 5, seed=32, episodes=5):
        e = r.reach.per_episode_ci
        assert e.value == 1.0 and e.high == pytest.approx(1.0) and 0.8 < e.low < 1.0, e
        assert r.reach.per_episode.std == 0.0  # the spread a t-interval would have used
        v = next(v for v in r.summary.verdicts if v.figure == "reach")
        assert v.low == e.low and v.bound < 1.0


def test_the_share_of_episodes_estimator_on_many_draws():
    """:func:`~hacaudit.audit.engine.intervals.share_of_episodes` alone, 2,000 draws per case: its 95%
    interval covers the true share between 92% and 99.5% of the time, independent goals or a
    share that varies by episode, few episodes or many, and is never of zero width."""
    from hacaudit.audit.engine.intervals import share_of_episodes

    rng = np.random.default_rng(33)
    for p, episodes, spread in ((0.97, 5, 0.0), (0.9, 20, 0.0), (0.8, 10, 5.0), (0.5, 5, 3.0), (0.95, 100, 0.0)):
        covered = zero = 0
        for _ in range(2000):
            n = rng.integers(3, 9, episodes)
            chance = rng.beta(p * spread, (1 - p) * spread, episodes) if spread else np.full(episodes, p)
            e = share_of_episodes(rng.binomial(n, chance) / n, n)
            covered += e.low <= p <= e.high
            zero += e.high <= e.low
        assert 0.92 <= covered / 2000 <= 0.995 and zero == 0, (p, episodes, spread, covered)
