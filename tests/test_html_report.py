"""hacaudit report / compare --format html: one self-contained page, checked in a real browser.

The page is rendered from the report's JSON document; the test reads that document to
know which sections the page must have. Headless Chromium (``tests/system_deps.py``:
skipped with the fix outside CI, a failure under ``CI=true``) loads the file with the
network off (host names resolve nowhere, the proxy is a closed loopback port) and logs
its network requests, its console and its rendered DOM.
"""

from __future__ import annotations

import html
import json
import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import invoke, one_line_error
from samples import SAMPLES
from system_deps import require_chromium

from hacaudit.audit.render.html import report_html

LOGS = {"mountaincar": SAMPLES / "mountaincar" / "eval.mcap",
        "lunarlander": SAMPLES / "lunarlander" / "eval.mcap"}
#: Figures the page must have for every sample log (the probe one adds sensitivity's).
FIGURES = ("fig-reach-histogram", "fig-reliability-per-k-realised-share", "fig-plan-length-lengths",
           "fig-episodes-returns")


class Page(HTMLParser):
    """Tags, ids, links and text of a page."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.h2: list[str] = []
        self._in_h2 = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_h2 = tag == "h2" or self._in_h2

    def handle_endtag(self, tag):
        if tag == "h2":
            self._in_h2 = False

    def handle_data(self, data):
        if self._in_h2 and data.strip():
            self.h2.append(data.strip())

    def ids(self, tag: str | None = None) -> set[str]:
        return {a["id"] for t, a in self.tags if "id" in a and (tag is None or t == tag)}


def report_doc(log: Path, *extra) -> dict:
    r = invoke("report", log, "--format", "json", *extra)
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def probe_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("probe") / "eval.probe.mcap"
    r = invoke("probe", SAMPLES / "mountaincar" / "checkpoint.pt", LOGS["mountaincar"], "--out", out,
               "--samples", "20")
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="module")
def pages(tmp_path_factory, probe_log):
    d = tmp_path_factory.mktemp("html")
    out = {}
    for name, log in LOGS.items():
        out[name] = (d / f"{name}.html", report_doc(log))
        r = invoke("report", log, "--format", "html", "--out", out[name][0])
        assert r.exit_code == 0, r.output
    out["probed"] = (d / "probed.html", report_doc(LOGS["mountaincar"], "--probe", probe_log))
    assert invoke("report", LOGS["mountaincar"], "--probe", probe_log, "--format", "html",
                  "--out", out["probed"][0]).exit_code == 0
    out["compare"] = (d / "compare.html", None)
    r = invoke("compare", LOGS["mountaincar"], LOGS["lunarlander"], "--across-spaces", "--format", "html",
               "--out", out["compare"][0])  # two envs: a page of every row, each saying so
    assert r.exit_code == 0, r.output
    return out


def test_every_section_of_the_document_is_in_the_page(pages):
    for name in ("mountaincar", "lunarlander", "probed"):
        path, doc = pages[name]
        page = Page(path.read_text())
        sections = page.ids("section")
        expected = {k.replace("_", "-") for k in doc if k != "schema"} | {"summary"}
        assert expected <= sections, (name, expected - sections)
        assert set(FIGURES) <= page.ids("figure"), name
        # every definition the document carries is printed
        text = path.read_text()
        for v in doc.values():
            if isinstance(v, dict) and v.get("definition"):
                assert html.escape(v["definition"], quote=True) in text
    assert "fig-sensitivity-per-scale-goal-beyond" in Page(pages["probed"][0].read_text()).ids("figure")


def test_the_summary_says_per_area_whether_to_trust_and_links_there(pages):
    path, doc = pages["mountaincar"]
    text = path.read_text()
    summary = text[text.index('<section id="summary">'):text.index("</section>")]
    for area in ("reach", "reward", "reliability", "stability", "sensitivity"):
        assert f'href="#{area}"' in summary
    # the figures it rests on are the document's
    assert f"{100 * doc['reach']['per_episode']['mean']:.1f}%" in summary
    assert f"{100 * doc['reliability']['per_k'][0]['realised']['value']:.1f}%" in summary
    assert 'href="#plan-horizon"' in summary
    left = doc["plan_horizon"]["steps_left"]["median"]  # the room the plans had, beside their horizon
    assert f"the median plan had {left:g} steps left in its episode" in summary
    alone = doc["plan_horizon"]["to_last_goal"]["median"]  # the horizon without foretold ends
    assert f"to their last goal alone, {alone:g}" in summary
    assert "no probe data" in summary  # the sample log has no probes: said, not judged
    pl = doc["plan_length"]  # a plan at a goal that ends the episode did stop before the limit
    assert pl["ends"].get("ends_episode", 0) > 0
    before = 100 * (1 - pl["max_goals"] / pl["plans"])
    assert before >= 100 * (pl["stabilised"] + pl["ends"]["ends_episode"]) / pl["plans"] - 0.05
    assert f"{before:.1f}% of them stopped before the goal limit" in summary


def test_self_contained_small_and_printable(pages):
    for path, _ in pages.values():
        text = path.read_text()
        assert path.stat().st_size < 5 * 2**20
        page = Page(text)
        tags = {t for t, _ in page.tags}
        assert not tags & {"script", "link", "img", "iframe", "object", "embed"}
        for _tag, attrs in page.tags:
            for k in ("href", "src"):
                if k in attrs:
                    assert attrs[k].startswith("#"), attrs  # only links within the page
        assert not re.search(r"@import|url\(|@font-face", text)
        assert "@media print" in text
        hrefs = {a["href"][1:] for t, a in page.tags if t == "a" and "href" in a}
        assert hrefs <= page.ids() | {"top"}, hrefs - page.ids()


def test_unknown_keys_get_a_table_and_known_shapes_a_figure():
    doc = report_doc(LOGS["mountaincar"])
    doc["calibration"] = {"definition": "a figure added later",
                          "histogram": {"edges": [0.0, 0.5, 1.0], "counts": [3, 7]},
                          "per_bin": [{"bin": 1, "share": 0.25}, {"bin": 2, "share": 0.75}],
                          "note": "free text"}
    page = Page(report_html(doc))
    assert "calibration" in page.ids("section")
    assert {"fig-calibration-histogram", "fig-calibration-per-bin-share"} <= page.ids("figure")
    assert "Calibration" in page.h2 and "free text" in report_html(doc)


def test_a_map_of_names_to_counts_gets_a_figure_and_one_row():
    """The plan horizon's outcomes (and the plan ends) are counts per name: one bar chart
    of the counts, and one row that names each count, in the document's order."""
    doc = report_doc(LOGS["mountaincar"])
    outcomes = doc["plan_horizon"]["end_outcomes"]
    assert len(outcomes) > 1 and sum(outcomes.values()) > 0
    text = report_html(doc)
    page = Page(text)
    assert {"fig-plan-horizon-end-outcomes", "fig-plan-length-ends"} <= page.ids("figure")
    row = ", ".join(f"{k.replace('_', ' ')}: {n:,}" for k, n in outcomes.items())
    assert f"<th>end outcomes</th><td>{html.escape(row)}</td>" in text
    assert "end outcomes.came_true" not in text  # not flattened into a row per name


