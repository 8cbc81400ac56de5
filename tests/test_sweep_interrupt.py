"""A sweep that is stopped, or whose resume fails, loses no run it had started.

The tests wait for progress (a resume state written, then written again), never for a
length of time.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hacaudit.audit.results.runs import summarize_run
from hacaudit.persist.resume_state import load_resume_state
from hacaudit.recording.compare import event_difference, event_stream
from hacaudit.runs import sweep, sweep_children
from hacaudit.runs.sweep import SweepRun

ROOT = Path(__file__).resolve().parents[1]


def _run(tmp_path: Path) -> SweepRun:
    folder = tmp_path / "r"
    folder.mkdir()
    return SweepRun("r", "hac-general-teacher", 0, folder, '{"seed": 0}')


@pytest.mark.parametrize("message", ["interrupted", "the run stopped on a fault", "exit -9: killed"])
def test_a_failed_resume_is_reported_and_never_followed_by_a_start_over(tmp_path, monkeypatch, message):
    modes = []

    def child(folder, mode):
        modes.append(mode)
        return {"status": "failed", "error": "", "message": message}

    monkeypatch.setattr(sweep, "run_child", child)
    monkeypatch.setattr(sweep, "resumable", lambda run: True)
    result = sweep.execute(_run(tmp_path))
    assert modes == ["resume"]  # a start over would replace the run's log and resume state
    assert (result.status, result.message) == ("failed", message)


def test_a_run_with_nothing_to_resume_from_is_trained(tmp_path, monkeypatch):
    modes = []
    monkeypatch.setattr(sweep, "run_child", lambda folder, mode: modes.append(mode) or {"status": "done"})
    monkeypatch.setattr(sweep, "resumable", lambda run: False)
    assert sweep.execute(_run(tmp_path)).status == "done" and modes == ["train"]


def test_a_stopping_sweep_starts_no_child(tmp_path):
    sweep_children.CHILDREN.stopping.set()
    try:
        assert sweep_children.run_child(tmp_path, "train")["message"] == "interrupted (not started)"
        assert not (tmp_path / sweep_children.OUTPUT_FILE).exists()
    finally:
        sweep_children.CHILDREN.stopping.clear()


def _sweep(out: Path, *extra: str) -> subprocess.Popen:
    """``hacaudit sweep`` of two MountainCar runs, one at a time, that would train for long,
    started with SIGINT ignored, as a shell starts a background job (and as pytest may run)."""
    cmd = [sys.executable, "-m", "hacaudit_cli.main", "sweep", "--algo", "hac-general-teacher", "--seeds", "2",
           "--jobs", "1", "--steps", "500000", "--set", "resume_every_episodes=1",
           "--set", "env.solved_return=1000", "--out", str(out), *extra]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))


def _wait_for_resume_state(proc: subprocess.Popen, path: Path, not_this: int | None = None) -> int:
    """Wait until the run writes a resume state (another than ``not_this``, by mtime); its mtime."""
    while True:
        try:
            mtime = path.stat().st_mtime_ns
        except FileNotFoundError:
            mtime = None
        if mtime is not None and mtime != not_this:
            return mtime
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)  # polls the run's progress; no assertion depends on how long it takes


def _stop(proc: subprocess.Popen, sig: int, resume_state: Path, allowed: int = 1) -> str:
    """Send ``sig`` to the sweep and wait for it to end; its stderr. A run that goes on
    training after it (more than ``allowed`` resume states written) fails the test instead
    of hanging it."""
    proc.send_signal(sig)
    seen, changes = resume_state.stat().st_mtime_ns, 0
    while proc.poll() is None:
        mtime = resume_state.stat().st_mtime_ns
        if mtime != seen:
            seen, changes = mtime, changes + 1
        if changes > allowed:
            proc.kill()
            pytest.fail("the sweep's run went on training after the stop")
        time.sleep(0.05)
    return proc.communicate()[1]


@pytest.mark.slow
def test_ctrl_c_or_sigterm_stops_the_sweep_and_its_runs_which_the_same_command_goes_on_with(tmp_path):
    out = tmp_path / "sweep"
    first = out / "mountaincarcontinuous-hac-general-teacher-s0"
    second = out / "mountaincarcontinuous-hac-general-teacher-s1"

    proc = _sweep(out)
    seen = _wait_for_resume_state(proc, first / "resume.pt")
    stderr = _stop(proc, signal.SIGINT, first / "resume.pt")  # the sweep only, as a terminal's Ctrl-C now does
    assert proc.returncode == 130, stderr
    assert "interrupted: each running run saved its state; rerun the same command to go on" in stderr
    stopped = summarize_run(first).ended
    assert stopped.reason == "interrupted" and stopped.episodes >= 1
    assert not (second / "train.mcap").exists(), "no run starts once the sweep is stopping"
    kept = load_resume_state(first / "resume.pt")[1]["log_events"]  # what a resume goes on from
    before = list(event_stream(first / "train.mcap"))

    proc = _sweep(out)  # the same command: the first run goes on from its resume state
    _wait_for_resume_state(proc, first / "resume.pt", not_this=seen)
    stderr = _stop(proc, signal.SIGTERM, first / "resume.pt")  # a kill, a CI runner's cancel: the same stop
    assert proc.returncode == 130, stderr
    assert summarize_run(first).ended.episodes > stopped.episodes
    # a continuation, not a start over: the log's first events are still the run's own
    after = list(event_stream(first / "train.mcap"))
    assert kept > 0 and len(after) > kept
    assert [event_difference(a, b) for a, b in zip(before[:kept], after[:kept])] == [None] * kept
    assert not (second / "train.mcap").exists()


def test_a_worker_whose_sweep_dies_stops_as_on_ctrl_c(tmp_path):
    """The worker's watch: a parent gone (SIGKILL) becomes a SIGINT to itself."""
    code = (
        "import os, signal, sys, threading\n"
        "from hacaudit.runs import sweep_worker\n"
        "got = threading.Event()\n"
        "signal.signal(signal.SIGINT, lambda *a: got.set())\n"
        "threading.Thread(target=sweep_worker._stop_when_orphaned, args=(os.getppid() + 10**7,), daemon=True).start()\n"
        "got.wait()\n"
        "print('stopped')\n"
    )
    # the watched "parent" is not ours, so the watch sees it gone at once and signals the process
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ})
    assert r.returncode == 0 and r.stdout.strip() == "stopped", r.stderr


