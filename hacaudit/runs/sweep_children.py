"""The child processes of a sweep: one per run, each in a session of its own.

:func:`run_child` starts :mod:`hacaudit.runs.sweep_worker` for a run folder and reads its
outcome (its JSON, or how the process died). :data:`CHILDREN` knows the live ones, so that
a stopping sweep starts no more and hands each running one a single SIGINT; a run's
process then finishes its log and saves its resume state, as ``hacaudit train`` does on
Ctrl-C. :func:`~hacaudit.runs.stopping.stop_on_signals` makes SIGINT and SIGTERM that stop.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

OUTPUT_FILE = "train.out"

#: How often a waiting sweep looks for an interrupt, in seconds (see :meth:`Children.wait`).
WAIT_S = 0.1

#: Child processes get one thread for every math library, not only torch.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def worker_command(folder: Path, mode: str, result: Path) -> list[str]:
    """The child process of one run: train the folder's config.json (``mode`` "train") or resume it."""
    return [sys.executable, "-m", "hacaudit.runs.sweep_worker", str(folder), mode, str(result)]


class Children:
    """The sweep's live child processes, and whether it is stopping."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.live: set[subprocess.Popen] = set()
        self.stopping = threading.Event()

    def start(self, cmd: list[str], **kwargs) -> subprocess.Popen | None:
        with self.lock:  # a stopping sweep starts nothing; one that stops later signals this child
            if self.stopping.is_set():
                return None
            proc = subprocess.Popen(cmd, start_new_session=True, **kwargs)
            self.live.add(proc)
            return proc

    def wait(self, proc: subprocess.Popen) -> int:
        """The child's exit code. Waited for in short waits: a KeyboardInterrupt that is not a
        signal (Ray's cancel of a task sets one in its worker's main thread) is seen only
        when Python code runs, never inside one blocking wait that lasts as long as the run."""
        try:
            while True:
                try:
                    return proc.wait(timeout=WAIT_S)
                except subprocess.TimeoutExpired:
                    continue
        except KeyboardInterrupt:  # raised in this thread: a Ray task cancelled, or a caller without threads
            self.interrupt()
            proc.wait()
            raise
        finally:
            with self.lock:
                self.live.discard(proc)

    def interrupt(self) -> None:
        """Start nothing more; each running child gets one SIGINT (it saves and ends its log)."""
        with self.lock:
            if self.stopping.is_set():
                return
            self.stopping.set()
            for proc in self.live:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)


CHILDREN = Children()
NOT_STARTED = {"status": "failed", "error": "", "message": "interrupted (not started)"}


def run_child(folder: Path, mode: str) -> dict:
    """Run the worker in a child process; its outcome (the worker's JSON, or how the process died)."""
    env = {**os.environ, **ONE_THREAD}
    if CHILDREN.stopping.is_set():
        return dict(NOT_STARTED)
    with tempfile.TemporaryDirectory(prefix="hacaudit-sweep-") as tmp:
        result = Path(tmp) / "result.json"
        with open(folder / OUTPUT_FILE, "ab" if mode == "resume" else "wb") as out:
            proc = CHILDREN.start(worker_command(folder, mode, result), stdout=out, stderr=subprocess.STDOUT,
                                   env=env, stdin=subprocess.DEVNULL)
            if proc is None:
                return dict(NOT_STARTED)
            code = CHILDREN.wait(proc)
        try:
            return json.loads(result.read_text(encoding="utf-8"))
        except (OSError, ValueError):  # the process died before it could tell
            return {"status": "failed", "error": "",
                    "message": f"exit {code}: {last_line(folder / OUTPUT_FILE)}"}


def last_line(path: Path) -> str:
    try:
        lines = [ln.strip() for ln in path.read_text(encoding="utf-8", errors="replace").splitlines()]
    except OSError:
        return "no output"
    return ([ln for ln in lines if ln] or ["no output"])[-1]
