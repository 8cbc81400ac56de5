"""``hacaudit check`` with a policy: rules over any figure, one line each, JUnit XML.

Logs: ``good`` has per-episode reach rates 0.9 x5 and 1.0 x5 (mean 0.95, std 0.0527);
``worse`` 0.6 x5 and 0.8 x5; every goal is one threshold from its state (non-trivial).
"""

from __future__ import annotations

import json
import math
from xml.etree import ElementTree as ET

import pytest
from cli_helpers import invoke, one_line_error
from samples import MOUNTAINCAR
from synth_logs import golden_episodes, simple_episodes, write_log

from hacaudit.audit.engine.policy import PolicyError, evaluate, parse_rule


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("policy")
    good = [[True] * 9 + [False]] * 5 + [[True] * 10] * 5
    worse = [[True] * 6 + [False] * 4] * 5 + [[True] * 8 + [False] * 2] * 5
    return {"good": write_log(d / "good.mcap", simple_episodes(good)),
            "worse": write_log(d / "worse.mcap", simple_episodes(worse)),
            "golden": write_log(d / "golden.mcap", golden_episodes()), "dir": d}


def test_one_line_per_rule_and_the_exit_code(logs):
    r = invoke("check", logs["good"], "--rule", "reach >= 0.9", "--rule", "reach >= 0.93",
               "--rule", "reach_nontrivial >= 0.8")
    assert r.exit_code == 1, r.output
    verdict, *lines = r.stdout.strip().splitlines()
    assert verdict == "FAIL: 1 of 3 rules failed"  # the verdict first, one line
    assert [x.split()[0] for x in lines] == ["PASS", "FAIL", "PASS"]
    # the same bound as --min-reach-rate: Wilson's on the 100 goals (the rates spread less than a
    # binomial would, so the binomial floor counts), one-sided 95%
    z, n = 1.6448536, 100
    lb = (0.95 + z * z / (2 * n) - z * math.sqrt(0.95 * 0.05 / n + z * z / (4 * n * n))) / (1 + z * z / n)
    assert f"{lb:.4g}" in lines[0] and "0.93" in lines[1]
    assert f"lower bound {lb:.3f}" in invoke("check", logs["good"], "--min-reach-rate", "0.9").stdout
    ok = invoke("check", logs["good"], "--rule", "reach >= 0.9", "--rule", "trivial <= 0.5")
    assert ok.exit_code == 0, ok.output


def test_both_questions_against_a_baseline(logs):
    """A run against itself: drop 0. "worse" never fails it; "noninferior" passes it only
    when the upper bound of the drop is within D."""
    same = ["check", logs["good"], "--baseline", logs["good"]]
    assert invoke(*same, "--rule", "reach drop <= 0", "--question", "worse").exit_code == 0
    r = invoke(*same, "--rule", "reach drop <= 0")
    assert r.exit_code == 1 and "upper bound of the drop" in r.stdout
    assert invoke(*same, "--rule", "reach drop <= 0.1").exit_code == 0
    # a real drop of 0.25: both questions fail it
    worse = ["check", logs["worse"], "--baseline", logs["good"], "--rule", "reach drop <= 0.05"]
    assert invoke(*worse).exit_code == 1
    assert invoke(*worse, "--question", "worse").exit_code == 1


def test_the_questions_differ_on_a_small_drop(logs):
    """Drop 0.05 over 10 episodes: not confidently worse than 0.02, nor confidently within it."""
    base = {"reach": {"per_episode": {"n": 10, "mean": 1.0, "std": 0.0}}}
    run = {"reach": {"per_episode": {"n": 10, "mean": 0.95, "std": 0.0527}}}
    worse = evaluate([parse_rule("reach drop <= 0.02", "worse")], run, 0.95, base)[0]
    non = evaluate([parse_rule("reach drop <= 0.02", "noninferior")], run, 0.95, base)[0]
    assert worse.passed and not non.passed
    assert worse.bound < 0.02 < non.bound


def test_not_enough_data_fails_under_either_question(logs):
    for q in ("noninferior", "worse"):
        r = invoke("check", logs["golden"], "--rule", "reliability@1 >= 0.1", "--question", q)
        assert r.exit_code == 1 and "not enough data" in r.stdout


