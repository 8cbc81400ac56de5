"""The CI door: outputs into folders that do not exist yet, a verdict line whatever else
fails, the strict question by default for --max-drop, truncated logs and logs without
one complete episode.

Runs on the sample logs (MountainCar: 100 episodes, reach 1.000; LunarLander: 5
episodes, reach 0.871) and on logs written by hand (tests/synth_logs.py).
"""

from __future__ import annotations

import json

import pytest
from cli_helpers import invoke, one_line_error
from samples import LUNARLANDER, MOUNTAINCAR
from synth_logs import golden_episodes, write_truncated_log

MC, LL = MOUNTAINCAR / "eval.mcap", LUNARLANDER / "eval.mcap"


@pytest.fixture(scope="module")
def mc_json(tmp_path_factory):
    path = tmp_path_factory.mktemp("baseline") / "mc.json"
    assert invoke("report", MC, "--format", "json", "--out", path).exit_code == 0
    return path


# --------------------------------------------------------------------------- output folders
def test_outputs_make_their_missing_folders(tmp_path):
    pytest.importorskip("rerun")
    cases = [
        (["report", MC, "--format", "html", "--out", tmp_path / "a" / "b" / "report.html"], 0),
        (["report", MC, "--format", "json", "--out", tmp_path / "c" / "report.json"], 0),
        (["compare", MC, MC, "--format", "markdown", "--out", tmp_path / "d" / "e" / "cmp.md"], 0),
        (["check", MC, "--min-reach-rate", "0.9", "--junit", tmp_path / "f" / "g" / "check.xml"], 0),
        (["view", MC, "--episodes", "0", "--save", tmp_path / "h" / "i" / "x.rrd"], 0),
    ]
    for args, code in cases:
        r = invoke(*args)
        assert r.exit_code == code, (args, r.output)
        assert args[-1].stat().st_size > 0


def test_an_output_under_a_file_is_refused_before_any_work(tmp_path):
    (tmp_path / "file").write_text("x")
    r = invoke("report", MC, "--format", "json", "--out", tmp_path / "file" / "r.json")
    assert r.exit_code == 5 and one_line_error(r) and "is a file" in r.stderr and r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


# --------------------------------------------------------------------------- the verdict line
@pytest.mark.parametrize("junit", ["a directory", "under a file"])
def test_check_prints_its_verdict_when_junit_cannot_be_written(tmp_path, junit):
    (tmp_path / "dir").mkdir()
    (tmp_path / "file").write_text("x")
    path = tmp_path / "dir" if junit == "a directory" else tmp_path / "file" / "check.xml"
    r = invoke("check", MC, "--min-reach-rate", "0.9", "--junit", path)
    assert r.exit_code == 5 and one_line_error(r) and "--junit" in r.stderr
    assert r.stdout.startswith("PASS: mean reach rate 1.000 over 100 episodes")


@pytest.mark.parametrize("fmt, first", [("text", "FAIL: not checked"), ("markdown", "### ❌ hacaudit check")])
def test_check_prints_fail_when_it_cannot_read_its_inputs(tmp_path, fmt, first):
    junit = tmp_path / "j" / "check.xml"
    r = invoke("check", MC, "--min-reach-rate", "0.9", "--baseline", tmp_path / "none.json",
               "--max-drop", "0.05", "--format", fmt, "--junit", junit)
    assert r.exit_code == 3 and one_line_error(r) and "none.json" in r.stderr
    assert r.stdout.startswith(first) and "none.json" in r.stdout
    assert 'failures="1"' in junit.read_text()


def test_check_json_says_why_it_did_not_check(tmp_path):
    r = invoke("check", tmp_path / "none.mcap", "--min-reach-rate", "0.9", "--format", "json")
    assert r.exit_code == 3 and one_line_error(r)
    data = json.loads(r.stdout)
    assert data["passed"] is False and "none.mcap" in data["error"]


