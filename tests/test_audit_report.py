"""Golden tests: the report of hand-made episodes matches figures worked out by hand.

The episodes are in tests/synth_logs.py (goal dims: state dims 0 and 2,
thresholds 1, H = 2). Episode 0 (8 steps) has four goals (reached, missed in dim 2,
missed in dim 2 after a state jump, reached by a teacher goal) and seven plans;
episode 1 (4 steps) two reached goals and one plan; episode 2 (2 steps) one goal
missed in both dims.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from synth_logs import golden_episodes, simple_episodes, write_log, write_truncated_log

from hacaudit.audit import REPORT_SCHEMA, audit_log, to_json_dict
from hacaudit.audit.engine.report import Share


@pytest.fixture(scope="module")
def golden(tmp_path_factory):
    path = write_log(tmp_path_factory.mktemp("golden") / "eval.mcap", golden_episodes())
    return audit_log(path)


def close(a, b):
    return a == pytest.approx(b, abs=1e-12)


def test_metadata(golden):
    m = golden.meta
    assert (m.env_id, m.kind, m.seed, m.goal_dims, m.thresholds) == ("Synthetic-v0", "eval", 7, (0, 2), (1.0, 1.0))
    assert (m.H, m.H_source) == (2, "config")
    assert (m.episodes, m.env_steps, m.incomplete_episodes, m.truncated) == (3, 14, 0, False)
    assert golden.schema == REPORT_SCHEMA


def test_reach_rates_quartiles_and_histogram(golden):
    d = golden.reach.per_episode_pooled  # all goals: 2/4, 2/2, 0/1
    assert d.n == 3 and close(d.mean, 0.5) and close(d.median, 0.5)
    assert close(d.q1, 0.25) and close(d.q3, 0.75) and close(d.std, 0.5)
    assert (d.min, d.max) == (0.0, 1.0)
    assert golden.reach.goals == Share(4, 7, 4 / 7)


def test_the_headline_reach_rate_is_the_agents_own(golden):
    """Episode 0's teacher goal (reached) is left out of the headline: 1/3, 2/2, 0/1."""
    d = golden.reach.per_episode
    assert d.n == 3 and close(d.mean, 4 / 9) and close(d.median, 1 / 3)
    assert golden.reach.histogram.counts == (1, 0, 0, 1, 0, 0, 0, 0, 0, 1)
    t = golden.reach.per_episode_teacher
    assert (t.n, t.mean) == (1, 1.0)
    np.testing.assert_allclose(golden.series.reach_rates, [1 / 3, 1.0, 0.0])


def test_reach_by_proposer_level_and_dim(golden):
    r = golden.reach
    assert r.by_proposer == {"agent": Share(3, 6, 0.5), "teacher": Share(1, 1, 1.0)}
    assert r.by_level == {1: Share(4, 7, 4 / 7)}
    assert [(x.dim, x.missed.count, x.missed.total) for x in r.dims_missed] == [(0, 1, 7), (2, 3, 7)]
    assert (r.trend.tenth, r.trend.first_tenth_mean, r.trend.last_tenth_mean) == (1, 1 / 3, 0.0)


def test_the_figures_receive_each_goal_as_named_records(tmp_path):
    """What every figure's ``add`` is given for episode 0: its four goals, proposed and ended,
    as records whose named fields hold the values worked out from the episode (a teacher
    goal, a subgoal test, misses in dim 2, margins of reward collected over the minimum)."""
    from synth_logs import write_log as write

    from hacaudit.audit.engine.aggregate import READ_TOPICS, Auditor
    from hacaudit.audit.engine.figures.base import Outcome, Proposal
    from hacaudit.recording import LogReader

    class Views:
        name, verdicts = "views", ()

        def __init__(self):
            self.seen = []

        def add(self, view):
            self.seen.append(view)

        def result(self, ctx):
            return None

    reader = LogReader(write(tmp_path / "eval.mcap", golden_episodes()))
    auditor, views = Auditor(reader.metadata, path="eval.mcap"), Views()
    auditor.figures.append(views)
    auditor.consume(reader.messages(READ_TOPICS))
    auditor.finish()
    ep0 = views.seen[0]
    assert ep0.proposals == [Proposal(0, 0, "agent", False, 2.0), Proposal(1, 2, "agent", True, 2.0),
                             Proposal(2, 4, "agent", False, 2.0), Proposal(3, 6, "teacher", False, 2.5)]
    assert ep0.outcomes == [
        Outcome(goal_index=0, time=2, level=1, proposer="agent", reached=True, reached_dims=[True, True],
                reward_met=True, margin=0.5, steps_used=2),
        Outcome(goal_index=1, time=4, level=1, proposer="agent", reached=False, reached_dims=[True, False],
                reward_met=False, margin=-1.0, steps_used=2),
        Outcome(goal_index=2, time=6, level=1, proposer="agent", reached=False, reached_dims=[True, False],
                reward_met=True, margin=1.0, steps_used=2),
        Outcome(goal_index=3, time=8, level=1, proposer="teacher", reached=True, reached_dims=[True, True],
                reward_met=True, margin=0.0, steps_used=2)]
    assert [o.reached for v in views.seen for o in v.outcomes] == [True, False, False, True, True, True, False]