def test_policy_file_and_junit(logs, tmp_path):
    pol = tmp_path / "gate.toml"
    pol.write_text('confidence = 0.9\n\n[[rule]]\nfigure = "reach"\nmin = 0.9\n\n'
                   '[[rule]]\nname = "real goals"\nfigure = "reach_nontrivial"\nmin = 0.99\n'
                   'question = "worse"\n\n[[rule]]\nfigure = "return"\nmin = -100\n')
    xml = tmp_path / "out" / "junit.xml"
    xml.parent.mkdir()
    r = invoke("check", logs["good"], "--policy", pol, "--junit", xml, "--format", "json")
    data = json.loads(r.stdout)
    assert data["schema"] == "hacaudit.check/2" and data["confidence"] == 0.9
    assert [x["passed"] for x in data["rules"]] == [True, False, True]
    assert r.exit_code == 1
    root = ET.parse(xml).getroot()
    cases = root.findall("./testsuite/testcase")
    assert [c.get("name") for c in cases] == ["reach >= 0.9", "real goals", "return >= -100"]
    assert root.get("failures") == "1" and cases[1].find("failure") is not None


@pytest.mark.parametrize("text,named", [
    ('[[rule]]\nfigure = "reachh"\nmin = 0.9\n', "reachh"),
    ('[[rule]]\nfigure = "reach"\nmin = 0.9\nmax = 1.0\n', "rule 1"),
    ('[[rule]]\nfigure = "reach"\n', "rule 1"),
    ('[[rule]]\nfigure = "reach"\nmin = "high"\n', "rule 1"),
    ('[[rule]]\nfigure = "reliability"\nmin = 0.5\n', "reliability@ARG"),
    ('[[rule]]\nfigure = "reach"\nmin = 0.9\nquestion = "maybe"\n', "maybe"),
    ('[[rule]]\nfigure = "reach"\nmin = 0.9\nsometimes = 1\n', "sometimes"),
    ("[[rule]\nfigure = 1", "not valid TOML"),
    ('confidence = 0.9\n', "no [[rule]]"),
])
def test_bad_policies_are_exit_2_naming_the_rule(logs, tmp_path, text, named):
    pol = tmp_path / "bad.toml"
    pol.write_text(text)
    out = tmp_path / "report.json"
    out.write_text("kept")
    r = invoke("check", logs["good"], "--policy", pol, "--junit", out)
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert named in r.stderr
    assert out.read_text() == "kept"  # nothing already written is lost


@pytest.mark.parametrize("text", ["reach > 0.9", "reach >= high", "nonsense >= 1", "reach drop <= -1"])
def test_bad_rules_are_exit_2(logs, text):
    r = invoke("check", logs["good"], "--rule", text)
    assert r.exit_code == 2 and one_line_error(r) and repr(text) in r.stderr


def test_a_drop_rule_needs_a_baseline(logs):
    with pytest.raises(PolicyError, match="baseline"):
        evaluate([parse_rule("reach drop <= 0.1")], {"reach": {"per_episode": {"n": 5, "mean": 1,
                                                                                "std": 0.1}}})


def test_the_projects_own_gate_policy_loads_and_the_mountaincar_sample_passes_it():
    from pathlib import Path

    from hacaudit.audit.engine.policy import load_policy

    root = Path(__file__).resolve().parents[1]
    rules, confidence = load_policy(root / ".ci" / "gate.toml")
    assert confidence == 0.95 and len(rules) == 5
    assert {r.question for r in rules} == {"noninferior"}
    r = invoke("check", MOUNTAINCAR / "eval.mcap",
               "--policy", root / ".ci" / "gate.toml")
    assert r.exit_code == 0, r.output
    assert r.stdout.strip().splitlines()[0] == "PASS: 5 of 5 rules"
    assert len(r.stdout.strip().splitlines()) == 1 + 5


def test_a_junit_file_that_cannot_be_written_is_exit_5(logs, tmp_path):
    r = invoke("check", logs["good"], "--rule", "reach >= 0.5", "--junit", tmp_path)  # a folder
    assert r.exit_code == 5 and one_line_error(r), r.output
    assert r.stdout.startswith("PASS: 1 of 1 rules")  # the verdict, whatever else fails
