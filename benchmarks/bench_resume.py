"""Time what ``hacaudit train --resume`` does before training goes on: keeping the log's events.

    python benchmarks/bench_resume.py [--steps 1000000]

The log is the synthetic one ``benchmarks/bench_report.py`` writes and caches
(``runs/bench_report/eval_<steps>.mcap``, about as many messages per step as a training
log). As the resume does it, a recorder (``open_recorder``: the writer in a child
process) is opened on a new file with ``keep_from=(LOG, n)`` for all ``n`` events of
the log, and timed up to ``sync()`` returning, the point where training resumes.
Baseline in the same run: the way resume kept events before, reading every event
(``LogReader.events()``) and emitting it into the recorder again. Both copies are
checked to hold the same messages as the log. Also timed: resume's scan of the log for
its ``RunEnded`` (to know whether the run had ended), and the keep of a resume that raises
the run's budget (``keep_from`` with ``new_start``: every event decoded and written again,
the RunStarted with the new budget in its place). Target: scan and copy of a
1,000,000-step log under 5 s. Not timed: loading resume.pt and rebuilding the agent,
whose cost does not grow with the log.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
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

from hacaudit.recording import LogReader, open_recorder  # noqa: E402


def same_messages(a: Path, b: Path, skip_first: bool = False) -> bool:
    ra, rb = LogReader(a).messages(), LogReader(b).messages()
    if skip_first:  # the RunStarted
        next(ra), next(rb)
    return all(x[1].SerializeToString() == y[1].SerializeToString() for x, y in zip(ra, rb, strict=True))


def main() -> None:
    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    args = ap.parse_args()
    log = cached_log(args.steps)
    log.read_bytes()  # warm the page cache
    with open(log, "rb") as f:
        from mcap.reader import make_reader

        n = make_reader(f).get_summary().statistics.message_count
    print(f"log: {log}: {args.steps:,} env steps, {n:,} events, {log.stat().st_size / 1e6:.1f} MB")
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    from hacaudit.events import RunEnded, RunStarted

    t0 = time.perf_counter()  # resume first looks for the run's end (a scan of the log)
    next(iter(LogReader(log).events(RunEnded)), None)
    t_scan = time.perf_counter() - t0
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        out = Path(tmp) / "copied.mcap"
        t0 = time.perf_counter()
        rec = open_recorder(out, keep_from=(log, n))
        assert rec.sync() == n
        t_copy = time.perf_counter() - t0
        rec.close()
        base = Path(tmp) / "reencoded.mcap"
        t0 = time.perf_counter()
        rec = open_recorder(base)
        for event in LogReader(log).events():
            rec.emit(event)
        assert rec.sync() == n
        t_base = time.perf_counter() - t0
        rec.close()
        raised = Path(tmp) / "raised.mcap"
        first = next(iter(LogReader(log).events(RunStarted)))
        bigger = json.dumps({**json.loads(first.config_json), "max_env_steps": 2 * args.steps})
        t0 = time.perf_counter()
        rec = open_recorder(raised, keep_from=(log, n), new_start=dataclasses.replace(first, config_json=bigger))
        assert rec.sync() == n
        t_raise = time.perf_counter() - t0
        rec.close()
        ok = same_messages(out, log) and same_messages(base, log)
        ok_raised = (same_messages(raised, log, skip_first=True)
                     and next(iter(LogReader(raised).events(RunStarted))).config_json == bigger)
    print(f"resume's scan for RunEnded (whole log):      {t_scan:6.2f} s")
    print(f"resume's copy (chunk by chunk, keep_from):   {t_copy:6.2f} s")
    print(f"scan + copy, the log's part before training goes on: {t_scan + t_copy:6.2f} s (target < 5 s)")
    print(f"baseline (decode and re-encode every event): {t_base:6.2f} s")
    print(f"ratio copy / baseline: {t_copy / t_base:.3f}; both copies equal the log: {ok}")
    print(f"a raised budget's keep (decoded, RunStarted replaced): {t_raise:6.2f} s "
          f"(ratio to baseline {t_raise / t_base:.2f}); the rest equals the log: {ok_raised}")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