def test_the_summary_counts_the_plans_that_ended_at_a_fixed_point_in_motion():
    doc = report_doc(LOGS["lunarlander"])
    assert "fixed_point_moving" not in doc["plan_horizon"]["end_outcomes_by_end"]
    assert "fixed point in motion" not in report_html(doc)  # the sample has none: nothing said
    outcomes = dict.fromkeys(doc["plan_horizon"]["end_outcomes"], 0)
    doc["plan_horizon"]["end_outcomes_by_end"] = {
        "ends_episode": {**outcomes, "came_true": 70}, "fixed_point_moving": {**outcomes, "broke": 20, "ended_elsewhere": 9,
                                                                              "came_true": 1}}
    text = report_html(doc)
    summary = text[text.index('<section id="summary">'):text.index("</section>")]
    assert ("30 of the 100 plans that ended at a stable goal (30.0%) ended at a fixed point in motion, "
            "a goal that the world cannot hold; 1 of those came true.") in summary


def test_an_unwritable_out_is_exit_5_in_one_line(tmp_path):
    (tmp_path / "a-file").write_text("x")
    for out in (tmp_path / "a-file" / "r.html", tmp_path):  # (a missing folder is made: tests/test_ci_door.py)
        r = invoke("report", LOGS["mountaincar"], "--format", "html", "--out", out)
        assert r.exit_code == 5 and one_line_error(r), r.output
    existing = tmp_path / "keep.html"
    existing.write_text("before")
    r = invoke("compare", LOGS["mountaincar"], LOGS["mountaincar"], "--format", "html", "--out",
               tmp_path / "a-file" / "c.html")
    assert r.exit_code == 5 and one_line_error(r)
    assert existing.read_text() == "before"
    r = invoke("report", LOGS["mountaincar"], "--out", tmp_path / "t.txt")  # text has no --out
    assert r.exit_code == 2 and one_line_error(r)


