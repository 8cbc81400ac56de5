"""Ablation of the plan-training switches: train each variant on a few seeds, probe the
final evaluation, and print return, reach and the explanation figures side by side.

    python benchmarks/ablation.py --env MountainCarContinuous-v0 --seeds 0,1,2 \\
        --variant base= --variant smooth100=hac.top.smooth_weight=100 --out runs/ablation

Each variant is a name and its ``--set`` settings (comma-separated; empty: the defaults;
a value may be a JSON list, whose commas stay inside it). ``--preset NAME`` starts every
variant from the env's named settings (``hacaudit train --preset``) instead of its defaults.
The table gives each variant's IQM over the seeds; a line per run follows it.
Runs go to OUT/<variant>-s<seed>; a run whose eval.mcap and probe log exist is not
trained again, so an interrupted ablation goes on where it stopped (a killed training
is resumed with ``hacaudit train --resume``). One run at a time, one torch thread.

A run stops at its first evaluation that clears the solved bars, and eval.mcap is that
evaluation's episodes again: a figure that a bar selected on (non-trivial reach, plan
reliability) is at least the bar there by construction. ``--held-out N`` evaluates each
checkpoint on N more episodes with env seeds 2**31 + i, which neither training nor its
evaluations ever used (OUT/<run>/held_out.mcap), and the table's explanation figures
then come from those episodes; the per-run lines give both.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import re
import subprocess
import sys
from pathlib import Path

from hacaudit.audit.results.runs import explanation_of, last_eval_result, summarize_run
from hacaudit.audit.results.seeds import iqm_interval
from hacaudit.run_files import CHECKPOINT, EVAL_LOG, HELD_OUT_LOG
from hacaudit.runs import HELD_OUT_SEEDS


def hacaudit(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "hacaudit_cli.main", *args], check=True, stdout=subprocess.DEVNULL)


def settings_of(spec: str) -> list[str]:
    """A variant's ``key=value`` settings: split at each comma that starts the next key
    (so ``env.goal_low=[-1.0,-0.2],hac.H=40`` is two settings)."""
    return [s for s in re.split(r",(?=[A-Za-z_][A-Za-z0-9_.]*=)", spec) if s]


def run_one(out: Path, env: str, seed: int, settings: list[str], steps: int | None, held_out: int,
            preset: str | None = None) -> Path:
    folder = out
    if not (folder / EVAL_LOG).exists():
        if (folder / "resume.pt").exists():
            hacaudit("train", "--resume", str(folder), "--quiet")
        else:
            args = ["train", "--env", env, "--seed", str(seed), "--out", str(folder), "--quiet"]
            args += ["--preset", preset] if preset else []
            args += [a for s in settings for a in ("--set", s)]
            if steps:
                args += ["--steps", str(steps)]
            hacaudit(*args)
    if held_out and not (folder / HELD_OUT_LOG).exists():
        hacaudit("eval", str(folder / CHECKPOINT), "--episodes", str(held_out), "--seed-offset",
                 str(HELD_OUT_SEEDS), "--out", str(folder / HELD_OUT_LOG), "--quiet")
    probe = folder / "eval.probe.mcap"
    if not probe.exists():
        hacaudit("probe", str(folder / CHECKPOINT), str(folder / EVAL_LOG), "--samples", "200",
                 "--seed", "0", "--out", str(probe))
    return folder


@functools.cache
def explanation(log: Path):
    """The explanation figures of one evaluation log (its probe log beside it), read once."""
    return explanation_of(log)


@functools.cache
def ended(folder: Path):
    """The run's RunEnded (None: no end recorded), read once."""
    return summarize_run(folder).ended


def explained(folder: Path, held_out: bool):
    """A run's explanation figures: of its held-out episodes, else of eval.mcap (its
    sensitivity always from eval.mcap's probes)."""
    x = explanation(folder / EVAL_LOG)
    if not held_out:
        return x
    return dataclasses.replace(explanation(folder / HELD_OUT_LOG), goal_moved=x.goal_moved)


