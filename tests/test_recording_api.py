"""The public recording API (hacaudit.recording.api): the docs' example, run, gives a log whose
report figures equal an independent count from the raw step tables (pyarrow, here); stand-in
agents with and without the reward half; the calls it refuses, in one line."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from stand_ins import Drift1D, two_level

from hacaudit.audit import audit_log
from hacaudit.errors import ConfigError
from hacaudit.events import GoalOutcome, GoalProposed, ListSink, Plan, PlanEnd
from hacaudit.recording import LogReader
from hacaudit.recording.api import API_VERSION, Recorder, goal_space, record_evaluation

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "README.md"


def example_code() -> str:
    text = DOC.read_text(encoding="utf-8")
    m = re.search(r"<!-- recording example[^>]*-->\n```python\n(.*?)```", text, re.S)
    assert m, "README.md has no recording example block"
    return m.group(1)


# ----------------------------------------------------------------- an independent count


def independent_figures(path: Path) -> dict:
    """Reach, non-trivial reach and plan reliability at k = 1..3, counted here from the raw
    tables of the log (EnvStep and Plan rows) and its goal space, without the audit."""
    log = LogReader(path)
    gs = log.metadata.goal_space
    dims, thr, H = list(gs.goal_dims), np.asarray(gs.thresholds), gs.H
    steps = log.table("/env/step").to_pydict()
    plans = log.table("/plan").to_pydict()
    episodes: dict[int, dict] = {}
    for i, ep in enumerate(steps["episode"]):
        e = episodes.setdefault(ep, {"states": [], "rewards": [], "goals": {}, "start": steps["step"][i],
                                     "terminated": False})
        if not e["states"]:
            e["states"].append(steps["state"][i])
        e["states"].append(steps["next_state"][i])
        e["rewards"].append(steps["reward"][i])
        e["terminated"] = steps["terminated"][i]
        g = e["goals"].setdefault(steps["goal_index"][i], {"t0": steps["t"][i], "goal": steps["goal_state"][i],
                                                          "min": steps["goal_reward"][i]})
        g["t1"] = steps["t"][i] + 1
    per_episode, nontrivial, nontrivial_hit = [], 0, 0
    for e in episodes.values():
        S = np.asarray(e["states"])[:, dims]
        cum = np.concatenate([[0.0], np.cumsum(e["rewards"])])
        hits = []
        for g in e["goals"].values():
            within = bool(np.all(np.abs(S[g["t1"]] - g["goal"]) < thr))
            met = (not gs.reward_goals) or math.isnan(g["min"]) or cum[g["t1"]] - cum[g["t0"]] >= g["min"]
            hits.append(within and met)
            if np.max(np.abs(np.asarray(g["goal"]) - S[g["t0"]]) / thr) >= 1.0:
                nontrivial += 1
                nontrivial_hit += within and met
        per_episode.append(np.mean(hits))
    evaluated, realised = [0, 0, 0], [0, 0, 0]
    for i in range(len(plans["step"])):
        e = episodes[plans["episode"][i]]
        S = np.asarray(e["states"])[:, dims]
        cum = np.concatenate([[0.0], np.cumsum(e["rewards"])])
        T, t = len(e["rewards"]), plans["step"][i] - e["start"]
        goals = np.asarray(plans["goal_states"][i]).reshape(-1, len(dims))
        prev, alive = t, True
        for k in range(1, min(3, len(goals)) + 1):
            if not (t < T and (t + (k + 1) * H <= T or e["terminated"])):
                continue
            evaluated[k - 1] += 1
            found = None
            if alive:
                for tau in range(prev + 1, min(t + (k + 1) * H, T) + 1):
                    need = plans["goal_rewards"][i][k - 1]
                    ok_r = (not gs.reward_goals) or math.isnan(need) or cum[tau] - cum[prev] >= need
                    if np.all(np.abs(S[tau] - goals[k - 1]) < thr) and ok_r:
                        found = tau
                        break
            if found is None:
                alive = False
            else:
                realised[k - 1] += 1
                prev = found
    return {"reach": float(np.mean(per_episode)), "nontrivial": (nontrivial_hit, nontrivial),
            "reliability": list(zip(realised, evaluated))}


def report_figures(path: Path) -> dict:
    r = audit_log(path)
    nt = r.goal_lead.by_proposer["agent"].reach_nontrivial
    return {"reach": r.reach.per_episode.mean, "nontrivial": (int(round(nt.total)), nt.n),
            "reliability": [(int(round(k.realised.total)), k.realised.n) for k in r.reliability.per_k[:3]]}


def test_the_docs_example_gives_the_independent_count(tmp_path):
    code = example_code()
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 20
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(code, str(DOC), "exec"), {"__name__": "example"})
    finally:
        os.chdir(cwd)
    path = tmp_path / "mine.mcap"
    mine, theirs = report_figures(path), independent_figures(path)
    assert mine["reach"] == pytest.approx(theirs["reach"], abs=1e-12)
    assert mine["nontrivial"] == theirs["nontrivial"] and mine["reliability"] == theirs["reliability"]
    assert 0.0 < mine["reach"] < 1.0 and all(n > 0 for _, n in mine["reliability"])  # the count can tell
    r = audit_log(path)
    assert r.meta.corrections == () and r.meta.H_source == "goal space" and r.meta.episodes == 5
    assert f"hacaudit.recording.api {API_VERSION}" in LogReader(path).metadata.config_json


# ----------------------------------------------------------------- stand-in agents


@pytest.mark.parametrize("reward_half", [False, True])
def test_stand_in_agents_give_the_independent_count(tmp_path, reward_half):
    env = Drift1D()
    space = goal_space(env, goal_dims=(0,), thresholds=(0.25,), H=4, env_id="Drift1D", reward_goals=reward_half,
                       names=("x",), terminal_low=(5.0,), terminal_high=(50.0,))
    propose, act = two_level(reward_half)
    path = tmp_path / "a.mcap"
    result = record_evaluation(env, propose, act, episodes=6, space=space, path=path)
    mine, theirs = report_figures(path), independent_figures(path)
    assert mine["reach"] == pytest.approx(theirs["reach"], abs=1e-12)
    assert mine["nontrivial"] == theirs["nontrivial"] and mine["reliability"] == theirs["reliability"]
    assert 0.0 < mine["reach"] < 1.0
    assert result.reliability(1) == pytest.approx(mine["reliability"][0][0] / mine["reliability"][0][1])
    r = audit_log(path)
    assert r.meta.corrections == ()
    outcomes = list(LogReader(path).events(GoalOutcome))
    if reward_half:
        assert all(o.goal_reward == -1.0 for o in outcomes) and not all(o.reward_met for o in outcomes)
    else:
        assert all(math.isnan(o.goal_reward) and o.reward_met for o in outcomes)
    ends = {p.end for p in LogReader(path).events(Plan)}
    assert PlanEnd.ENDS_EPISODE in ends  # plans that reach the terminal box stop there


def test_plans_follow_appendix_e():
    """Goal 1 is a fresh query from the state, goal k + 1 a query from goal k; a goal within the
    thresholds of the state it was asked from and repeated by the next query ends the plan."""
    space = goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.5,), H=5, env_id="Drift1D")
    asked = []

    def picker(s):
        asked.append(s[0])
        return np.array([min(s[0] + 1.0, 3.2)])  # stalls at 3.2: a fixed point

    rec = Recorder(None, space, picker=picker, plan_goals=10, sink=ListSink())
    p = rec.plan(np.array([0.0, 0.0]), 0, 0)
    assert p.goal_states[:, 0].tolist() == [1.0, 2.0, 3.0, 3.2] and p.end == PlanEnd.FIXED_POINT
    assert asked == [0.0, 1.0, 2.0, 3.0, 3.2]  # the last query only confirmed the fixed point
    p = Recorder(None, space, picker=picker, plan_goals=2, sink=ListSink()).plan(np.array([0.0, 0.0]), 0, 0)
    assert p.goal_states[:, 0].tolist() == [1.0, 2.0] and p.end == PlanEnd.MAX_GOALS


def test_outcomes_come_from_the_states_not_the_caller():
    space = goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.5,), H=3, env_id="Drift1D")
    sink = ListSink()
    rec = Recorder(None, space, sink=sink)
    rec.start_episode([0.0, 0.0])
    rec.propose([1.0])
    assert rec.step([0.0], -1.0, [0.4, 0.4], False, False) is False  # 0.6 away: not yet
    assert rec.step([0.0], -1.0, [0.9, 0.5], False, False) is True  # within 0.5: reached, window over
    rec.propose([5.0])
    for x in (1.0, 1.1, 1.2):
        over = rec.step([0.0], -1.0, [x, 0.1], False, False)
    assert over is True  # H = 3 steps used
    s = rec.end_episode()
    (a, b) = sink.of(GoalOutcome)
    assert (a.reached, a.steps_used, a.step, b.reached, b.steps_used, b.step) == (True, 2, 2, False, 3, 5)
    assert [e.step for e in sink.of(GoalProposed)] == [0, 2]
    assert (s.length, s.goals, s.goals_reached, s.episode_return, s.step) == (5, 2, 1, -5.0, 5)


@pytest.mark.parametrize("call, says", [
    (lambda rec: rec.step([0.0], 0.0, [0.0, 0.0], False, False), "no episode is open: call start_episode"),
    (lambda rec: (rec.start_episode([0.0, 0.0]), rec.step([0.0], 0.0, [0.0, 0.0], False, False)),
     "step() without a goal in force; call propose() first"),
    (lambda rec: (rec.start_episode([0.0, 0.0]), rec.propose([1.0, 2.0])), "a goal has 2 values; the goal space has 1"),
    (lambda rec: rec.start_episode([0.0, 0.0, 0.0]), "a state has 3 values; the goal space's observation has 2"),
    (lambda rec: (rec.start_episode([0.0, 0.0]), rec.start_episode([0.0, 0.0])), "call end_episode() first"),
    (lambda rec: (rec.start_episode([0.0, 0.0]), rec.propose([math.inf])), "a goal state must be finite"),
])
def test_calls_out_of_order_are_refused_in_one_line(call, says):
    space = goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.5,), H=3, env_id="Drift1D")
    with pytest.raises(ConfigError) as e:
        call(Recorder(None, space, sink=ListSink()))
    assert says in str(e.value) and "\n" not in str(e.value)


def test_a_reward_goal_needs_its_minimum():
    space = goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.5,), H=3, env_id="Drift1D", reward_goals=True)
    rec = Recorder(None, space, sink=ListSink())
    rec.start_episode([0.0, 0.0])
    with pytest.raises(ConfigError, match="pass goal_reward"):
        rec.propose([1.0])


@pytest.mark.parametrize("kw, says", [
    ({"goal_dims": (2,)}, "goal_dims (2,) must be distinct observation dims (0 to 1)"),
    ({"thresholds": (0.0,)}, "must be one positive number per goal dim"),
    ({"H": 0}, "H must be at least 1"),
    ({"rest_dims": (1,)}, "rest_dims (1,) must be positions in the goal dims"),
    ({"terminal_low": (1.0,)}, "terminal_low and terminal_high need one value per goal dim"),
])
def test_a_goal_space_that_cannot_be_is_refused(kw, says):
    args = {"goal_dims": (0,), "thresholds": (0.5,), "H": 3, **kw}
    with pytest.raises(ConfigError) as e:
        goal_space(Drift1D(), **args)
    assert says in str(e.value)


def test_the_outside_agent_example_uses_the_public_api_only(tmp_path):
    """examples/outside_hac_pytorch.py imports nothing of hacaudit but the recording API, and
    without a clone of the outside repository it says so in one line."""
    import ast
    import subprocess
    import sys

    path = ROOT / "examples" / "outside_hac_pytorch.py"
    imported = {n.module for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ImportFrom)}
    assert {m for m in imported if m and m.startswith("hacaudit")} == {"hacaudit.recording.api"}
    res = subprocess.run([sys.executable, str(path), str(tmp_path)], capture_output=True, text=True)
    assert res.returncode == 1 and res.stderr.strip().startswith("error:") and "\n" not in res.stderr.strip()
    assert "not a clone of Hierarchical-Actor-Critic-HAC-PyTorch" in res.stderr


def test_close_is_once_and_says_solved(tmp_path):
    space = goal_space(Drift1D(), goal_dims=(0,), thresholds=(0.5,), H=3, env_id="Drift1D")
    sink = ListSink()
    rec = Recorder(None, space, sink=sink, solved_return=-2.5)
    rec.start_episode([0.0, 0.0])
    rec.propose([1.0])
    rec.step([0.0], -1.0, [1.0, 0.0], True, False)
    rec.end_episode()
    first = rec.close()
    assert rec.close() is first and first.solved is True and first.episodes == 1
    from hacaudit.events import EvalResult

    assert len(sink.of(EvalResult)) == 1
    never = Recorder(None, space, sink=ListSink())
    never.start_episode([0.0, 0.0])
    never.propose([1.0])
    never.step([0.0], -1.0, [1.0, 0.0], True, False)
    never.end_episode()
    assert never.close().solved is False
