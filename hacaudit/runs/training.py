"""Training a run into its folder, then its final evaluation.

``train`` builds the run (:mod:`hacaudit.runs.setup`), trains with the trainer
of ``cfg.algo`` (:mod:`hacaudit.algo.registry`), saves the checkpoint and, every
``cfg.resume_every_episodes`` episodes, a resume state (:mod:`hacaudit.persist`),
closes the log with RunEnded and evaluates the checkpoint into eval.mcap (and, with
``eval.held_out_episodes``, on held-out seeds into held_out.mcap; with
``eval.probe_samples``, probes it into eval.probe.mcap).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from hacaudit.algo.hac_general import HACGeneral
from hacaudit.algo.progress import TrainProgress
from hacaudit.algo.registry import trainer_class
from hacaudit.config import TrainConfig
from hacaudit.errors import NonFiniteError, RecordingError
from hacaudit.events import EvalResult, EventSink, FanOut, RunEnded
from hacaudit.persist.checkpoint import save_checkpoint
from hacaudit.persist.resume_state import RESUME_STATE, resume_state, save_resume_state
from hacaudit.run_files import CHECKPOINT, EVAL_LOG, EVAL_PROBE_LOG, HELD_OUT_LOG, TRAIN_LOG
from hacaudit.runs.evaluation import HELD_OUT_SEEDS, evaluate_checkpoint
from hacaudit.runs.folders import check_outputs, make_folder
from hacaudit.runs.setup import build_agent, prepare, run_started


@dataclass
class TrainOutcome:
    """What a training run (or a resumed one) did and wrote."""

    progress: TrainProgress
    train_log: Path | None
    checkpoint: Path
    eval_log: Path | None
    final_eval: EvalResult | None
    wall_s: float
    interrupted: bool
    config: TrainConfig | None = None  #: the config trained with (goal space completed)
    fault: str = ""  #: why training stopped on a fault (non-finite values), else ""
    trained: bool = True  #: False for a resumed run whose training had already ended
    complete: bool = False  #: a resumed run that had ended and been evaluated: nothing was done
    held_out_eval: EvalResult | None = None  #: the held-out evaluation (eval.held_out_episodes), if any
    held_out_log: Path | None = None  #: where it was recorded (held_out.mcap), if it was
    probe_log: Path | None = None  #: the probe of eval.mcap (eval.probe_samples), if one was written
    kept_outputs: Path | None = None  #: a raised budget: where the outputs of the run's earlier end were moved


@dataclass(frozen=True)
class FinalEval:
    """How a run's final evaluation is done, once training has ended without a fault or a stop."""

    enabled: bool = True  #: False: no final evaluation (the caller evaluates, or not at all)
    watchers: tuple[EventSink, ...] | None = None  #: its watchers (None: the training's)
    on_trained: Callable[[TrainOutcome], None] | None = None  #: told the outcome before it starts

    def run(self, outcome: TrainOutcome, cfg: TrainConfig, out_dir: Path, *, record: bool,
            watchers: tuple[EventSink, ...]) -> TrainOutcome:
        """``outcome`` with the evaluation of its checkpoint (into eval.mcap when ``record``)."""
        if self.on_trained is not None:
            self.on_trained(outcome)
        if not self.enabled or outcome.interrupted or outcome.fault:
            return outcome
        eval_log = out_dir / EVAL_LOG
        watchers = watchers if self.watchers is None else self.watchers
        result = evaluate_checkpoint(outcome.checkpoint, eval_log, episodes=cfg.eval.episodes, overwrite=True,
                                     record=record, watchers=watchers)
        outcome = replace(outcome, final_eval=result, eval_log=eval_log if record else None)
        if cfg.eval.held_out_episodes:  # no watchers: they follow the final evaluation
            held_log = out_dir / HELD_OUT_LOG
            held = evaluate_checkpoint(outcome.checkpoint, held_log, episodes=cfg.eval.held_out_episodes,
                                       overwrite=True, record=record, seed_offset=HELD_OUT_SEEDS)
            outcome = replace(outcome, held_out_eval=held, held_out_log=held_log if record else None)
        if cfg.eval.probe_samples and record:  # the audit's own probe, as `hacaudit probe` runs it
            from hacaudit.runs.probe import probe

            probed = probe(outcome.checkpoint, eval_log, samples=cfg.eval.probe_samples, seed=0, overwrite=True)
            outcome = replace(outcome, probe_log=probed.path)
        return outcome


def stderr_warning(message: str) -> None:
    """The default ``warn`` of a run: one line on stderr."""
    print(f"warning: {message}", file=sys.stderr)


