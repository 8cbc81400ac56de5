"""Putting a run together: env, agent, teacher, recorder, trainer, checkpoint, evaluation.

This is the library behind ``hacaudit train`` and ``hacaudit eval``; the
command layer only parses options and prints.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import torch

from hacaudit.agent.hierarchy import HierarchicalAgent
from hacaudit.algo.evaluate import evaluate
from hacaudit.algo.hac_general import HACGeneral, TrainProgress
from hacaudit.checkpoint import load_checkpoint, save_checkpoint
from hacaudit.config import TrainConfig
from hacaudit.errors import ConfigError, OutputExistsError
from hacaudit.events import EvalResult, EventSink, FanOut, RunStarted
from hacaudit.teachers import make_teacher

TRAIN_LOG = "train.mcap"
EVAL_LOG = "eval.mcap"
CHECKPOINT = "checkpoint.pt"


def make_env(cfg: TrainConfig):
    """The gymnasium env of ``cfg``, or a ConfigError that says why not."""
    import gymnasium as gym

    try:
        env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
    except gym.error.Error as e:
        raise ConfigError(f"cannot make env {cfg.env.env_id!r}: {e}") from None
    if not isinstance(env.observation_space, gym.spaces.Box) or not isinstance(env.action_space, gym.spaces.Box):
        raise ConfigError(f"env {cfg.env.env_id!r} must have Box observation and action spaces")
    n_obs = env.observation_space.shape[0]
    if max(cfg.env.goal_dims) >= n_obs or min(cfg.env.goal_dims) < 0:
        raise ConfigError(f"goal_dims {cfg.env.goal_dims} do not fit the {n_obs}-dim observation")
    return env


def build_agent(cfg: TrainConfig, env) -> HierarchicalAgent:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(3)[2])
    return HierarchicalAgent(
        cfg.env, cfg.hac, env.observation_space.low, env.observation_space.high,
        env.action_space.low, env.action_space.high, rng,
    )


def package_versions() -> dict[str, str]:
    out = {}
    for name in ("hacaudit", "torch", "gymnasium", "numpy", "mcap", "protobuf"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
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


def train(
    cfg: TrainConfig,
    out_dir: Path,
    *,
    record: bool = True,
    overwrite: bool = False,
    final_eval: bool = True,
    watchers: tuple[EventSink, ...] = (),
) -> TrainOutcome:
    """Train into ``out_dir`` (train.mcap, checkpoint.pt, eval.mcap).

    Ctrl-C stops training between env steps; the log is finished and a
    checkpoint saved all the same.
    """
    from hacaudit.recording import McapRecorder

    torch.set_num_threads(cfg.torch_threads)
    out_dir = Path(out_dir)
    train_log, ckpt, eval_log = out_dir / TRAIN_LOG, out_dir / CHECKPOINT, out_dir / EVAL_LOG
    env = make_env(cfg)
    eval_env = make_env(cfg)
    teacher = make_teacher(cfg.teacher, cfg.env.env_id, env)
    check_outputs([train_log, ckpt, eval_log], overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    agent = build_agent(cfg, env)
    sinks: list[EventSink] = list(watchers)
    if record:
        sinks.insert(0, McapRecorder(train_log, overwrite=overwrite))
    sink = FanOut(*sinks)
    trainer = HACGeneral(cfg, agent, env, eval_env, teacher, sink, clock=time.perf_counter)
    try:
        sink.emit(run_started(cfg, "train"))
        with _stop_on_sigint(trainer):
            trainer.train()
        save_checkpoint(ckpt, cfg, agent, trainer.progress)
    finally:
        sink.close()
    interrupted = trainer.progress.stop_reason == "interrupted"
    result = None
    if final_eval and not interrupted:
        result = evaluate_checkpoint(ckpt, eval_log, episodes=cfg.eval.episodes, overwrite=True,
                                     record=record, watchers=watchers)
    return TrainOutcome(
        progress=trainer.progress, train_log=train_log if record else None, checkpoint=ckpt,
        eval_log=eval_log if (record and result is not None) else None, final_eval=result,
        wall_s=time.perf_counter() - t0, interrupted=interrupted,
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


def evaluate_checkpoint(
    checkpoint: Path,
    out: Path | None,
    *,
    episodes: int = 100,
    overwrite: bool = False,
    record: bool = True,
    plans: bool = True,
    watchers: tuple[EventSink, ...] = (),
) -> EvalResult:
    """Deterministic evaluation of a checkpoint, recorded with a plan at every step."""
    from hacaudit.recording import McapRecorder

    if episodes <= 0:
        raise ConfigError("episodes must be positive")
    cfg, state = load_checkpoint(checkpoint)
    torch.set_num_threads(cfg.torch_threads)
    if record and out is not None:
        check_outputs([Path(out)], overwrite)
    env = make_env(cfg)
    agent = build_agent(cfg, env)
    agent.load_state_dict(state["agent"])
    sinks: list[EventSink] = list(watchers)
    if record and out is not None:
        sinks.insert(0, McapRecorder(Path(out), overwrite=overwrite))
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
    env = cfg.env.env_id.split("-")[0].lower()
    teacher = "teacher" if cfg.teacher_enabled else "noteacher"
    base = Path(root) / f"{env}-{teacher}-s{cfg.seed}-{stamp}"
    path, i = base, 1
    while path.exists():
        i += 1
        path = Path(f"{base}-{i}")
    return path
