"""Values a new user types that once ended in a traceback (exit 1, which means a failed
check): each is now one ``error:`` line, its documented exit code, and nothing written.

The runs use the sample logs and their checkpoints, in a fresh folder per test.
"""

from __future__ import annotations

import re

import pytest
from cli_helpers import invoke, one_line_error
from samples import LUNARLANDER, MOUNTAINCAR

CKPT = MOUNTAINCAR / "checkpoint.pt"
LOG = MOUNTAINCAR / "eval.mcap"


def files_in(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("args, code, word", [
    (["train", "--seed", "-1"], 2, "seed"),
    (["train", "--seed", "99999999999999999999"], 2, "seed"),
    (["train", "--seed", str(2**32)], 2, "seed"),
    (["explain", CKPT, "--state", "-0.5,0", "--goals", "99999999999999999999"], 2, "goals"),
    (["explain", CKPT, "--state", "-0.5,0", "--goals", "-3"], 2, "goals"),
    (["explain", CKPT, "--state", "5,5"], 2, "observation"),
    (["explain", CKPT, "--state", "-0.5,-0.5"], 2, "observation"),
    (["explain", LOG, "--state", "-0.5,0"], 3, "checkpoint"),
    (["eval", LOG, "--episodes", "1", "--out", "e.mcap"], 3, "checkpoint"),
    (["eval", CKPT, "--episodes", "1", "--out", "e.mcap", "--rerun", "bogus::"], 2, "bogus::"),
    (["view", LOG, "--connect", "bogus::"], 2, "bogus::"),
    (["view", LOG, "--serve", "--web-port", "99999"], 2, "--web-port"),
    # found by tests/test_cli_fuzz.py
    (["probe", CKPT, LOG, "--seed", "99999999999999999999", "--out", "p.mcap"], 2, "--seed"),
    (["report", LOG, "--episodes", ""], 2, "--episodes"),
    (["report", LOG, "--episodes", "99999999999999999999"], 2, "episode number"),
    (["view", LOG, "--episodes", "0-99999999999999999999", "--save", "x.rrd"], 2, "episode number"),
], ids=lambda v: " ".join(map(str, v)) if isinstance(v, list) else None)
def test_one_line_instead_of_a_traceback(tmp_path, monkeypatch, args, code, word):
    monkeypatch.chdir(tmp_path)
    if args[0] == "train":
        args = [*args, "--steps", "200", "--out", "new", "-q"]
    r = invoke(*args)
    assert r.exit_code == code and one_line_error(r), r.output
    assert word in r.stderr
    assert "weights_only" not in r.stderr  # torch's advice to unpickle code is not ours to give
    assert files_in(tmp_path) == []


def test_report_out_refuses_to_overwrite(tmp_path):
    out = tmp_path / "report.json"
    assert invoke("report", LOG, "--format", "json", "--out", out).exit_code == 0
    out.write_text("mine")
    r = invoke("report", LOG, "--format", "json", "--out", out)
    assert r.exit_code == 2 and one_line_error(r) and "--overwrite" in r.stderr
    assert out.read_text() == "mine"
    assert invoke("report", LOG, "--format", "json", "--out", out, "--overwrite").exit_code == 0
    assert out.read_text().startswith("{")
    c = tmp_path / "compare.md"
    c.write_text("mine")
    r = invoke("compare", LOG, LUNARLANDER / "eval.mcap", "--format", "markdown", "--out", c)
    assert r.exit_code == 2 and one_line_error(r) and "--overwrite" in r.stderr
    assert c.read_text() == "mine"


def test_check_format_lists_only_what_it_takes():
    r = invoke("check", "--help")
    assert r.exit_code == 0
    listed = re.search(r"--format\s+[<\[]([^>\]]+)[>\]]", r.stdout.replace("\n", " "))
    assert listed and listed.group(1).replace(" ", "").split("|") == ["text", "json", "markdown"]
    r = invoke("check", LOG, "--min-reach-rate", "0.5", "--format", "html")
    assert r.exit_code == 2 and "html" in r.output


def test_version():
    from importlib.metadata import version

    r = invoke("--version")
    assert r.exit_code == 0
    assert r.stdout.strip() == f"hacaudit {version('hacaudit')}"


@pytest.mark.parametrize("sample", [MOUNTAINCAR, LUNARLANDER], ids=["mountaincar", "lunarlander"])
def test_plots_of_the_samples(tmp_path, sample):
    pytest.importorskip("matplotlib")
    r = invoke("report", sample / "eval.mcap", "--plots", tmp_path / "new" / "plots")
    assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "new" / "plots").glob("*.png"))) >= 3
