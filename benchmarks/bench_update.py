"""What ``Critic.judge`` saves: one learner update with the actor's loss reading the critic
through ``judge`` (weights held fixed) against reading it through ``forward`` (weight
gradients computed and thrown away).

Two learners with the same seed and the same buffer take their updates in alternated
blocks, so the machine's load hits both alike; their weights must end equal (the change
keeps every bit). Prints the median time per update of each and the ratio.

    python benchmarks/bench_update.py --algo sac --hidden 256 256
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch

from hacaudit.agent.learner import Learner
from hacaudit.config import LearnerConfig


def learner(cfg: LearnerConfig, through_forward: bool) -> Learner:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    lrn = Learner(17, 9, cfg, rng)
    n = 5000
    lrn.buffer.add_batch(rng.normal(size=(n, 17)).astype(np.float32), rng.uniform(-1, 1, (n, 9)).astype(np.float32),
                         rng.normal(size=n).astype(np.float32), rng.normal(size=(n, 17)).astype(np.float32),
                         np.full(n, 0.98, np.float32))
    if through_forward:
        lrn.critic.judge = lrn.critic.forward
    lrn.train(10)
    return lrn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", default="sac", choices=("sac", "td3", "ddpg"))
    ap.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    ap.add_argument("--blocks", type=int, default=15)
    ap.add_argument("--updates", type=int, default=20, help="updates per block")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = LearnerConfig(algo=args.algo, hidden=tuple(args.hidden), lr_actor=3e-4, lr_critic=3e-4, tau=0.005,
                        batch_size=128)
    print(f"{args.algo}, hidden {args.hidden}, batch 128; load {os.getloadavg()[0]:.2f}")
    old, new = learner(cfg, True), learner(cfg, False)
    t_old, t_new = [], []
    for _ in range(args.blocks):
        for lrn, times in ((old, t_old), (new, t_new)):
            t0 = time.perf_counter()
            lrn.train(args.updates)
            times.append((time.perf_counter() - t0) / args.updates * 1e3)
    same = all(torch.equal(a, b) for a, b in zip(old.actor.parameters(), new.actor.parameters()))
    a, b = statistics.median(t_old), statistics.median(t_new)
    print(f"forward {a:.2f} ms/update, judge {b:.2f} ms/update: {a / b:.3f}x; equal weights: {same}; "
          f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
