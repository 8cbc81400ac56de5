"""``probe`` and ``explain`` with ``--picker module:factory``: any agent's goal picker, in the goal
space of its log, gives the same output sections as a hacaudit checkpoint, and figures that
follow from the picker by construction."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from stand_ins import drift_log

from hacaudit.events import ProbeResult
from hacaudit.recording import LogReader

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "mountaincar"

AGENT = """
import numpy as np

def make_follower():
    # the goal moves with the state: a goal change equal to the perturbation
    def propose(state):
        return np.array([state[0] + 1.2]), -1.0
    return propose

def make_fixed():
    # one goal wherever the state is: no goal change at all
    return lambda state: (np.array([3.0]), -1.0)

def make_broken():
    def propose(state):
        raise RuntimeError("no model loaded")
    return propose

not_a_factory = 3
"""


@pytest.fixture(scope="module")
def agent_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("picker")
    (d / "stand_in_agent.py").write_text(AGENT)
    return drift_log(d / "mine.mcap"), d


@pytest.fixture(autouse=True)
def importable(agent_log, monkeypatch):
    monkeypatch.syspath_prepend(str(agent_log[1]))


def _titles(text: str) -> list[str]:
    """The section titles and table headers of a command's output (the numbers left out)."""
    keep = []
    for line in text.splitlines():
        s = line.strip()
        if s and not re.search(r"\d", s) and not set(s) <= set("─ "):
            keep.append(" ".join(s.split()))
    return keep


def test_probe_with_a_picker_measures_by_construction(agent_log, tmp_path):
    log, _ = agent_log
    out = tmp_path / "f.probe.mcap"
    res = invoke("probe", log, "--picker", "stand_in_agent:make_follower", "--samples", "25", "--out", out)
    assert res.exit_code == 0, res.output
    results = list(LogReader(out).events(ProbeResult))
    assert len(results) == 25 * 3
    for r in results:  # goal = x + 1.2: the goal moves exactly as far as the state did
        assert r.goal_change == pytest.approx(r.perturbation, abs=1e-9)
        np.testing.assert_allclose(r.goal_state, r.state[:1] + 1.2)
    fixed = tmp_path / "c.probe.mcap"
    assert invoke("probe", log, "--picker", "stand_in_agent:make_fixed", "--samples", "25", "--out", fixed).exit_code == 0
    assert all(r.goal_change == 0.0 and r.plan_change == 0.0 for r in LogReader(fixed).events(ProbeResult))
    run = LogReader(out).metadata
    assert run.kind == "probe" and run.goal_space == LogReader(log).metadata.goal_space
    assert json.loads(run.config_json)["picker"] == "stand_in_agent:make_follower"
    report = invoke("report", log, "--probe", out, "--format", "json")
    assert json.loads(report.stdout)["sensitivity"]["available"] is True


def test_probe_with_a_picker_prints_what_a_checkpoint_probe_prints(agent_log, tmp_path):
    log, _ = agent_log
    mine = invoke("probe", log, "--picker", "stand_in_agent:make_follower", "--samples", "10",
                  "--out", tmp_path / "a.probe.mcap")
    theirs = invoke("probe", SAMPLE / "checkpoint.pt", SAMPLE / "eval.mcap", "--samples", "10",
                    "--out", tmp_path / "b.probe.mcap")
    assert mine.exit_code == theirs.exit_code == 0, (mine.output, theirs.output)
    assert _titles(mine.stdout) == _titles(theirs.stdout) and _titles(mine.stdout)


def test_explain_with_a_picker(agent_log):
    log, _ = agent_log
    res = invoke("explain", log, "--picker", "stand_in_agent:make_follower", "--state", "0.0,0.0", "--json")
    assert res.exit_code == 0, res.output
    plan = json.loads(res.stdout)
    # 1.2 a goal, each asked from the one before, until 6.0 lies in the terminal box x >= 5
    assert [round(g["state"][0], 9) for g in plan["goals"]] == [1.2, 2.4, 3.6, 4.8, 6.0]
    assert all(g["min_reward"] == -1.0 for g in plan["goals"]) and "ends the episode" in plan["stop"]
    assert plan["env_id"] == "Drift1D" and plan["goal_dims"] == [0]
    fixed = json.loads(invoke("explain", log, "--picker", "stand_in_agent:make_fixed", "--state", "2.9,0.0",
                              "--json").stdout)
    assert [g["state"] for g in fixed["goals"]] == [[3.0]] and "fixed point" in fixed["stop"]
    text = invoke("explain", log, "--picker", "stand_in_agent:make_follower", "--state", "0.0,0.0")
    ckpt = invoke("explain", SAMPLE / "checkpoint.pt", "--state", "-0.5,0.0")
    assert text.exit_code == ckpt.exit_code == 0
    assert [ln.split(":")[0].strip() for ln in text.stdout.splitlines()][1:3] == ["g1", "g2"]
    assert text.stdout.splitlines()[0].startswith("Drift1D: plan from state")
    assert ckpt.stdout.splitlines()[0].startswith("MountainCarContinuous-v0: plan from state")


@pytest.mark.parametrize("args, says", [
    (["probe", "{log}", "--picker", "nosuch_module:f"], "cannot import module 'nosuch_module'"),
    (["probe", "{log}", "--picker", "stand_in_agent:nothing"], "has no 'nothing'"),
    (["probe", "{log}", "--picker", "stand_in_agent:not_a_factory"], "is not callable"),
    (["probe", "{log}", "--picker", "stand_in_agent:make_broken"], "failed on a state: RuntimeError: no model loaded"),
    (["probe", "{log}", "{log}", "--picker", "stand_in_agent:make_fixed"], "with --picker, give the log only"),
    (["probe", "{log}"], "give a checkpoint and a log"),
    (["explain", "{log}", "--picker", "stand_in_agent:make_fixed", "--state", "1,2,3"], "the state has 3 values"),
])
def test_a_picker_that_cannot_be_used_is_one_line(agent_log, tmp_path, args, says):
    log, _ = agent_log
    res = invoke(*[str(log) if a == "{log}" else a for a in args], *(["--out", tmp_path / "x.mcap"]
                 if args[0] == "probe" else []))
    assert res.exit_code == 2 and one_line_error(res), res.output
    assert says in res.stderr
