"""Each shipped sample checkpoint on held-out seeds: does it keep its figures?

The logged evaluations (sample_logs/*/eval.mcap) use env seeds 1,000,000 + i. Here
each checkpoint is evaluated again, on ``--episodes`` episodes with seeds 2**31 + i,
which training can never have drawn (its reset seeds lie below 2**31), and the figures
are printed beside the logged ones: return and goal reach, and the explanation figures
of ``hacaudit report`` (non-trivial reach, goals not trivial, plan reliability at goals 2
and 3, plan horizon). The held-out evaluation is recorded, with its plans, into a
temporary folder that is deleted at the end.

    python benchmarks/held_out_eval.py --episodes 200
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import torch

from hacaudit import runs
from hacaudit.audit.results.runs import explanation_of
from hacaudit.events import EvalResult
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.recording import LogReader

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def describe(ex) -> str:
    def pct(v):
        return "—" if v is None else f"{v:.1%}"
    horizon = "—" if ex.horizon_median is None else f"{ex.horizon_median:.0f}"
    if ex.horizon_to_goal_median is not None:
        horizon += f" (to the last goal {ex.horizon_to_goal_median:.0f})"
    return (f"non-trivial reach {pct(ex.nontrivial_reach)}, not trivial {pct(ex.not_trivial)}, "
            f"reliability k=2 {pct(ex.reliability_k2)}, k=3 {pct(ex.reliability_k3)}, horizon {horizon} steps")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"held-out seeds {runs.HELD_OUT_SEEDS:,} + i, {args.episodes} episodes; load {os.getloadavg()[0]:.2f}")
    for folder in sorted(p for p in SAMPLES.iterdir() if (p / "checkpoint.pt").is_file()):
        cfg, _ = load_checkpoint(folder / "checkpoint.pt")
        logged = [e for e in LogReader(folder / "eval.mcap").events(EvalResult)][-1]
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "held_out.mcap"
            held = runs.evaluate_checkpoint(folder / "checkpoint.pt", log, episodes=args.episodes,
                                           seed_offset=runs.HELD_OUT_SEEDS)
            held_ex = explanation_of(log)
        logged_ex = explanation_of(folder / "eval.mcap")
        print(f"{folder.name:<12} logged ({logged.episodes} ep., seeds {cfg.eval.seed_offset:,} + i): return "
              f"{logged.mean_return:8.2f} ± {logged.std_return:6.2f}, goal reach {logged.mean_reach_rate:6.1%}")
        print(f"{'':<12} held out ({held.episodes} ep.):                  return "
              f"{held.mean_return:8.2f} ± {held.std_return:6.2f}, goal reach {held.mean_reach_rate:6.1%}, "
              f"solved {held.solved}")
        for name, ex in (("logged", logged_ex), ("held out", held_ex)):
            print(f"{'':<12} {name:<9} explanations: {describe(ex)}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
