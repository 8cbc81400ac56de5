"""Sweeps: many training runs (algorithms x seeds), one process each, on a pool or on Ray.

Each run is trained in a child process of its own (:mod:`hacaudit.runs.sweep_worker`:
one torch thread, one BLAS thread), writing into its own folder ``OUT/<env>-<algorithm>-s<seed>/``:
``config.json`` (the exact config asked for), ``train.mcap``, ``checkpoint.pt``,
``eval.mcap`` and ``train.out`` (what the child printed: warnings). The child
tells its outcome, an error included, as data (a small JSON file).

* **local** engine: at most ``jobs`` children at a time, started by a thread pool.
* **ray** engine: one Ray task per run (``num_cpus=1``), on a local Ray cluster
  started for the sweep, or on a running cluster at ``address``. The task starts
  the same child process on whichever node runs it, so the output folder must be
  on storage every node sees.

A run is skipped when its folder already holds a finished run of the same config
(:mod:`hacaudit.audit.runs` defines "finished"); a finished run of a different
config is a conflict, reported and left alone, unless only its budget differs: a run
that ended on its budget (env steps or wall time) and is asked for a larger one trains
on from its resume state (``hacaudit train --resume RUN --steps N``; its earlier outputs
are kept in ``RUN/ended-at-STEP/``), and where that cannot be done it is reported as failed
and left as it was. A run that was killed or
interrupted, and left a resume state of the same config, is continued from it
(and started over if that cannot be done). A run that fails is reported with its
error (or, if its process died, its exit status and the last line it printed);
the others go on.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from hacaudit.algo.registry import algorithm_name, check_algorithm, with_algorithm
from hacaudit.audit.runs import same_config, summarize_run
from hacaudit.config import BUDGET_FIELDS, TrainConfig
from hacaudit.errors import ConfigError, LogError
from hacaudit.run_files import TRAIN_LOG
from hacaudit.runs.folders import env_slug
from hacaudit.runs.sweep_worker import CONFIG_FILE

ENGINES = ("local", "ray")
OUTPUT_FILE = "train.out"

#: Child processes get one thread for every math library, not only torch.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep."""

    name: str  #: the folder name: <env>-<algorithm>-s<seed>
    algorithm: str
    seed: int
    folder: Path
    config_json: str  #: the full config the run trains with


@dataclass(frozen=True)
class RunResult:
    """What became of one run."""

    name: str
    status: str  #: "done" (trained now), "skipped" (finished before), "failed" or "conflict"
    message: str = ""  #: why, for failed and conflicting runs; "resumed" for a run continued from its resume state
    wall_s: float = 0.0  #: wall time of the child process (0 when skipped)
    error: str = ""  #: the class of the error a failed run raised (e.g. "ConfigError"), "" if none

    @property
    def ok(self) -> bool:
        return self.status in ("done", "skipped")


def plan_runs(base: TrainConfig, algorithms: Sequence[str], seeds: Sequence[int], out: Path) -> list[SweepRun]:
    """Every (algorithm, seed) run of a sweep, algorithm-major, each config checked now.

    A bad setting raises a ConfigError here, before anything runs.
    """
    if not seeds:
        raise ConfigError("a sweep needs at least one seed")
    runs = []
    for name in algorithms:
        for seed in seeds:
            cfg = dataclasses.replace(with_algorithm(base, name), seed=seed)
            check_algorithm(cfg, name)
            folder_name = f"{env_slug(cfg.env.env_id)}-{algorithm_name(cfg)}-s{seed}"
            runs.append(SweepRun(folder_name, name, seed, Path(out) / folder_name, cfg.to_json()))
    return runs


def run_state(run: SweepRun) -> tuple[str, str]:
    """``("finished" | "todo" | "raise" | "conflict", why)`` for a run, from its folder's logs
    ("raise": a finished run asked for a larger budget than the one it ended on)."""
    if not (run.folder / TRAIN_LOG).is_file():
        return "todo", "not run yet"
    try:
        s = summarize_run(run.folder)
    except LogError as e:
        return "todo", f"unreadable log ({e})"
    if not s.finished:
        return "todo", "not finished"
    if same_config(run.config_json, s.config_json):
        return "finished", s.ended.reason if s.ended else ""
    if same_but_budget(run.config_json, s.config_json):
        logged, asked = json.loads(s.config_json), json.loads(run.config_json)
        key = BUDGET_FIELDS.get(s.ended.reason)
        if key is not None and asked[key] > logged[key]:
            return "raise", f"budget raised from {logged[key]:,} to {asked[key]:,} ({key})"
    return "conflict", (f"{run.folder} holds a finished run of another config; "
                        "use another sweep folder or remove this one")


def same_but_budget(requested_json: str, logged_json: str) -> bool:
    """Whether a logged config is the requested one but for its budget (env steps, wall time)."""
    logged = json.loads(logged_json)
    asked = json.loads(requested_json)
    return same_config(requested_json, json.dumps({**logged, **{k: asked[k] for k in BUDGET_FIELDS.values()}}))


def worker_command(folder: Path, mode: str, result: Path) -> list[str]:
    """The child process of one run: train the folder's config.json (``mode`` "train") or resume it."""
    return [sys.executable, "-m", "hacaudit.runs.sweep_worker", str(folder), mode, str(result)]


