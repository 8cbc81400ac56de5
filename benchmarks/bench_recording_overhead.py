"""What recording costs: the same seed trained with the MCAP log and with ``--no-log``.

Training is deterministic, so both runs take the same steps and do the same
updates; the difference in wall time is the cost of the recorder (train.mcap and
eval.mcap with a plan at every evaluation step). Runs alternate, to spread
the machine's noise evenly, and the medians are compared.

    python benchmarks/bench_recording_overhead.py --repeats 3

Target (issue 2): at most 3% more wall time with recording on.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def timed_train(seed: int, steps: int, out: Path, log: bool) -> float:
    cmd = [
        sys.executable, "-m", "hacaudit_cli.main", "train", "--seed", str(seed), "--steps", str(steps),
        "--out", str(out), "--quiet", "--overwrite",
    ]
    if not log:
        cmd.append("--no-log")
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("runs/bench_overhead"))
    args = ap.parse_args()
    print(f"seed {args.seed}, up to {args.steps:,} env steps, {args.repeats} pairs; "
          f"load before {os.getloadavg()[0]:.2f}")
    with_log, without = [], []
    for i in range(args.repeats):
        with_log.append(timed_train(args.seed, args.steps, args.out / "log", True))
        without.append(timed_train(args.seed, args.steps, args.out / "nolog", False))
        print(f"pair {i}: recorded {with_log[-1]:.2f} s, --no-log {without[-1]:.2f} s")
    a, b = statistics.median(with_log), statistics.median(without)
    size = sum(p.stat().st_size for p in (args.out / "log").glob("*.mcap"))
    print(f"median recorded {a:.2f} s, median --no-log {b:.2f} s, ratio {a / b:.3f} "
          f"({(a / b - 1) * 100:+.1f}%); logs {size / 1e6:.1f} MB; load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
