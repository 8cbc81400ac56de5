"""Resuming a killed or interrupted run from its resume state (:mod:`hacaudit.persist.resume_state`)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from hacaudit import numerics
from hacaudit.algo.progress import TrainProgress
from hacaudit.algo.registry import trainer_class
from hacaudit.config import BUDGET_FIELDS, TrainConfig
from hacaudit.errors import ConfigError, LogError
from hacaudit.events import EvalResult, EventSink, FanOut, RunEnded, RunStarted
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.persist.resume_state import (
    RESUME_STATE,
    load_resume_state,
    restore,
    save_resume_state,
)
from hacaudit.run_files import (
    CHECKPOINT,
    EVAL_LOG,
    EVAL_PROBE_LOG,
    HELD_OUT_LOG,
    TRAIN_LOG,
    ended_at,
)
from hacaudit.runs.setup import build_agent, prepare
from hacaudit.runs.training import (
    FinalEval,
    TrainOutcome,
    as_final_eval,
    stderr_warning,
    train_to_end,
)


@dataclass(frozen=True)
class Budget:
    """A new training budget for a resumed run (``hacaudit train --resume RUN --steps N``);
    None keeps the run's own."""

    max_env_steps: int | None = None
    max_wall_s: float | None = None

    def changes(self, cfg: TrainConfig) -> bool:
        return ((self.max_env_steps is not None and self.max_env_steps != cfg.max_env_steps)
                or (self.max_wall_s is not None and self.max_wall_s != cfg.max_wall_s))

    def apply(self, cfg: TrainConfig, state: dict, ended: RunEnded | None) -> TrainConfig:
        """``cfg`` with this budget; a ConfigError if it leaves nothing to train from ``state``
        or would stop the run where it ``ended`` again."""
        prog = state["trainer"]["progress"]
        at_step, at_wall = int(prog["env_steps"]), float(state["trainer"]["wall_s"])
        steps = cfg.max_env_steps if self.max_env_steps is None else self.max_env_steps
        wall = cfg.max_wall_s if self.max_wall_s is None else self.max_wall_s
        new = dataclasses.replace(cfg, max_env_steps=steps, max_wall_s=wall)
        if ended is not None:
            spent = BUDGET_FIELDS.get(ended.reason)
            if spent is None:
                raise ConfigError(f"the run ended {ended.reason} at env step {ended.step:,}; "
                                  "a larger budget would end it at the same place")
            if getattr(new, spent) <= getattr(cfg, spent):
                flag = {"max_env_steps": "--steps", "max_wall_s": "--max-wall"}[spent]
                raise ConfigError(f"the run ended on its {ended.reason} budget at env step {ended.step:,}; "
                                  f"give a larger {flag} to train it further")
        if steps <= at_step:
            raise ConfigError(f"the run's last resume state is at env step {at_step:,}: a budget of "
                              f"{steps:,} env steps leaves nothing to train")
        if wall <= at_wall:
            raise ConfigError(f"the run's last resume state is at {at_wall:,.0f} s of training: a budget "
                              f"of {wall:,.0f} s leaves nothing to train")
        if at_step >= cfg.max_env_steps:
            raise ConfigError(f"the run's last resume state was saved at the end of its budget "
                              f"({at_step:,} env steps), after an episode the budget cut short: a run "
                              "with a larger budget has no such point to go on from")
        return new


def raise_budget(run_dir: Path, ended: RunEnded) -> Path:
    """Move the outputs of the run that ended in ``run_dir`` into its subfolder
    ``ended-at-STEP/`` (a run folder of its own, as it was), before the run trains on.

    The resumed run's train.mcap keeps the events before the resume state from the
    moved log; its checkpoint and final evaluations are written anew. Nothing written is lost.
    """
    keep = run_dir / ended_at(ended.step)
    if keep.exists():
        raise ConfigError(f"{keep} exists: move it away to raise this run's budget again")
    keep.mkdir()
    for name in (TRAIN_LOG, CHECKPOINT, EVAL_LOG, HELD_OUT_LOG, EVAL_PROBE_LOG):
        if (run_dir / name).exists():
            os.replace(run_dir / name, keep / name)
    return keep


