"""What hacaudit promises about reproducibility, checked as stated in the README:

* the same seed on the same machine gives the same event stream (``test_train_e2e.py``);
* on any x86-64 CPU with AVX2, Intel or AMD, the same bits too (``hacaudit/numerics.py``
  pins the code paths a CPU model would pick). Here other CPUs are emulated by forcing the code paths
  they would take: MKL's instruction set and numpy's (AVX-512 off), in a child process;
* every shipped sample checkpoint, evaluated again, gives its logged evaluation, event for
  event, on this CPU and on the emulated ones.

(``benchmarks/bench_numerics.py`` also forces OpenBLAS's kernel, and measures the cost.)
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from samples import SAMPLES

from hacaudit import numerics
from hacaudit.events import RunStarted
from hacaudit.recording import LogReader
from hacaudit.recording.compare import event_stream, first_difference

#: The code paths of a CPU without AVX-512 (MKL's and numpy's), forced on this one.
AVX2_CPU = {"MKL_ENABLE_INSTRUCTIONS": "AVX2", "NPY_DISABLE_CPU_FEATURES": numerics.NUMPY_WITHOUT_AVX512}
CPUS = {"this CPU": {}, "an AVX2 CPU (emulated)": AVX2_CPU}


def unpinned_env(**extra: str) -> dict[str, str]:
    """This process's environment without the numerics variables (as a user's shell has it)."""
    return {**numerics.unpinned_env(), **extra}


def hacaudit(*args: str, env: dict[str, str]) -> None:
    r = subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *args], capture_output=True,
                       text=True, env=unpinned_env(**env))
    assert r.returncode == 0, r.stderr


def test_importing_hacaudit_pins_the_code_paths():
    code = "import hacaudit, os, torch; print(os.environ['MKL_CBWR'], torch.backends.cpu.get_cpu_capability())"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=unpinned_env())
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["COMPATIBLE", "AVX2"]
    started = next(LogReader(SAMPLES / "mountaincar" / "eval.mcap").events(RunStarted))
    assert "einsum inference" in started.versions["numerics"]  # the samples were made so


def test_torchs_mkl_runs_the_branch_that_intel_and_amd_cpus_share():
    """MKL reports the branch it took; its AVX2 branch would read ``CNR:AUTO`` on an AMD CPU."""
    code = "import hacaudit, torch; torch.ones(64, 64) @ torch.ones(64, 64)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=unpinned_env(MKL_VERBOSE="1"))
    assert r.returncode == 0, r.stderr
    calls = [line for line in r.stdout.splitlines() if "GEMM" in line]
    assert calls and all("CNR:COMPATIBLE" in line for line in calls), r.stdout[-2000:]


@pytest.mark.slow
def test_training_gives_the_same_bits_on_an_emulated_avx2_cpu(tmp_path):
    args = ["train", "--seed", "3", "--steps", "1500", "--eval-episodes", "2", "-q"]
    for name, env in (("here", {}), ("avx2", AVX2_CPU)):
        hacaudit(*args, "--out", str(tmp_path / name), env=env)
    for log in ("train.mcap", "eval.mcap"):
        d = first_difference(event_stream(tmp_path / "here" / log), event_stream(tmp_path / "avx2" / log))
        assert d is None, f"{log}: {d}"


def first_episodes(path: Path, n: int) -> list:
    """The events of a log's episodes 0 .. n - 1, in file order."""
    out = []
    for e in event_stream(path):
        episode = getattr(e, "episode", None)
        if episode is not None and episode >= n:
            break
        if episode is not None:
            out.append(e)
    return out


@pytest.mark.parametrize("cpu", list(CPUS))
@pytest.mark.parametrize("sample", ["mountaincar", "lunarlander"])
@pytest.mark.slow
def test_a_sample_checkpoint_gives_its_logged_evaluation(sample, cpu, tmp_path):
    folder = SAMPLES / sample
    again = tmp_path / "again.mcap"
    hacaudit("eval", str(folder / "checkpoint.pt"), "--episodes", "2", "--out", str(again), env=CPUS[cpu])
    logged, made = first_episodes(folder / "eval.mcap", 2), first_episodes(again, 2)
    assert len(logged) > 100 and len(made) == len(logged)
    assert first_difference(made, logged) is None
