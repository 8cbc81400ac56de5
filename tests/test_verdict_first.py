"""Verdict first: the text and Markdown reports open with a summary of at most 15 lines,
each figure's verdict with its 95% interval and its bar; the text details stop at 120
lines unless ``--full``; a verdict and ``check --rule`` on the same bar agree; one
notation for intervals; no interval of zero width for a share; trends only with enough
episodes."""

from __future__ import annotations

import json
import re

import pytest
from cli_helpers import invoke
from samples import LUNARLANDER, MOUNTAINCAR

from hacaudit.audit.engine.report import Share
from hacaudit.audit.engine.summary import DEFAULT_BARS, DOES_NOT_APPLY, NOT_TRUSTED, TRUSTED
from hacaudit.audit.engine.tables import share_ci

SAMPLES = {"mountaincar": MOUNTAINCAR / "eval.mcap", "lunarlander": LUNARLANDER / "eval.mcap"}
INTERVAL = re.compile(r"\d+(\.\d+)?% \[(\d+(?:\.\d+)?), (\d+(?:\.\d+)?)\]")


def summary_block(text: str) -> list[str]:
    """The lines from the summary's title to the blank line after it."""
    lines = text.splitlines()
    start = next(i for i, x in enumerate(lines) if x.startswith(("Summary:", "### Summary:")))
    end = next(i for i in range(start + 1, len(lines)) if lines[i].strip() == "" and not lines[i + 1].startswith("|"))
    return lines[start:end]


@pytest.mark.parametrize("name", SAMPLES)
def test_the_text_report_opens_with_its_verdict(name):
    r = invoke("report", SAMPLES[name])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[1].startswith("Summary: ")  # right after the report's title
    block = summary_block(r.stdout)
    assert len(block) <= 15, block
    verdict_lines = [x for x in block if x.split("  ")[1:2] and x.strip().startswith(
        (TRUSTED, NOT_TRUSTED, "not enough data", DOES_NOT_APPLY))]
    assert len(verdict_lines) == len(DEFAULT_BARS)
    for x in verdict_lines:
        assert re.search(r"[≥≤] \d+%", x), x  # the bar
        if not x.strip().startswith(DOES_NOT_APPLY):
            assert INTERVAL.search(x), x
    assert any(x.strip().startswith("solved (the run's own bars, point estimates): ") for x in block)
    assert any(x.strip().startswith("verdicts (one-sided 95% bound vs bar): ") for x in block)


@pytest.mark.parametrize("name", SAMPLES)
def test_text_details_stop_at_120_lines_unless_full(name):
    short = invoke("report", SAMPLES[name]).stdout.splitlines()
    full = invoke("report", SAMPLES[name], "--full").stdout.splitlines()
    details = len(short) - 1 - len(summary_block("\n".join(short)))
    assert details <= 120 + 2  # (the blank line after the summary, the line naming the rest)
    assert len(full) > len(short)
    assert short[-1].endswith(f"hacaudit report {SAMPLES[name]} --full")
    for title in ("Sensitivity (Appendix D.2)", "Returns and episode lengths"):
        assert any(x.startswith(title) for x in full)


@pytest.mark.parametrize("name", SAMPLES)
def test_markdown_opens_with_the_summary_and_folds_the_rest(name):
    md = invoke("report", SAMPLES[name], "--format", "markdown").stdout
    head = md.split("<details>")[0].strip().splitlines()
    assert len(head) <= 15 + 2, head  # (the report's title and the blank line after it)
    assert "| verdict | figure | value [95% interval] | n | bar |" in head
    assert "</details>" in md


@pytest.mark.parametrize("name", SAMPLES)
def test_a_verdict_and_check_rule_on_its_bar_agree(name):
    doc = json.loads(invoke("report", SAMPLES[name], "--format", "json").stdout)
    judged = [v for v in doc["summary"]["verdicts"] if v["status"] in (TRUSTED, NOT_TRUSTED)]
    assert judged
    for v in judged:
        r = invoke("check", SAMPLES[name], "--rule", f"{v['figure']} {v['op']} {v['bar']!r}")
        assert r.exit_code == (0 if v["status"] == TRUSTED else 1), (v, r.output)
        assert v["low"] <= v["value"] <= v["high"]


def test_the_run_s_own_bars_are_used():
    doc = json.loads(invoke("report", SAMPLES["mountaincar"], "--format", "json").stdout)
    reach = next(v for v in doc["summary"]["verdicts"] if v["figure"] == "reach")
    assert reach["bar"] == 0.95 and reach["bar_from"] == "the run's eval.min_reach_rate"
    assert doc["summary"]["solved"] is True and doc["summary"]["missed"] == []


def test_a_share_of_none_has_an_interval_above_zero():
    text = share_ci(Share(0, 23_475, 0.0))
    low, high = INTERVAL.search(text).group(2, 3)
    assert float(low) == 0.0 and float(high) > 0.0, text
    text = share_ci(Share(23_475, 23_475, 1.0))
    low, high = INTERVAL.search(text).group(2, 3)
    assert float(low) < 100.0 and float(high) == 100.0, text