def train(
    cfg: TrainConfig,
    out_dir: Path,
    *,
    record: bool = True,
    overwrite: bool = False,
    final_eval: bool | FinalEval = True,
    watchers: tuple[EventSink, ...] = (),
    warn: Callable[[str], None] | None = stderr_warning,
) -> TrainOutcome:
    """Train into ``out_dir`` (train.mcap, checkpoint.pt, resume.pt), then evaluate into eval.mcap.

    Ctrl-C stops training between env steps; the log is finished and a
    checkpoint saved all the same (and there is no final evaluation). An env
    without a full goal space in ``cfg`` gets a derived one (said through
    ``warn``; the log and checkpoint hold it). Every ``cfg.resume_every_episodes``
    episodes a resume state is saved, from which :func:`hacaudit.runs.resume`
    continues the run if it is killed. ``final_eval`` is True, False or a
    :class:`FinalEval` (its own watchers; a callback between training and evaluation).
    """
    from hacaudit.recording import open_recorder

    torch.set_num_threads(cfg.torch_threads)
    out_dir = Path(out_dir)
    train_log, ckpt, eval_log = out_dir / TRAIN_LOG, out_dir / CHECKPOINT, out_dir / EVAL_LOG
    cfg, env, eval_env, teacher = prepare(cfg, warn)
    # files only some runs write: with overwrite, a stale one must not be resumed (resume.pt)
    # nor read beside the new eval.mcap as if it were this run's
    optional = [out_dir / name for name in (RESUME_STATE, HELD_OUT_LOG, EVAL_PROBE_LOG)]
    check_outputs([train_log, ckpt, eval_log, *optional], overwrite)
    make_folder(out_dir)
    for stale in optional:
        stale.unlink(missing_ok=True)

    t0 = time.perf_counter()
    agent = build_agent(cfg, env)
    recorder = open_recorder(train_log, overwrite=overwrite) if record else None
    trainer = trainer_class(cfg)(cfg, agent, env, eval_env, teacher, FanOut(recorder, *watchers),
                                 clock=time.perf_counter)
    trainer.sink.emit(run_started(cfg, "train", env))
    return train_to_end(cfg, trainer, recorder, out_dir, t0, final_eval=final_eval, watchers=watchers)


def as_final_eval(final_eval: bool | FinalEval) -> FinalEval:
    return final_eval if isinstance(final_eval, FinalEval) else FinalEval(enabled=bool(final_eval))


def train_to_end(cfg: TrainConfig, trainer: HACGeneral, recorder, out_dir: Path, t0: float, *,
                 final_eval: bool | FinalEval, watchers: tuple[EventSink, ...]) -> TrainOutcome:
    """Train, save the checkpoint, close the log with RunEnded, then the final evaluation."""
    record = recorder is not None
    ckpt = out_dir / CHECKPOINT
    every = cfg.resume_every_episodes

    def save_resume(tr: HACGeneral) -> None:
        if every and tr.progress.episodes % every == 0:
            n_events = recorder.sync() if record else -1
            save_resume_state(out_dir / RESUME_STATE, resume_state(cfg, tr, n_events))

    trainer.on_boundary = save_resume
    sink = trainer.sink
    fault = ""
    try:
        with _stop_on_sigint(trainer):
            try:
                trainer.train()
            except NonFiniteError as e:
                trainer.progress.stop_reason, fault = "non-finite", str(e)
            except RecordingError:
                # The log could not be written (disk full...): keep the weights if the disk allows.
                with contextlib.suppress(RecordingError):
                    save_checkpoint(ckpt, cfg, trainer.agent, trainer.progress)
                raise
        save_checkpoint(ckpt, cfg, trainer.agent, trainer.progress)
        p = trainer.progress
        sink.emit(RunEnded(step=p.env_steps, reason=p.stop_reason, message=fault, episodes=p.episodes,
                           solved_at_step=-1 if p.solved_at_step is None else p.solved_at_step,
                           wall_s=trainer.wall_s))
    except BaseException:
        with contextlib.suppress(RecordingError):  # the first error is the one to report
            sink.close()
        raise
    sink.close()
    outcome = TrainOutcome(
        progress=trainer.progress, train_log=out_dir / TRAIN_LOG if record else None, checkpoint=ckpt,
        eval_log=None, final_eval=None, wall_s=time.perf_counter() - t0,
        interrupted=trainer.progress.stop_reason == "interrupted", config=cfg, fault=fault,
    )
    outcome = as_final_eval(final_eval).run(outcome, cfg, out_dir, record=record, watchers=watchers)
    outcome.wall_s = time.perf_counter() - t0
    return outcome


@contextlib.contextmanager
def _stop_on_sigint(trainer: HACGeneral):
    """Ctrl-C asks the trainer to stop before its next env step, so nothing is cut mid-write."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request_stop(signum, frame):
        trainer.stop_requested = True

    previous = signal.signal(signal.SIGINT, request_stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
