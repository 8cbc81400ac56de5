"""What building the learners costs at the start of ``hacaudit train``: hacaudit's Adam
against ``torch.optim.Adam``, whose first construction imports ``torch._dynamo``.

    python benchmarks/bench_train_start.py [--runs 7]

Each run is a fresh subprocess, interleaved so that all see the same load: ``import torch``
alone; ``import torch`` and the four learners of a MountainCar agent (hacaudit's defaults,
``hacaudit.runs.setup.build_agent``); and ``import torch`` and one ``torch.optim.Adam(fused=True)``
(what each learner built before). Prints the median wall time and child CPU time of each,
the difference to ``import torch`` alone, and the load average.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

CASES = {
    "import torch": "import torch",
    "hacaudit's learners (MountainCar agent)": (
        "import torch\n"
        "from hacaudit.config import TrainConfig\n"
        "from hacaudit.runs.setup import build_agent, prepare\n"
        "cfg, env, _, _ = prepare(TrainConfig())\n"
        "build_agent(cfg, env)\n"
        "import sys; assert 'torch._dynamo' not in sys.modules\n"
    ),
    "one torch.optim.Adam": (
        "import torch\n"
        "torch.optim.Adam([torch.nn.Parameter(torch.zeros(2))], lr=1e-3, fused=True)\n"
    ),
}


def run(code: str) -> tuple[float, float]:
    """(wall s, CPU s) of a fresh ``python -c code``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    print(f"{args.runs} runs of each, interleaved; load {os.getloadavg()[0]:.2f}")
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in CASES}
    for _ in range(args.runs):
        for name, code in CASES.items():
            times[name].append(run(code))
    base_wall, base_cpu = (statistics.median(t[i] for t in times["import torch"]) for i in (0, 1))
    for name, ts in times.items():
        wall, cpu = (statistics.median(t[i] for t in ts) for i in (0, 1))
        extra = "" if name == "import torch" else f"  (+{wall - base_wall:.2f} s wall, +{cpu - base_cpu:.2f} s CPU)"
        print(f"{name:<42} {wall:6.2f} s wall {cpu:6.2f} s CPU{extra}")
    print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
