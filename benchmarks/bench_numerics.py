"""The two numerics modes side by side (hacaudit/numerics.py): what each costs, and that
the portable one holds across CPUs.

1. **Kernels.** The matrix products that dominate a 256-wide update (the twin critic's
   batched layer, a linear layer's forward and backward), timed in a child process per
   setting: the fast default, the portable mode (``MKL_CBWR=COMPATIBLE``), and MKL's other
   conditional-reproducibility branches (``AVX2``, ``AVX``, ``SSE4_2``). Each line says
   the branch MKL reports it took (``MKL_VERBOSE``): on an AMD CPU only COMPATIBLE is
   honoured, the others read ``CNR:AUTO``, so COMPATIBLE is the only portable branch.
2. **Trainings.** The same training (a fixed env-step budget, short enough that no run
   is solved and stops early) in the fast mode and in the portable mode, alternated,
   ``--repeats`` pairs for each env: LunarLander's defaults (256-wide networks) and
   MountainCar's (64-wide). The two modes differ in the last bits, not in the work done.
   Medians and their ratio are printed.
3. **Inference.** One layer with einsum (the portable mode) and with BLAS (the fast one).
4. **Other CPUs, emulated** (``--emulate``): the code paths a CPU model picks are forced
   to those of other CPUs: MKL's instruction set, numpy's (AVX-512 off), OpenBLAS's
   kernel (Haswell, as on AMD Zen, and Sandybridge). In the portable mode each run's
   train and eval logs must equal the unforced run's, event for event; in the fast
   mode the same forcing of MKL is the control (it changes the log on a CPU with AVX-512).

    python benchmarks/bench_numerics.py --repeats 3
    python benchmarks/bench_numerics.py --only kernels
    python benchmarks/bench_numerics.py --only trainings --only-paper-code --repeats 1
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import textwrap
import time
import timeit
from pathlib import Path

import numpy as np

from hacaudit.numerics import FAST, NUMPY_WITHOUT_AVX512, PORTABLE, cpu_model, env_for

EMULATED = {
    "MKL AVX2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "numpy without AVX-512": {"NPY_DISABLE_CPU_FEATURES": NUMPY_WITHOUT_AVX512},
    "OpenBLAS Haswell kernel": {"OPENBLAS_CORETYPE": "Haswell"},
    "OpenBLAS Sandybridge kernel": {"OPENBLAS_CORETYPE": "Sandybridge"},
}
#: (label, env id, env steps per run: below each env's first possible early stop, extra arguments)
TRAININGS = (("LunarLander defaults (256 wide)", "LunarLander-v3", 8000, ()),
             ("MountainCar defaults (64 wide)", "MountainCarContinuous-v0", 6000, ()))
#: with --paper-code: the paper's setting with its code's learner (SAC, 40 updates per level
#: after each episode), where updates are nearly all of the time
PAPER_CODE = ("LunarLander --preset paper-code (256 wide, SAC)", "LunarLander-v3", 20000, ("--preset", "paper-code"))
KERNEL_SETTINGS = {
    "fast (the default)": env_for(FAST),
    "portable (MKL_CBWR=COMPATIBLE)": env_for(PORTABLE),
    "MKL_CBWR=AVX2": {**env_for(FAST), "MKL_CBWR": "AVX2"},
    "MKL_CBWR=AVX": {**env_for(FAST), "MKL_CBWR": "AVX"},
    "MKL_CBWR=SSE4_2": {**env_for(FAST), "MKL_CBWR": "SSE4_2"},
}
#: run in a child process, so that MKL reads its branch afresh: prints two timings (us)
#: and, with MKL_VERBOSE on for one more call, the branch MKL reports
_KERNELS = textwrap.dedent("""
    import os, timeit, hacaudit, torch
    torch.set_num_threads(1)
    def best(f, n=100):
        f()
        return min(timeit.repeat(f, number=n, repeat=7)) / n * 1e6
    h, w, b = torch.randn(2, 128, 256), torch.randn(2, 256, 256), torch.randn(2, 1, 256)
    lin, x = torch.nn.Linear(256, 256), torch.randn(128, 256)
    def linear():
        lin.zero_grad(set_to_none=True)
        lin(x).sum().backward()
    print(best(lambda: torch.baddbmm(b, h, w)), best(linear))