def resume(
    run_dir: Path,
    *,
    budget: Budget | None = None,
    final_eval: bool | FinalEval = True,
    watchers: tuple[EventSink, ...] = (),
    warn: Callable[[str], None] | None = stderr_warning,
) -> TrainOutcome:
    """Continue the killed or interrupted run in ``run_dir`` from its last resume state.

    The first ``log_events`` events of train.mcap (those from before the resume
    state) are kept, copied chunk by chunk without decoding, in a new file that then takes the old one's place
    atomically; training goes on from there, writing what an uninterrupted run
    would have written. A metadata record ``hacaudit.resumed`` in the log says
    where the run was resumed.

    With a ``budget``, the run goes on to that budget instead of its own: a run that
    ended on its budget (env steps or wall time) trains on as a run started with the
    new budget would have (the budget changes nothing before it is spent), from its
    last resume state. Its earlier outputs are moved, whole, into the run's subfolder
    ``ended-at-STEP/`` (:func:`raise_budget`), and the log's RunStarted says the new budget.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir} is not a run folder")
    cfg, state = load_resume_state(run_dir / RESUME_STATE)
    torch.set_num_threads(cfg.torch_threads)
    train_log = run_dir / TRAIN_LOG
    n_events = int(state["log_events"])
    ended = _run_ended(train_log) if n_events >= 0 else None
    raised = budget is not None and budget.changes(cfg)
    if raised:
        cfg = budget.apply(cfg, state, ended)
    elif ended is not None:
        return _finish_ended_run(run_dir, ended, final_eval, watchers)
    cfg, env, eval_env, teacher = prepare(cfg, warn)
    if warn is not None and n_events >= 0:
        _warn_other_numerics(train_log, warn)

    t0 = time.perf_counter()
    agent = build_agent(cfg, env)
    trainer = trainer_class(cfg)(cfg, agent, env, eval_env, teacher, FanOut(*watchers), clock=time.perf_counter)
    restore(trainer, state)
    recorder, kept = None, None
    if n_events >= 0:
        recorder, kept = _continue_log(run_dir, n_events, trainer.progress, cfg if raised else None, ended)
    if raised:  # the new budget holds from here, should the run be killed again
        save_resume_state(run_dir / RESUME_STATE, {**state, "config_json": cfg.to_json()})
    trainer.sink = FanOut(recorder, *watchers)
    outcome = train_to_end(cfg, trainer, recorder, run_dir, t0, final_eval=final_eval, watchers=watchers)
    outcome.kept_outputs = kept
    return outcome


def _continue_log(run_dir: Path, n_events: int, progress: TrainProgress, raised: TrainConfig | None,
                  ended: RunEnded | None):
    """The recorder of the resumed run (a new train.mcap that starts with the first ``n_events``
    events of the old one, which it replaces atomically), and the folder the run's earlier
    outputs were moved into (None if they were not).

    ``raised``: the config of a raised budget, which the new log's RunStarted then says; if
    the run had ended, its outputs are first moved into ``ended-at-STEP/`` (put back should
    the new log fail to start).
    """
    from hacaudit.recording import LogReader, open_recorder
    from hacaudit.recording.format import RESUMED_METADATA

    train_log = run_dir / TRAIN_LOG
    kept_log, new_start, moved = train_log, None, None
    if raised is not None:
        if ended is not None:
            moved = raise_budget(run_dir, ended)
            kept_log = moved / TRAIN_LOG
        first = next(iter(LogReader(kept_log).events(RunStarted)))
        new_start = dataclasses.replace(first, config_json=raised.to_json())
    fresh = train_log.with_name(train_log.name + ".resuming")
    recorder = None
    try:  # copied chunk by chunk (hacaudit.recording.prefix), or decoded for a new RunStarted
        recorder = open_recorder(fresh, overwrite=True, keep_from=(kept_log, n_events), new_start=new_start)
        budget = {} if raised is None else {"max_env_steps": raised.max_env_steps, "max_wall_s": raised.max_wall_s}
        recorder.add_metadata(RESUMED_METADATA, {
            "at_step": progress.env_steps, "at_episode": progress.episodes,
            "events_kept": n_events, "wall_time_unix": time.time(), **budget})
        recorder.sync()
    except BaseException:
        if recorder is not None:
            recorder.close()
        fresh.unlink(missing_ok=True)
        if moved is not None:
            _put_back(moved, run_dir)
        raise
    os.replace(fresh, train_log)  # the writer's open file follows the rename
    return recorder, moved


def _put_back(moved: Path, run_dir: Path) -> None:
    for f in moved.iterdir():
        os.replace(f, run_dir / f.name)
    moved.rmdir()


def _warn_other_numerics(train_log: Path, warn: Callable[[str], None]) -> None:
    """Say so where the run started in the other numerics mode than this process runs: it goes
    on, but its continuation is not the bits an unbroken run would have given."""
    from hacaudit.recording import LogReader

    started = next(iter(LogReader(train_log).events(RunStarted)), None)
    if started is None or "numerics" not in started.versions:
        return
    was = numerics.mode_of(started.versions["numerics"])
    if was != numerics.MODE:
        warn(f"the run started in the {was} numerics and goes on in the {numerics.MODE} mode: its steps from here "
             f"are not those an unbroken run would take (resume with --numerics {was} for those)")


def _run_ended(train_log: Path) -> RunEnded | None:
    """How the run of ``train_log`` ended; None if it was killed or interrupted (resumable).

    A LogError if the log is missing, unreadable or not a training log.
    """
    from hacaudit.recording import LogReader

    if not train_log.is_file():
        raise LogError(f"{train_log} is missing: there is no log to continue")
    reader = LogReader(train_log)
    if reader.kind != "train":
        raise LogError(f"{train_log} is a {reader.kind or 'non-training'} log, not a training log")
    ended = next(iter(reader.events(RunEnded)), None)
    if ended is None or ended.reason == "interrupted":
        return None
    if ended.reason == "non-finite":
        raise ConfigError(f"the run in {train_log.parent} stopped on a fault at env step {ended.step:,} "
                          f"({ended.message}); resuming would meet it again")
    return ended


def _finish_ended_run(run_dir: Path, ended: RunEnded, final_eval: bool | FinalEval,
                      watchers: tuple[EventSink, ...]) -> TrainOutcome:
    """A run whose training ended but whose final evaluation was cut off: evaluate only."""
    from hacaudit.recording import LogReader

    eval_log = run_dir / EVAL_LOG
    t0 = time.perf_counter()
    cfg, state = load_checkpoint(run_dir / CHECKPOINT)
    prog = state["progress"]
    progress = TrainProgress(env_steps=int(prog["env_steps"]), episodes=int(prog["episodes"]),
                             solved_at_step=prog.get("solved_at_step"), stop_reason=str(prog["stop_reason"]))
    if eval_log.is_file():
        with contextlib.suppress(LogError):
            reader = LogReader(eval_log)
            done = next(iter(reader.events(EvalResult)), None) if not reader.truncated else None
            if done is not None:  # resuming a finished run is a no-op, so that "resume until done" ends
                return TrainOutcome(progress=progress, train_log=run_dir / TRAIN_LOG,
                                    checkpoint=run_dir / CHECKPOINT, eval_log=eval_log, final_eval=done,
                                    wall_s=0.0, interrupted=False, config=cfg, trained=False,
                                    complete=True)
    outcome = TrainOutcome(progress=progress, train_log=run_dir / TRAIN_LOG, checkpoint=run_dir / CHECKPOINT,
                           eval_log=None, final_eval=None, wall_s=0.0, interrupted=False, config=cfg,
                           trained=False)
    outcome = as_final_eval(final_eval).run(outcome, cfg, run_dir, record=True, watchers=watchers)
    outcome.wall_s = time.perf_counter() - t0
    return outcome
