"""Two numerics modes: the machine's speed (the default), or the same bits on any CPU.

**fast** (the default): MKL, ATen and BLAS take the code paths they pick for the CPU they
run on, the fastest ones. The promise: the same machine (the same CPU model, the same
package versions, one torch thread per process) gives the same bits, run after run.

**portable** (``--numerics portable``, or ``HACAUDIT_NUMERICS=portable``): the same bits on
any x86-64 CPU with AVX2, Intel or AMD. A CPU model changes results in the last bits in
three places, and this mode pins each:

* **numpy inference** (the agent acts and plans with numpy copies of its actors):
  ``x @ w`` calls OpenBLAS, whose kernel (and so its summation order) is picked for
  the CPU at run time. :func:`matmul` uses ``np.einsum`` without BLAS instead: its
  order is fixed by the numpy build, not by the CPU. (Measured: re-evaluating a
  LunarLander checkpoint with OpenBLAS's SkylakeX kernel gave another action at
  step 7 than with its Haswell or Zen kernel; with :func:`matmul`, all agree.)
* **torch's MKL** (training): its code path is picked for the CPU too. ``MKL_CBWR``
  (MKL's conditional numerical reproducibility) fixes it to the ``COMPATIBLE``
  branch, the one MKL runs alike on Intel and AMD CPUs. MKL honours no other branch on
  an AMD CPU: under ``MKL_CBWR=AVX2``, ``AVX`` or ``SSE4_2``, MKL_VERBOSE shows
  ``CNR:AUTO`` there (benchmarks/bench_numerics.py prints it), and a training's first
  update differed from an Intel Xeon's in the 8th digit. COMPATIBLE is MKL's slowest
  branch: 3x slower on a 256-wide layer, most of a LunarLander training's time.
* **torch's own kernels**: ``ATEN_CPU_CAPABILITY`` fixes ATen's vectorised kernels to
  their AVX2 build, whatever wider vectors the CPU has.

numpy's elementwise functions (``tanh``) have one implementation for AVX2 and
AVX-512 CPUs and another for older ones; hence the promise covers CPUs with AVX2
(x86-64-v3: Intel since Haswell, AMD since Excavator and every Zen). Some of numpy's
float64 functions (``arctan2``) and BLAS (``np.dot``) are not alike: hacaudit's
deterministic paths use :mod:`math` and plain sums for them, in both modes.

The mode is read once, from ``HACAUDIT_NUMERICS``, when hacaudit is first imported:
:func:`pin` must run before torch first calls MKL, and ``import hacaudit`` does it. The
command line's ``--numerics`` sets the variable before it imports the library
(:func:`choose`). Every log records its mode and the CPU model (:func:`describe`,
:func:`cpu_model`).
"""

from __future__ import annotations

import os

import numpy as np

from hacaudit.errors import ConfigError

FAST, PORTABLE = "fast", "portable"
MODES = (FAST, PORTABLE)
#: earlier names of the two modes, still understood
_ALIASES = {"native": FAST, "pinned": PORTABLE}
PINNED = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "avx2"}
#: ``NPY_DISABLE_CPU_FEATURES`` that gives a CPU with AVX-512 numpy's code paths of one
#: without it (tests and benchmarks force other CPUs' paths with it).
NUMPY_WITHOUT_AVX512 = "AVX512_ICL,AVX512_SPR,X86_V4"
ENV = "HACAUDIT_NUMERICS"


def parse_mode(value: str | None) -> str:
    """``fast`` or ``portable`` from a command line or ``HACAUDIT_NUMERICS`` (empty: fast)."""
    text = (value or "").strip().lower()
    if not text:
        return FAST
    mode = _ALIASES.get(text, text)
    if mode not in MODES:
        raise ConfigError(f"numerics {value!r}: use fast (the default: this machine's speed) or portable "
                          "(the same bits on any CPU with AVX2)")
    return mode


try:
    MODE = parse_mode(os.environ.get(ENV))
except ConfigError:
    MODE = None  # refused by check() where a command starts, with one line
PORTABLE_MODE = MODE == PORTABLE


def check() -> str:
    """The mode in force; a ConfigError (one line) where ``HACAUDIT_NUMERICS`` names no mode."""
    if MODE is None:
        parse_mode(os.environ.get(ENV))
    return MODE


def choose(mode: str | None) -> str:
    """Use ``mode`` (None: the environment's) in this process and the processes it starts.

    Must run before hacaudit's numerics are loaded, or agree with them: a process runs one
    mode, since MKL reads its branch once.
    """
    wanted = check() if mode is None else parse_mode(mode)
    if wanted != MODE:
        raise ConfigError(f"--numerics {wanted}: this process already runs hacaudit in the {MODE} mode; "
                          f"start it with {ENV}={wanted}")
    os.environ[ENV] = wanted
    return wanted


def pin() -> None:
    """In the portable mode, fix MKL's code path to its COMPATIBLE branch and ATen's to AVX2,
    unless already set; in the fast mode, leave both to the CPU."""
    if not PORTABLE_MODE:
        return
    for key, value in PINNED.items():
        os.environ.setdefault(key, value)


def unpinned_env(environ=None) -> dict[str, str]:
    """``environ`` (this process's by default) without the numerics variables: what a
    user's shell has before ``import hacaudit`` pins them, for starting child processes."""
    env = os.environ if environ is None else environ
    return {k: v for k, v in env.items() if k not in (*PINNED, ENV)}


def env_for(mode: str, environ=None) -> dict[str, str]:
    """A child process's environment that runs ``mode`` and nothing else pinned."""
    return {**unpinned_env(environ), ENV: parse_mode(mode)}


def describe() -> str:
    """The numerical settings in force, in one line, for a log's metadata."""
    if not PORTABLE_MODE:
        return "fast (BLAS inference; MKL and ATen as the CPU picks: the same bits on the same CPU model)"
    return "portable: " + " ".join(f"{key}={os.environ.get(key, '')}" for key in PINNED) + " (einsum inference)"


def mode_of(described: str) -> str:
    """The mode a log's ``versions["numerics"]`` names (logs of earlier versions included)."""
    return PORTABLE if "einsum inference" in described else FAST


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


#: ``x @ w`` for a 2-D ``w``: in the portable mode without BLAS, in an order that does not
#: depend on the CPU; in the fast mode BLAS's own.
matmul = _fixed_order_matmul if PORTABLE_MODE else np.matmul
