"""A full disk or an unwritable output: one line, exit 5, and the log kept as far as it got.

A full disk is simulated with RLIMIT_FSIZE (writes past the limit fail with EFBIG,
as they would with ENOSPC), applied to the ``hacaudit train`` process and so to
its recorder child.
"""

from __future__ import annotations

import resource
import signal
import subprocess
import sys

import pytest
from hacaudit_cli.main import app
from typer.testing import CliRunner

from hacaudit.events import EpisodeSummary
from hacaudit.recording import LogReader

runner = CliRunner()


def limited(nbytes: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # fail the write instead of killing the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return apply


@pytest.mark.parametrize("limit", [120_000, 300_000])
@pytest.mark.slow
def test_a_full_disk_stops_training_with_exit_5_and_a_readable_log(tmp_path, limit):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hacaudit_cli.main", "train", "--steps", "30000", "--out", str(out), "-q"],
                       preexec_fn=limited(limit), capture_output=True, text=True, timeout=1200)
    assert r.returncode == 5, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in r.stderr
    assert "failed" in lines[0]
    # What was written is kept: the log reads, with the episodes flushed before the failure.
    reader = LogReader(out / "train.mcap")
    episodes = list(reader.events(EpisodeSummary))
    assert episodes and [e.episode for e in episodes] == list(range(len(episodes)))
    rep = runner.invoke(app, ["report", str(out / "train.mcap")])
    assert rep.exit_code == 0 and "Traceback" not in rep.output
    assert not (out / "resume.pt.tmp").exists() and not (out / "checkpoint.pt.tmp").exists()


def test_a_run_folder_that_cannot_be_made_exits_5(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = runner.invoke(app, ["train", "--steps", "100", "--out", str(blocker / "run"), "-q"])
    assert r.exit_code == 5, r.output
    text = r.output.strip()
    assert text.startswith("error:") and "\n" not in text and "run folder" in text


def test_an_evaluation_log_that_cannot_be_written_exits_5(tmp_path, short_run):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = runner.invoke(app, ["eval", str(short_run.outcome.checkpoint), "--episodes", "1",
                            "--out", str(blocker / "eval.mcap"), "-q"])
    assert r.exit_code == 5, r.output
    assert r.output.strip().startswith("error:") and "\n" not in r.output.strip()
