"""Evaluating a checkpoint: deterministic episodes, recorded with a plan at every step."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from hacaudit.algo.evaluate import evaluate
from hacaudit.errors import ConfigError
from hacaudit.events import EvalResult, EventSink, FanOut
from hacaudit.persist.checkpoint import load_checkpoint
from hacaudit.runs.folders import check_outputs
from hacaudit.runs.setup import build_agent, make_env, run_started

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
        sink.emit(run_started(cfg, "eval", env))
        result = evaluate(agent, env, cfg, episodes=episodes, train_steps=int(state["progress"]["env_steps"]),
                          sink=sink, plans=plans)
        sink.emit(result)
    finally:
        sink.close()
    return result
