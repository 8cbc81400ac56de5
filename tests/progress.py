"""Waiting for a child process's progress, never for a number of seconds.

Tests that kill or interrupt a running ``hacaudit`` poll its log until it holds enough,
so that they act at the same point of the run on a machine of any speed or load.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from hacaudit.errors import LogError
from hacaudit.events import EpisodeSummary
from hacaudit.recording import LogReader

POLL_S = 0.005  # how often a waiting test looks again


def episodes_in(log: Path) -> int:
    """The complete episodes in a log that may still be being written (0 if none can be read)."""
    if not log.exists():
        return 0
    try:
        return sum(1 for _ in LogReader(log).events(EpisodeSummary))
    except LogError:
        return 0


def wait_for(proc: subprocess.Popen, ready: Callable[[], bool]) -> bool:
    """Poll until ``ready()`` holds with ``proc`` still running (True), or ``proc`` ended first
    (False). No time limit: a slow machine only makes the wait longer."""
    while proc.poll() is None:
        if ready():
            return proc.poll() is None
        time.sleep(POLL_S)
    return False
