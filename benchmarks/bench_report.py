"""Time ``hacaudit report`` against a bare decode of the same log; measure its peak memory.

    python benchmarks/bench_report.py [--steps 1000000] [--rewrite]

The log (cached as ``runs/bench_report/eval_<steps>.mcap``, written once with the
project's own :class:`~hacaudit.recording.McapRecorder`) is eval-like: MountainCar-sized
states (2 dims, both goal dims), an ``EnvStep`` every step, a ``GoalProposed`` /
``GoalOutcome`` pair every 20 steps (H = 20), an ``EpisodeSummary`` every 200 steps,
and a ``Plan`` of 1 to 10 goals **every 10 steps** (a real ``hacaudit eval`` logs a
plan at every step; at 1M steps that would be a 10M-goal log, so the benchmark plans
every 10th step and says so).

Timed, in this process, ``--repeats`` times each, alternated, after a warm-up read of the
file (page cache); the medians of wall time and of CPU time (``time.process_time``) are
printed, and the ratio of each. Both are single-threaded, so on a shared, loaded machine
the CPU-time ratio is the one to trust:

* bare decode: ``mcap.reader.make_reader(f).iter_messages(log_time_order=False)`` and
  ``ParseFromString`` of every message into its runtime protobuf class from
  :data:`hacaudit.recording.schema.MESSAGE_CLASSES`;
* report: :func:`hacaudit.audit.audit_log` on the same file (the whole report,
  plan reliability and stability included).

Peak memory: ``audit_log`` is first run in a fresh subprocess, which prints its
``resource.getrusage(RUSAGE_SELF).ru_maxrss`` (and ``VmHWM`` from /proc, which exec
resets) — the interpreter, numpy and protobuf included. It runs before the timings
because Linux hands a parent's peak RSS down to a child's ``ru_maxrss``, and the bare
mcap decode makes this process large. Targets: ratio <= 1.5, peak RSS < 300 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

try:
    import hacaudit  # noqa: F401
except ImportError:  # run from a checkout that is not pip-installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    GoalOutcome,
    GoalProposed,
    Mode,
    Plan,
    PlanStop,
    RunStarted,
)
from hacaudit.recording import McapRecorder

EPISODE = 200
H = 20
PLAN_EVERY = 10
MAX_GOALS = 10
THR = np.array([0.05, 0.05])
CACHE = Path(__file__).resolve().parents[1] / "runs" / "bench_report"


def cached_log(steps: int, rewrite: bool = False) -> Path:
    """The synthetic log of ``steps`` steps under :data:`CACHE`, written first if missing (or ``rewrite``)."""
    path = CACHE / f"eval_{steps}.mcap"
    if rewrite or not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        write_log(path, steps)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB) in {time.perf_counter() - t0:.1f} s")
    return path


def write_log(path: Path, steps: int, seed: int = 0) -> None:
    """An eval-like synthetic log of ``steps`` env steps (see the module docstring)."""
    rng = np.random.default_rng(seed)
    config = {"hac": {"H": H}, "plan": {"max_goals": MAX_GOALS, "stop_when_stable": True}}
    tmp = path.with_suffix(".part")
    with McapRecorder(tmp, overwrite=True) as rec:
        rec.emit(
            RunStarted(step=0, kind="eval", config_json=json.dumps(config), seed=seed,
                       versions={}, wall_time_unix=time.time(), env_id="Synthetic-v0",
                       goal_dims=(0, 1), thresholds=THR)
        )
        step, ep = 0, 0
        while step < steps:
            T = min(EPISODE, steps - step)
            # a random walk: states[t] is the state before step t, states[T] the last one
            states = np.cumsum(rng.normal(0.0, 0.01, (T + 1, 2)), axis=0)
            actions = rng.uniform(-1, 1, (T, 1))
            rewards = rng.normal(-0.1, 0.05, T)
            ret, goals, reached_n = 0.0, 0, 0
            for w0 in range(0, T, H):
                w1 = min(w0 + H, T)
                # the goal: where the window will end, off by some noise (~70 % reached)
                goal = states[w1] + rng.normal(0.0, 0.03, 2)
                goal_r = -2.5
                rec.emit(GoalProposed(step=step + w0, episode=ep, goal_index=goals, level=1,
                                      state=states[w0], goal_state=goal, goal_reward=goal_r,
                                      proposer=Actor.AGENT, subgoal_test=False))
                for t in range(w0, w1):
                    if t % PLAN_EVERY == 0:
                        n = int(rng.integers(1, MAX_GOALS + 1))
                        ahead = [min(t + (k + 1) * H, T) for k in range(n)]
                        gs = states[ahead] + rng.normal(0.0, 0.03, (n, 2))
                        rec.emit(Plan(step=step + t, episode=ep, mode=Mode.EVAL, state=states[t],
                                      goal_states=gs, goal_rewards=np.full(n, goal_r),
                                      stop=PlanStop.STABILISED if n < MAX_GOALS else PlanStop.MAX_GOALS))
                    last = t == T - 1
                    rec.emit(EnvStep(step=step + t, episode=ep, t=t, state=states[t], action=actions[t],
                                     reward=float(rewards[t]), next_state=states[t + 1], terminated=False,
                                     truncated=last, actor=Actor.AGENT, goal_index=goals,
                                     goal_state=goal, goal_reward=goal_r))
                collected = float(rewards[w0:w1].sum())
                ret += collected
                per_dim = np.abs(states[w1] - goal) < THR
                reached = bool(per_dim.all() and collected >= goal_r)
                rec.emit(GoalOutcome(step=step + w1, episode=ep, goal_index=goals, level=1,
                                     proposer=Actor.AGENT, goal_state=goal, goal_reward=goal_r,
                                     reached=reached, reached_dims=per_dim,
                                     reward_met=collected >= goal_r, state_reached=states[w1],
                                     reward_collected=collected, steps_used=w1 - w0))
                goals += 1
                reached_n += reached
            rec.emit(EpisodeSummary(step=step + T, episode=ep, mode=Mode.EVAL, episode_return=ret,
                                    length=T, goals=goals, goals_reached=reached_n, agent_steps=T,
                                    teacher_steps=0, random_steps=0, terminated=False, truncated=True))
            step += T
            ep += 1
    tmp.replace(path)


def bare_decode(path: Path) -> int:
    """mcap's reader plus a protobuf parse of every message; returns the message count."""
    from mcap.reader import make_reader

    from hacaudit.recording.schema import EVENT_BY_MESSAGE_NAME, MESSAGE_CLASSES

    classes = {name: MESSAGE_CLASSES[cls] for name, cls in EVENT_BY_MESSAGE_NAME.items()}
    n = 0
    with open(path, "rb") as f:
        for schema, _channel, message in make_reader(f).iter_messages(log_time_order=False):
            msg = classes[schema.name]()
            msg.ParseFromString(message.data)
            n += 1
    return n


