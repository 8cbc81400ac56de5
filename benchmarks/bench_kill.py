"""SIGKILL ``hacaudit train`` again and again, resume it each time, and compare with a run
that was never killed.

    python benchmarks/bench_kill.py                  # 20 kills, MountainCar seed 1, default config
    python benchmarks/bench_kill.py --kills 40 --seed 3 --min-delay 1 --max-delay 10
    python benchmarks/bench_kill.py --env LunarLander-v3 --seed 0 --kills 5 --set resume_every_episodes=2

First an uninterrupted ``hacaudit train --seed S`` is run. Then the same command
is started and killed after a random delay; each next process is
``hacaudit train --resume`` (or a fresh start, if it was killed before the first
resume state), killed in turn, until ``--kills`` kills have landed on a live
process; a last resume runs to the end. After every kill it checks that:

* ``hacaudit report`` reads the log (exit 0, no traceback);
* the log's event stream is a prefix of the uninterrupted run's (nothing torn,
  nothing out of order);
* the log holds at least the episodes the resume state counts.

At the end the resumed run's train.mcap and eval.mcap must equal the
uninterrupted run's, event for event (wall-clock fields aside). Prints one line
per kill and a summary; exits 1 on any failure.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hacaudit.events import EpisodeSummary
from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state
from hacaudit.recording import LogReader
from hacaudit.recording.compare import event_stream, first_difference


def hacaudit(*args: str) -> list[str]:
    return [sys.executable, "-m", "hacaudit_cli.main", *args]


def verify_after_kill(run: Path, reference: Path) -> str:
    """The checks after one kill; returns a short description, raises AssertionError on failure."""
    log = run / "train.mcap"
    if not log.exists():
        return "no log yet"
    r = subprocess.run(hacaudit("report", str(log), "--format", "json"), capture_output=True, text=True)
    assert r.returncode == 0 and "Traceback" not in r.stderr, f"report failed: {r.stderr.strip()[-300:]}"
    diff = first_difference(event_stream(log), event_stream(reference / "train.mcap"), prefix=True)
    assert diff is None, f"the killed log is not a prefix of the uninterrupted one: {diff}"
    episodes = sum(1 for _ in LogReader(log).events(EpisodeSummary))
    saved = "-"
    if (run / RESUME_STATE).exists():
        _, state = load_resume_state(run / RESUME_STATE)
        saved = int(state["trainer"]["progress"]["episodes"])
        assert episodes >= saved, f"the log has {episodes} episodes, the resume state counts {saved}"
    return f"log: {episodes} episodes, resume state at episode {saved}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--env", default="MountainCarContinuous-v0", help="a built-in env (its per-env defaults apply)")
    ap.add_argument("--seed", type=int, default=1, help="training seed")
    ap.add_argument("--rng", type=int, default=0, help="seed of the kill delays")
    ap.add_argument("--min-delay", type=float, default=2.0)
    ap.add_argument("--max-delay", type=float, default=12.0)
    ap.add_argument("--set", action="append", default=[], help="config settings for both runs")
    args = ap.parse_args()
    rng = random.Random(args.rng)
    extra = [x for s in args.set for x in ("--set", s)]
    train_args = ["--env", args.env, "--seed", str(args.seed), *extra, "-q"]

    with tempfile.TemporaryDirectory() as tmp:
        reference, run = Path(tmp) / "reference", Path(tmp) / "run"
        print(f"load before {os.getloadavg()[0]:.2f}", flush=True)
        t0 = time.perf_counter()
        r = subprocess.run(hacaudit("train", *train_args, "--out", str(reference)), capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"the uninterrupted run failed: {r.stderr.strip()[-300:]}")
        ref_wall = time.perf_counter() - t0
        print(f"uninterrupted run: {ref_wall:.1f} s", flush=True)

        kills = starts = resumes = 0
        t1 = time.perf_counter()
        try:
            while kills < args.kills:
                if (run / RESUME_STATE).exists():
                    cmd, what = hacaudit("train", "--resume", str(run), "-q"), "resume"
                    resumes += 1
                else:
                    cmd, what = hacaudit("train", *train_args, "--out", str(run), "--overwrite"), "start"
                    starts += 1
                proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                delay = rng.uniform(args.min_delay, args.max_delay)
                time.sleep(delay)
                if proc.poll() is not None:
                    _, err = proc.communicate()
                    assert proc.returncode == 0 and "Traceback" not in err, err[-300:]
                    print(f"  {what} finished before its kill at {delay:.1f} s; starting over")
                    shutil.rmtree(run)
                    continue
                proc.send_signal(signal.SIGKILL)
                _, err = proc.communicate()
                assert "Traceback" not in err, err[-300:]
                kills += 1
                print(f"kill {kills:2d} ({what}, after {delay:4.1f} s): {verify_after_kill(run, reference)}", flush=True)
            cmd = (hacaudit("train", "--resume", str(run), "-q") if (run / RESUME_STATE).exists()
                   else hacaudit("train", *train_args, "--out", str(run), "--overwrite"))
            r = subprocess.run(cmd, capture_output=True, text=True)
            assert r.returncode == 0, f"the last resume failed: {r.stderr.strip()[-300:]}"
            for name in ("train.mcap", "eval.mcap"):
                diff = first_difference(event_stream(run / name), event_stream(reference / name))
                assert diff is None, f"{name} differs from the uninterrupted run's: {diff}"
        except AssertionError as e:
            print(f"FAILED: {e}")
            sys.exit(1)
        print(f"{kills} kills survived ({starts} starts, {resumes} resumes, {time.perf_counter() - t1:.0f} s); "
              f"the resumed run's train.mcap and eval.mcap equal the uninterrupted run's; "
              f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
