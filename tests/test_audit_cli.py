"""report / check / compare on the command line: formats, exit codes, bad input."""

from __future__ import annotations

import builtins
import json
import math

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from mcap.writer import Writer
from synth_logs import golden_episodes, simple_episodes, write_log, write_truncated_log
from typer.testing import CliRunner

runner = CliRunner()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    good = [[True] * 9 + [False]] * 5 + [[True] * 10] * 5  # rates 0.9 x5, 1.0 x5
    perfect = [[True] * 10] * 10
    worse = [[True] * 6 + [False] * 4] * 5 + [[True] * 8 + [False] * 2] * 5  # 0.6 x5, 0.8 x5
    return {
        "golden": write_log(d / "golden.mcap", golden_episodes()),
        "good": write_log(d / "good.mcap", simple_episodes(good)),
        "perfect": write_log(d / "perfect.mcap", simple_episodes(perfect)),
        "worse": write_log(d / "worse.mcap", simple_episodes(worse, returns=[-5.0] * 10)),
        "single": write_log(d / "single.mcap", simple_episodes([[True, True]])),
        "dir": d,
    }


# ----------------------------------------------------------------- report


def test_report_text(logs):
    r = invoke("report", logs["golden"], "--full")
    assert r.exit_code == 0, r.output
    for words in ("Goal-reach rate", "Plan reliability", "Plan stability", "no probe data", "Synthetic-v0"):
        assert words in r.stdout


def test_report_json_is_one_document_with_the_schema(logs):
    r = invoke("report", logs["golden"], "--format", "json")
    assert r.exit_code == 0
    data = json.loads(r.stdout)  # exactly one document: json.loads rejects trailing data
    assert data["schema"] == "hacaudit.report/3"
    assert data["reach"]["per_episode_pooled"]["mean"] == 0.5
    assert data["meta"]["truncated"] is False and r.stderr == ""


def test_report_markdown(logs):
    r = invoke("report", logs["golden"], "--format", "markdown")
    assert r.exit_code == 0
    assert r.stdout.startswith("## hacaudit report") and "| goal k |" in r.stdout


def test_report_unknown_format_is_a_usage_error(logs):
    assert invoke("report", logs["golden"], "--format", "yaml").exit_code == 2


def test_plots_without_matplotlib_is_a_one_line_usage_error(logs, monkeypatch, tmp_path):
    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("no matplotlib")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    r = invoke("report", logs["golden"], "--plots", tmp_path / "figs")
    assert r.exit_code == 2 and one_line_error(r) and "matplotlib" in r.stderr
    assert not (tmp_path / "figs").exists()


def test_truncated_log_is_reported_and_marked(logs, tmp_path):
    path = write_truncated_log(tmp_path / "cut.mcap", golden_episodes(), golden_episodes()[0])
    r = invoke("report", path, "--format", "json")
    assert r.exit_code == 0
    data = json.loads(r.stdout)
    assert data["meta"]["truncated"] is True and data["meta"]["episodes"] == 3
    assert data["meta"]["incomplete_episodes"] == 1
    assert "truncated" in r.stderr and "3 complete episodes" in r.stderr


# ----------------------------------------------------------------- bad input


def _other_tool_mcap(path):
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="some-other-tool 2.0")
        sid = w.register_schema(name="Foo", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/foo", message_encoding="json", schema_id=sid)
        w.add_message(cid, log_time=0, data=b"{}", publish_time=0)
        w.finish()
    return path


def _future_schema_mcap(path):
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="hacaudit 9.0.0")
        w.add_metadata("hacaudit", {"schema_version": "9.0", "kind": "eval"})
        w.finish()
    return path


@pytest.mark.parametrize("make", ["missing", "text", "empty", "other", "future", "dir"])
@pytest.mark.parametrize("cmd", ["report", "check", "compare"])
def test_bad_input_is_one_line_and_exit_3(tmp_path, logs, make, cmd):
    path = tmp_path / "bad.mcap"
    if make == "text":
        path.write_text("not a log\n")
    elif make == "empty":
        path.write_bytes(b"")
    elif make == "other":
        _other_tool_mcap(path)
    elif make == "future":
        _future_schema_mcap(path)
    elif make == "dir":
        path.mkdir()
    args = {"report": ["report", path], "check": ["check", path, "--min-reach-rate", "0.5"],
            "compare": ["compare", logs["golden"], path]}[cmd]
    r = invoke(*args)
    assert r.exit_code == 3, r.output
    assert one_line_error(r), r.stderr
    if make == "future":
        assert "9.0" in r.stderr


