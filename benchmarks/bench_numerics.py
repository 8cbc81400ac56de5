"""What the cross-CPU numerics cost (hacaudit/numerics.py), and that they hold.

1. **Cost.** The same training run (a fixed env-step budget, short enough that no run
   is solved and stops early) with the pinned numerics (the default), with MKL's AVX2
   branch instead of its COMPATIBLE one (``MKL_CBWR=AVX2``, which only Intel CPUs run),
   and with ``HACAUDIT_NUMERICS=native`` (MKL's and ATen's fastest paths for this CPU).
   The two differ in the last bits, not in the work done: both take every step of
   the budget. Runs alternate, and the medians are compared. The inference part
   alone (einsum against BLAS matmul, one state and a batch) is timed too.
2. **Other CPUs, emulated.** The code paths that a CPU model picks are forced to
   those of other CPUs: MKL's instruction set (``MKL_ENABLE_INSTRUCTIONS=AVX2``),
   numpy's (AVX-512 off), OpenBLAS's kernel (``OPENBLAS_CORETYPE``: Haswell, as on
   AMD Zen, and Sandybridge). Each run's train and eval logs must equal the
   default's event for event. With ``HACAUDIT_NUMERICS=native`` the same forcing
   of MKL changes the training log, on a CPU with AVX-512 (the control).

    python benchmarks/bench_numerics.py --repeats 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
import timeit
from pathlib import Path

import numpy as np

from hacaudit.numerics import NUMPY_WITHOUT_AVX512, unpinned_env

EMULATED = {
    "MKL AVX2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "numpy without AVX-512": {"NPY_DISABLE_CPU_FEATURES": NUMPY_WITHOUT_AVX512},
    "OpenBLAS Haswell kernel": {"OPENBLAS_CORETYPE": "Haswell"},
    "OpenBLAS Sandybridge kernel": {"OPENBLAS_CORETYPE": "Sandybridge"},
}


def train(out: Path, steps: int, env: dict[str, str]) -> float:
    cmd = [sys.executable, "-m", "hacaudit_cli.main", "train", "--seed", "0", "--steps", str(steps),
           "--eval-episodes", "2", "--out", str(out), "--quiet", "--overwrite"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env={**unpinned_env(), **env})
    return time.perf_counter() - t0


def same_logs(a: Path, b: Path) -> str:
    from hacaudit.recording.compare import event_stream, first_difference

    for name in ("train.mcap", "eval.mcap"):
        d = first_difference(event_stream(a / name), event_stream(b / name))
        if d is not None:
            return f"{name} differs: {str(d)[:120]}"
    return "identical"


def inference_times() -> None:
    from hacaudit.numerics import matmul

    rng = np.random.default_rng(0)
    for k, m in ((64, 64), (256, 256)):
        w = rng.normal(size=(k, m))
        for n in (1, 200):
            x = rng.normal(size=(n, k))
            t_blas = min(timeit.repeat(lambda x=x, w=w: x @ w, number=500, repeat=5)) / 500 * 1e6
            t_ein = min(timeit.repeat(lambda x=x, w=w: matmul(x, w), number=500, repeat=5)) / 500 * 1e6
            print(f"  layer {k}x{m}, {n:>3} states: BLAS {t_blas:8.1f} us, einsum {t_ein:8.1f} us "
                  f"(x{t_ein / t_blas:.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=6000, help="env steps per run (no early stop below ~8k)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("runs/bench_numerics"))
    args = ap.parse_args()
    print(f"MountainCar seed 0, {args.steps:,} env steps, {args.repeats} pairs; load {os.getloadavg()[0]:.2f}")
    pinned, avx2, native = [], [], []
    for i in range(args.repeats):
        pinned.append(train(args.out / "pinned", args.steps, {}))
        avx2.append(train(args.out / "mkl-avx2", args.steps, {"MKL_CBWR": "AVX2"}))
        native.append(train(args.out / "native", args.steps, {"HACAUDIT_NUMERICS": "native"}))
        print(f"round {i}: pinned {pinned[-1]:.2f} s, MKL's AVX2 branch {avx2[-1]:.2f} s, native {native[-1]:.2f} s")
    a, m, b = statistics.median(pinned), statistics.median(avx2), statistics.median(native)
    print(f"median pinned {a:.2f} s, median native {b:.2f} s: ratio {a / b:.3f} ({(a / b - 1) * 100:+.1f}%)")
    print(f"median with MKL's AVX2 branch (Intel's only; the pin before) {m:.2f} s: pinned / it {a / m:.3f}")
    print("inference, one layer (median of 5 x 500 calls):")
    inference_times()
    print("other CPUs, emulated (train and eval logs against the default run):")
    for name, env in EMULATED.items():
        train(args.out / "emulated", args.steps, env)
        print(f"  {name:<28} {same_logs(args.out / 'pinned', args.out / 'emulated')}")
    train(args.out / "control", args.steps, {"HACAUDIT_NUMERICS": "native", "MKL_ENABLE_INSTRUCTIONS": "AVX2"})
    print(f"  control: native numerics, MKL AVX2, against native: "
          f"{same_logs(args.out / 'native', args.out / 'control')}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