_UNTIL_SIGINT = (  # a stand-in for a run: says it is running, then runs until a SIGINT (or, failing, 120 s);
    # like a run, it sets its own SIGINT handler, so that a SIGINT ignored where it was started counts too
    "import pathlib, signal, sys, time\n"
    "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
    "try:\n"  # the SIGINT may come as soon as the file is written
    "    pathlib.Path(sys.argv[1]).write_text('running')\n"
    "    time.sleep(120)\n"
    "except KeyboardInterrupt:\n"
    "    sys.exit(0)\n"
    "sys.exit(3)\n"
)


def test_a_waiting_sweep_sees_an_interrupt_that_is_no_signal(tmp_path):
    """Ray's cancel of a task raises KeyboardInterrupt in its worker's main thread without a
    signal (``_thread.interrupt_main``). The wait for a run's process must see it while the
    run goes on, and hand the run its SIGINT; a wait blocked in the OS until the run ends
    would let it train on (the child here would end by itself after 120 s, exit 3)."""
    import _thread
    import threading

    children = sweep_children.Children()
    ready = tmp_path / "running"
    proc = children.start([sys.executable, "-c", _UNTIL_SIGINT, str(ready)])

    def cancel_when_running():
        while not ready.exists() and proc.poll() is None:
            time.sleep(0.02)  # polls the child's progress
        _thread.interrupt_main()

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a Ray worker
    try:
        threading.Thread(target=cancel_when_running, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            children.wait(proc)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert proc.returncode == 0, "the run got its SIGINT and stopped"
    assert children.stopping.is_set() and not children.live


def test_a_worker_unblocks_the_signals_its_parent_blocked(tmp_path):
    """A Ray worker blocks SIGINT, and its children inherit the mask: the sweep's Ctrl-C to a
    run would wait for ever. The worker unblocks SIGINT and SIGTERM before it trains."""
    code = (
        "import signal, sys\n"
        "from hacaudit.runs import sweep_worker\n"
        "sweep_worker.run_one = lambda folder, mode: {'status': 'done', 'error': '', 'message': ''}\n"
        "assert signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])\n"
        "sweep_worker.main([sys.argv[1], 'train', sys.argv[2]])\n"
        "print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path), str(tmp_path / "result.json")],
                       capture_output=True, text=True,
                       preexec_fn=lambda: signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM}))
    assert r.returncode == 0, r.stderr
    blocked = eval(r.stdout.strip().splitlines()[-1])
    assert int(signal.SIGINT) not in blocked and int(signal.SIGTERM) not in blocked


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs ray (the dev extra installs it)")
@pytest.mark.slow
def test_ctrl_c_stops_a_ray_sweep_and_its_run(tmp_path):
    """The same stop on the Ray engine: the sweep cancels its tasks, each task hands its run
    one SIGINT, the run ends its log as interrupted, and the sweep exits 130."""
    out = tmp_path / "sweep"
    first = out / "mountaincarcontinuous-hac-general-teacher-s0"
    proc = _sweep(out, "--engine", "ray")
    _wait_for_resume_state(proc, first / "resume.pt")
    # Ray notices the Ctrl-C in its wait and cancels the task by a message to its worker, so
    # the run may end a few more of its short episodes (one resume state each) before it stops
    stderr = _stop(proc, signal.SIGINT, first / "resume.pt", allowed=50)
    assert proc.returncode == 130, stderr
    assert "interrupted: each running run saved its state; rerun the same command to go on" in stderr
    assert summarize_run(first).ended.reason == "interrupted"
    assert not (out / "mountaincarcontinuous-hac-general-teacher-s1" / "train.mcap").exists()
