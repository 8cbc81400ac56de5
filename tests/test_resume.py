"""SIGKILL at random moments, then ``hacaudit train --resume``: nothing is lost, and the
resumed run writes exactly what an uninterrupted run with the same seed writes.

The reference run and the killed runs are ``hacaudit train`` processes with the
same arguments. After every kill the log must be readable by ``report``, hold
every episode the last resume state counted, and be a prefix of the reference
log's event stream; after the last resume the whole stream, and the final
evaluation, must equal the reference's.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import random
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from cli_helpers import one_line_error_in_output as one_line_error
from hacaudit_cli.main import app
from progress import episodes_in, wait_for
from typer.testing import CliRunner

from hacaudit.events import EpisodeSummary, EvalResult
from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state
from hacaudit.recording import LogReader
from hacaudit.recording.compare import event_stream, first_difference

# The budget can be changed to try the test at other machine speeds: a 4x smaller budget is
# like a 4x faster machine (the kills are placed by progress, never by time).
STEPS = os.environ.get("HACAUDIT_KILL_TEST_STEPS", "4000")
ARGS = ["--seed", "0", "--steps", STEPS, "--eval-episodes", "3", "--set", "resume_every_episodes=1", "-q"]
KILLS = 5  # the benchmark benchmarks/bench_kill.py adds 20 more, on a full-length run
runner = CliRunner()


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "hacaudit_cli.main", *args]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("resume") / "reference"
    r = subprocess.run(cli("train", *ARGS, "--out", str(out)), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


def reached(run: Path, phase: str, n: int) -> bool:
    if phase == "eval":
        return (run / "eval.mcap").exists()
    return episodes_in(run / "train.mcap") >= n


def kill_points(reference: Path, rng: random.Random) -> list[tuple[str, int]]:
    """Where each kill comes, by progress: after the training log holds n episodes, with at
    least 3 training episodes and the final evaluation still to go, so the process is always
    still running; and one kill once the final evaluation has started."""
    total = episodes_in(reference / "train.mcap")
    assert total >= 4, f"the reference run has only {total} episodes: raise HACAUDIT_KILL_TEST_STEPS"
    ns = sorted(rng.randint(0, total - 3) for _ in range(KILLS - 1))
    return [("train", n) for n in ns] + [("eval", 0)]


def check_killed_log(run: Path, reference: Path) -> None:
    """What must hold of a run folder right after a SIGKILL."""
    log = run / "train.mcap"
    if not log.exists():  # killed before the recorder opened the file: nothing was lost
        return
    r = runner.invoke(app, ["report", str(log)])
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output
    assert first_difference(event_stream(log), event_stream(reference / "train.mcap"), prefix=True) is None
    if (run / RESUME_STATE).exists():
        _, state = load_resume_state(run / RESUME_STATE)
        episodes = sum(1 for _ in LogReader(log).events(EpisodeSummary))
        assert episodes >= int(state["trainer"]["progress"]["episodes"])


@pytest.mark.slow
def test_killed_and_resumed_run_equals_the_uninterrupted_one(reference, tmp_path):
    rng = random.Random(20261213)
    run = tmp_path / "run"
    for phase, n in kill_points(reference, rng):
        if (run / RESUME_STATE).exists():
            cmd = cli("train", "--resume", str(run), "-q")
        else:  # killed before its first resume state: starts over
            cmd = cli("train", *ARGS, "--out", str(run), "--overwrite")
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        alive = wait_for(proc, functools.partial(reached, run, phase, n))
        assert alive, f"the run ended before its kill ({phase}, {n} episodes): {proc.stderr.read()[-2000:]}"
        proc.send_signal(signal.SIGKILL)
        _, stderr = proc.communicate()
        assert "Traceback" not in stderr
        check_killed_log(run, reference)
    # Resume until done (a run killed before its first resume state starts over).
    cmd = (cli("train", "--resume", str(run), "-q") if (run / RESUME_STATE).exists()
           else cli("train", *ARGS, "--out", str(run), "--overwrite"))
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert first_difference(event_stream(run / "train.mcap"), event_stream(reference / "train.mcap")) is None
    assert first_difference(event_stream(run / "eval.mcap"), event_stream(reference / "eval.mcap")) is None
    assert not LogReader(run / "train.mcap").truncated
    # and resuming once more is a no-op
    r = subprocess.run(cli("train", "--resume", str(run), "-q"), capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("nothing to resume"), r.stdout + r.stderr


KILLED_BEFORE_SWAP = """
import os, runpy, signal, sys
swap = os.replace
def killed_instead(src, dst, *args, **kwargs):
    if str(src).endswith(".resuming"):
        os.kill(os.getpid(), signal.SIGKILL)
    return swap(src, dst, *args, **kwargs)
