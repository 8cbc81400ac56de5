"""PipedRecorder: the same log as McapRecorder, written by a child process that outlives the trainer."""

import dataclasses
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from event_samples import one_of_each

from hacaudit.errors import LogError, OutputExistsError
from hacaudit.events import EpisodeSummary, RunStarted
from hacaudit.recording import LogReader, McapRecorder, PipedRecorder


def same_events(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert type(x) is type(y)
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            if isinstance(u, np.ndarray):
                assert np.array_equal(u, v, equal_nan=u.dtype.kind == "f")
            else:
                assert u == v or (u != u and v != v)  # NaN equals NaN here


def test_piped_log_equals_in_process_log(tmp_path):
    events = one_of_each()
    for cls, path in ((McapRecorder, tmp_path / "a.mcap"), (PipedRecorder, tmp_path / "b.mcap")):
        with cls(path) as rec:
            for e in events:
                rec.emit(e)
    a, b = LogReader(tmp_path / "a.mcap"), LogReader(tmp_path / "b.mcap")
    assert not a.truncated and not b.truncated
    same_events(list(a.events()), list(b.events()))


def test_existing_output_is_refused_in_the_parent(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        PipedRecorder(path)
    assert path.read_bytes() == b"keep"


def test_the_log_is_finished_when_the_trainer_is_killed(tmp_path):
    """SIGKILL the process that records: its child still closes the log properly."""
    path = tmp_path / "killed.mcap"
    tests_dir = str(Path(__file__).parent)
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {tests_dir!r})
        from event_samples import one_of_each
        from hacaudit.events import EpisodeSummary
        from hacaudit.recording import PipedRecorder
        events = one_of_each()
        rec = PipedRecorder({str(path)!r})
        rec.emit(events[0])
        summary = next(e for e in events if isinstance(e, EpisodeSummary))
        for i in range(5):
            rec.emit(summary)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert r.returncode == -9
    # The recorder's child may still be finishing the log: wait until it is whole. The guard
    # is a hang detector only (the child takes well under a second).
    guard = time.monotonic() + 600
    while time.monotonic() < guard:
        try:
            if not LogReader(path).truncated:
                break
        except LogError:
            pass
        time.sleep(0.01)
    reader = LogReader(path)
    assert not reader.truncated
    kinds = [type(e) for e in reader.events()]
    assert kinds[0] is RunStarted and kinds.count(EpisodeSummary) == 5