# ----------------------------------------------------------------- check


def lower_bound(rates, goals=10, confidence=0.95):
    """The bound ``check`` decides on: the mean of the per-episode rates as a share, Wilson's
    bound on the goals (10 an episode here), floored by the binomial (the rates' own spread is
    smaller than a binomial one: the binomial counts)."""
    from statistics import NormalDist

    p, n = float(np.mean(rates)), goals * len(rates)
    z = NormalDist().inv_cdf(confidence)
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n)


def test_check_passes_on_the_lower_bound(logs):
    lb = lower_bound([0.9] * 5 + [1.0] * 5)  # 0.9008
    r = invoke("check", logs["good"], "--min-reach-rate", "0.9")
    assert r.exit_code == 0, r.output
    first = r.stdout.splitlines()[0]
    assert first.startswith("PASS") and f"{lb:.3f}" in first
    # the same bound as the rule on the same figure
    assert f"{lb:.4g}" in invoke("check", logs["good"], "--rule", "reach >= 0.9").stdout


def test_check_fails_on_the_bound_even_when_the_mean_is_above(logs):
    # mean 0.95 > 0.92, but the 95 % lower bound 0.901 < 0.92
    r = invoke("check", logs["good"], "--min-reach-rate", "0.92")
    assert r.exit_code == 1
    assert r.stdout.startswith("FAIL") and "0.950" in r.stdout and "0.901" in r.stdout
    # a lower confidence gives a higher bound: 80 %
    lb80 = lower_bound([0.9] * 5 + [1.0] * 5, confidence=0.8)
    assert lb80 > 0.92
    assert invoke("check", logs["good"], "--min-reach-rate", "0.92", "--confidence", "0.8").exit_code == 0


def test_a_perfect_run_s_bound_is_below_one(logs):
    """Every goal of every episode reached: the t-interval of rates that never vary would have
    no width; the bound is Wilson's on the 100 goals, below 1."""
    r = invoke("check", logs["perfect"], "--min-reach-rate", "0.99")
    assert r.exit_code == 1 and f"lower bound {lower_bound([1.0] * 10):.3f}" in r.stdout, r.stdout
    assert lower_bound([1.0] * 10) < 0.98


def test_check_needs_two_episodes(logs):
    r = invoke("check", logs["single"], "--min-reach-rate", "0.1")
    assert r.exit_code == 1 and "at least 2" in r.stdout


def test_check_usage_errors(logs):
    assert invoke("check", logs["good"], "--min-reach-rate", "1.5").exit_code == 2
    assert invoke("check", logs["good"], "--min-reach-rate", "0.5", "--confidence", "1").exit_code == 2
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", logs["perfect"])
    assert r.exit_code == 2 and one_line_error(r)
    assert invoke("check", logs["good"]).exit_code == 2  # --min-reach-rate is required


def test_check_against_a_json_baseline(logs):
    base = logs["dir"] / "perfect.json"
    base.write_text(invoke("report", logs["perfect"], "--format", "json").stdout)
    # drop 0.05, decided as the rule 'reach drop <= D' decides it: normal, from the two reach
    # shares' standard errors (each the larger of the binomial one and Wilson's half width over
    # z: the perfect baseline's is not 0), one-sided 95%
    from statistics import NormalDist

    from hacaudit.audit.engine.intervals import wilson

    z = NormalDist().inv_cdf(0.975)

    def se(p, n=100):
        low, high = wilson(p, n)
        return max(math.sqrt(p * (1 - p) / n), (high - low) / 2 / z)

    half = NormalDist().inv_cdf(0.95) * math.hypot(se(0.95), se(1.0))
    dlb, dub = 0.05 - half, 0.05 + half  # 0.009, 0.091
    worse = ("--question", "worse")
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", base, "--max-drop", "0.005", *worse)
    assert r.exit_code == 1 and "drop +0.050" in r.stdout and f"lower bound on the drop {dlb:.3f}" in r.stdout
    rule = invoke("check", logs["good"], "--baseline", base, "--rule", "reach drop <= 0.005", *worse)
    assert rule.exit_code == 1 and f"lower bound of the drop {dlb:.4g}" in rule.stdout  # the same bound
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", base, "--max-drop", "0.03", *worse)
    assert r.exit_code == 0 and r.stdout.startswith("PASS")
    # the default question is the strict one: the upper bound must be under --max-drop
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", base, "--max-drop", "0.03")
    assert r.exit_code == 1 and f"upper bound on the drop {dub:.3f} > --max-drop 0.03" in r.stdout
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", base, "--max-drop", f"{dub + 0.001:.3f}")
    assert r.exit_code == 0 and r.stdout.startswith("PASS")
    # a log works as a baseline too, and under "worse" a run never fails against itself
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", logs["good"], "--max-drop", "0", *worse)
    assert r.exit_code == 0


