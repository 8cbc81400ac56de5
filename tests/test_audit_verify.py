"""The audit verifies what a log claims (hacaudit.audit.engine.verify): every claim it can recompute
from the log's states, rewards and goal space is recomputed; a wrong claim is replaced by
the audit's own value and said once per kind, with its count; a log that cannot be read
consistently stops the audit with one line naming the first offending event (exit 3).

The logs are synthetic (tests/synth_logs.py), so their truth is known by construction, and
each wrong one is a clean one edited (tests/logs_edit.py).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from logs_edit import edited, events_of, index_of, replace_all, write_events
from synth_logs import Ep, G, H, golden_episodes, settled, simple_episodes, write_log

from hacaudit.audit import audit_log
from hacaudit.errors import LogError
from hacaudit.events import EnvStep, EpisodeSummary, GoalOutcome, GoalProposed, Plan


def goal_episodes(seed: int, episodes: int = 12, goals: int = 6) -> list[Ep]:
    """Episodes of H-step windows; each goal reached with probability 0.6 (its states agree)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        T = goals * H
        ep = Ep([(float(t), 0.0) for t in range(T + 1)], [-0.25] * T, [])
        for j in range(goals):
            hit = bool(rng.random() < 0.6)
            ep.goals.append(G(j * H, (j + 1) * H, (ep.states[j * H][0] + 2.0, 0.0), -100.0, -0.5, (hit, True)))
            ep = settled(ep)
        ep.plans = [(t, [ep.goals[t // H].goal] + [g.goal for g in ep.goals[t // H + 1:]][:2], 0)
                    for t in range(0, T, H)]
        out.append(ep)
    return out


@pytest.fixture
def clean(tmp_path):
    eps = goal_episodes(3)
    return write_log(tmp_path / "clean.mcap", eps), eps


def figures(r) -> dict:
    """The figures a wrong claim could move."""
    return {
        "reach": r.reach.per_episode.mean, "goals": (r.reach.goals.count, r.reach.goals.total),
        "steps": r.meta.env_steps, "episodes": r.meta.episodes,
        "reliability": [(k.realised.total, k.realised.n) for k in r.reliability.per_k],
        "returns": r.episodes.returns.mean, "lengths": r.episodes.lengths.mean,
    }


def kinds(r) -> dict[str, int]:
    return {c["kind"]: c["count"] for c in r.meta.corrections}


def test_a_clean_log_is_believed_and_says_nothing(clean):
    path, eps = clean
    r = audit_log(path)
    assert r.meta.corrections == ()
    truth = [np.mean([g.reached for g in ep.goals]) for ep in eps]
    assert r.reach.per_episode.mean == pytest.approx(np.mean(truth))


def test_false_reached_flags_are_recomputed(clean, tmp_path):
    """Every GoalOutcome says reached: the report keeps the states' 60%, and says how many lied."""
    path, eps = clean
    missed = sum(not g.reached for ep in eps for g in ep.goals)
    assert missed > 0
    bad = edited(path, tmp_path / "bad.mcap", replace_all(
        GoalOutcome, reached=True, reward_met=True, reached_dims=lambda e: np.ones_like(e.reached_dims)))
    r0, r = audit_log(path), audit_log(bad)
    assert figures(r) == figures(r0)
    assert kinds(r) == {"reached": missed, "reached_dims": missed}
    (c,) = [c for c in r.meta.corrections if c["kind"] == "reached"]
    assert c["of"] == sum(len(ep.goals) for ep in eps) and "the audit uses its own value" in c["message"]


def test_wrong_lengths_and_returns_are_recomputed(clean, tmp_path):
    """EpisodeSummary.length 5 too large and a return off by 1: steps, plans and returns stay."""
    path, eps = clean
    bad = edited(path, tmp_path / "bad.mcap", replace_all(
        EpisodeSummary, length=lambda e: e.length + 5, episode_return=lambda e: e.episode_return + 1.0))
    r0, r = audit_log(path), audit_log(bad)
    assert figures(r) == figures(r0) and r.meta.env_steps == sum(len(ep.rewards) for ep in eps)
    assert kinds(r) == {"length": len(eps), "return": len(eps)}


def test_wrong_steps_used_and_collected_rewards_are_recomputed(clean, tmp_path):
    path, eps = clean
    bad = edited(path, tmp_path / "bad.mcap", replace_all(
        GoalOutcome, steps_used=lambda e: e.steps_used + 3, reward_collected=lambda e: e.reward_collected - 7.0))
    r0, r = audit_log(path), audit_log(bad)
    assert figures(r) == figures(r0)
    assert kinds(r) == {"steps_used": 72, "reward_collected": 72}
    assert r.goal_lead.by_proposer["agent"].steps_trivial.n == r0.goal_lead.by_proposer["agent"].steps_trivial.n


@pytest.mark.parametrize("what, edit, says", [
    ("an outcome after its summary",
     lambda evs: _move_after(evs, index_of(evs, GoalOutcome, 0), index_of(evs, EpisodeSummary, 0)),
     "/goal/outcome at step 2 belongs to episode 0, whose EpisodeSummary came before it"),
    ("a step counted twice", lambda evs: _insert(evs, index_of(evs, EnvStep, 3), evs[index_of(evs, EnvStep, 3)]),
     "episode 0: EnvStep at step 3 follows the one at step 3 (the same step twice)"),
    ("steps out of order", lambda evs: _swap(evs, index_of(evs, EnvStep, 4), index_of(evs, EnvStep, 5)),
     "episode 0: EnvStep at step 5 follows the one at step 3 (out of order)"),
    ("a goal counted twice", lambda evs: _insert(evs, index_of(evs, GoalOutcome, 1), evs[index_of(evs, GoalOutcome, 1)]),
     "episode 0: goal 1 has a second GoalOutcome, at step 4"),
    ("a second summary", lambda evs: _insert(evs, index_of(evs, EpisodeSummary, 0), evs[index_of(evs, EpisodeSummary, 0)]),
     "/episode at step 12 belongs to episode 0, whose EpisodeSummary came before it"),
])
def test_an_inconsistent_log_stops_with_one_line(clean, tmp_path, what, edit, says):
    path, _ = clean
    bad = edited(path, tmp_path / "bad.mcap", edit)
    with pytest.raises(LogError) as e:
        audit_log(bad)
    assert says in str(e.value) and "\n" not in str(e.value), what
    res = invoke("report", bad)
    assert res.exit_code == 3 and one_line_error(res) and says in res.stderr


def _move_after(evs: list, i: int, j: int) -> list:
    out = list(evs)
    e = out.pop(i)
    out.insert(j, e)  # j was after i: after the pop it is the slot after the old j - 1
    return out


def _insert(evs: list, i: int, e) -> list:
    return evs[:i] + [e] + evs[i:]


def _swap(evs: list, i: int, j: int) -> list:
    out = list(evs)
    out[i], out[j] = out[j], out[i]
    return out


def test_the_report_says_each_correction_once(clean, tmp_path):
    path, eps = clean
    bad = edited(path, tmp_path / "bad.mcap", replace_all(GoalOutcome, reached=True))
    res = invoke("report", bad)
    assert res.exit_code == 0
    text = " ".join(res.stdout.split())  # the text report wraps long notes
    assert text.count("warning:") == 1 and "GoalOutcome.reached disagrees" in text
    missed = sum(not g.reached for ep in eps for g in ep.goals)
    assert f"rewards in {missed:,} of 72 goals; the audit uses its own value" in text
    data = json.loads(invoke("report", bad, "--format", "json").stdout)
    assert [c["kind"] for c in data["meta"]["corrections"]] == ["reached"]


# ----------------------------------------------------------------- H, inferred once


def _plans_and_short(order: str) -> list[Ep]:
    """Episodes with plans and H-step windows, and one episode of 1-step windows, first or last."""
    short = simple_episodes([[True, False, True]])[0]
    eps = golden_episodes()
    return [short] + eps if order == "short first" else eps + [short]


def test_H_is_inferred_once_over_the_whole_log(tmp_path):
    """Without H in the log, the order of the episodes does not change any figure: H is the
    longest goal window of the whole log, found before the figures, and the report says so."""
    a = audit_log(write_log(tmp_path / "a.mcap", _plans_and_short("short first"), H_steps=None))
    b = audit_log(write_log(tmp_path / "b.mcap", _plans_and_short("short last"), H_steps=None))
    given = audit_log(write_log(tmp_path / "c.mcap", _plans_and_short("short first"), H_steps=H))
    assert a.meta.H == b.meta.H == H and a.meta.H_source == b.meta.H_source == "inferred"
    assert given.meta.H_source == "config"
    for r in (a, b):
        assert [(k.realised.total, k.realised.n) for k in r.reliability.per_k] == [
            (k.realised.total, k.realised.n) for k in given.reliability.per_k]
    res = invoke("report", tmp_path / "a.mcap")
    assert f"H = {H} inferred once over the whole log" in res.stdout


# ----------------------------------------------------------------- claims of plans and proposals


def test_a_plan_whose_state_is_not_its_steps_is_said(clean, tmp_path):
    path, _ = clean
    bad = edited(path, tmp_path / "bad.mcap", replace_all(Plan, state=lambda e: e.state + 5.0))
    r0, r = audit_log(path), audit_log(bad)
    assert figures(r) == figures(r0) and kinds(r) == {"plan_state": 72}


def test_a_proposal_whose_state_is_not_its_steps_is_said(clean, tmp_path):
    """Lead is measured from the logged state at the proposal's step, not from its own claim."""
    path, _ = clean
    bad = edited(path, tmp_path / "bad.mcap", replace_all(GoalProposed, state=lambda e: e.state + 50.0))
    r0, r = audit_log(path), audit_log(bad)
    assert r.goal_lead == r0.goal_lead and kinds(r) == {"proposal_state": 72}


def test_an_edit_helper_can_fail(clean, tmp_path):
    """The clean log written again through the edit helpers is the same log (the tests above
    compare against it), and an edit does change it."""
    path, _ = clean
    again = write_events(tmp_path / "again.mcap", events_of(path))
    assert figures(audit_log(again)) == figures(audit_log(path))
    moved = edited(path, tmp_path / "m.mcap", replace_all(EnvStep, reward=lambda e: e.reward - 1.0))
    assert figures(audit_log(moved))["returns"] != figures(audit_log(path))["returns"]
    assert dataclasses.is_dataclass(events_of(path)[0])


# ----------------------------------------------------------------- one goal space per comparison


def _other_space(src, dst, **changes):
    """``src`` with its RunStarted's thresholds (or H in its config) changed."""
    from hacaudit.events import RunStarted

    def edit(evs):
        run = evs[0]
        assert isinstance(run, RunStarted)
        new = dataclasses.replace(run, **changes)
        return [new] + evs[1:]
    return edited(src, dst, edit)


@pytest.mark.parametrize("changes, named", [
    ({"thresholds": np.array([0.5, 0.5])}, "thresholds [1.0, 1.0] vs [0.5, 0.5]"),
    ({"config_json": json.dumps({"hac": {"H": 7}})}, "H 2 vs 7"),
    ({"env_id": "Other-v0"}, "env_id Synthetic-v0 vs Other-v0"),
])
def test_compare_refuses_two_goal_spaces(clean, tmp_path, changes, named):
    path, _ = clean
    other = _other_space(path, tmp_path / "other.mcap", **changes)
    res = invoke("compare", path, other)
    assert res.exit_code == 2 and one_line_error(res), res.output
    assert named in res.stderr and "--across-spaces" in res.stderr
    same = invoke("compare", path, edited(path, tmp_path / "same.mcap", lambda evs: evs))
    assert same.exit_code == 0 and "goal spaces differ" not in same.stdout
    res = invoke("compare", path, other, "--across-spaces", "--format", "json")
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["spaces_differ"] and all(f"[goal spaces differ: {named}" in r["name"] for r in data["rows"])


def test_check_baseline_refuses_another_goal_space(clean, tmp_path):
    path, _ = clean
    other = _other_space(path, tmp_path / "other.mcap", thresholds=np.array([0.5, 0.5]))
    report = tmp_path / "base.json"
    assert invoke("report", other, "--format", "json", "--out", report).exit_code == 0
    for base in (other, report):  # a log or its JSON report
        res = invoke("check", path, "--baseline", base, "--min-reach-rate", "0", "--max-drop", "0.1")
        assert res.exit_code == 2 and one_line_error(res), res.output
        assert "the baseline and the log have different goal spaces (thresholds [0.5, 0.5] vs [1.0, 1.0])" in res.stderr
        res = invoke("check", path, "--baseline", base, "--rule", "reach drop <= 0.1", "--across-spaces")
        lines = [ln for ln in res.stdout.splitlines() if ln.strip()]
        assert lines and all("[goal spaces differ: thresholds" in ln for ln in lines), res.stdout
    ok = invoke("check", path, "--baseline", path, "--rule", "reach drop <= 0.1")
    assert ok.exit_code in (0, 1) and ok.stdout.strip() and "goal spaces differ" not in ok.stdout
