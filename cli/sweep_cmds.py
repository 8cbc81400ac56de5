"""``sweep`` and ``curves``: many runs, and their learning curves.

Thin wrappers over :mod:`hacaudit.runs.sweep` and :mod:`hacaudit.audit.results.curves`.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import os
import sys
from pathlib import Path

import typer
from hacaudit_cli.flags import ENV_IDS, PRESET_HELP, config_from_flags, with_env_ids
from hacaudit_cli.terminal import (
    EXIT_CHECK_FAILED,
    EXIT_INTERRUPTED,
    NUMERICS_HELP,
    err,
    exit_codes,
    out,
    say,
    use_numerics,
)


class Engine(str, enum.Enum):
    local = "local"
    ray = "ray"


class Format(str, enum.Enum):
    text = "text"
    json = "json"


def _fmt(x, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def summary_rows(folders: list[Path], statuses: dict[str, str]) -> list[dict]:
    """One row per run folder, from its logs (status from this sweep where given); a folder
    whose log cannot be read gets its reason as ``error``."""
    from hacaudit.audit.results.runs import summarize_run
    from hacaudit.errors import LogError

    rows = []
    for folder in folders:
        row: dict[str, object] = {"run": folder.name, "status": statuses.get(folder.name, "")}
        try:
            s = summarize_run(folder)
        except LogError as e:
            rows.append({**row, "error": str(e)})
            continue
        row.update(
            algorithm=s.algorithm, seed=s.seed,
            stop=s.ended.reason if s.ended else None,
            env_steps=s.ended.step if s.ended else None,
            solved_at_step=s.solved_at_step,
            train_wall_s=round(s.ended.wall_s, 1) if s.ended else None,
            final_return=round(s.final.mean_return, 2) if s.final else None,
            final_reach=round(s.final.mean_reach_rate, 4) if s.final else None,
        )
        rows.append(row)
    return rows


@with_env_ids
@exit_codes
def sweep_cmd(
    env: str | None = typer.Option(None, help=f"Env id (built-in, or any gymnasium env with Box spaces). Default: the --config file's, else {ENV_IDS.DEFAULT}."),
    algo: str = typer.Option("hac-general-teacher,hac-general,hac", "--algo", help="Comma-separated: hac-general-teacher, hac-general-teacher+bc, hac-general, hac."),
    preset: str | None = typer.Option(None, "--preset", help=PRESET_HELP),
    seeds: int = typer.Option(5, help="Seeds 0 .. N-1 for every algorithm (with --seed-start S: S .. S+N-1)."),
    seed_start: int = typer.Option(0, help="First seed."),
    out_dir: Path = typer.Option(Path("runs/sweep"), "--out", help="Folder of the sweep: one sub-folder per run."),
    steps: int | None = typer.Option(None, help="Training budget of every run in env steps."),
    max_wall: float | None = typer.Option(None, help="Training budget of every run in wall-clock seconds."),
    eval_episodes: int | None = typer.Option(None, help="Episodes of each run's final evaluation."),
    config: Path | None = typer.Option(None, "--config", "-c", help="A TOML config file every run starts from."),
    settings: list[str] = typer.Option([], "--set", help="Any config field for every run, e.g. --set hac.H=10 (repeatable)."),
    jobs: int = typer.Option(max(1, os.cpu_count() or 1), help="Runs at a time (local engine; a local Ray cluster gets this many CPUs)."),
    engine: Engine = typer.Option(Engine.local, help="local (a process pool on this machine) or ray (needs: pip install \"hacaudit\\[ray]\")."),
    address: str | None = typer.Option(None, help="With --engine ray: a running Ray cluster (e.g. ray://host:10001 or auto); the output folder must be on storage its nodes share."),
    fmt: Format = typer.Option(Format.text, "--format", help="text (a table) or json (one document on stdout)."),
    numerics: str | None = typer.Option(None, "--numerics", help=NUMERICS_HELP),
) -> None:
    """Train every algorithm x seed, one process per run (one torch thread each).

    Each run writes its own folder under --out (train.mcap, checkpoint.pt, eval.mcap,
    train.out). Re-running skips finished runs (a RunEnded record that is not an
    interruption or a fault, and an evaluation). A failed run is reported and the
    others go on. Exit code 1 when some run failed or conflicts with an earlier one.
    Ctrl-C (or SIGTERM) stops every running run as on `train` (log finished, resume state saved) and
    starts no other; exit code 130, and the same command goes on.

    Example: hacaudit sweep --env {mountain_car} --algo hac-general-teacher,hac-general,hac --seeds 5 --out runs/mc

    Example: hacaudit sweep --seeds 3 --engine ray --address auto --out /shared/runs
    """
    use_numerics(numerics)  # the runs' processes inherit it
    from hacaudit import runs as run
    from hacaudit.algo.registry import parse_algorithms
    from hacaudit.config import TrainConfig, with_settings
    from hacaudit.runs import sweep

    _check_sweep_options(seeds, jobs, engine, address)
    names = parse_algorithms(algo)
    # without --env, a --config file keeps its env (else the default config's)
    cfg = config_from_flags(config, env, preset=preset,
                            steps=steps, max_wall=max_wall, eval_episodes=eval_episodes)
    runs = sweep.plan_runs(cfg, names, range(seed_start, seed_start + seeds), out_dir)
    # every run's settings, checked before anything starts
    checked = [with_settings(TrainConfig.from_json(r.config_json), settings) for r in runs]
    runs = [dataclasses.replace(r, config_json=c.to_json()) for r, c in zip(runs, checked)]
    run.make_env(checked[0]).close()
    if engine is Engine.ray:
        _import_ray()
    err.print(f"sweep: {len(runs)} runs into {out_dir} ({engine.value}, {jobs} at a time)",
              markup=False, highlight=False)
    try:
        results = sweep.run_sweep(runs, jobs=jobs, engine=engine.value, address=address, on_result=_said)
        interrupted = False
    except sweep.SweepInterrupted as e:
        results, interrupted = e.results, True
    rows = summary_rows([r.folder for r in runs], {r.name: r.status for r in results})
    failed = [r for r in results if not r.ok]
    if fmt is Format.json:
        sys.stdout.write(json.dumps({"schema": "hacaudit.sweep/1", "runs": rows,
                                     "failed": [r.name for r in failed]}, allow_nan=False) + "\n")
    else:
        _print_table(rows)
        out.print(f"{len(results) - len(failed)} of {len(results)} runs finished"
                  + (f"; failed: {', '.join(r.name for r in failed)}" if failed else ""))
        out.print(f"next: hacaudit curves {out_dir} --out {out_dir}/curves.png")
    if interrupted:
        err.print("interrupted: each running run saved its state; rerun the same command to go on",
                  markup=False, highlight=False)
        raise typer.Exit(EXIT_INTERRUPTED)
    if failed:
        raise typer.Exit(EXIT_CHECK_FAILED)


def _check_sweep_options(seeds: int, jobs: int, engine: Engine, address: str | None) -> None:
    from hacaudit.errors import ConfigError

    if seeds <= 0:
        raise ConfigError(f"--seeds must be positive, not {seeds}")
    if jobs <= 0:
        raise ConfigError(f"--jobs must be positive, not {jobs}")
    if address and engine is not Engine.ray:
        raise ConfigError("--address is for --engine ray")


def _import_ray() -> None:
    from hacaudit.errors import ConfigError

    try:
        import ray  # noqa: F401
    except ImportError:
        raise ConfigError('--engine ray needs Ray: pip install "hacaudit[ray]"') from None


def _said(result) -> None:
    """One line on stderr as each run ends."""
    line = f"{result.name}: {result.status}" + (f" ({result.wall_s:.0f} s)" if result.wall_s else "")
    if result.message and result.status != "skipped":
        line += f": {result.message}"
    say(err, line)


def _print_table(rows: list[dict]) -> None:
    from rich.table import Table

    t = Table(box=None, pad_edge=False)
    for h in ("algorithm", "seed", "status", "stop", "env steps", "solved at", "train s", "return", "reach"):
        t.add_column(h, justify="left" if h in ("algorithm", "status", "stop") else "right", no_wrap=True)
    for r in rows:
        stop = "unreadable log" if r.get("error") else r.get("stop") or "—"
        t.add_row(r.get("algorithm") or r["run"], _fmt(r.get("seed"), "d"), r["status"], stop,
                  _fmt(r.get("env_steps"), ","),
                  _fmt(r.get("solved_at_step"), ","), _fmt(r.get("train_wall_s"), ".1f"),
                  _fmt(r.get("final_return"), ".2f"), _fmt(r.get("final_reach"), ".1%"))
    from rich.console import Console

    # at least 120 columns, so that a pipe or a log file gets whole numbers
    Console(width=max(out.width, 120), highlight=False).print(t)
    for r in rows:
        if r.get("error"):
            say(err, f"{r['run']}: its log cannot be read: {r['error']}")


@exit_codes
def curves_cmd(
    paths: list[Path] = typer.Argument(..., help="Run folders, logs inside them, or folders holding run folders (a sweep's --out)."),
    out_path: Path | None = typer.Option(None, "--out", help="Write the figure (PNG) here; needs matplotlib: pip install \"hacaudit\\[plots]\"."),
    fmt: Format = typer.Option(Format.text, "--format", help="text (a summary table) or json (every number of the curves)."),
    points: int = typer.Option(200, help="Grid points along the env-step axis."),
) -> None:
    """Learning curves from the training logs: mean and spread of evaluation return per algorithm.

    Each screen and full evaluation in a run's train.mcap is a point (a confirming
    evaluation judges the same weights on other episodes). A solved run stays at the
    return of its solving evaluation; an unsolved run ends where it stopped.

    Example: hacaudit curves runs/mc --out curves.png

    Example: hacaudit curves runs/mc/*/train.mcap --format json > curves.json
    """
    from hacaudit.audit.results.curves import CARRY_RULE, curves_json, learning_curves, plot_curves
    from hacaudit.audit.results.runs import find_runs, summarize_run
    from hacaudit.errors import ConfigError, LogError

    if points < 2:
        raise ConfigError(f"--points must be at least 2, not {points}")
    if out_path is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ConfigError('--out needs matplotlib: pip install "hacaudit[plots]"') from None
    folders = find_runs(paths)
    if not folders:
        raise LogError(f"no run folders (with a train.mcap) in {', '.join(map(str, paths))}")
    envs = learning_curves([summarize_run(f) for f in folders], points)
    if out_path is not None:
        plot_curves(envs, out_path)
    if fmt is Format.json:
        sys.stdout.write(json.dumps(curves_json(envs), allow_nan=False) + "\n")
        return
    for e in envs:
        out.print(f"{e.env_id} (solved at {e.solved_return:g})", style="bold")
        for c in e.curves:
            last = c.mean[~_isnan(c.mean)]
            out.print(f"  {c.algorithm}: {c.runs} runs, {c.solved} solved, "
                        f"mean return at {int(c.steps[-1]):,} steps: "
                        f"{_fmt(float(last[-1]) if len(last) else None, '.2f')}")
    out.print(f"carried forward: {CARRY_RULE}")
    if out_path is not None:
        out.print(f"figure: {out_path}")


def _isnan(a):
    import numpy as np

    return np.isnan(a)
