"""The evaluations a run made while it trained, one line each, read from its train.mcap.

Each ``EvalResult`` of the training log is a five-episode screen or, where a screen
passed, a full evaluation (or, where that one cleared the bars and the run asked for it,
a confirmation of the same weights on other episodes, marked "confirm"): this prints
its training step, its episodes, its mean return, its goal reach, the reach of its goals
not satisfied at proposal, their share of its goals and, where it made plans, how often goals 2 and 3 of them
came true; then the range of each over the lines shown. ``hacaudit curves`` draws the returns; this says why a run did not stop. Exit code
2, with one line on stderr, for a missing or unreadable log.

    python benchmarks/eval_history.py runs/mc/mountaincarcontinuous-hac-general-s0 --from 85000
    python benchmarks/eval_history.py runs/ablation-ll-lead/lead1-s0 --from 60000 --full
    python benchmarks/eval_history.py runs/ll-papercode/lunarlander-hac-general-teacher-s0 --blocks 100000

With ``--blocks N``, one line per block of N training steps instead: how many evaluations
it holds and their mean return and mean goal reach. Both forms end with how many
evaluations ran how many episodes (a screen that ran two got past its first).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from pathlib import Path

from hacaudit.errors import HacauditError
from hacaudit.events import EvalResult
from hacaudit.recording import LogReader
from hacaudit.run_files import TRAIN_LOG


def pct(v: float) -> str:
    return "—" if math.isnan(v) else f"{v:.1%}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a run folder (or its train.mcap)")
    ap.add_argument("--from", dest="start", type=int, default=0, help="first training step shown")
    ap.add_argument("--blocks", type=int, default=0, help="one line per block of this many training steps")
    ap.add_argument("--full", action="store_true", help="only the full evaluations (more than 5 episodes) and their confirmations")
    args = ap.parse_args()
    log = args.run / TRAIN_LOG if args.run.is_dir() else args.run
    try:
        shown = [e for e in LogReader(log).events(EvalResult) if isinstance(e, EvalResult)
                 and e.train_steps >= args.start and (not args.full or e.episodes > 5 or e.confirmation)]
    except HacauditError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{log}: {len(shown)} evaluations from step {args.start:,}" + (" (full ones only)" if args.full else ""))
    if args.blocks > 0:
        print_blocks(shown, args.blocks)
    else:
        print_lines(shown)
    if shown:
        rets, reach = [e.mean_return for e in shown], [e.mean_reach_rate for e in shown]
        print(f"range: return {min(rets):.1f} to {max(rets):.1f}, reach {min(reach):.1%} to {max(reach):.1%}")
        ran = Counter(int(e.episodes) for e in shown)
        print("episodes run: " + ", ".join(f"{n}: {ran[n]:,}" for n in sorted(ran)))
    return 0


def print_blocks(shown: list[EvalResult], size: int) -> None:
    blocks: dict[int, list[EvalResult]] = {}
    for e in shown:
        blocks.setdefault(e.train_steps // size, []).append(e)
    print(" block (train steps)   evaluations   mean return   mean reach")
    for b, es in sorted(blocks.items()):
        ret = sum(e.mean_return for e in es) / len(es)
        reach = sum(e.mean_reach_rate for e in es) / len(es)
        print(f"{b * size:>9,} - {(b + 1) * size:<9,} {len(es):11d} {ret:13.1f} {reach:12.1%}")


def print_lines(shown: list[EvalResult]) -> None:
    print(" train step  episodes   return   reach  non-trivial reach  not trivial  goal 2  goal 3")
    for e in shown:
        print(f"{e.train_steps:11,} {e.episodes:9d} {e.mean_return:8.1f} {e.mean_reach_rate:7.1%} "
              f"{pct(e.nontrivial_reach_rate):>18} {pct(e.nontrivial_share):>12} {pct(e.reliability(2)):>7} "
              f"{pct(e.reliability(3)):>7}"
              + ("  confirm" if e.confirmation else ""))


if __name__ == "__main__":
    sys.exit(main())
