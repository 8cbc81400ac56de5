"""Wrong and inconsistent logs, one kind each: a clean log of a stand-in agent written by the
public recording API (tests/stand_ins.py), edited (tests/logs_edit.py). Each kind has one
expected outcome, checked through ``hacaudit report``:

* **recomputed**: exit 0, the figures equal the clean log's, and ``meta.corrections`` names
  exactly the kinds of claim that were wrong (each said once, with its count);
* **refused**: exit 3 and one line, naming the first offending event or field.

Never a traceback, and never a figure that differs from the clean log's without a line that
says why.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from logs_edit import edited, events_of, index_of
from stand_ins import drift_log

from hacaudit.events import EnvStep, EpisodeSummary, GoalOutcome, GoalProposed, Plan, RunStarted


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    path = drift_log(tmp_path_factory.mktemp("contract") / "clean.mcap")
    res = invoke("report", path, "--format", "json")
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["meta"]["corrections"] == []
    return path, data


def figures(d: dict, lead: bool = True) -> dict:
    """The report's figures a wrong claim could move (JSON data)."""
    out = {"reach": d["reach"]["per_episode"], "goals": d["reach"]["goals"], "reward": d["reward"]["met"],
           "steps": d["meta"]["env_steps"], "episodes": d["meta"]["episodes"], "returns": d["episodes"]["returns"],
           "lengths": d["episodes"]["lengths"], "reliability": d["reliability"]["per_k"],
           "horizon": d["plan_horizon"]["steps"]}
    if lead:
        out["lead"] = d["goal_lead"]
    return out


# ----------------------------------------------------------------- edits


def each(kind, **changes):
    """Replace fields of every event of ``kind`` (a change may be a function of the event)."""
    def edit(evs):
        return [dataclasses.replace(e, **{k: (v(e) if callable(v) else v) for k, v in changes.items()})
                if isinstance(e, kind) else e for e in evs]
    return edit


def first(kind, n=0, **changes):
    def edit(evs):
        i = index_of(evs, kind, n)
        e = evs[i]
        return evs[:i] + [dataclasses.replace(e, **{k: (v(e) if callable(v) else v) for k, v in changes.items()})] + evs[i + 1:]
    return edit


def space(**changes):
    """Change RunStarted's goal space (or, with ``run=``, RunStarted itself)."""
    run_changes = changes.pop("run", {})

    def edit(evs):
        run = evs[0]
        gs = dataclasses.replace(run.goal_space, **changes) if changes else run.goal_space
        return [dataclasses.replace(run, **{"goal_space": gs, **run_changes})] + evs[1:]
    return edit


def move_after(kind, n, after_kind, m):
    """Move the ``n``-th event of ``kind`` to just after the ``m``-th of ``after_kind``."""
    def edit(evs):
        i, j = index_of(evs, kind, n), index_of(evs, after_kind, m)
        e = evs[i]
        out = evs[:i] + evs[i + 1:]
        j = j - 1 if j > i else j
        return out[:j + 1] + [e] + out[j + 1:]
    return edit


def twice(kind, n=0):
    def edit(evs):
        i = index_of(evs, kind, n)
        return evs[:i + 1] + [evs[i]] + evs[i + 1:]
    return edit


def drop(kind):
    return lambda evs: [e for e in evs if not isinstance(e, kind)]


def swap(kind, n, m):
    def edit(evs):
        i, j = index_of(evs, kind, n), index_of(evs, kind, m)
        out = list(evs)
        out[i], out[j] = out[j], out[i]
        return out
    return edit


def renumber_steps(offset_from: int, by: int):
    """Shift the log step of every episode event from the ``offset_from``-th EnvStep on."""
    def edit(evs):
        k = index_of(evs, EnvStep, offset_from)
        return evs[:k] + [dataclasses.replace(e, step=e.step + by) if hasattr(e, "episode") and e.episode == evs[k].episode
                          else e for e in evs[k:]]
    return edit


def _restart_clock(episode: int):
    """Episode ``episode`` and the ones after it stamped from step 0 again."""
    def edit(evs):
        first = next(e.step for e in evs if isinstance(e, EnvStep) and e.episode == episode)
        return [dataclasses.replace(e, step=e.step - first) if getattr(e, "episode", -1) >= episode else e
                for e in evs]
    return edit


def _last_step(evs, episode: int) -> int:
    return sum(1 for e in evs if isinstance(e, EnvStep) and e.episode == episode) - 1