@pytest.mark.parametrize("name", SAMPLES)
def test_brackets_are_95_intervals_only(name):
    full = invoke("report", SAMPLES[name], "--full").stdout
    md = invoke("report", SAMPLES[name], "--format", "markdown").stdout  # no column wraps a cell there
    assert "[q1, q3]" not in full and "median [" not in full
    assert "[q1" not in md and "median [" not in md
    for m in INTERVAL.finditer(full):
        assert float(m.group(2)) <= float(m.group(3))


def test_no_trend_of_five_episodes():
    full = invoke("report", SAMPLES["lunarlander"], "--full").stdout  # 5 episodes
    assert "first 1 episodes" not in full and "no trend: 5 episodes" in full
    assert "trend: first 10 episodes" in invoke("report", SAMPLES["mountaincar"], "--full").stdout


@pytest.mark.parametrize("name", SAMPLES)
def test_the_html_page_opens_with_the_same_verdicts(tmp_path, name):
    doc = json.loads(invoke("report", SAMPLES[name], "--format", "json").stdout)
    page = tmp_path / "r.html"
    assert invoke("report", SAMPLES[name], "--format", "html", "--out", page).exit_code == 0
    html = page.read_text(encoding="utf-8")
    top = html[html.index('<section id="summary">'):html.index("</section>")]
    rows = re.findall(r'<tr><td><span class="badge \w+">([a-z ]+)</span></td><td>([^<]+)</td>', top)
    assert rows == [(v["status"], v["label"]) for v in doc["summary"]["verdicts"]]
    statuses = [v["status"] for v in doc["summary"]["verdicts"]]
    for status in set(statuses):  # the count of each verdict, at the top
        assert f">{statuses.count(status)} {status}</span>" in top
    chart = top[top.index('id="fig-summary"'):top.index("</figure>")]
    shown = [v for v in doc["summary"]["verdicts"] if v["value"] is not None]
    assert chart.count('class="err"') == chart.count('class="threshold"') == len(shown) > 0
    for judged in ("can be trusted", "cannot be trusted", "Trusted"):  # no verdict but the table's
        assert judged not in top.split("</table>", 1)[1]


def test_misses_on_the_reward_half_are_reported_as_such():
    doc = json.loads(invoke("report", SAMPLES["lunarlander"], "--format", "json").stdout)
    reach = doc["reach"]
    on_reward = reach["missed_on_reward"]["missed"]
    assert all(d["missed"]["count"] == 0 for d in reach["dims_missed"])  # no dim was missed ...
    missed = reach["goals"]["total"] - reach["goals"]["count"]
    assert on_reward["count"] == missed > 0  # ... so every miss was on the reward
    text = invoke("report", SAMPLES["lunarlander"]).stdout
    line = next(x for x in text.splitlines() if "missed on the reward alone" in x)
    assert f"{100 * on_reward['share']:.1f}%" in line


def test_dims_are_named_from_the_env_spec():
    from hacaudit.envs.registry import builtin

    for name, env_id in (("mountaincar", "MountainCarContinuous-v0"), ("lunarlander", "LunarLander-v3")):
        full = invoke("report", SAMPLES[name], "--full").stdout
        names = builtin(env_id).dim_names
        assert names
        assert f"missed in {names[0]} (s[0])" in full
        assert not re.search(r"(?<![\w(])s\[\d\]", full)  # no bare s[i] left


@pytest.mark.parametrize("name", SAMPLES)
def test_the_html_page_reads_as_words_and_draws_each_chart_once(tmp_path, name):
    page = tmp_path / "r.html"
    assert invoke("report", SAMPLES[name], "--format", "html", "--out", page).exit_code == 0
    html = page.read_text(encoding="utf-8")
    labels = re.findall(r'<table class="kv">.*?</table>', html, re.S)
    heads = [h for t in labels for h in re.findall(r"<th>([^<]*)</th>", t)]
    assert heads and not [h for h in heads if "_" in h], [h for h in heads if "_" in h][:5]
    assert not re.search(r"median [\d.,−-]+ \[", html)  # quartiles are not written as [a, b]
    bodies = [b.split("</title>", 1)[-1] for b in re.findall(r"<figure [^>]*>(.*?)</figure>", html, re.S)]
    assert len(bodies) == len(set(bodies))  # no chart twice


def _point_mass_log(path, names=()):
    """A custom env (tests/fake_envs.py's PointMass, unknown to hacaudit) recorded through the
    recording API, its goal dims named by the user (or not)."""
    import numpy as np
    from fake_envs import PointMass

    from hacaudit.recording.api import goal_space, record_evaluation

    env = PointMass(max_steps=30)
    space = goal_space(env, goal_dims=(0, 1), thresholds=(0.05, 0.05), H=3, env_id="PointMass-custom", names=names)

    def propose(state):
        return np.asarray(state) + 0.3 * np.sign(np.array([1.0, 1.0]) - np.asarray(state))

    def act(state, goal):
        return np.clip((goal.state - np.asarray(state)) / 0.1, -1.0, 1.0)

    record_evaluation(env, propose, act, episodes=4, space=space, path=path)
    return path