def positional_record_reads(source: str) -> list[int]:
    """Lines of ``source`` that read a goal record (an element of ``X.outcomes`` or
    ``X.proposals``, ``self`` aside) by position: unpacked in a loop, or subscripted by a
    number."""
    import ast

    tree = ast.parse(source)
    loops = [(n.target, n.iter) for n in ast.walk(tree) if isinstance(n, (ast.For, ast.comprehension))]
    bad, names = [], set()
    for target, it in loops:
        if (isinstance(it, ast.Attribute) and it.attr in ("outcomes", "proposals")
                and not (isinstance(it.value, ast.Name) and it.value.id == "self")):
            if isinstance(target, ast.Name):
                names.add(target.id)
            else:
                bad.append(it.lineno)
    for n in ast.walk(tree):
        if isinstance(n, ast.Subscript) and isinstance(n.slice, ast.Constant) and isinstance(n.slice.value, int):
            inner = n.value
            if (isinstance(inner, ast.Name) and inner.id in names) or (
                    isinstance(inner, ast.Subscript) and isinstance(inner.value, ast.Attribute)
                    and inner.value.attr in ("outcomes", "proposals")):
                bad.append(n.lineno)
    return sorted(bad)


def test_every_figure_reads_the_goal_records_by_name():
    from pathlib import Path

    import hacaudit.audit.engine.figures as figures

    old = ("lead_of = {p[0]: p[4] for p in v.proposals}\n"
           "for gi, _t, _level, proposer, reached, _rd, _met, _margin, used in v.outcomes:\n"
           "    pass\n"
           "first = v.outcomes[0][4]\n"
           "for o in self.outcomes:\n"
           "    o[1]\n")
    assert positional_record_reads(old) == [1, 1, 2, 4]  # the reader sees the old forms
    found = {p.name: positional_record_reads(p.read_text(encoding="utf-8"))
             for p in sorted(Path(figures.__file__).parent.glob("*.py"))}
    assert not {k: v for k, v in found.items() if v}, found


def test_reward_satisfaction(golden):
    # margins 0.5, -1, 1, 0 | 0.8, 0.8 | -3
    assert golden.reward.met == Share(5, 7, 5 / 7)
    assert close(golden.reward.margin.mean, -0.9 / 7)
    assert close(golden.reward.margin.median, 0.5)


def test_plan_reliability_k1_to_k3(golden):
    """Worked by hand in order and in time (goal rewards -1, all met), H = 2, T = 8 and 4.

    Episode 0: the plan at t=0 holds (goals at t=2, 4, 6); t=1 realises goals 1-2 (goal 3's
    window (1, 9] passes T: not evaluated); t=2 breaks at goal 2; t=3 breaks at goal 1 (its
    goal 2 is visited, out of order, and never counts); t=4 realises goal 1 (goal 2 not
    evaluated); t=6 is not evaluated; t=8 is made at T and counts nowhere. Episode 1: goal 1
    realised, goal 2 not evaluated (the time limit ended the episode first).
    """
    rel = golden.reliability
    assert rel.plans == 7 and rel.plans_skipped == 0
    got = [(x.k, x.realised.n, x.realised.total, x.state_only.total, x.not_evaluated)
           for x in rel.per_k]
    assert got == [(1, 6, 5, 5, 1), (2, 3, 2, 2, 3), (3, 1, 1, 1, 1)]
    assert all(not x.realised.enough and x.realised.value is None for x in rel.per_k)
    assert (rel.fully_evaluated, rel.first_break, rel.held) == (2, {2: 1}, 1)