def _copy_after(evs: list, i: int, j: int) -> list:
    """Event ``i`` again, just after event ``j``."""
    return evs[:j + 1] + [evs[i]] + evs[j + 1:]


def flip(a):
    return ~np.asarray(a, dtype=bool)


# ----------------------------------------------------------------- the kinds

#: kind -> (edit, the correction kinds the report names, whether the goal-lead figure can stay)
RECOMPUTED = {
    "every goal claims reached": (each(GoalOutcome, reached=True), {"reached"}, True),
    "every goal claims missed": (each(GoalOutcome, reached=False), {"reached"}, True),
    "reached dims flipped": (each(GoalOutcome, reached_dims=lambda e: flip(e.reached_dims)), {"reached_dims"}, True),
    "reward met flipped": (each(GoalOutcome, reward_met=lambda e: not e.reward_met), {"reward_met"}, True),
    "reward collected off": (each(GoalOutcome, reward_collected=lambda e: e.reward_collected + 3.0),
                             {"reward_collected"}, True),
    "state reached off": (each(GoalOutcome, state_reached=lambda e: e.state_reached + 9.0), {"state_reached"}, True),
    "steps used off": (each(GoalOutcome, steps_used=lambda e: e.steps_used + 2), {"steps_used"}, True),
    "outcome's goal differs from its proposal": (first(GoalOutcome, 2, goal_state=lambda e: e.goal_state + 4.0),
                                                 {"goal_state"}, True),
    "proposal state not the logged state": (each(GoalProposed, state=lambda e: e.state + 1.0), {"proposal_state"},
                                            True),
    "plan state not the logged state": (first(Plan, 5, state=lambda e: e.state + 1.0), {"plan_state"}, True),
    "summary length too large": (each(EpisodeSummary, length=lambda e: e.length + 5), {"length"}, True),
    "summary step off": (first(EpisodeSummary, 1, step=lambda e: e.step + 1), {"summary_step"}, True),
    "summary return off": (each(EpisodeSummary, episode_return=lambda e: e.episode_return * 2 - 1), {"return"}, True),
    "summary end swapped": (each(EpisodeSummary, terminated=lambda e: not e.terminated,
                                 truncated=lambda e: not e.truncated), {"end"}, True),
    "summary actor counts wrong": (each(EpisodeSummary, agent_steps=0, teacher_steps=lambda e: e.length),
                                   {"actor_steps"}, True),
    "summary goal counts wrong": (each(EpisodeSummary, goals_reached=lambda e: e.goals), {"goals"}, True),
    "outcomes without proposals": (drop(GoalProposed), {"no_proposal"}, False),
    "goal space missing (H inferred once)": (space(run={"goal_space": None, "config_json": "{}"}), set(), True),
}