os.replace = killed_instead
sys.argv = ["hacaudit", "train", "--resume", sys.argv[1], "-q"]
runpy.run_module("hacaudit_cli.main", run_name="__main__")
"""


@pytest.mark.slow
def test_an_interrupted_resume_leaves_the_log_whole(reference, tmp_path):
    """Killed while it copies the kept events: the old log is untouched, and resuming again works."""
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    _, state = load_resume_state(run / RESUME_STATE)
    # The reference finished; make it look killed mid-run by cutting the log after its resume state.
    (run / "eval.mcap").unlink()
    kept = list(LogReader(run / "train.mcap").events())[: int(state["log_events"])]
    from hacaudit.recording import McapRecorder

    (run / "train.mcap").unlink()
    with McapRecorder(run / "train.mcap") as rec:
        for e in kept:
            rec.emit(e)
    before = (run / "train.mcap").read_bytes()
    # SIGKILL at the copy's last moment, whatever the machine's speed: every kept event is in
    # train.mcap.resuming, and the process dies as it is about to swap it in.
    r = subprocess.run([sys.executable, "-c", KILLED_BEFORE_SWAP, str(run)], capture_output=True, text=True)
    assert r.returncode == -signal.SIGKILL, r.stderr[-2000:]
    assert (run / "train.mcap.resuming").exists()  # it died in the copy phase
    assert (run / "train.mcap").read_bytes() == before
    r = subprocess.run(cli("train", "--resume", str(run), "-q"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert first_difference(event_stream(run / "train.mcap"), event_stream(reference / "train.mcap")) is None


def test_resume_refuses_other_options(reference):
    r = runner.invoke(app, ["train", "--resume", str(reference), "--seed", "3"])
    assert r.exit_code == 2 and one_line_error(r) and "--seed" in r.output


def test_resuming_a_finished_and_evaluated_run_is_a_no_op(reference):
    """A script that resumes until done must not fail on its last call: exit 0, one line."""
    before = {p.name: p.read_bytes() for p in reference.iterdir() if p.is_file()}
    r = runner.invoke(app, ["train", "--resume", str(reference), "-q"])
    assert r.exit_code == 0, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nothing to resume"), r.output
    assert {p.name: p.read_bytes() for p in reference.iterdir() if p.is_file()} == before


def test_a_run_killed_during_its_final_evaluation_is_evaluated(reference, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    data = (run / "eval.mcap").read_bytes()
    (run / "eval.mcap").write_bytes(data[: len(data) // 2])
    r = runner.invoke(app, ["train", "--resume", str(run), "-q"])
    assert r.exit_code == 0, r.output
    assert "final evaluation" in r.output
    a = next(LogReader(run / "eval.mcap").events(EvalResult))
    b = next(LogReader(reference / "eval.mcap").events(EvalResult))
    assert a.returns.tolist() == b.returns.tolist()


def test_a_folder_without_resume_state_exits_3(tmp_path):
    (tmp_path / "run").mkdir()
    r = runner.invoke(app, ["train", "--resume", str(tmp_path / "run")])
    assert r.exit_code == 3 and one_line_error(r) and "resume" in r.output


def test_a_log_shorter_than_its_resume_state_is_refused(reference, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    (run / "eval.mcap").unlink()
    events = list(LogReader(run / "train.mcap").events())
    from hacaudit.recording import McapRecorder

    (run / "train.mcap").unlink()
    with McapRecorder(run / "train.mcap") as rec:
        for e in events[:50]:
            rec.emit(e)
    r = runner.invoke(app, ["train", "--resume", str(run), "-q"])
    assert r.exit_code == 3 and one_line_error(r) and "fewer" in r.output


class Payload:
    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_planted_payload_in_the_resume_state_does_not_run(reference, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    marker = tmp_path / "pwned"
    torch.save({"format": "hacaudit-resume", "version": 1, "x": Payload(str(marker))}, run / RESUME_STATE)
    r = runner.invoke(app, ["train", "--resume", str(run), "-q"])
    assert r.exit_code == 3 and one_line_error(r)
    assert not marker.exists()


def test_the_payload_is_live(tmp_path):
    """Unpickling the payload does create the marker, so the test above means something."""
    import pickle

    marker = tmp_path / "pwned"
    pickle.loads(pickle.dumps(Payload(str(marker)))).close()
    assert marker.exists()
    os.remove(marker)


class CtrlCAfter:
    """A watcher that sends this process SIGINT when the n-th training episode ends."""

    def __init__(self, n: int):
        self.n, self.seen = n, 0

    def emit(self, event) -> None:
        if isinstance(event, EpisodeSummary):
            self.seen += 1
            if self.seen == self.n:
                os.kill(os.getpid(), signal.SIGINT)

    def close(self) -> None:
        pass


@pytest.mark.slow
def test_a_run_interrupted_with_ctrl_c_resumes_to_the_same_log(reference, tmp_path):
    from hacaudit import runs as hrun
    from hacaudit.config import TrainConfig, config_for_env

    # the reference's config: the CLI's default env with its defaults, and ARGS
    base = config_for_env(TrainConfig().env)
    cfg = dataclasses.replace(base, seed=0, max_env_steps=int(STEPS),
                              eval=dataclasses.replace(base.eval, episodes=3), resume_every_episodes=1)
    out = tmp_path / "run"
    first = hrun.train(cfg, out, watchers=(CtrlCAfter(7),), warn=None)
    assert first.interrupted and first.progress.stop_reason == "interrupted"
    second = hrun.resume(out, warn=None)
    assert not second.interrupted
    assert first_difference(event_stream(out / "train.mcap"), event_stream(reference / "train.mcap")) is None
    assert first_difference(event_stream(out / "eval.mcap"), event_stream(reference / "eval.mcap")) is None


@pytest.mark.slow
def test_the_hac_baseline_resumes_too(tmp_path):
    from hacaudit import runs as hrun
    from hacaudit.config import EvalConfig, TrainConfig

    cfg = TrainConfig(algo="hac", teacher="none", seed=1, max_env_steps=2500, eval=EvalConfig(episodes=2),
                      resume_every_episodes=1)
    hrun.train(cfg, tmp_path / "reference", warn=None)
    out = tmp_path / "run"
    assert hrun.train(cfg, out, watchers=(CtrlCAfter(2),), warn=None).interrupted
    hrun.resume(out, warn=None)
    for name in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(out / name), event_stream(tmp_path / "reference" / name)) is None


@pytest.mark.slow
def test_demonstration_buffers_resume_too(tmp_path):
    """With behaviour cloning on (LunarLander's defaults), the teacher's buffers are saved and restored."""
    import dataclasses

    from hacaudit import runs as hrun
    from hacaudit.config import EvalConfig, TrainConfig

    cfg = TrainConfig(seed=3, max_env_steps=2500, eval=EvalConfig(episodes=2), resume_every_episodes=1)
    hac = dataclasses.replace(cfg.hac, top=dataclasses.replace(cfg.hac.top, bc_weight=1.0),
                              bottom=dataclasses.replace(cfg.hac.bottom, bc_weight=1.0))
    cfg = dataclasses.replace(cfg, hac=hac)
    hrun.train(cfg, tmp_path / "reference", warn=None)
    out = tmp_path / "run"
    assert hrun.train(cfg, out, watchers=(CtrlCAfter(3),), warn=None).interrupted
    _, state = load_resume_state(out / RESUME_STATE)
    assert {"top_demos", "bottom_demos"} <= set(state["buffers"])
    hrun.resume(out, warn=None)
    for name in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(out / name), event_stream(tmp_path / "reference" / name)) is None


def test_resuming_in_the_other_numerics_mode_says_so(reference, tmp_path):
    """The suite runs portable (conftest.py); a resume in the fast mode goes on, and warns
    that its steps are no longer those of an unbroken run."""
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    steps = str(int(STEPS) + 400)
    env = {**os.environ, "HACAUDIT_NUMERICS": "fast"}
    r = subprocess.run(cli("train", "--resume", str(run), "--steps", steps, "-q"), capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert "started in the portable numerics and goes on in the fast mode" in r.stderr, r.stderr
    same = tmp_path / "same"
    shutil.copytree(reference, same)
    r = subprocess.run(cli("train", "--resume", str(same), "--steps", steps, "-q"), capture_output=True, text=True)
    assert r.returncode == 0 and "numerics" not in r.stderr, r.stderr  # the mode it started in