_RSS_SNIPPET = """
import resource, sys, time
from hacaudit.audit import audit_log
t0 = time.perf_counter()
r = audit_log(sys.argv[1])
dt = time.perf_counter() - t0
hwm = 0
try:
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            hwm = int(line.split()[1])
except OSError:
    pass
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, hwm, dt, r.meta.episodes)
"""


def peak_rss(path: Path) -> tuple[float, float, float]:
    """(ru_maxrss MB, VmHWM MB or 0, seconds) of ``audit_log`` in a fresh interpreter.

    Run while this process is still small: Linux carries a parent's peak RSS over
    fork + exec into the child's ``ru_maxrss``, so it is measured first.
    """
    res = subprocess.run([sys.executable, "-c", _RSS_SNIPPET, str(path)], capture_output=True,
                         text=True, check=True)
    rss_kb, hwm_kb, dt, _ = res.stdout.split()
    return int(rss_kb) / 1024, int(hwm_kb) / 1024, float(dt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--rewrite", action="store_true", help="write the log again even if cached")
    ap.add_argument("--repeats", type=int, default=3, help="alternated runs of each (medians)")
    args = ap.parse_args()

    path = cached_log(args.steps, args.rewrite)
    print(f"log: {path}: {args.steps:,} env steps, plans every {PLAN_EVERY} steps, "
          f"{path.stat().st_size / 1e6:.1f} MB")

    rss_mb, hwm_mb, dt_sub = peak_rss(path)

    from hacaudit.audit import audit_log

    path.read_bytes()  # warm the page cache
    wall: dict[str, list[float]] = {"bare": [], "report": []}
    cpu: dict[str, list[float]] = {"bare": [], "report": []}
    for _ in range(args.repeats):  # alternated, so a change of load hits both alike
        for name, fn in (("bare", bare_decode), ("report", audit_log)):
            w0, c0 = time.perf_counter(), time.process_time()
            out = fn(path)
            wall[name].append(time.perf_counter() - w0)
            cpu[name].append(time.process_time() - c0)
            if name == "bare":
                n = out
            else:
                report = out
    med = {k: {n_: statistics.median(v) for n_, v in d.items()} for k, d in (("wall", wall), ("cpu", cpu))}
    print(f"medians of {args.repeats} alternated runs; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    print(f"bare decode (mcap make_reader + ParseFromString): wall {med['wall']['bare']:6.2f} s, "
          f"CPU {med['cpu']['bare']:6.2f} s  ({n:,} messages)")
    print(f"report (hacaudit.audit.audit_log):                wall {med['wall']['report']:6.2f} s, "
          f"CPU {med['cpu']['report']:6.2f} s  "
          f"({report.meta.episodes:,} episodes, {report.reliability.plans:,} plans)")
    print(f"ratio report / bare decode: CPU {med['cpu']['report'] / med['cpu']['bare']:.2f}x, "
          f"wall {med['wall']['report'] / med['wall']['bare']:.2f}x (target <= 1.5x; CPU time is the "
          "figure to trust on a loaded machine: both are one thread)")
    hwm = f", VmHWM {hwm_mb:.0f} MB" if hwm_mb else ""
    print(f"peak RSS of report in a fresh process: ru_maxrss {rss_mb:.0f} MB{hwm} "
          f"(target < 300 MB; that run took {dt_sub:.2f} s)")


if __name__ == "__main__":
    main()
