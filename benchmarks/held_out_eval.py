"""Each shipped sample checkpoint on held-out seeds: does it keep its figures?

The logged evaluations (sample_logs/*/eval.mcap) use env seeds 1,000,000 + i. Here
each checkpoint is evaluated again, on ``--episodes`` episodes with seeds 2**31 + i,
which training can never have drawn (its reset seeds lie below 2**31), and the figures
are printed beside the logged ones. No plans are recorded (they do not change the
episodes), and nothing is written.

    python benchmarks/held_out_eval.py --episodes 200
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import torch

from hacaudit import runs
from hacaudit.events import EvalResult
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.recording import LogReader

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"held-out seeds {runs.HELD_OUT_SEEDS:,} + i, {args.episodes} episodes; load {os.getloadavg()[0]:.2f}")
    for folder in sorted(p for p in SAMPLES.iterdir() if (p / "checkpoint.pt").is_file()):
        cfg, _ = load_checkpoint(folder / "checkpoint.pt")
        logged = [e for e in LogReader(folder / "eval.mcap").events(EvalResult)][-1]
        held = runs.evaluate_checkpoint(folder / "checkpoint.pt", None, episodes=args.episodes, record=False,
                                       plans=False, seed_offset=runs.HELD_OUT_SEEDS)
        print(f"{folder.name:<12} logged ({logged.episodes} ep., seeds {cfg.eval.seed_offset:,} + i): return "
              f"{logged.mean_return:8.2f} ± {logged.std_return:6.2f}, goal reach {logged.mean_reach_rate:6.1%}")
        print(f"{'':<12} held out ({held.episodes} ep.):                  return "
              f"{held.mean_return:8.2f} ± {held.std_return:6.2f}, goal reach {held.mean_reach_rate:6.1%}, "
              f"solved {held.solved}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
