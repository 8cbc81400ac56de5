"""What hacaudit promises about reproducibility, checked as stated in the README:

* in the fast numerics (the default), the same seed on the same machine gives the same
  event stream (here, and ``test_train_e2e.py``), and MKL takes the CPU's own branch;
* in the portable numerics (``--numerics portable``), on any x86-64 CPU with AVX2, Intel or
  AMD, the same bits too (``hacaudit/numerics.py`` pins the code paths a CPU model would
  pick). Here other CPUs are emulated by forcing the code paths they would take: MKL's
  instruction set and numpy's (AVX-512 off), in a child process;
* every shipped sample checkpoint, evaluated again in the portable mode, gives its logged
  evaluation, event for event, on this CPU and on the emulated ones.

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


def portable_env(**extra: str) -> dict[str, str]:
    """A user's shell that asks for the portable numerics."""
    return {**numerics.env_for(numerics.PORTABLE), **extra}


def hacaudit(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *args], capture_output=True,
                       text=True, env=env)
    assert r.returncode == 0, r.stderr
    return r


def numerics_of(log: Path) -> str:
    return next(LogReader(log).events(RunStarted)).versions["numerics"]


def mkl_branches(env: dict[str, str]) -> set[str]:
    """The CNR branches MKL reports for a matrix product after ``import hacaudit``."""
    code = "import hacaudit, torch; torch.ones(64, 64) @ torch.ones(64, 64)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**env, "MKL_VERBOSE": "1"})
    assert r.returncode == 0, r.stderr
    calls = [line for line in r.stdout.splitlines() if "GEMM" in line]
    assert calls, r.stdout[-2000:]
    return {word for line in calls for word in line.split() if word.startswith("CNR:")}


def test_importing_hacaudit_pins_the_code_paths_in_the_portable_mode_only():
    code = ("import hacaudit, os, torch; print(os.environ.get('MKL_CBWR', '-'), "
            "torch.backends.cpu.get_cpu_capability(), hacaudit.numerics.matmul.__name__)")
    for env, expected in ((portable_env(), "COMPATIBLE AVX2 _fixed_order_matmul"),
                          (unpinned_env(), "-"), (unpinned_env(HACAUDIT_NUMERICS="fast"), "-")):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        words = r.stdout.split()
        if expected == "-":  # the fast default: MKL and ATen as the CPU picks, BLAS inference
            assert words[0] == "-" and words[2] == "matmul", r.stdout
        else:
            assert words == expected.split()
    assert "einsum inference" in numerics_of(SAMPLES / "mountaincar" / "eval.mcap")  # the samples were made so


def test_torchs_mkl_runs_the_branch_that_intel_and_amd_cpus_share_when_portable():
    """MKL reports the branch it took; its AVX2 branch would read ``CNR:AUTO`` on an AMD CPU."""
    assert mkl_branches(portable_env()) == {"CNR:COMPATIBLE"}
    assert "CNR:COMPATIBLE" not in mkl_branches(unpinned_env())  # the default takes the CPU's own


def test_an_unknown_numerics_mode_is_one_line_and_exit_2(tmp_path):
    for args, env in ((["train", "--numerics", "fastest", "--out", str(tmp_path / "a")], unpinned_env()),
                      (["train", "--out", str(tmp_path / "b")], unpinned_env(HACAUDIT_NUMERICS="fastest"))):
        r = subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *args], capture_output=True, text=True, env=env)
        assert r.returncode == 2, r.stderr
        assert r.stderr.startswith("error: numerics 'fastest': use fast") and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_the_fast_default_gives_the_same_bits_twice_on_this_machine(tmp_path):
    args = ["train", "--seed", "3", "--steps", "1500", "--eval-episodes", "2", "-q"]
    for name in ("one", "two"):
        hacaudit(*args, "--out", str(tmp_path / name), env=unpinned_env())
    for log in ("train.mcap", "eval.mcap"):
        assert numerics_of(tmp_path / "one" / log).startswith("fast")
        d = first_difference(event_stream(tmp_path / "one" / log), event_stream(tmp_path / "two" / log))
        assert d is None, f"{log}: {d}"
    # --numerics portable is the same run as HACAUDIT_NUMERICS=portable, and is recorded so
    hacaudit(*args, "--out", str(tmp_path / "flag"), "--numerics", "portable", env=unpinned_env())
    hacaudit(*args, "--out", str(tmp_path / "var"), env=portable_env())
    assert numerics_of(tmp_path / "flag" / "train.mcap").startswith("portable: MKL_CBWR=COMPATIBLE")
    for log in ("train.mcap", "eval.mcap"):
        assert first_difference(event_stream(tmp_path / "flag" / log), event_stream(tmp_path / "var" / log)) is None


@pytest.mark.slow
def test_training_gives_the_same_bits_on_an_emulated_avx2_cpu_when_portable(tmp_path):
    args = ["train", "--seed", "3", "--steps", "1500", "--eval-episodes", "2", "-q", "--numerics", "portable"]
    for name, env in (("here", {}), ("avx2", AVX2_CPU)):
        hacaudit(*args, "--out", str(tmp_path / name), env=unpinned_env(**env))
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
    hacaudit("eval", str(folder / "checkpoint.pt"), "--episodes", "2", "--out", str(again), env=portable_env(**CPUS[cpu]))
    logged, made = first_episodes(folder / "eval.mcap", 2), first_episodes(again, 2)
    assert len(logged) > 100 and len(made) == len(logged)
    assert first_difference(made, logged) is None
