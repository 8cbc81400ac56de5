"""Ctrl-C during training: the log is finished properly and a checkpoint is saved."""

import signal
import subprocess
import sys

import pytest
from progress import episodes_in, wait_for

from hacaudit.events import EnvStep, EpisodeSummary
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.recording import LogReader


@pytest.mark.slow
def test_sigint_finishes_log_and_saves_checkpoint(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hacaudit_cli.main", "train", "--steps", "200000", "--out", str(out), "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    log = out / "train.mcap"
    # Interrupt once two episodes are on disk (the third is in progress), whatever the speed.
    assert wait_for(proc, lambda: episodes_in(log) >= 2), proc.stderr.read()[-2000:]
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    reader = LogReader(log)
    events = list(reader.events((EnvStep, EpisodeSummary)))
    assert not reader.truncated  # finished with a summary, not cut off
    assert any(isinstance(e, EpisodeSummary) for e in events)
    cfg, state = load_checkpoint(out / "checkpoint.pt")
    steps = [e for e in events if isinstance(e, EnvStep)]
    assert state["progress"]["env_steps"] == len(steps)
    assert state["progress"]["stop_reason"] == "interrupted"
    assert "checkpoint" in stdout
