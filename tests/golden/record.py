"""Record the golden logs: short runs through the command line whose decoded events and
reports must stay identical while the code is reshaped (tests/test_golden.py).

    python tests/golden/record.py tests/golden/files     # re-record (only on purpose)

Each run is small (seconds) and covers one path that a redesign could change: the default
algorithm with its final evaluation, the two other algorithms, the two other built-in envs,
an evaluation of a shipped checkpoint, a sensitivity probe and the reports of them all.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from hacaudit import numerics

ROOT = Path(__file__).resolve().parents[2]
LUNAR_CHECKPOINT = ROOT / "sample_logs" / "lunarlander" / "checkpoint.pt"

#: name -> arguments of ``hacaudit train`` (each writes train.mcap and eval.mcap)
TRAININGS: dict[str, list[str]] = {
    "mc": ["--seed", "0", "--steps", "2500", "--eval-episodes", "2"],
    "mc-hac": ["--algo", "hac", "--seed", "1", "--steps", "1200", "--eval-episodes", "1"],
    "mc-general": ["--algo", "hac-general", "--seed", "2", "--steps", "1200", "--eval-episodes", "1"],
    "lunar": ["--env", "LunarLanderContinuous-v3", "--seed", "0", "--steps", "800", "--eval-episodes", "1"],
    "pendulum": ["--env", "Pendulum-v1", "--seed", "0", "--steps", "800", "--eval-episodes", "1"],
}


#: numpy's AVX2 code paths on every CPU (its AVX-512 ones off), so that files recorded on
#: one CPU hold on another: what AVX-512 changes is tests/test_reproducibility.py's to check.
#: The portable numerics (hacaudit/numerics.py) apply as they do for a user who asks for them.
AVX2_NUMPY = {"NPY_DISABLE_CPU_FEATURES": numerics.NUMPY_WITHOUT_AVX512}


def hacaudit(out: Path, *args: str) -> None:
    """Run one command in ``out`` with paths relative to it, so no file names where it was made."""
    subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *args], check=True, cwd=out,
                   stdout=subprocess.DEVNULL, env={**numerics.env_for(numerics.PORTABLE), **AVX2_NUMPY})


def record(out: Path) -> list[Path]:
    """Write every golden file under ``out``; return the logs and reports written."""
    out.mkdir(parents=True, exist_ok=True)
    for name, args in TRAININGS.items():
        hacaudit(out, "train", *args, "--out", name, "--quiet")
    shutil.copyfile(LUNAR_CHECKPOINT, out / "lunar-sample.pt")
    hacaudit(out, "eval", "lunar-sample.pt", "--episodes", "2", "--out", "lunar-sample-eval.mcap", "--overwrite",
             "--quiet")
    (out / "lunar-sample.pt").unlink()
    hacaudit(out, "probe", "mc/checkpoint.pt", "mc/eval.mcap", "--samples", "20", "--seed", "0",
             "--out", "mc/eval.probe.mcap", "--overwrite")
    for log in sorted(out.rglob("*.mcap")):
        if log.name.endswith(".probe.mcap"):
            continue
        rel = log.relative_to(out)
        args = ["report", str(rel), "--format", "json", "--out", str(rel.with_suffix(".report.json"))]
        if log.name == "eval.mcap" and (log.parent / "eval.probe.mcap").exists():
            args += ["--probe", str(rel.parent / "eval.probe.mcap")]
        hacaudit(out, *args)
    return sorted(p for p in out.rglob("*") if p.suffix in (".mcap", ".json"))


if __name__ == "__main__":
    for p in record(Path(sys.argv[1])):
        print(p)
