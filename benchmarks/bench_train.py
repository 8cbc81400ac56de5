"""Train an env over several seeds with ``hacaudit train`` and print what the logs say.

Each seed is a separate ``hacaudit train`` process with one torch thread, on the
env's built-in config (its per-env defaults included). The figures come from the
logs it writes: steps and time to solve from train.mcap, and the final 100-episode
evaluation (return and goal reach) from eval.mcap. A run counts as solved when
that evaluation reaches the env's solved return and the run's ``eval.min_reach_rate``
(both read from the log's config), within the wall-time target.

    python benchmarks/bench_train.py                       # MountainCar, teacher, seeds 0-4
    python benchmarks/bench_train.py --teacher none --steps 150000 --jobs 2
    python benchmarks/bench_train.py --env LunarLander-v3 --max-wall 2700 --budget-wall 2700
    python benchmarks/bench_train.py --env LunarLander-v3 --max-wall 2700 --numerics fast portable

Targets (issue 2): MountainCar with the teacher, 5 of 5 seeds reach a mean return
>= 90 and a mean goal reach >= 95%, each within 60 s wall and 30,000 env steps.
Issue 5: LunarLander with the teacher, 5 of 5 seeds reach a mean return >= 200 and a
mean goal reach >= 85%, each within 45 minutes wall.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from hacaudit import numerics
from hacaudit.events import EpisodeSummary, EvalResult, RunEnded, RunStarted
from hacaudit.recording import LogReader


def train_one(seed: int, args, root: Path, mode: str | None = None) -> dict:
    out = root / (f"seed{seed}" if mode is None else f"{mode}/seed{seed}")
    cmd = [
        sys.executable, "-m", "hacaudit_cli.main", "train", "--env", args.env, "--teacher", args.teacher,
        "--seed", str(seed), "--out", str(out), "--quiet", "--overwrite",
    ]
    if args.steps is not None:
        cmd += ["--steps", str(args.steps)]
    if args.budget_wall is not None:
        cmd += ["--max-wall", str(args.budget_wall)]
    for item in args.set:
        cmd += ["--set", item]
    env = None if mode is None else numerics.env_for(mode)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"seed": seed, "error": proc.stderr.strip().splitlines()[-1:] or ["?"]}
    steps = 0
    solved_at = None
    train_s = None
    cfg = None
    for e in LogReader(out / "train.mcap").events((RunStarted, EpisodeSummary, RunEnded)):
        if isinstance(e, RunStarted):
            cfg = json.loads(e.config_json)
            ran = numerics.mode_of(e.versions.get("numerics", ""))
            if mode is not None and ran != mode:
                return {"seed": seed, "mode": mode, "error": [f"asked for the {mode} mode, the log says {ran}"]}
        elif isinstance(e, EpisodeSummary):
            steps = max(steps, e.step)
        elif e.reason == "solved":
            # the trainer's own stop: an evaluation that cleared every bar (return, reach, the
            # plan bars) and was confirmed on other episodes; an earlier evaluation may have
            # cleared the return and the reach only
            solved_at = e.solved_at_step
        if isinstance(e, RunEnded):
            train_s = e.wall_s
    final = next(LogReader(out / "eval.mcap").events(EvalResult))
    return {
        "seed": seed, "mode": mode, "wall": wall, "train_s": train_s, "steps": steps, "solved_at": solved_at,
        "ret": final.mean_return, "reach": final.mean_reach_rate,
        "solved_return": float(cfg["env"]["solved_return"]), "min_reach": cfg["eval"]["min_reach_rate"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="MountainCarContinuous-v0")
    ap.add_argument("--teacher", default="heuristic")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--steps", type=int, default=None,
                    help="env-step budget per run (default: the env's built-in one; MountainCar 30,000)")
    ap.add_argument("--max-wall", type=float, default=60.0, help="wall-time target per run (s)")
    ap.add_argument("--budget-wall", type=float, default=None,
                    help="also stop each run's training after this many seconds (default: no limit)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (at most one per core)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_train"))
    ap.add_argument("--set", action="append", default=[], help="config setting passed to hacaudit train")
    ap.add_argument("--numerics", nargs="+", choices=["fast", "portable"], default=None,
                    help="run every seed in each of these numerics modes, alternated, and print the ratio "
                         "of their median wall times (default: the mode $HACAUDIT_NUMERICS names, else fast)")
    args = ap.parse_args()

    sets = "".join(f" --set {x}" for x in args.set)
    steps = f" --steps {args.steps}" if args.steps is not None else ""
    budget = f" --max-wall {args.budget_wall:g}" if args.budget_wall is not None else ""
    print(f"hacaudit train --env {args.env} --teacher {args.teacher}{steps}{budget}{sets}; "
          f"seeds {args.seeds}, {args.jobs} at a time on {os.cpu_count()} cores; "
          f"load before {os.getloadavg()[0]:.2f}")
    modes = args.numerics or [None]
    jobs = [(seed, mode) for seed in args.seeds for mode in modes]  # alternated, so load hits each mode alike
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(lambda j: train_one(j[0], args, args.out, j[1]), jobs))
    medians = {}
    for mode in modes:
        if mode is not None:
            print(f"\nnumerics: {mode}")
        medians[mode] = table([r for r in rows if r.get("mode", mode) == mode], args)
    if len(modes) == 2 and all(medians.values()):
        (a, wa), (b, wb) = medians.items()
        print(f"\nmedian wall, {a} / {b}: {wa / wb:.2f}x ({wa:.1f} s / {wb:.1f} s)")
    print(f"load after {os.getloadavg()[0]:.2f}")


def table(rows: list[dict], args) -> float | None:
    """Print one mode's rows; return its median wall time (None when no run finished)."""
    print(f"{'seed':>4} {'wall s':>7} {'train s':>7} {'env steps':>9} {'solved at':>9} {'eval return':>11} "
          f"{'goal reach':>10}  ok")
    ok = 0
    for r in rows:
        if "error" in r:
            print(f"{r['seed']:>4} failed: {r['error'][0]}")
            continue
        good = (r["solved_at"] is not None and r["wall"] <= args.max_wall and r["ret"] >= r["solved_return"]
                and r["reach"] >= r["min_reach"])
        ok += good
        solved = f"{r['solved_at']:,}" if r["solved_at"] is not None else "-"
        train_s = f"{r['train_s']:7.1f}" if r["train_s"] is not None else f"{'-':>7}"
        print(f"{r['seed']:>4} {r['wall']:7.1f} {train_s} {r['steps']:9,} {solved:>9} {r['ret']:11.2f} "
              f"{r['reach']:10.1%}  {'yes' if good else 'no'}")
    done = [r for r in rows if "error" not in r]
    if done:
        print(f"median wall {statistics.median(r['wall'] for r in done):.1f} s, "
              f"median env steps {statistics.median(r['steps'] for r in done):,.0f}, "
              f"mean eval return {statistics.mean(r['ret'] for r in done):.2f}, "
              f"mean goal reach {statistics.mean(r['reach'] for r in done):.1%}")
    bar = next((r for r in rows if "error" not in r), None)
    what = (f"return >= {bar['solved_return']:g}, reach >= {bar['min_reach']:.0%}, " if bar else "")
    print(f"solved ({what}within the step budget and {args.max_wall:g} s): {ok} of {len(rows)}")
    return statistics.median(r["wall"] for r in done) if done else None

if __name__ == "__main__":
    main()