def row(name: str, folders: list[Path], held_out: bool) -> list[str]:
    returns, reach, goals, ex = [], [], [], []
    for f in folders:
        res = last_eval_result(f / (HELD_OUT_LOG if held_out else EVAL_LOG))
        returns.append(res.mean_return)
        reach.append(res.mean_reach_rate)
        goals.append(res.goals)
        ex.append(explained(f, held_out))

    def iqm(vals, fmt=".1f", scale=1.0, items=None):
        """The IQM [95% interval]; a share with its goals (``items``) is never of zero width."""
        kept = [(v, n) for v, n in zip(vals, items or [None] * len(vals)) if v is not None]
        if not kept:
            return "—"
        e = iqm_interval([[v for v, _ in kept]], items=[[n for _, n in kept]] if items else None)
        v, lo, hi = (None if x is None else x * scale for x in (e.value, e.low, e.high))
        return format(v, fmt) if lo is None else f"{v:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"

    pct = lambda attr: iqm([getattr(x, attr) * 100 if getattr(x, attr) is not None else None for x in ex])  # noqa: E731
    return [name, str(len(folders)), solved(folders), iqm(returns), iqm(reach, scale=100.0, items=goals), pct("nontrivial_reach"),
            pct("not_trivial"), pct("reliability_k2"), pct("reliability_k3"), iqm([x.horizon_median for x in ex], ".0f"),
            iqm([x.horizon_to_goal_median for x in ex], ".0f"), pct("goal_moved")]


def per_run(name: str, folder: Path, held_out: bool) -> str:
    """One run's line: how it stopped, and its return and explanation figures (the cells of
    ``row``), those of its held-out episodes after them."""
    e = ended(folder)

    def pct(v):
        return "—" if v is None else f"{v:.1%}"

    def figures(log: Path) -> str:
        x, res = explanation(log), last_eval_result(log)
        horizon = "—" if x.horizon_median is None else f"{x.horizon_median:.0f}"
        if x.horizon_to_goal_median is not None:
            horizon += f" (to the last goal {x.horizon_to_goal_median:.0f})"
        return (f"return {res.mean_return:.1f} ± {res.std_return:.1f}, non-trivial reach {pct(x.nontrivial_reach)}, "
                f"not trivial {pct(x.not_trivial)}, goal 2 {pct(x.reliability_k2)}, goal 3 {pct(x.reliability_k3)}, "
                f"horizon {horizon}")
    stop = f"{e.reason} at {e.step:,} env steps, {e.wall_s:.0f} s" if e is not None else "no end recorded"
    line = f"{name} ({stop}): {figures(folder / EVAL_LOG)}, first goal moved {pct(explanation(folder / EVAL_LOG).goal_moved)}"
    if held_out:
        line += f"; held out: {figures(folder / HELD_OUT_LOG)}"
    return line


def solved(folders: list[Path]) -> str:
    """How many runs solved, and the range of env steps and training seconds they took."""
    done = [e for e in map(ended, folders) if e is not None and e.reason == "solved"]
    if not done:
        return f"0/{len(folders)}"
    steps = sorted(e.solved_at_step for e in done)
    secs = sorted(e.wall_s for e in done)
    return f"{len(done)}/{len(folders)} ({steps[0]:,}–{steps[-1]:,} steps, {secs[0]:.0f}–{secs[-1]:.0f} s)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    ap.add_argument("--env", default="MountainCarContinuous-v0")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--variant", action="append", required=True, help="NAME=key=value,key=value")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--preset", default=None, help="the env's named settings every variant starts from")
    ap.add_argument("--out", type=Path, default=Path("runs/ablation"))
    ap.add_argument("--held-out", type=int, default=0, metavar="N",
                    help="evaluate each checkpoint on N episodes of held-out seeds; the table gives those")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows, runs = [], []
    for spec in args.variant:
        name, _, sets = spec.partition("=")
        settings = settings_of(sets)
        folders = [run_one(args.out / f"{name}-s{seed}", args.env, seed, settings, args.steps, args.held_out,
                           args.preset)
                   for seed in seeds]
        rows.append(row(name, folders, bool(args.held_out)))
        runs += [per_run(f.name, f, bool(args.held_out)) for f in folders]
        print(f"done: {name}", file=sys.stderr)
    head = ["variant", "seeds", "solved", "eval return", "reach %", "non-trivial reach %", "goals not trivial %",
            "reliability k=2 %", "reliability k=3 %", "plan horizon (steps)", "to the last goal (steps)",
            "first goal moved at 0.25 %"]
    episodes = (f"held-out episodes ({args.held_out} per run, env seeds 2**31 + i)" if args.held_out
                else "eval.mcap (the episodes of the evaluation that stopped each run)")
    preset = f" (--preset {args.preset})" if args.preset else ""
    print(f"{args.env}{preset}; IQM [95% stratified bootstrap] over seeds {args.seeds}; return, reach and "
          f"explanation figures of {episodes}")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print("\nPer run:")
    for line in runs:
        print(f"- {line}")


if __name__ == "__main__":
    main()
