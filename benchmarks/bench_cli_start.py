"""How long ``hacaudit report --help`` takes to answer, against a bare Python start.

    python benchmarks/bench_cli_start.py [--runs 11]

Each run is a fresh subprocess, timed from start to exit: ``python -m hacaudit_cli.main
report --help`` (what the ``hacaudit`` script runs), ``python -c pass`` (the interpreter
alone) and a bare typer app of one command answering ``--help`` (what typer itself
costs), interleaved so that all see the same load. Prints the median of each (wall
clock, and the child's CPU time, which the machine's load moves less), the ratios, and
the load average.

Target: ``report --help`` under 0.5 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

TARGET_S = 0.5
#: A typer app of one command with one option: what typer itself costs to answer --help.
BARE_TYPER = """
import typer
app = typer.Typer(add_completion=False)
@app.command()
def report(x: int = typer.Option(1, help="x")):
    pass
@app.command()
def other():
    pass
app()
"""
COMMANDS = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "bare typer app --help": [sys.executable, "-c", BARE_TYPER, "report", "--help"],
    "hacaudit report --help": [sys.executable, "-m", "hacaudit_cli.main", "report", "--help"],
}


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall-clock seconds, CPU seconds of the child) of one run of ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=11, help="fresh subprocesses per command")
    args = ap.parse_args()
    for argv in COMMANDS.values():  # a first start fills the page cache and writes the .pyc files
        timed(argv)
    walls: dict[str, list[float]] = {name: [] for name in COMMANDS}
    cpus: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(args.runs):
        for name, argv in COMMANDS.items():
            wall, cpu = timed(argv)
            walls[name].append(wall)
            cpus[name].append(cpu)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"runs: {args.runs} each, fresh subprocesses; load average {load} on {os.cpu_count()} CPUs")
    for name in COMMANDS:
        print(f"{name:<24} median {statistics.median(walls[name]):.3f} s wall "
              f"(min {min(walls[name]):.3f} s), {statistics.median(cpus[name]):.3f} s CPU")
    bare, framework, cli = (statistics.median(walls[name]) for name in COMMANDS)
    print(f"ratio to python -c pass {cli / bare:.1f}x, to the bare typer app {cli / framework:.2f}x; "
          f"target under {TARGET_S} s: {'met' if cli < TARGET_S else 'missed'}")


if __name__ == "__main__":
    main()
