"""Putting a run together: env, agent, teacher, recorder, trainer, checkpoint, evaluation.

This is the library behind ``hacaudit train`` and ``hacaudit eval``; the
command layer only parses options and prints.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

import numpy as np
import torch

from hacaudit import numerics
from hacaudit.agent.factory import make_agent
from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.algo.evaluate import evaluate
from hacaudit.algo.hac import trainer_for
from hacaudit.algo.hac_general import HACGeneral, TrainProgress
from hacaudit.checkpoint import load_checkpoint, save_checkpoint
from hacaudit.config import TrainConfig, config_for_env
from hacaudit.errors import ConfigError, LogError, NonFiniteError, OutputExistsError, RecordingError
from hacaudit.events import EvalResult, EventSink, FanOut, RunEnded, RunStarted
from hacaudit.resume import (
    RESUME_STATE,
    load_resume_state,
    restore,
    resume_state,
    save_resume_state,
)
from hacaudit.teachers import make_teacher

TRAIN_LOG = "train.mcap"
EVAL_LOG = "eval.mcap"
CHECKPOINT = "checkpoint.pt"


def make_env(cfg: TrainConfig):
    """The gymnasium env of ``cfg``, or a ConfigError that says why not.

    ``cfg.env.entry_point`` ("module:factory"), when set, is called with
    ``env_kwargs`` instead of ``gymnasium.make(env_id, **env_kwargs)``.
    """
    import gymnasium as gym

    spec = cfg.env
    if spec.entry_point:
        from hacaudit.envs.entry_points import load_object

        factory = load_object(spec.entry_point, "env entry point")
        if not callable(factory):
            raise ConfigError(f"env entry point {spec.entry_point!r} is not callable")
        try:
            env = factory(**spec.env_kwargs)
        except Exception as e:  # a user's factory: any failure is a configuration problem
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            raise ConfigError(
                f"env entry point {spec.entry_point!r} failed: {type(e).__name__}: {first}"
            ) from None
        name = spec.entry_point
        if not (hasattr(env, "reset") and hasattr(env, "step")):
            raise ConfigError(f"env entry point {name!r} returned {type(env).__name__}, not an env")
    else:
        name = spec.env_id
        try:
            env = gym.make(spec.env_id, **spec.env_kwargs)
        except gym.error.Error as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ConfigError(f"cannot make env {spec.env_id!r}: {first}") from None
        except TypeError as e:  # an unknown keyword in env_kwargs
            raise ConfigError(f"cannot make env {spec.env_id!r} with env_kwargs {spec.env_kwargs}: {e}") from None
    obs_space = getattr(env, "observation_space", None)
    act_space = getattr(env, "action_space", None)
    if not isinstance(obs_space, gym.spaces.Box) or not isinstance(act_space, gym.spaces.Box):
        raise ConfigError(
            f"env {name!r} must have Box observation and action spaces, not "
            f"{type(obs_space).__name__} and {type(act_space).__name__}"
        )
    if len(obs_space.shape) != 1 or len(act_space.shape) != 1:
        raise ConfigError(
            f"env {name!r} must have 1-D observations and actions, not shapes "
            f"{obs_space.shape} and {act_space.shape}"
        )
    n_obs = obs_space.shape[0]
    if spec.goal_dims and (max(spec.goal_dims) >= n_obs or min(spec.goal_dims) < 0):
        raise ConfigError(f"goal_dims {spec.goal_dims} do not fit the {n_obs}-dim observation")
    return env


def prepare(cfg: TrainConfig, warn: Callable[[str], None] | None = None):
    """Env, evaluation env, teacher and the completed config of a training run.

    The teacher is tried once on a first observation, so that a bad one fails
    here, in one line, rather than in the middle of training. Where the env has
    no full goal space in ``cfg``, it is derived (:mod:`hacaudit.envs.derive`),
    ``warn`` is told so in one line, and the returned config holds the result.
    """
    from hacaudit.envs.derive import complete_spec

    env = make_env(cfg)
    teacher = make_teacher(cfg.teacher, cfg.env.env_id, env, warn) if cfg.teacher_enabled else None
    if teacher is not None:
        check_teacher(teacher, cfg.teacher, make_env(cfg), cfg.seed)
    if not cfg.env.complete:
        d = complete_spec(cfg.env, lambda: make_env(cfg), H=cfg.hac.H, seed=cfg.seed,
                          teacher=teacher, reduce_fraction=cfg.hac.reduce_fraction)
        cfg = replace(cfg, env=d.spec)
        message = d.warning()
        if message and warn is not None:
            warn(message)
    eval_env = make_env(cfg)
    return cfg, env, eval_env, teacher


def check_teacher(teacher, name: str, env, seed: int = 0) -> None:
    """Call ``teacher`` on one observation of ``env``; a ConfigError if its action does not fit."""
    obs, _ = env.reset(seed=seed)
    try:
        action = np.asarray(teacher(np.asarray(obs, dtype=np.float64)), dtype=np.float64)
    except Exception as e:  # a user's teacher: any failure is a configuration problem
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise ConfigError(f"teacher {name!r} failed on a first observation: {type(e).__name__}: {first}") from None
    shape = env.action_space.shape
    if action.size != int(np.prod(shape)):
        raise ConfigError(
            f"teacher {name!r} returned an action of shape {action.shape}; the env's actions have shape {shape}"
        )
    if not np.all(np.isfinite(action)):
        raise ConfigError(f"teacher {name!r} returned a non-finite action {action.tolist()}")
    close = getattr(env, "close", None)
    if close is not None:
        close()


def starting_config(env_id: str, entry_point: str = "", teacher: str | None = None,
                    warn: Callable[[str], None] | None = None) -> TrainConfig:
    """The configuration a run of this env starts from: the built-in one, else a derived one.

    For an env without a built-in spec the goal space is derived as training
    would derive it (from the observation space and a seeded rollout), so the
    result is a complete starting file; its teacher is "none" unless given.
    """
    from hacaudit.envs.registry import spec_for
    from hacaudit.envs.spec import EnvSpec

    spec = EnvSpec(env_id=env_id or entry_point, entry_point=entry_point) if entry_point else spec_for(env_id)
    builtin = spec.complete
    cfg = replace(config_for_env(spec), teacher=teacher or ("heuristic" if builtin else "none"))
    if not builtin:
        cfg = prepare(cfg, warn)[0]
    return cfg


def _stderr_warning(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def build_agent(cfg: TrainConfig, env) -> HierarchicalAgent:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(3)[2])
    return make_agent(cfg, env.observation_space.low, env.observation_space.high,
                      env.action_space.low, env.action_space.high, rng)


def package_versions() -> dict[str, str]:
    out = {}
    for name in ("hacaudit", "torch", "gymnasium", "numpy", "mcap", "protobuf"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    out["numerics"] = numerics.describe()
    out["cpu"] = numerics.cpu_model()
    return out


def run_started(cfg: TrainConfig, kind: str) -> RunStarted:
    return RunStarted(
        step=0, kind=kind, config_json=cfg.to_json(), seed=cfg.seed, versions=package_versions(),
        wall_time_unix=time.time(), env_id=cfg.env.env_id, goal_dims=tuple(cfg.env.goal_dims),
        thresholds=np.asarray(cfg.env.thresholds, dtype=np.float64),
    )


def check_outputs(paths: list[Path], overwrite: bool) -> None:
    if overwrite:
        return
    for p in paths:
        if p.exists():
            raise OutputExistsError(f"{p} exists; pass --overwrite to replace it")


@dataclass
class TrainOutcome:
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


def train(
    cfg: TrainConfig,
    out_dir: Path,
    *,
    record: bool = True,
    overwrite: bool = False,
    final_eval: bool = True,
    watchers: tuple[EventSink, ...] = (),
    warn: Callable[[str], None] | None = _stderr_warning,
) -> TrainOutcome:
    """Train into ``out_dir`` (train.mcap, checkpoint.pt, resume.pt, eval.mcap).

    Ctrl-C stops training between env steps; the log is finished and a
    checkpoint saved all the same. An env without a full goal space in ``cfg``
    gets a derived one (said through ``warn``; the log and checkpoint hold it).
    Every ``cfg.resume_every_episodes`` episodes a resume state is saved, from
    which :func:`resume` continues the run if it is killed.
    """
    from hacaudit.recording import open_recorder

    torch.set_num_threads(cfg.torch_threads)
    out_dir = Path(out_dir)
    train_log, ckpt, eval_log = out_dir / TRAIN_LOG, out_dir / CHECKPOINT, out_dir / EVAL_LOG
    cfg, env, eval_env, teacher = prepare(cfg, warn)
    check_outputs([train_log, ckpt, eval_log, out_dir / RESUME_STATE], overwrite)
    _make_folder(out_dir)
    (out_dir / RESUME_STATE).unlink(missing_ok=True)  # only with overwrite: a stale one must not be resumed

    t0 = time.perf_counter()
    agent = build_agent(cfg, env)
    recorder = open_recorder(train_log, overwrite=overwrite) if record else None
    trainer = trainer_for(cfg)(cfg, agent, env, eval_env, teacher, FanOut(recorder, *watchers), clock=time.perf_counter)
    trainer.sink.emit(run_started(cfg, "train"))
    return _train_to_end(cfg, trainer, recorder, out_dir, t0, final_eval=final_eval, watchers=watchers)


def resume(
    run_dir: Path,
    *,
    final_eval: bool = True,
    watchers: tuple[EventSink, ...] = (),
    warn: Callable[[str], None] | None = _stderr_warning,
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
    trainer = trainer_for(cfg)(cfg, agent, env, eval_env, teacher, FanOut(*watchers), clock=time.perf_counter)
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
    return _train_to_end(cfg, trainer, recorder, run_dir, t0, final_eval=final_eval, watchers=watchers)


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


def _finish_ended_run(run_dir: Path, ended: RunEnded, final_eval: bool,
                      watchers: tuple[EventSink, ...]) -> TrainOutcome:
    """A run whose training ended but whose final evaluation was cut off: evaluate only."""
    from hacaudit.algo.hac_general import TrainProgress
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
    result = None
    if final_eval:
        result = evaluate_checkpoint(run_dir / CHECKPOINT, eval_log, episodes=cfg.eval.episodes,
                                     overwrite=True, watchers=watchers)
    return TrainOutcome(progress=progress, train_log=run_dir / TRAIN_LOG, checkpoint=run_dir / CHECKPOINT,
                        eval_log=eval_log if result is not None else None, final_eval=result,
                        wall_s=time.perf_counter() - t0, interrupted=False, config=cfg, trained=False)


def _make_folder(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RecordingError(f"cannot create the run folder {path}: {e.strerror or e}") from None


def _train_to_end(cfg: TrainConfig, trainer: HACGeneral, recorder, out_dir: Path, t0: float, *,
                  final_eval: bool, watchers: tuple[EventSink, ...]) -> TrainOutcome:
    """Train, save the checkpoint, close the log with RunEnded, then evaluate (if asked)."""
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
    interrupted = trainer.progress.stop_reason == "interrupted"
    result = None
    eval_log = out_dir / EVAL_LOG
    if final_eval and not interrupted:
        result = evaluate_checkpoint(ckpt, eval_log, episodes=cfg.eval.episodes, overwrite=True,
                                     record=record, watchers=watchers)
    return TrainOutcome(
        progress=trainer.progress, train_log=out_dir / TRAIN_LOG if record else None, checkpoint=ckpt,
        eval_log=eval_log if (record and result is not None) else None, final_eval=result,
        wall_s=time.perf_counter() - t0, interrupted=interrupted, config=cfg, fault=fault,
    )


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


HELD_OUT_SEEDS = 2**31  #: training's env reset seeds all lie below this


def evaluate_checkpoint(
    checkpoint: Path,
    out: Path | None,
    *,
    episodes: int = 100,
    overwrite: bool = False,
    record: bool = True,
    plans: bool = True,
    watchers: tuple[EventSink, ...] = (),
    seed_offset: int | None = None,
) -> EvalResult:
    """Deterministic evaluation of a checkpoint, recorded with a plan at every step.

    Episode i resets the env with seed ``seed_offset + i`` (default: the config's
    ``eval.seed_offset``). Training draws its reset seeds below 2**31, so an offset of at
    least :data:`HELD_OUT_SEEDS` evaluates on seeds that training can never have met.
    """
    from hacaudit.recording import open_recorder

    if episodes <= 0:
        raise ConfigError("episodes must be positive")
    if seed_offset is not None and seed_offset < 0:
        raise ConfigError(f"the seed offset must not be negative, not {seed_offset}")
    cfg, state = load_checkpoint(checkpoint)
    if seed_offset is not None:
        cfg = replace(cfg, eval=replace(cfg.eval, seed_offset=seed_offset))
    torch.set_num_threads(cfg.torch_threads)
    if record and out is not None:
        check_outputs([Path(out)], overwrite)
    env = make_env(cfg)
    agent = build_agent(cfg, env)
    agent.load_state_dict(state["agent"])
    sinks: list[EventSink] = list(watchers)
    if record and out is not None:
        sinks.insert(0, open_recorder(Path(out), overwrite=overwrite))
    sink = FanOut(*sinks)
    try:
        sink.emit(run_started(cfg, "eval"))
        result = evaluate(agent, env, cfg, episodes=episodes, train_steps=int(state["progress"]["env_steps"]),
                          sink=sink, plans=plans)
        sink.emit(result)
    finally:
        sink.close()
    return result


def new_run_dir(root: Path, cfg: TrainConfig) -> Path:
    """A fresh folder under ``root`` named after the env, the teacher, the seed and the time."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    env = re.sub(r"[^a-z0-9_]+", "_", cfg.env.env_id.split("-")[0].lower()).strip("_") or "env"
    teacher = "hac" if cfg.algo == "hac" else "teacher" if cfg.teacher_enabled else "noteacher"
    base = Path(root) / f"{env}-{teacher}-s{cfg.seed}-{stamp}"
    path, i = base, 1
    while path.exists():
        i += 1
        path = Path(f"{base}-{i}")
    return path