def test_plan_horizon(golden):
    h = golden.plan_horizon  # fully evaluated plans: t=0 explains 6 steps, t=2 one
    assert h.plans == 2 and sorted([h.steps.min, h.steps.max]) == [1.0, 6.0]
    assert close(h.share_of_remaining.mean, (6 / 8 + 1 / 6) / 2)
    assert sorted([h.steps_left.min, h.steps_left.max]) == [6.0, 8.0]  # the episode's 8 steps, less t


def test_plan_stability_and_revisions(golden):
    st = golden.stability
    same = [(s.j, s.pairs, s.mean, s.beyond, s.max) for s in st.same_goal]
    # pairs (t0,t1) and (t2,t3): distances j1 [0, 2], j2 [0, 9], j3 [17]
    assert same == [(1, 2, 1.0, 0.5, 2.0), (2, 2, 4.5, 0.5, 9.0), (3, 1, 17.0, 1.0, 17.0)]
    change = [(s.j, s.pairs, s.beyond, s.max) for s in st.goal_change]
    # pairs (t1,t2), (t3,t4), (t4,t6): j1 [1, 0, 0], j2 [11]
    assert change == [(1, 3, 1 / 3, 1.0), (2, 1, 1.0, 11.0)]
    assert close(st.goal_change[0].mean, 1 / 3)
    assert (st.after_reached_goal.pairs, st.after_reached_goal.mean) == (1, 1.0)
    assert (st.after_missed_goal.pairs, st.after_missed_goal.mean) == (2, 0.0)
    assert (st.after_state_jump.pairs, st.after_state_jump.mean) == (1, 0.0)
    assert (st.steady.pairs, st.steady.mean, st.steady.beyond) == (2, 1.0, 0.5)


def test_plan_lengths(golden):
    pl = golden.plan_length
    assert (pl.plans, pl.stabilised, pl.max_goals, pl.mean) == (8, 6, 2, 2.0)
    assert pl.lengths == {1: 2, 2: 4, 3: 2}


def test_hindsight_subgoal_tests_and_teacher(golden):
    h = golden.hindsight
    assert h.replaced == Share(3, 7, 3 / 7)
    assert h.replaced_by_proposer == {"agent": Share(3, 6, 0.5), "teacher": Share(0, 1, 0.0)}
    assert close(h.distance.mean, 13 / 3) and h.distance.median == 3.0 and h.distance.max == 8.0
    assert h.subgoal_test_failures == Share(1, 2, 0.5)
    t = golden.teacher
    assert t.teacher == Share(2, 14, 2 / 14) and t.agent_steps == 12
    # episode midpoints 4, 10, 13 of [0, 14] fall in tenths 3, 8 and 10
    assert [d.index for d in t.deciles if d.teacher.total] == [2, 7, 9]
    assert t.deciles[2].teacher == Share(2, 8, 0.25)


def test_returns_lengths_and_trend(golden):
    e = golden.episodes
    assert close(e.returns.mean, -5.9 / 3) and e.returns.median == -2.0
    assert close(e.return_trend.slope_per_episode, 0.75)
    assert (e.return_trend.first_tenth_mean, e.return_trend.last_tenth_mean) == (-3.5, -2.0)
    assert e.lengths.mean == pytest.approx(14 / 3) and e.length_trend.slope_per_episode == -3.0
    assert (e.terminated, e.truncated) == (1, 2)


def test_sensitivity_says_no_probe_data(golden):
    assert not golden.sensitivity.available
    assert "no probe data" in golden.sensitivity.note


def test_training_order_gives_the_same_figures(tmp_path, golden):
    """Training announces teacher windows after their steps and logs hindsight goals."""
    r = audit_log(write_log(tmp_path / "train.mcap", golden_episodes(), order="train"))
    assert r.meta.kind == "train"
    assert r.hindsight.hindsight_goals == 7
    for name in ("reach", "reward", "reliability", "stability", "plan_length", "teacher", "episodes"):
        assert getattr(r, name) == getattr(golden, name), name


def test_H_is_inferred_when_the_config_lacks_it(tmp_path, golden):
    r = audit_log(write_log(tmp_path / "noh.mcap", golden_episodes(), H_steps=None))
    assert (r.meta.H, r.meta.H_source) == (2, "inferred")
    assert r.reliability == golden.reliability