# --------------------------------------------------------------------------- in a browser
# Chromium's own background services (updates, clock, spelling, accounts): their requests
# are in the net log whatever the page, and fail like any other with the network off.
BROWSER_HOSTS = re.compile(r"^(?:https?|wss?)://(?:[^/]*\.)?(?:google\.com|googleapis\.com|gvt1\.com|"
                           r"gstatic\.com|~notfound)(?:[:/]|$)")


def page_requests(netlog: Path) -> set[str]:
    """The network URLs in a Chromium net log, less the browser's own services."""
    urls = set(re.findall(r'"(?:url|host)":"((?:https?|wss?)://[^"]*)"', netlog.read_text()))
    return {u for u in urls if not BROWSER_HOSTS.match(u)}


def chromium(exe: str, page: Path, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    netlog = tmp / f"{page.stem}.netlog.json"
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=http://127.0.0.1:9",
           "--disable-background-networking", "--no-first-run",
           "--enable-logging=stderr", "--log-level=0", f"--log-net-log={netlog}",
           *args, page.resolve().as_uri()]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    requested = page_requests(netlog)
    assert not requested, f"the page asked the network for {requested}"
    console = [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln]
    assert not console, console
    return r


def test_the_browser_checks_see_a_page_that_uses_the_network(tmp_path):
    exe = require_chromium()
    bad = tmp_path / "bad.html"
    bad.write_text('<html><body><img src="http://example.invalid/x.png">'
                   '<script>console.error("boom")</script></body></html>')
    with pytest.raises(AssertionError, match="example.invalid"):
        chromium(exe, bad, tmp_path, "--dump-dom")
    bad.write_text('<html><body><script>console.error("boom")</script></body></html>')
    with pytest.raises(AssertionError, match="boom"):
        chromium(exe, bad, tmp_path, "--dump-dom")


def test_in_headless_chromium(pages, tmp_path):
    exe = require_chromium()
    from PIL import Image

    for name, (path, doc) in pages.items():
        r = chromium(exe, path, tmp_path, "--dump-dom")
        dom = Page(r.stdout)
        want = ({k.replace("_", "-") for k in doc if k != "schema"} | {"summary"}) if doc else {
            "summary", "differences"}
        assert want <= dom.ids("section"), (name, want - dom.ids("section"))
        assert len(dom.h2) >= len(want)
        figs = set(FIGURES) if doc else {"fig-differences-intervals"}
        assert figs <= dom.ids("figure"), (name, figs - dom.ids("figure"))
        svg = [t for t, _ in dom.tags if t == "svg"]
        assert len(svg) == len(dom.ids("figure"))
        shot = tmp_path / f"{name}.png"
        chromium(exe, path, tmp_path, f"--screenshot={shot}", "--window-size=1100,1600")
        img = np.asarray(Image.open(shot).convert("RGB")).astype(float)
        assert img.shape[:2] == (1600, 1100)
        assert img.std() > 10, f"{name}: the screenshot is blank"
        blue = (np.abs(img - np.array([61, 111, 182])).sum(axis=2) < 40).sum()
        green = (np.abs(img - np.array([29, 122, 70])).sum(axis=2) < 40).sum()
        assert blue + green > 200, f"{name}: no badge or bar on screen"