# --------------------------------------------------------------------------- the question
def test_max_drop_asks_the_strict_question_by_default(mc_json):
    # the pair: LunarLander against a MountainCar baseline, two goal spaces (so --across-spaces)
    args = ["check", LL, "--min-reach-rate", "0", "--baseline", mc_json, "--max-drop", "0.05", "--across-spaces"]
    strict = invoke(*args)
    assert strict.exit_code == 1, strict.output
    assert strict.stdout.startswith("FAIL") and "upper bound on the drop 0.222 > --max-drop 0.05" in strict.stdout
    lenient = invoke(*args, "--question", "worse")
    assert lenient.exit_code == 0, lenient.output
    assert "lower bound on the drop 0.037 <= --max-drop 0.05" in lenient.stdout
    # the rule form gives the same answers, on the same bounds
    rule = invoke("check", LL, "--baseline", mc_json, "--rule", "reach drop <= 0.05", "--across-spaces")
    assert rule.exit_code == 1 and "upper bound of the drop 0.222 > 0.05" in rule.stdout
    assert invoke("check", LL, "--baseline", mc_json, "--rule", "reach drop <= 0.05",
                  "--question", "worse", "--across-spaces").exit_code == 0
    # an identical run with no spread (every goal reached) against itself: under "worse" it never
    # fails; under "noninferior" a drop of 0 exactly cannot be shown (the shares' intervals have
    # width: 500 goals are not all goals), a small one can
    same = ["check", MC, "--min-reach-rate", "0.9", "--baseline", mc_json]
    assert invoke(*same, "--max-drop", "0", "--question", "worse").exit_code == 0
    r = invoke(*same, "--max-drop", "0")
    assert r.exit_code == 1 and "drop +0.000" in r.stdout, r.output
    assert invoke(*same, "--max-drop", "0.02").exit_code == 0


def test_a_bad_question_is_a_usage_error(mc_json):
    r = invoke("check", MC, "--min-reach-rate", "0.9", "--question", "maybe")
    assert r.exit_code == 2 and one_line_error(r) and "noninferior" in r.stderr


# --------------------------------------------------------------------------- truncated and empty logs
@pytest.fixture(scope="module")
def cut_log(tmp_path_factory):
    """The MountainCar sample cut at 30% of its bytes: a killed evaluation."""
    path = tmp_path_factory.mktemp("cut") / "cut.mcap"
    data = MC.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.3)])
    return path


def test_a_truncated_log_fails_check_unless_allowed(cut_log):
    r = invoke("check", cut_log, "--min-reach-rate", "0.5")
    assert r.exit_code == 1, r.output
    assert r.stdout.startswith("FAIL: ") and "truncated" in r.stdout.splitlines()[0]
    assert "--allow-truncated" in r.stdout
    r = invoke("check", cut_log, "--min-reach-rate", "0.5", "--allow-truncated")
    assert r.exit_code == 0 and r.stdout.startswith("PASS"), r.output
    r = invoke("check", cut_log, "--rule", "reach >= 0.5")
    assert r.exit_code == 1 and r.stdout.startswith("FAIL: 1 of 2 rules failed") and "truncated" in r.stdout
    r = invoke("check", cut_log, "--rule", "reach >= 0.5", "--allow-truncated", "--format", "json")
    assert r.exit_code == 0 and json.loads(r.stdout)["passed"] is True


@pytest.fixture(scope="module")
def no_episode(tmp_path_factory):
    folder = tmp_path_factory.mktemp("empty")
    return write_truncated_log(folder / "empty.mcap", [], golden_episodes()[0])


@pytest.mark.parametrize("args", [
    ["report", "{log}"],
    ["report", "{log}", "--format", "json"],
    ["check", "{log}", "--min-reach-rate", "0.5"],
    ["check", "{log}", "--min-reach-rate", "0.5", "--allow-truncated"],
    ["compare", str(MC), "{log}"],
    ["probe", str(MOUNTAINCAR / "checkpoint.pt"), "{log}", "--out", "{out}"],
    ["view", "{log}", "--save", "{out}"],
], ids=lambda a: " ".join(a[:1] + a[2:]))
def test_no_complete_episode_is_exit_3_for_every_command(no_episode, tmp_path, args):
    if args[0] == "view":
        pytest.importorskip("rerun")
    out = tmp_path / "out"
    r = invoke(*[a.format(log=no_episode, out=out) for a in args])
    assert r.exit_code == 3 and one_line_error(r), r.output
    assert "no complete episode" in r.stderr
    assert not out.exists()