def test_truncated_log_reports_every_complete_episode(tmp_path, golden):
    partial = golden_episodes()[1]
    path = write_truncated_log(tmp_path / "cut.mcap", golden_episodes(), partial)
    r = audit_log(path)
    assert r.meta.truncated and r.meta.stop_reason
    assert (r.meta.episodes, r.meta.incomplete_episodes) == (3, 1)
    assert r.reach == golden.reach and r.reliability == golden.reliability


def test_json_is_plain_and_versioned(golden):
    data = to_json_dict(golden)
    text = json.dumps(data, allow_nan=False)
    back = json.loads(text)
    assert next(iter(back)) == "schema" and back["schema"] == "hacaudit.report/3"
    assert back["meta"]["truncated"] is False
    assert back["reach"]["per_episode_pooled"]["median"] == 0.5
    assert back["reliability"]["first_break"] == {"2": 1}
    assert back["reliability"]["per_k"][0]["realised"]["value"] is None
    assert back["reach"]["by_level"] == {"1": {"count": 4, "total": 7, "share": 4 / 7}}
    assert "series" not in back


def test_empty_log_has_no_figures_but_a_report(tmp_path):
    r = audit_log(write_log(tmp_path / "empty.mcap", []))
    assert r.meta.episodes == 0 and r.reach.per_episode.mean is None
    assert r.reliability.per_k == () and r.plan_length.mean is None
    json.dumps(to_json_dict(r), allow_nan=False)


def test_simple_episodes_rates(tmp_path):
    r = audit_log(write_log(tmp_path / "s.mcap", simple_episodes([[True, False], [True, True, True, False]])))
    np.testing.assert_allclose(r.series.reach_rates, [0.5, 0.75])
    assert r.goal_lead.by_proposer["agent"].goals == 6
    assert r.hindsight.replaced == Share(2, 6, 2 / 6)


def test_how_plans_ended_is_reported_and_old_logs_say_unknown(tmp_path, golden):
    # the golden plans carry no end reason: a log of schema 1.1 reads the same
    assert golden.plan_length.ends == {"unknown": 8}
    from hacaudit.events import PlanEnd, PlanStop

    eps = golden_episodes()
    ends = [PlanEnd.FIXED_POINT, PlanEnd.ENDS_EPISODE, PlanEnd.MAX_GOALS]
    eps[0].plans = [(t, gs, stop, [-1.0] * len(gs), ends[i % 3])
                    for i, (t, gs, stop) in enumerate(eps[0].plans)]
    r = audit_log(write_log(tmp_path / "ends.mcap", eps))
    assert r.plan_length.ends == {"max_goals": 2, "fixed_point": 3, "ends_episode": 2, "unknown": 1}
    # as the planner writes them: a plan at a goal that ends the episode carries the stop
    # flag MAX_GOALS, yet it did not stop at the goal limit; it is in neither count
    eps = golden_episodes()
    ends = {0: PlanEnd.ENDS_EPISODE, 1: PlanEnd.MAX_GOALS}
    eps[0].plans = [(t, gs, stop, [-1.0] * len(gs), ends.get(i, PlanEnd.FIXED_POINT))
                    for i, (t, gs, stop) in enumerate(eps[0].plans)]
    pl = audit_log(write_log(tmp_path / "flags.mcap", eps)).plan_length
    assert eps[0].plans[0][2] == PlanStop.MAX_GOALS
    assert (pl.plans, pl.stabilised, pl.max_goals) == (8, 6, 1)
    assert pl.ends == {"max_goals": 1, "fixed_point": 5, "ends_episode": 1, "unknown": 1}


def test_a_log_that_trained_nothing_says_its_hindsight_shares_are_no_figure(short_run):
    from hacaudit.audit.engine.figures.hindsight import NOT_TRAINED
    from hacaudit.audit.render.text import report_sections, to_markdown

    def text(log):
        r = audit_log(short_run.folder / log)
        return r.hindsight, to_markdown(report_sections(r))

    ev, ev_text = text("eval.mcap")
    assert ev.replaced.total > 0 and ev.replaced.count == 0 and ev.hindsight_goals == 0
    assert NOT_TRAINED in ev_text
    tr, tr_text = text("train.mcap")  # a training log relabels: its shares are figures
    assert tr.hindsight_goals > 0
    assert NOT_TRAINED not in tr_text
