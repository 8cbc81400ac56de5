"""What a change to the learner's update saves, one update at a time, the change keeping
every bit. ``--compare judge`` (the default): the actor's loss reading the critic through
``Critic.judge`` (weights held fixed) against reading it through ``forward`` (weight
gradients computed and thrown away). ``--compare adam``: the optimisers' steps through
:class:`hacaudit.agent.optim.Adam` against ``torch.optim.Adam(fused=True)``.

Two learners with the same seed and the same buffer take their updates in alternated
blocks, so the machine's load hits both alike; their weights must end equal (the change
keeps every bit). Prints the median time per update of each and the ratio. Times are the
process's CPU time (one torch thread): on a shared core the time the process waits for it
is left out, what the other processes do to its caches is not.

Then the floor of an update on this core: the matrix products' floating-point operations
of one update (counted by torch's ``FlopCounterMode``) at the rate the core reaches on the
update's largest product shape (timed here, in the same run), against the update's
measured time. With ``--run-updates N`` it also prints that floor for a training of N
updates (``--preset paper-code`` on LunarLander: 40 per level after each episode).

    python benchmarks/bench_update.py --algo sac --hidden 256 256
    python benchmarks/bench_update.py --compare adam --algo td3 --hidden 64 64 --batch 256
    python benchmarks/bench_update.py --algo sac --hidden 256 256 --run-updates 507200
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from hacaudit.agent.learner import Learner
from hacaudit.config import LearnerConfig


class TorchAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` as the learner calls an optimiser."""

    def __init__(self, params, lr: float):
        super().__init__(params, lr=lr, fused=True)

    def zero_grad(self) -> None:
        super().zero_grad(set_to_none=True)

    def tensors(self) -> list[torch.Tensor]:
        return [v for state in self.state.values() for v in state.values()]


def learner(cfg: LearnerConfig, compare: str, baseline: bool) -> Learner:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    lrn = Learner(17, 9, cfg, rng)
    n = 5000
    lrn.buffer.add_batch(rng.normal(size=(n, 17)).astype(np.float32), rng.uniform(-1, 1, (n, 9)).astype(np.float32),
                         rng.normal(size=n).astype(np.float32), rng.normal(size=(n, 17)).astype(np.float32),
                         np.full(n, 0.98, np.float32))
    if baseline and compare == "judge":
        lrn.critic.judge = lrn.critic.forward
    if baseline and compare == "adam":
        lrn.actor_opt = TorchAdam(lrn.actor.parameters(), lr=cfg.lr_actor)
        lrn.critic_opt = TorchAdam(lrn.critic.parameters(), lr=cfg.lr_critic)
    lrn.train(10)
    return lrn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--compare", default="judge", choices=("judge", "adam"))
    ap.add_argument("--algo", default="sac", choices=("sac", "td3", "ddpg"))
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    ap.add_argument("--blocks", type=int, default=15)
    ap.add_argument("--updates", type=int, default=20, help="updates per block")
    ap.add_argument("--run-updates", type=int, default=None,
                    help="also print the floor of a training of this many updates (minutes)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = LearnerConfig(algo=args.algo, hidden=tuple(args.hidden), lr_actor=3e-4, lr_critic=3e-4, tau=0.005,
                        batch_size=args.batch)
    print(f"{args.algo}, hidden {args.hidden}, batch {args.batch}; load {os.getloadavg()[0]:.2f}")
    old, new = learner(cfg, args.compare, True), learner(cfg, args.compare, False)
    t_old, t_new = [], []
    for _ in range(args.blocks):
        for lrn, times in ((old, t_old), (new, t_new)):
            t0 = time.process_time()
            lrn.train(args.updates)
            times.append((time.process_time() - t0) / args.updates * 1e3)
    same = all(torch.equal(a, b) for a, b in zip(old._all_tensors(), new._all_tensors()))
    a, b = statistics.median(t_old), statistics.median(t_new)
    names = {"judge": ("forward", "judge"), "adam": ("torch.optim.Adam", "hacaudit's Adam")}[args.compare]
    print(f"{names[0]} {a:.2f} ms/update, {names[1]} {b:.2f} ms/update: {a / b:.3f}x; "
          f"equal weights and optimiser state: {same}; "
          f"load {os.getloadavg()[0]:.2f}")
    floor(new, args, b)


def floor(lrn: Learner, args, measured_ms: float) -> None:
    """Print the update's matrix-product FLOPs, the core's rate on its largest product, and
    the time those products would take at that rate against ``measured_ms``."""
    counter = FlopCounterMode(display=False)
    with counter:
        lrn.train(args.updates)
    flops = counter.get_total_flops() / args.updates
    width, batch = max(args.hidden), lrn.cfg.batch_size
    heads = len(lrn.critic.weights[0])
    h, w, b = torch.randn(heads, batch, width), torch.randn(heads, width, width), torch.randn(heads, 1, width)
    times = []
    for _ in range(7):
        t0 = time.process_time()
        for _ in range(50):
            torch.baddbmm(b, h, w)
        times.append((time.process_time() - t0) / 50)
    rate = 2 * heads * batch * width * width / statistics.median(times)
    floor_ms = flops / rate * 1e3
    print(f"floor: {flops / 1e6:.1f} MFLOP of matrix products per update; the core's rate on "
          f"[{heads},{batch},{width}] x [{heads},{width},{width}]: {rate / 1e9:.1f} GFLOP/s; so at least "
          f"{floor_ms:.2f} ms/update, against {measured_ms:.2f} measured ({measured_ms / floor_ms:.2f}x the floor)")
    if args.run_updates:
        print(f"a training of {args.run_updates:,} updates: at least {args.run_updates * floor_ms / 6e4:.1f} min "
              f"of updates at the floor, {args.run_updates * measured_ms / 6e4:.1f} min at the measured time; "
              f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