""")


def kernels() -> None:
    print("kernels, one torch thread (best of 7 x 100 calls): twin critic's 256-wide layer "
          "(baddbmm [2,128,256] x [2,256,256]); 256x256 linear forward and backward at batch 128")
    base = None
    for name, env in KERNEL_SETTINGS.items():
        r = subprocess.run([sys.executable, "-c", _KERNELS], capture_output=True, text=True, env=env, check=True)
        bmm, linear = (float(v) for v in r.stdout.split())
        branch = mkl_branch(env)
        base = base or (bmm, linear)
        print(f"  {name:<32} baddbmm {bmm:7.0f} us (x{bmm / base[0]:.2f}), linear {linear:7.0f} us "
              f"(x{linear / base[1]:.2f}); MKL reports {branch}")


def mkl_branch(env: dict[str, str]) -> str:
    code = "import hacaudit, torch; torch.ones(64, 64) @ torch.ones(64, 64)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**env, "MKL_VERBOSE": "1"})
    words = {w for line in r.stdout.splitlines() if "GEMM" in line for w in line.split() if w.startswith("CNR:")}
    return ", ".join(sorted(words)) or "no CNR field"


def train(out: Path, env_id: str, steps: int, env: dict[str, str], extra: tuple[str, ...] = ()) -> float:
    cmd = [sys.executable, "-m", "hacaudit_cli.main", "train", "--env", env_id, "--seed", "0", "--steps", str(steps),
           "--eval-episodes", "2", "--out", str(out), "--quiet", "--overwrite", *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def same_logs(a: Path, b: Path) -> str:
    from hacaudit.recording.compare import event_stream, first_difference

    for name in ("train.mcap", "eval.mcap"):
        d = first_difference(event_stream(a / name), event_stream(b / name))
        if d is not None:
            return f"{name} differs: {str(d)[:120]}"
    return "identical"


def trainings(out: Path, repeats: int, paper_code: bool, only_paper_code: bool = False) -> None:
    runs = (() if only_paper_code else TRAININGS) + ((PAPER_CODE,) if paper_code else ())
    for label, env_id, steps, extra in runs:
        print(f"{label}: seed 0, {steps:,} env steps, {repeats} pairs alternated; load {os.getloadavg()[0]:.2f}")
        times: dict[str, list[float]] = {FAST: [], PORTABLE: []}
        for i in range(repeats):
            for mode in times:
                times[mode].append(train(out / "_".join((env_id, *extra)).replace("-", "") / mode, env_id, steps, env_for(mode), extra))
            print(f"  pair {i}: fast {times[FAST][-1]:.1f} s, portable {times[PORTABLE][-1]:.1f} s")
        fast, portable = statistics.median(times[FAST]), statistics.median(times[PORTABLE])
        print(f"  median fast {fast:.1f} s, median portable {portable:.1f} s: "
              f"the fast default is {portable / fast:.2f}x faster; load {os.getloadavg()[0]:.2f}")


def inference() -> None:
    from hacaudit.numerics import _fixed_order_matmul

    print("inference, one layer (best of 5 x 500 calls): BLAS (fast) against einsum (portable)")
    rng = np.random.default_rng(0)
    for k, m in ((64, 64), (256, 256)):
        w = rng.normal(size=(k, m))
        for n in (1, 200):
            x = rng.normal(size=(n, k))
            t_blas = min(timeit.repeat(lambda x=x, w=w: x @ w, number=500, repeat=5)) / 500 * 1e6
            t_ein = min(timeit.repeat(lambda x=x, w=w: _fixed_order_matmul(x, w), number=500, repeat=5)) / 500 * 1e6
            print(f"  layer {k}x{m}, {n:>3} states: BLAS {t_blas:8.1f} us, einsum {t_ein:8.1f} us (x{t_ein / t_blas:.2f})")


def emulate(out: Path) -> None:
    env_id, steps = "MountainCarContinuous-v0", 6000
    print("other CPUs, emulated (MountainCar, train and eval logs against the unforced run of the same mode):")
    train(out / "portable", env_id, steps, env_for(PORTABLE))
    for name, forced in EMULATED.items():
        train(out / "emulated", env_id, steps, {**env_for(PORTABLE), **forced})
        print(f"  portable, {name:<28} {same_logs(out / 'portable', out / 'emulated')}")
    train(out / "fast", env_id, steps, env_for(FAST))
    train(out / "control", env_id, steps, {**env_for(FAST), "MKL_ENABLE_INSTRUCTIONS": "AVX2"})
    print(f"  control: fast, MKL AVX2, against fast: {same_logs(out / 'fast', out / 'control')}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3, help="pairs of trainings per env")
    ap.add_argument("--only", choices=("kernels", "trainings", "inference", "emulate"), action="append",
                    help="run only these parts (repeatable); default: all")
    ap.add_argument("--paper-code", action="store_true", help="also LunarLander's --preset paper-code (20,000 env steps)")
    ap.add_argument("--only-paper-code", action="store_true", help="of the trainings, only that one")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_numerics"))
    args = ap.parse_args()
    parts = args.only or ["kernels", "trainings", "inference", "emulate"]
    print(f"CPU: {cpu_model()}; {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}")
    if "kernels" in parts:
        kernels()
    if "trainings" in parts:
        trainings(args.out, args.repeats, args.paper_code or args.only_paper_code, args.only_paper_code)
    if "inference" in parts:
        inference()
    if "emulate" in parts:
        emulate(args.out / "emulate")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
