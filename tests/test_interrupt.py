"""Ctrl-C during training: the log is finished properly and a checkpoint is saved."""

import signal
import subprocess
import sys
import time

from hacaudit.checkpoint import load_checkpoint
from hacaudit.events import EnvStep, EpisodeSummary
from hacaudit.recording import LogReader


def test_sigint_finishes_log_and_saves_checkpoint(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hacaudit_cli.main", "train", "--steps", "200000", "--out", str(out), "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    log = out / "train.mcap"
    deadline = time.monotonic() + 60
    # wait until at least one episode is on disk
    while time.monotonic() < deadline:
        if log.exists() and log.stat().st_size > 50_000:
            break
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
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
