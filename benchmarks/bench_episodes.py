"""Time ``view --episodes 0-4`` and ``report --episodes 0-4`` on a long log against a short one.

    python benchmarks/bench_episodes.py [--long 1000000] [--short 10000] [--episodes 0-4]

Both logs are the synthetic ones ``benchmarks/bench_report.py`` writes and caches
(``runs/bench_report/eval_<steps>.mcap``: an env step every step, a goal every 20 steps,
a plan every 10 steps, an episode every 200 steps), written by today's recorder, so they
carry the episode index. Timed in this process, the median of 5 calls, after a warm-up read of the
file (page cache), for each log:

* view: ``convert_log(LOG, rec, episodes=...)`` into a saved .rrd, as ``hacaudit view LOG
  --episodes 0-4 --save OUT.rrd`` does it;
* report: ``audit_log(LOG, episodes=...)``, as ``hacaudit report LOG --episodes 0-4``.

As a baseline in the same run, the same selection on the long log read linearly (as a
log without an index is read). Target: long / short <= 2x for both.
"""

from __future__ import annotations

import argparse
import os
import statistics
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

import torch  # noqa: E402
from bench_report import CACHE, cached_log  # noqa: E402

from hacaudit.audit import audit_log  # noqa: E402
from hacaudit.recording import LogReader  # noqa: E402
from hacaudit.viz import convert_log, new_recording, parse_episodes  # noqa: E402


def view(log: Path, out: Path, episodes: frozenset[int]) -> int:
    rec = new_recording(LogReader(log).metadata, extra="bench")
    rec.save(str(out))
    result = convert_log(log, rec, episodes=episodes)
    rec.flush()
    rec.disconnect()
    return result.env_steps


REPEAT = 5


def timed(fn, *args, **kwargs) -> tuple[float, object]:
    """The median of REPEAT timed calls (each is tens of milliseconds: one is noise)."""
    times = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--long", type=int, default=1_000_000)
    ap.add_argument("--short", type=int, default=10_000)
    ap.add_argument("--episodes", default="0-4")
    args = ap.parse_args()
    sel = parse_episodes(args.episodes)
    logs = {n: cached_log(n) for n in (args.short, args.long)}
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    res: dict[tuple[str, int], float] = {}
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        view(logs[args.short], Path(tmp) / "warm.rrd", sel)  # rerun-sdk's first-use costs
        audit_log(logs[args.short], episodes=sel)
        for n, path in logs.items():
            path.read_bytes()  # warm the page cache
            assert LogReader(path).episode_index() is not None, f"{path} has no episode index"
            t, steps = timed(view, path, Path(tmp) / f"v{n}.rrd", sel)
            res["view", n] = t
            t, report = timed(audit_log, path, episodes=sel)
            res["report", n] = t
            print(f"{n:>9,}-step log ({path.stat().st_size / 1e6:6.1f} MB): view --episodes "
                  f"{args.episodes} {res['view', n]:6.3f} s ({steps:,} steps), report "
                  f"{res['report', n]:6.3f} s ({report.meta.episodes} episodes)")
        # the baseline: the long log read linearly (no index)
        LogReader.episode_index = lambda self: None  # as an old log is read
        t_lin_view, _ = timed(view, logs[args.long], Path(tmp) / "lin.rrd", sel)
        t_lin_report, _ = timed(audit_log, logs[args.long], episodes=sel)
    print(f"baseline, {args.long:,}-step log read linearly: view {t_lin_view:6.2f} s, "
          f"report {t_lin_report:6.2f} s")
    for what in ("view", "report"):
        ratio = res[what, args.long] / res[what, args.short]
        print(f"ratio {what} --episodes {args.episodes}, long / short: {ratio:.2f}x (target <= 2x); "
              f"index / linear on the long log: {res[what, args.long] / (t_lin_view if what == 'view' else t_lin_report):.3f}")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