def resumable(run: SweepRun) -> bool:
    """Whether the run's folder holds a log and a resume state of the run's own config
    (but for its budget, which the resume then takes from the run's config)."""
    from hacaudit.errors import CheckpointError
    from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state

    if not (run.folder / TRAIN_LOG).is_file():
        return False
    try:
        cfg, _ = load_resume_state(run.folder / RESUME_STATE)
    except CheckpointError:
        return False
    return same_but_budget(run.config_json, cfg.to_json())


def execute(run: SweepRun, raising: bool = False) -> RunResult:
    """Train one run in a child process, waiting for it. Safe to call in a Ray task.

    ``raising``: the run is a finished one whose budget is raised (:func:`run_state`'s "raise"),
    which is never started over."""
    run.folder.mkdir(parents=True, exist_ok=True)
    (run.folder / CONFIG_FILE).write_text(run.config_json + "\n", encoding="utf-8")
    t0 = time.perf_counter()
    resumed = resumable(run)
    outcome = _child(run.folder, "resume") if resumed else None
    if raising and outcome is None:
        outcome = {"status": "failed", "error": "ConfigError",
                   "message": "no resume state of this run to train it on from; remove the folder to train it anew"}
    if not raising and (outcome is None or outcome["status"] != "done"):
        # not resumable, or the resume was refused: start over (a finished run is never replaced)
        resumed, outcome = False, _child(run.folder, "train")
    wall = time.perf_counter() - t0
    if outcome["status"] == "done":
        return RunResult(run.name, "done", "resumed" if resumed else "", wall)
    return RunResult(run.name, "failed", outcome["message"], wall, error=outcome["error"])


def _child(folder: Path, mode: str) -> dict:
    """Run the worker in a child process; its outcome (the worker's JSON, or how the process died)."""
    env = {**os.environ, **ONE_THREAD}
    with tempfile.TemporaryDirectory(prefix="hacaudit-sweep-") as tmp:
        result = Path(tmp) / "result.json"
        with open(folder / OUTPUT_FILE, "ab" if mode == "resume" else "wb") as out:
            code = subprocess.call(worker_command(folder, mode, result), stdout=out, stderr=subprocess.STDOUT,
                                   env=env, stdin=subprocess.DEVNULL)
        try:
            return json.loads(result.read_text(encoding="utf-8"))
        except (OSError, ValueError):  # the process died before it could tell
            return {"status": "failed", "error": "",
                    "message": f"exit {code}: {_last_line(folder / OUTPUT_FILE)}"}


def _last_line(path: Path) -> str:
    try:
        lines = [ln.strip() for ln in path.read_text(encoding="utf-8", errors="replace").splitlines()]
    except OSError:
        return "no output"
    return ([ln for ln in lines if ln] or ["no output"])[-1]


def run_sweep(
    runs: Sequence[SweepRun],
    *,
    jobs: int = 1,
    engine: str = "local",
    address: str | None = None,
    on_result: Callable[[RunResult], None] | None = None,
) -> list[RunResult]:
    """Run every run that is not finished yet; results in the order of ``runs``."""
    if engine not in ENGINES:
        raise ConfigError(f"the engine must be one of {', '.join(ENGINES)}, not {engine!r}")
    if jobs <= 0:
        raise ConfigError(f"the number of jobs at a time must be positive, not {jobs}")
    if address and engine != "ray":
        raise ConfigError("a cluster address is for the ray engine")
    results: dict[str, RunResult] = {}

    def report(r: RunResult) -> None:
        results[r.name] = r
        if on_result is not None:
            on_result(r)

    todo = []
    for run in runs:
        state, why = run_state(run)
        if state == "finished":
            report(RunResult(run.name, "skipped", why))
        elif state == "conflict":
            report(RunResult(run.name, "conflict", why))
        else:
            todo.append((run, state == "raise"))
    if todo:
        if engine == "ray":
            _run_on_ray(todo, jobs, address, report)
        else:
            _run_locally(todo, jobs, report)
    return [results[r.name] for r in runs]


def _run_locally(runs: Sequence[tuple[SweepRun, bool]], jobs: int, report: Callable[[RunResult], None]) -> None:
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(execute, r, raising): r for r, raising in runs}
        for f in as_completed(futures):
            run = futures[f]
            try:
                report(f.result())
            except Exception as e:  # could not even start the child (e.g. a disk full)
                report(RunResult(run.name, "failed", f"{type(e).__name__}: {e}"))


def _run_on_ray(runs: Sequence[tuple[SweepRun, bool]], jobs: int, address: str | None,
                report: Callable[[RunResult], None]) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError('the ray engine needs Ray: pip install "hacaudit[ray]"') from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address:
        ray.init(address=address, log_to_driver=False)
    else:  # a local cluster for this sweep, sized to jobs
        ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(execute)
        pending = {task.remote(r, raising): r for r, raising in runs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                run = pending.pop(ref)
                try:
                    report(ray.get(ref))
                except Exception as e:  # the task or its worker died
                    first = (str(e).strip().splitlines() or [type(e).__name__])[0]
                    report(RunResult(run.name, "failed", f"ray: {first}"))
    finally:
        ray.shutdown()