#: kind -> (edit, what the one line says)
REFUSED = {
    "an outcome after its summary": (move_after(GoalOutcome, 0, EpisodeSummary, 0), "whose EpisodeSummary came before it"),
    "an env step after its summary": (lambda evs: _copy_after(evs, index_of(evs, EnvStep, _last_step(evs, 0)),
                                                              index_of(evs, EpisodeSummary, 0)),
                                      "/env/step at step"),
    "a step moved after its summary": (lambda evs: move_after(EnvStep, _last_step(evs, 0), EpisodeSummary, 0)(evs),
                                       "does not close a window of its episode"),
    "a step cut out of its episode": (move_after(EnvStep, 3, EpisodeSummary, 0), "(1 step missing)"),
    "a plan after its summary": (move_after(Plan, 3, EpisodeSummary, 0), "whose EpisodeSummary came before it"),
    "a proposal after its summary": (move_after(GoalProposed, 1, EpisodeSummary, 0),
                                     "whose EpisodeSummary came before it"),
    "a second summary": (twice(EpisodeSummary, 0), "/episode at step"),
    "a step counted twice": (twice(EnvStep, 4), "(the same step twice)"),
    "steps out of order": (swap(EnvStep, 4, 5), "(out of order)"),
    "a step missing": (renumber_steps(6, 1), "(1 step missing)"),
    "an episode on steps already counted": (_restart_clock(1), "comes before the end of episode 0"),
    "a goal proposed twice": (twice(GoalProposed, 1), "goal 1 is proposed twice"),
    "a goal counted twice": (twice(GoalOutcome, 1), "goal 1 has a second GoalOutcome"),
    "an outcome past its episode": (first(GoalOutcome, 0, step=lambda e: e.step + 500), "does not close a window"),
    "a proposal outside its episode": (first(GoalProposed, 1, step=lambda e: e.step + 500), "lies outside its episode"),
    "a goal of the wrong size": (first(GoalProposed, 0, goal_state=np.zeros(3)), "has 3 goal dims, the goal space 1"),
    "states of two sizes": (first(EnvStep, 2, next_state=np.zeros(5)), "do not all have 2 dims"),
    "goal dims outside the observation": (space(goal_dims=(7,), run={"goal_dims": (7,)}),
                                          "goal dim 7 is outside the observation (2 dims)"),
    "a threshold of 0": (space(thresholds=np.array([0.0]), run={"thresholds": np.array([0.0])}),
                         "must be positive and finite"),
    "a negative threshold in RunStarted only": (space(run={"goal_space": None, "thresholds": np.array([-1.0])}),
                                                "must be positive and finite"),
    "thresholds that disagree with RunStarted's": (space(thresholds=np.array([0.5])),
                                                   "disagree with its goal_space.thresholds"),
    "goal dims that disagree with RunStarted's": (space(run={"goal_dims": (1,)}), "disagree with its goal_space.goal_dims"),
    "more thresholds than goal dims": (space(thresholds=np.array([0.25, 0.25]), run={"thresholds": np.array([0.25, 0.25])}),
                                       "has 2 thresholds for 1 goal dims"),
    "a horizon of 0": (space(horizons=(0,)), "horizons (0,) must be at least 1"),
    "names for other goal dims": (space(goal_dim_names=("x", "v")), "2 goal dim names for 1 goal dims"),
    "rest dims outside the goal dims": (space(rest_dims=(3,)), "rest dims (3,) are not distinct positions"),
    "a terminal box of the wrong size": (space(terminal_low=np.zeros(2)), "terminal box needs one low and one high"),
    "an observation box of two sizes": (space(observation_low=np.zeros(3)), "3 observation_low values and 2"),
    "repeated goal dims": (space(goal_dims=(0, 0), thresholds=np.array([0.25, 0.25]),
                                 run={"goal_dims": (0, 0), "thresholds": np.array([0.25, 0.25])}),
                           "are not distinct non-negative observation dims"),
}


def test_the_suite_is_large_enough():
    assert len(RECOMPUTED) + len(REFUSED) >= 30


@pytest.mark.parametrize("kind", list(RECOMPUTED))
def test_a_wrong_claim_is_recomputed_and_said(clean, tmp_path, kind):
    path, data = clean
    edit, expected, lead = RECOMPUTED[kind]
    bad = edited(path, tmp_path / "bad.mcap", edit)
    res = invoke("report", bad, "--format", "json")
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    got = json.loads(res.stdout)
    assert {c["kind"] for c in got["meta"]["corrections"]} == expected
    assert all(c["count"] > 0 and c["count"] <= c["of"] for c in got["meta"]["corrections"])
    assert figures(got, lead) == figures(data, lead), kind
    text = invoke("report", bad)
    assert text.exit_code == 0 and " ".join(text.stdout.split()).count("warning:") == len(expected)
    if "goal space missing" in kind:
        assert got["meta"]["H_source"] == "inferred" and got["meta"]["H"] == data["meta"]["H"]
        assert "inferred once over the whole log" in " ".join(text.stdout.split())


@pytest.mark.parametrize("kind", list(REFUSED))
def test_an_inconsistent_log_is_refused_in_one_line(clean, tmp_path, kind):
    path, _ = clean
    edit, says = REFUSED[kind]
    bad = edited(path, tmp_path / "bad.mcap", edit)
    for fmt in ("text", "json"):
        res = invoke("report", bad, "--format", fmt)
        assert res.exit_code == 3 and one_line_error(res), (kind, res.output)
        assert says in res.stderr, (kind, res.stderr)


def test_the_edits_are_real(clean, tmp_path):
    """The suite can fail: a wrong reward in the steps (which no claim states) moves the returns,
    and an edit that changes nothing changes nothing."""
    path, data = clean
    same = edited(path, tmp_path / "same.mcap", lambda evs: evs)
    assert figures(json.loads(invoke("report", same, "--format", "json").stdout)) == figures(data)
    moved = edited(path, tmp_path / "moved.mcap", each(EnvStep, reward=lambda e: e.reward - 1.0))
    got = json.loads(invoke("report", moved, "--format", "json").stdout)
    assert got["episodes"]["returns"] != data["episodes"]["returns"]
    assert isinstance(events_of(path)[0], RunStarted) and events_of(path)[0].goal_space is not None
