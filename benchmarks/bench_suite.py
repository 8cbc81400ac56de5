"""How much the test suite gains from running its files in worker processes (pytest-xdist).

The same test files run in one process (``-n 0``) and in ``--workers`` processes
(``--dist loadfile``, as ``pyproject.toml`` sets it), alternately, ``--repeats`` times.
The machine's speed drifts on shared cores, so before each run a fixed piece of work (200
updates of a small learner, in a fresh process) is timed too, and each run's wall time
is also given per millisecond of that probe: the ratio of those is the gain with the
drift taken out. By default the files are five of the suite's heaviest.

    python benchmarks/bench_suite.py --repeats 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

HEAVY = ["tests/test_plan_terms.py", "tests/test_sac.py", "tests/test_audit_truth.py",
         "tests/test_sweep.py", "tests/test_hostile_logs.py"]

PROBE = """
import time, numpy as np, torch
import hacaudit
from hacaudit.agent.learner import Learner
from hacaudit.config import LearnerConfig
torch.set_num_threads(1); torch.manual_seed(0)
learner = Learner(2, 3, LearnerConfig(batch_size=64, policy_delay=1), np.random.default_rng(0))
data = np.random.default_rng(1)
for _ in range(512):
    learner.buffer.add(data.uniform(-1, 1, 2), data.uniform(-1, 1, 3), 0.0, data.uniform(-1, 1, 2), 0.0)
learner.train(20)
t0 = time.perf_counter(); learner.train(200); print((time.perf_counter() - t0) / 200 * 1000)
"""


def probe_ms() -> float:
    """Milliseconds per update of a small learner, one torch thread: the machine's speed now."""
    out = subprocess.run([sys.executable, "-c", PROBE], check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def run_suite(files: list[str], workers: int) -> float:
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", str(workers), *files]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"pytest -n {workers} failed:\n{done.stdout[-2000:]}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", default=HEAVY)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    if args.workers < 1:
        ap.error("--workers must be at least 1 (the one-process run is always made)")
    print(f"load average before: {os.getloadavg()[0]:.2f}; {os.cpu_count()} CPUs; files: {' '.join(args.files)}")
    rows: dict[int, list[tuple[float, float]]] = {0: [], args.workers: []}
    for i in range(args.repeats):
        for n in rows:
            ms = probe_ms()
            wall = run_suite(args.files, n)
            rows[n].append((wall, wall / ms))
            print(f"repeat {i}: -n {n}: {wall:6.1f} s (probe {ms:.2f} ms/update, {wall / ms:.1f} s per ms) "
                  f"load {os.getloadavg()[0]:.2f}")
    med = {n: (statistics.median(w for w, _ in r), statistics.median(x for _, x in r)) for n, r in rows.items()}
    for n, (wall, norm) in med.items():
        print(f"-n {n}: median {wall:.1f} s, {norm:.1f} s per ms of probe")
    (w0, n0), (w1, n1) = med[0], med[args.workers]
    print(f"gain with {args.workers} workers: {w0 / w1:.2f}x by wall time, {n0 / n1:.2f}x with the drift taken out")


if __name__ == "__main__":
    main()
