"""Train MountainCar over several seeds with ``hacaudit train`` and print what the logs say.

Each seed is a separate ``hacaudit train`` process with one torch thread. The
figures come from the logs it writes: steps and time to solve from train.mcap,
and the final 100-episode evaluation (return and goal reach) from eval.mcap.

    python benchmarks/bench_train.py                       # teacher, seeds 0-4
    python benchmarks/bench_train.py --teacher none --steps 150000 --jobs 2

Targets (issue 2): with the teacher, 5 of 5 seeds reach a mean return >= 90
and a mean goal reach >= 95%, each within 60 s wall and 30,000 env steps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from hacaudit.events import EpisodeSummary, EvalResult
from hacaudit.recording import LogReader


def train_one(seed: int, args, root: Path) -> dict:
    out = root / f"seed{seed}"
    cmd = [
        sys.executable, "-m", "hacaudit_cli.main", "train", "--env", args.env, "--teacher", args.teacher,
        "--seed", str(seed), "--steps", str(args.steps), "--out", str(out), "--quiet", "--overwrite",
    ]
    for item in args.set:
        cmd += ["--set", item]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"seed": seed, "error": proc.stderr.strip().splitlines()[-1:] or ["?"]}
    steps = 0
    solved_at = None
    for e in LogReader(out / "train.mcap").events((EpisodeSummary, EvalResult)):
        if isinstance(e, EpisodeSummary):
            steps = max(steps, e.step)
        elif e.episodes >= 100 and e.solved and e.mean_reach_rate >= 0.95 and solved_at is None:
            solved_at = e.step
    final = next(LogReader(out / "eval.mcap").events(EvalResult))
    return {
        "seed": seed, "wall": wall, "steps": steps, "solved_at": solved_at,
        "ret": final.mean_return, "reach": final.mean_reach_rate,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="MountainCarContinuous-v0")
    ap.add_argument("--teacher", default="heuristic")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--steps", type=int, default=30_000, help="env-step budget per run")
    ap.add_argument("--max-wall", type=float, default=60.0, help="wall-time target per run (s)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (at most one per core)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_train"))
    ap.add_argument("--set", action="append", default=[], help="config setting passed to hacaudit train")
    args = ap.parse_args()

    sets = "".join(f" --set {x}" for x in args.set)
    print(f"hacaudit train --env {args.env} --teacher {args.teacher} --steps {args.steps}{sets}; "
          f"seeds {args.seeds}, {args.jobs} at a time on {os.cpu_count()} cores; "
          f"load before {os.getloadavg()[0]:.2f}")
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(lambda s: train_one(s, args, args.out), args.seeds))
    print(f"{'seed':>4} {'wall s':>7} {'env steps':>9} {'solved at':>9} {'eval return':>11} {'goal reach':>10}  ok")
    ok = 0
    for r in rows:
        if "error" in r:
            print(f"{r['seed']:>4} failed: {r['error'][0]}")
            continue
        good = (r["solved_at"] is not None and r["wall"] <= args.max_wall and r["ret"] >= 90
                and r["reach"] >= 0.95)
        ok += good
        solved = f"{r['solved_at']:,}" if r["solved_at"] is not None else "-"
        print(f"{r['seed']:>4} {r['wall']:7.1f} {r['steps']:9,} {solved:>9} {r['ret']:11.2f} "
              f"{r['reach']:10.1%}  {'yes' if good else 'no'}")
    done = [r for r in rows if "error" not in r]
    if done:
        print(f"median wall {statistics.median(r['wall'] for r in done):.1f} s, "
              f"median env steps {statistics.median(r['steps'] for r in done):,.0f}, "
              f"mean eval return {statistics.mean(r['ret'] for r in done):.2f}, "
              f"mean goal reach {statistics.mean(r['reach'] for r in done):.1%}")
    print(f"solved (return >= 90, reach >= 95%, within {args.steps:,} steps and {args.max_wall:g} s): "
          f"{ok} of {len(rows)}; load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
