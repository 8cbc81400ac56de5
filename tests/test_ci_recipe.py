"""docs/ci.md's workflow, run as the page gives it.

The YAML block of the page is parsed, and each step's shell script is run exactly as
written, with ``bash --noprofile --norc -eo pipefail`` as GitHub Actions runs it, in a
fresh folder with ``$GITHUB_STEP_SUMMARY`` set. Steps are chosen by their ``if:`` as a
runner would for the event. Two steps have stand-ins: the install (this checkout's
hacaudit is on PATH) and Train (the folder starts with a sample run in ``run/``; training
one would take an hour). The two artifact actions
are done by copying files (the download as the page says: main's report, when there is
one). The upload step's files must be there.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import invoke
from samples import MOUNTAINCAR

yaml = pytest.importorskip("yaml")  # PyYAML: installed with the dev extra (ray needs it too)

PAGE = Path(__file__).resolve().parents[1] / "docs" / "ci.md"
#: The steps done before the job: hacaudit is installed (this checkout), run/ holds a sample run.
STAND_INS = ("Install hacaudit", "Train")


def workflow() -> dict:
    block = re.search(r"```yaml\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)
    assert block, "docs/ci.md has no yaml block"
    return yaml.safe_load(block.group(1))


def steps() -> list[dict]:
    (job,) = workflow()["jobs"].values()
    return job["steps"]


def runs_now(condition: str | None, event: str, ref: str, ok: bool) -> bool:
    """A step's ``if:``, for the few expressions the page uses."""
    if condition is None:
        return ok
    expr = (condition.replace("github.event_name", repr(event)).replace("github.ref", repr(ref))
            .replace("&&", " and ").replace("||", " or ").replace("always()", "True")
            .replace("success()", repr(ok)).replace("failure()", repr(not ok)))
    assert re.fullmatch(r"[\s\w'/.=()!]*", expr), f"an expression this test cannot read: {condition}"
    return bool(eval(expr, {"__builtins__": {}}))  # noqa: S307 (the page's own text, checked above)


def run_job(folder: Path, event: str, ref: str, artifacts: dict[str, Path]) -> dict:
    """Run the job's steps in ``folder``: {step name: exit code}; ``artifacts`` gets what it uploads."""
    env = dict(os.environ, GITHUB_STEP_SUMMARY=str(folder / "summary.md"),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("HACAUDIT_NUMERICS", None)
    codes, ok = {}, True
    for i, step in enumerate(steps()):
        name = step.get("name", f"step {i}")
        if not runs_now(step.get("if"), event, ref, ok):
            continue
        uses = step.get("uses", "")
        if name in STAND_INS:
            continue
        if "download-artifact" in uses:
            got = artifacts.get(step["with"]["name"])
            if got is None:
                assert step.get("continue-on-error"), "the first run has no baseline to download"
                continue
            dest = folder / step["with"]["path"]
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copy(got, dest / got.name)
        elif "upload-artifact" in uses:
            paths = step["with"]["path"].split()
            kept = [folder / p for p in paths if (folder / p).exists()]
            assert kept, f"{name}: none of {paths} exists"
            artifacts[step["with"]["name"]] = kept[0]
            codes[name] = 0
        elif "run" in step:
            r = subprocess.run(["bash", "--noprofile", "--norc", "-eo", "pipefail", "-c", step["run"]],
                               cwd=folder, env=env, capture_output=True, text=True, timeout=300)
            codes[name] = r.returncode
            assert r.returncode in (0, 1), f"{name}: exit {r.returncode}: {r.stderr}"
            assert "Traceback" not in r.stderr
            if r.returncode and not step.get("continue-on-error"):
                ok = False
    return codes


def fresh(tmp_path: Path, name: str, sample: Path) -> Path:
    folder = tmp_path / name
    shutil.copytree(sample, folder / "run")
    return folder


def test_the_page_runs_on_main_then_on_a_pull_request(tmp_path):
    artifacts: dict[str, Path] = {}
    main = fresh(tmp_path, "main", MOUNTAINCAR)
    codes = run_job(main, "push", "refs/heads/main", artifacts)
    assert codes["Gate on the goal-reach rate"] == 0, codes
    summary = (main / "summary.md").read_text(encoding="utf-8")
    assert "hacaudit check" in summary and "PASS" in summary
    assert (main / "audit" / "report.html").stat().st_size > 0
    assert (main / "audit" / "check.xml").read_text().startswith("<?xml")
    assert (main / "baseline-out" / "report.json").exists()
    assert set(artifacts) == {"audit", "audit-baseline"}

    # a pull request of the same agent: main's report is its baseline, and it passes
    pr = fresh(tmp_path, "pr", MOUNTAINCAR)
    codes = run_job(pr, "pull_request", "refs/pull/1/merge", dict(artifacts))
    assert codes["Gate on the goal-reach rate"] == 0, codes
    assert "baseline" in (pr / "summary.md").read_text(encoding="utf-8")
    assert not (pr / "baseline-out").exists()  # kept on main only


def test_a_worse_agent_fails_the_gate_and_still_gets_its_report(tmp_path):
    """The pull request's agent: MountainCar trained for 300 env steps (reach 0%), in the
    baseline's goal space."""
    artifacts: dict[str, Path] = {}
    run_job(fresh(tmp_path, "main", MOUNTAINCAR), "push", "refs/heads/main", artifacts)
    worse = tmp_path / "worse"
    r = invoke("train", "--steps", "300", "--eval-episodes", "2", "--out", worse, "-q")
    assert r.exit_code == 0, r.output
    pr = fresh(tmp_path, "pr", worse)
    codes = run_job(pr, "pull_request", "refs/pull/2/merge", dict(artifacts))
    assert codes["Gate on the goal-reach rate"] == 1, codes
    summary = (pr / "summary.md").read_text(encoding="utf-8")
    assert "❌" in summary and "FAIL" in summary
    assert "Upload the audit" in codes  # it ran, and found its files
    assert (pr / "audit" / "report.html").exists() and (pr / "audit" / "check.xml").exists()
