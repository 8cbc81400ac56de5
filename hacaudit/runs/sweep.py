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
(:mod:`hacaudit.audit.results.runs` defines "finished"); a finished run of a different
config is a conflict, reported and left alone, unless only its budget differs: a run
that ended on its budget (env steps or wall time) and is asked for a larger one trains
on from its resume state (``hacaudit train --resume RUN --steps N``; its earlier outputs
are kept in ``RUN/ended-at-STEP/``), and where that cannot be done it is reported as failed
and left as it was. A run that was killed or
interrupted, and left a resume state of the same config, is continued from it; where
that resume fails, the run is reported as failed and its folder left as it was. A run is
started over only when its folder holds no resume state to go on from. A folder holding an
unfinished run of another config, or a log that cannot be read, is a conflict. A run that
fails is reported with its error (or, if its process died, its exit status and the last
line it printed); the others go on.

**Interruption** (:mod:`hacaudit.runs.sweep_children`). Each child runs in a session of its
own, so a Ctrl-C (SIGINT) reaches the sweep only; a SIGTERM stops the sweep the same way.
The sweep then starts no further run, hands each running child one SIGINT (it finishes its
log and saves its resume state, as ``hacaudit train`` does on Ctrl-C), waits for them, and
raises :class:`SweepInterrupted`; rerunning the same sweep goes on. A child whose sweep
dies without a word (SIGKILL) stops the same way on its own
(:mod:`hacaudit.runs.sweep_worker`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from hacaudit.algo.registry import algorithm_name, check_algorithm, with_algorithm
from hacaudit.audit.results.runs import same_config, summarize_run
from hacaudit.config import BUDGET_FIELDS, TrainConfig
from hacaudit.errors import ConfigError, LogError
from hacaudit.run_files import TRAIN_LOG
from hacaudit.runs.folders import env_slug
from hacaudit.runs.stopping import stop_on_signals
from hacaudit.runs.sweep_children import CHILDREN, NOT_STARTED, run_child
from hacaudit.runs.sweep_worker import CONFIG_FILE

ENGINES = ("local", "ray")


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
        return "conflict", f"{run.folder / TRAIN_LOG} cannot be read ({e}); remove it to train the run anew"
    if not s.finished:
        if same_but_budget(run.config_json, s.config_json):
            return "todo", "not finished"
        return "conflict", (f"{run.folder} holds an unfinished run of another config; "
                            "use another sweep folder or remove this one")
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
    if resumed:  # a failed resume is reported, never followed by a start over: it would lose the run
        outcome = run_child(run.folder, "resume")
    elif raising:
        outcome = {"status": "failed", "error": "ConfigError",
                   "message": "no resume state of this run to train it on from; remove the folder to train it anew"}
    else:  # nothing to go on from (a finished run is never here: it is skipped or a conflict)
        outcome = run_child(run.folder, "train")
    wall = time.perf_counter() - t0
    if outcome["status"] == "done":
        return RunResult(run.name, "done", "resumed" if resumed else "", wall)
    return RunResult(run.name, "failed", outcome["message"], wall, error=outcome["error"])


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C, after its running children saved their state."""

    def __init__(self, results: Sequence[RunResult]):
        super().__init__("sweep interrupted")
        self.results = list(results)  #: what became of each run, in the sweep's order (interrupted: "failed")


def run_sweep(
    runs: Sequence[SweepRun],
    *,
    jobs: int = 1,
    engine: str = "local",
    address: str | None = None,
    on_result: Callable[[RunResult], None] | None = None,
) -> list[RunResult]:
    """Run every run that is not finished yet; results in the order of ``runs``.

    A Ctrl-C stops it as the module says, raising :class:`SweepInterrupted` with the results.
    """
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
    CHILDREN.stopping.clear()
    try:
        with stop_on_signals():
            if todo and engine == "ray":
                _run_on_ray(todo, jobs, address, report)
            elif todo:
                _run_locally(todo, jobs, report)
    except KeyboardInterrupt:
        for run in runs:
            if run.name not in results:
                report(RunResult(run.name, "failed", NOT_STARTED["message"]))
        raise SweepInterrupted([results[r.name] for r in runs]) from None
    return [results[r.name] for r in runs]


def _run_locally(runs: Sequence[tuple[SweepRun, bool]], jobs: int, report: Callable[[RunResult], None]) -> None:
    pool = ThreadPoolExecutor(max_workers=jobs)
    futures = {pool.submit(execute, r, raising): r for r, raising in runs}

    def collect(f) -> None:
        try:
            report(f.result())
        except Exception as e:  # could not even start the child (e.g. a disk full)
            report(RunResult(futures[f].name, "failed", f"{type(e).__name__}: {e}"))

    try:
        for f in as_completed(futures):
            collect(f)
    except KeyboardInterrupt:  # only this thread sees it: stop the children, keep what they say
        CHILDREN.interrupt()
        pool.shutdown(wait=True, cancel_futures=True)
        for f in futures:
            if f.done() and not f.cancelled():
                collect(f)
        raise
    pool.shutdown()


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
    except KeyboardInterrupt:  # a cancelled task hands its child one SIGINT (_Children.wait)
        for ref in pending:
            ray.cancel(ref)
        for ref, run in pending.items():
            try:
                report(ray.get(ref))
            except Exception:
                report(RunResult(run.name, "failed", "interrupted"))
        raise
    finally:
        ray.shutdown()
