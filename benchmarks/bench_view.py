"""Time ``hacaudit view`` (a log -> a saved .rrd recording) against a bare decode of the log.

    python benchmarks/bench_view.py [--steps 1000000] [--rewrite] [--keep]

The log is the one ``benchmarks/bench_report.py`` writes and caches
(``runs/bench_report/eval_<steps>.mcap``: an env step every step, a goal every 20 steps,
a plan of 1 to 10 goals every 10 steps; env id ``Synthetic-v0``, so the recording has
the goal-dim time series, the plots and the events, and no 2D picture).

Timed, in this process, each once after a warm-up read of the file (page cache):

* bare decode: ``mcap.reader.make_reader(f).iter_messages(log_time_order=False)`` and
  ``ParseFromString`` of every message (``bench_report.bare_decode``);
* view: :func:`hacaudit.viz.convert_log` into a recording saved to an .rrd file, up to
  the file being complete (``flush`` and ``disconnect``), exactly as ``hacaudit view
  LOG --save OUT.rrd`` does it.

With ``--picture``, the log is drawn as if it were MountainCar's (its goal dims are
MountainCar's: position and velocity), so the hill and the phase plane (car, goals,
plans, trajectories, outcomes) are converted too; the benchmark log's states are a
random walk, not MountainCar physics, which costs the same.

Target: view <= 2x the bare decode.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
try:
    import hacaudit  # noqa: F401
except ImportError:  # run from a checkout that is not pip-installed
    sys.path.insert(0, str(HERE.parent))

from bench_report import CACHE, bare_decode, cached_log  # noqa: E402

import hacaudit.viz.convert as convert  # noqa: E402
from hacaudit.envs.mountain_car import SCENE as MOUNTAIN_CAR  # noqa: E402
from hacaudit.recording import LogReader  # noqa: E402
from hacaudit.viz import convert_log, new_recording  # noqa: E402


def view(log: Path, out: Path):
    """``hacaudit view LOG --save OUT``, without the command around it."""
    rec = new_recording(LogReader(log).metadata)
    rec.save(str(out))
    result = convert_log(log, rec)
    rec.flush()
    rec.disconnect()
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--rewrite", action="store_true", help="write the log again even if cached")
    ap.add_argument("--keep", type=Path, default=None, help="keep the recording at this path")
    ap.add_argument("--picture", action="store_true",
                    help="draw the log as MountainCar's (hill and phase plane) as well")
    args = ap.parse_args()
    if args.picture:
        convert.scene_for = lambda env_id, goal_dims: (MOUNTAIN_CAR, None)

    path = cached_log(args.steps, args.rewrite)
    print(f"log: {path}: {args.steps:,} env steps, {path.stat().st_size / 1e6:.1f} MB"
          + (" (drawn as MountainCar)" if args.picture else ""))

    path.read_bytes()  # warm the page cache
    t0 = time.perf_counter()
    n = bare_decode(path)
    t_bare = time.perf_counter() - t0

    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        out = args.keep or Path(tmp) / "view.rrd"
        t0 = time.perf_counter()
        result = view(path, out)
        t_view = time.perf_counter() - t0
        size = out.stat().st_size / 1e6
    rows = sum(result.rows.values())
    print(f"bare decode (mcap make_reader + ParseFromString): {t_bare:6.2f} s  ({n:,} messages)")
    print(f"view (convert_log, saved .rrd):                   {t_view:6.2f} s  "
          f"({result.env_steps:,} steps, {result.plans:,} plans, {rows:,} rows in "
          f"{len(result.rows)} entities, {size:.0f} MB)")
    print(f"ratio view / bare decode: {t_view / t_bare:.2f}x (target <= 2x)")
    for w in result.warnings:
        print(f"(warning from the conversion: {w})")


if __name__ == "__main__":
    main()
