"""Resuming a killed or interrupted run from its resume state (:mod:`hacaudit.persist.resume_state`)."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

import torch

from hacaudit.algo.progress import TrainProgress
from hacaudit.algo.registry import trainer_class
from hacaudit.errors import ConfigError, LogError
from hacaudit.events import EvalResult, EventSink, FanOut, RunEnded
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.persist.resume_state import RESUME_STATE, load_resume_state, restore
from hacaudit.run_files import CHECKPOINT, EVAL_LOG, TRAIN_LOG
from hacaudit.runs.setup import build_agent, prepare
from hacaudit.runs.training import (
    FinalEval,
    TrainOutcome,
    as_final_eval,
    stderr_warning,
    train_to_end,
)


def resume(
    run_dir: Path,
    *,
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
    """
    from hacaudit.recording import open_recorder

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir} is not a run folder")
    cfg, state = load_resume_state(run_dir / RESUME_STATE)
    torch.set_num_threads(cfg.torch_threads)
    train_log = run_dir / TRAIN_LOG
    n_events = int(state["log_events"])
    ended = _run_ended(train_log) if n_events >= 0 else None
    if ended is not None:
        return _finish_ended_run(run_dir, ended, final_eval, watchers)
    cfg, env, eval_env, teacher = prepare(cfg, warn)

    t0 = time.perf_counter()
    agent = build_agent(cfg, env)
    trainer = trainer_class(cfg)(cfg, agent, env, eval_env, teacher, FanOut(*watchers), clock=time.perf_counter)
    restore(trainer, state)
    recorder = None
    if n_events >= 0:
        fresh = train_log.with_name(train_log.name + ".resuming")
        try:  # the kept events are copied chunk by chunk (hacaudit.recording.prefix)
            recorder = open_recorder(fresh, overwrite=True, keep_from=(train_log, n_events))
        except BaseException:
            fresh.unlink(missing_ok=True)
            raise
        try:
            recorder.add_metadata("hacaudit.resumed", {
                "at_step": trainer.progress.env_steps, "at_episode": trainer.progress.episodes,
                "events_kept": n_events, "wall_time_unix": time.time()})
            recorder.sync()
        except BaseException:
            recorder.close()
            fresh.unlink(missing_ok=True)
            raise
        os.replace(fresh, train_log)  # the writer's open file follows the rename
    trainer.sink = FanOut(recorder, *watchers)
    return train_to_end(cfg, trainer, recorder, run_dir, t0, final_eval=final_eval, watchers=watchers)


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