def test_check_json_and_markdown(logs):
    r = invoke("check", logs["good"], "--min-reach-rate", "0.92", "--format", "json")
    assert r.exit_code == 1
    data = json.loads(r.stdout)
    assert data["passed"] is False and data["figures"]["episodes"] == 10
    r = invoke("check", logs["good"], "--min-reach-rate", "0.9", "--format", "markdown")
    assert r.exit_code == 0 and "✅" in r.stdout


def test_bad_baseline_is_exit_3(logs, tmp_path):
    bad = tmp_path / "b.json"
    bad.write_text(json.dumps({"schema": "something/else"}))
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", bad, "--max-drop", "0.1")
    assert r.exit_code == 3 and one_line_error(r)
    bad.write_text("{not json")
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", bad, "--max-drop", "0.1")
    assert r.exit_code == 3 and one_line_error(r)
    # a report of the previous version (another plan horizon) is refused, saying how to mend it
    old = json.loads(invoke("report", logs["perfect"], "--format", "json").stdout)
    bad.write_text(json.dumps({**old, "schema": "hacaudit.report/2"}))
    r = invoke("check", logs["good"], "--min-reach-rate", "0.5", "--baseline", bad, "--max-drop", "0.1")
    assert r.exit_code == 3 and one_line_error(r)
    assert "'hacaudit.report/2'" in r.output and "hacaudit report LOG --format json" in r.output


# ----------------------------------------------------------------- compare


def test_compare_gives_differences_and_intervals(logs):
    """The reach row is the gate's reach (a share with its binomial floor): b - a with the normal
    interval of the two standard errors; the return row is Welch's, of no width without spread."""
    from statistics import NormalDist

    from hacaudit.audit.engine.intervals import wilson

    r = invoke("compare", logs["good"], logs["worse"], "--format", "json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    rows = {row["name"]: row for row in data["rows"]}
    reach = rows["reach rate (mean per episode)"]
    assert reach["a"] == pytest.approx(0.95) and reach["b"] == pytest.approx(0.7)
    assert reach["diff"] == pytest.approx(-0.25)
    # both logs' rates (0.9 and 1.0; 0.6 and 0.8) spread less than a binomial on their 100 goals
    # would: the binomial floor counts, and each standard error is the larger of the binomial
    # one and the Wilson interval's half width over z
    z = NormalDist().inv_cdf(0.975)

    def se(p, n=100):
        low, high = wilson(p, n)
        return max(math.sqrt(p * (1 - p) / n), (high - low) / 2 / z)

    half = z * math.hypot(se(0.95), se(0.7))
    assert reach["low"] == pytest.approx(-0.25 - half, rel=1e-3) and reach["high"] == pytest.approx(-0.25 + half, rel=1e-3)
    ret = rows["return (mean per episode)"]
    assert ret["b"] == pytest.approx(-5.0) and ret["low"] == pytest.approx(ret["diff"])  # no spread
    assert rows["plan goal 1 realised (in order, in time)"]["diff"] is None  # no plans in these logs
    assert rows["non-trivial agent goals reached (pooled)"]["a"] is not None


def test_compare_text(logs):
    r = invoke("compare", logs["golden"], logs["good"])
    assert r.exit_code == 0
    assert "reach rate (mean per episode)" in r.stdout and "Welch" in r.stdout


def test_help_documents_exit_codes():
    for cmd in ("report", "check", "compare"):
        r = invoke(cmd, "--help")
        assert r.exit_code == 0 and "Exit codes" in r.stdout and "3 unreadable" in r.stdout


def test_plots_with_matplotlib(logs, tmp_path):
    pytest.importorskip("matplotlib")
    r = invoke("report", logs["golden"], "--plots", tmp_path / "figs", "--format", "json")
    assert r.exit_code == 0 and json.loads(r.stdout)["schema"] == "hacaudit.report/3"
    assert (tmp_path / "figs" / "reach_rate_histogram.png").stat().st_size > 0