def test_dims_are_named_as_the_log_s_goal_space_names_them(tmp_path):
    """A custom env names its dims in its log (the recording API's ``goal_space(names=...)``):
    the text, Markdown and HTML reports use those names; without names (the API's ``obs{i}``
    placeholders) and with no built-in spec, they fall back to ``s[i]``."""
    named = _point_mass_log(tmp_path / "named.mcap", names=("east", "north"))
    doc = json.loads(invoke("report", named, "--format", "json").stdout)
    assert doc["meta"]["goal_space"]["goal_dim_names"] == ["east", "north"]
    text = invoke("report", named, "--full").stdout
    md = invoke("report", named, "--format", "markdown").stdout
    page = tmp_path / "named.html"
    assert invoke("report", named, "--format", "html", "--out", page).exit_code == 0
    html = page.read_text(encoding="utf-8")
    for rendering in (text, md, html):
        assert "east (s[0])" in rendering and "north (s[1])" in rendering
        assert not re.search(r"(?<![\w(])s\[\d\]", rendering)  # no bare s[i] left
    assert "missed in east (s[0])" in text and "missed in north (s[1])" in md
    plain = invoke("report", _point_mass_log(tmp_path / "plain.mcap"), "--full").stdout
    assert "missed in s[0]" in plain and "obs0 (s[0])" not in plain


def test_solved_and_not_trusted_say_what_each_is_judged_on(tmp_path):
    """The LunarLander sample is solved by the trainer's rule (its own bars, on point estimates)
    and has figures that are not trusted (judged on the one-sided 95% bound): each line says
    which, in the text, the Markdown and the HTML summary alike."""
    doc = json.loads(invoke("report", SAMPLES["lunarlander"], "--format", "json").stdout)
    assert doc["summary"]["solved"] is True
    assert any(v["status"] == NOT_TRUSTED for v in doc["summary"]["verdicts"])
    block = summary_block(invoke("report", SAMPLES["lunarlander"]).stdout)
    md = invoke("report", SAMPLES["lunarlander"], "--format", "markdown").stdout.split("<details>")[0]
    page = tmp_path / "r.html"
    assert invoke("report", SAMPLES["lunarlander"], "--format", "html", "--out", page).exit_code == 0
    top = page.read_text(encoding="utf-8").split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    solved = "solved (the run&#x27;s own bars, point estimates): yes"
    for text in ("\n".join(block), md, top):
        text = text.replace("'", "&#x27;")
        assert solved in text and "solved: yes" not in text
    assert any(x.strip().startswith("verdicts (one-sided 95% bound vs bar): 3 trusted, 2 not trusted") for x in block)
    assert "one-sided 95% bound against the bar" in top and "point estimates" in top


@pytest.mark.parametrize("name", SAMPLES)
def test_every_bar_chart_has_error_bars_and_the_bars_it_is_judged_on(tmp_path, name):
    """Every bar of every chart of the page (the summary's and each section's: shares, counts,
    histograms) carries its 95% interval as an error bar; the chart of plan reliability draws the
    bar each verdict of goal k is judged against."""
    page = tmp_path / "r.html"
    assert invoke("report", SAMPLES[name], "--format", "html", "--out", page).exit_code == 0
    html = page.read_text(encoding="utf-8")
    charts = {fid: body for fid, body in re.findall(r'<figure id="([^"]+)"[^>]*>(.*?)</figure>', html, re.S)
              if 'class="bar"' in body}
    assert len(charts) >= 10 and "fig-reach-histogram" in charts
    for fid, body in charts.items():
        assert body.count('class="err"') == body.count('class="bar"') > 0, fid
    doc = json.loads(invoke("report", SAMPLES[name], "--format", "json").stdout)
    judged = [v for v in doc["summary"]["verdicts"] if v["figure"].startswith("reliability@")]
    realised = charts["fig-reliability-per-k-realised-share"]
    assert realised.count('class="threshold"') == len(judged) == 3
    for v in judged:
        assert f"<title>bar {100 * v['bar']:.0f}%</title>" in realised


def test_the_readme_shows_the_mountaincar_sample_s_summary_as_report_prints_it():
    """README's "Reading a report's summary" block is the sample's real summary, line for line
    (the report's wrapped title line joined back), so the page cannot go stale."""
    readme = (MOUNTAINCAR.parents[1] / "README.md").read_text()
    start = readme.index("```\nSummary: ") + 4
    shown = readme[start:readme.index("```", start)].rstrip("\n").splitlines()
    r = invoke("report", SAMPLES["mountaincar"])
    assert r.exit_code == 0, r.output
    block = summary_block(r.stdout)
    title_end = next(i for i, x in enumerate(block) if x.startswith("  "))
    printed = [" ".join(x.strip() for x in block[:title_end])] + [x.rstrip() for x in block[title_end:]]
    assert [x.rstrip() for x in shown] == printed
