"""Numerics that give the same bits on any x86-64 CPU with AVX2, Intel or AMD.

A CPU model changes results in the last bits in three places, and hacaudit pins each:

* **numpy inference** (the agent acts and plans with numpy copies of its actors):
  ``x @ w`` calls OpenBLAS, whose kernel (and so its summation order) is picked for
  the CPU at run time. :func:`matmul` uses ``np.einsum`` without BLAS instead: its
  order is fixed by the numpy build, not by the CPU. (Measured: re-evaluating a
  LunarLander checkpoint with OpenBLAS's SkylakeX kernel gave another action at
  step 7 than with its Haswell or Zen kernel; with :func:`matmul`, all agree.)
* **torch's MKL** (training): its code path is picked for the CPU too. ``MKL_CBWR``
  (MKL's conditional numerical reproducibility) fixes it to the ``COMPATIBLE``
  branch, the one MKL runs alike on Intel and AMD CPUs. (Its ``AVX2`` branch is
  Intel's only: on an AMD EPYC, MKL_VERBOSE shows ``CNR:AUTO`` under ``MKL_CBWR=AVX2``,
  and a training's first update differed from an Intel Xeon's in the 8th digit.)
  It costs 10% to 18% of a short MountainCar training's time (benchmarks/bench_numerics.py).
* **torch's own kernels**: ``ATEN_CPU_CAPABILITY`` fixes ATen's vectorised kernels to
  their AVX2 build, whatever wider vectors the CPU has.

numpy's elementwise functions (``tanh``) have one implementation for AVX2 and
AVX-512 CPUs and another for older ones; hence the promise covers CPUs with AVX2
(x86-64-v3: Intel since Haswell, AMD since Excavator and every Zen). Some of numpy's
float64 functions (``arctan2``) and BLAS (``np.dot``) are not alike: hacaudit's
deterministic paths use :mod:`math` and plain sums for them. One torch thread per
process is part of it (``torch.set_num_threads(1)``, as hacaudit sets).

:func:`pin` sets the two variables unless the user set them, and must run before
torch first calls MKL: ``import hacaudit`` does it. ``HACAUDIT_NUMERICS=native``
leaves them alone and acts with BLAS: the CPU's fastest paths, the same bits on the
same machine only.
"""

from __future__ import annotations

import os

import numpy as np

PINNED = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "avx2"}
#: ``NPY_DISABLE_CPU_FEATURES`` that gives a CPU with AVX-512 numpy's code paths of one
#: without it (tests and benchmarks force other CPUs' paths with it).
NUMPY_WITHOUT_AVX512 = "AVX512_ICL,AVX512_SPR,X86_V4"
OPT_OUT = "HACAUDIT_NUMERICS"
NATIVE = os.environ.get(OPT_OUT, "").lower() == "native"


def pin() -> None:
    """Fix MKL's code path to its COMPATIBLE branch and ATen's to AVX2, unless opted out or already set."""
    if NATIVE:
        return
    for key, value in PINNED.items():
        os.environ.setdefault(key, value)


def unpinned_env(environ=None) -> dict[str, str]:
    """``environ`` (this process's by default) without the numerics variables: what a
    user's shell has before ``import hacaudit`` pins them, for starting child processes."""
    env = os.environ if environ is None else environ
    return {k: v for k, v in env.items() if k not in (*PINNED, OPT_OUT)}


def describe() -> str:
    """The numerical settings in force, in one line, for a log's metadata."""
    if NATIVE:
        return f"{OPT_OUT}=native (BLAS; MKL and ATen as the CPU picks)"
    return " ".join(f"{key}={os.environ.get(key, '')}" for key in PINNED) + " (einsum inference)"


def cpu_model() -> str:
    """The CPU's model name, as Linux reports it ("unknown" elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def _fixed_order_matmul(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.einsum("...k,km->...m", x, w)


#: ``x @ w`` for a 2-D ``w``: without BLAS, in an order that does not depend on the CPU;
#: BLAS's own under ``HACAUDIT_NUMERICS=native``.
matmul = np.matmul if NATIVE else _fixed_order_matmul
