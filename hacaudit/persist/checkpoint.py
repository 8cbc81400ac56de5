"""Checkpoints: the networks and the config, loadable with ``torch.load(weights_only=True)``.

A checkpoint holds what acting, planning and evaluating need: both levels' actors
and critics, the config and the spaces' bounds. The optimisers, target networks
and replay buffers, which only training needs, are in the run's resume state
(:mod:`hacaudit.persist.resume_state`). A checkpoint holds only tensors, numbers, strings, lists
and dicts, so loading one never unpickles code.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

import torch

from hacaudit.config import TrainConfig
from hacaudit.errors import CheckpointError, RecordingError

FORMAT = "hacaudit-checkpoint"
VERSION = 1


def save_checkpoint(path: Path, cfg: TrainConfig, agent, progress) -> None:
    """Write atomically: a killed process leaves the previous checkpoint, never half of one."""
    path = Path(path)
    prog = asdict(progress)
    prog.pop("last_eval", None)
    state = {
        "format": FORMAT,
        "version": VERSION,
        "config_json": cfg.to_json(),
        "agent": agent.state_dict(training=False),  # resume.pt holds the optimisers and targets
        # the spaces' bounds, so the agent can be rebuilt without its env (hacaudit explain)
        "shapes": {
            "obs_low": agent.obs_low.tolist(),
            "obs_high": agent.obs_high.tolist(),
            "act_low": agent.act_low.tolist(),
            "act_high": agent.act_high.tolist(),
        },
        "progress": {k: v for k, v in prog.items() if v is not None},
    }
    atomic_save(path, state, "checkpoint")


def atomic_save(path: Path, state: dict, what: str) -> None:
    """``torch.save`` to a temporary file, then rename: a kill leaves the old file, never half."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as e:  # torch reports a failed write as a RuntimeError
        tmp.unlink(missing_ok=True)
        why = getattr(e, "strerror", None) or "the write was cut short"
        raise RecordingError(f"writing the {what} {path} failed: {why} (is the disk full?)") from None


def _why_not_loadable(error: Exception) -> str:
    """torch's reason in a few words. Its own message for a file that is not tensors advises
    loading it with ``weights_only=False``, which would run code from the file: not repeated."""
    text = str(error).strip()
    if "weights_only" in text or "Weights only load failed" in text:
        return "not a file of tensors that hacaudit wrote (torch.save of a checkpoint)"
    return text.splitlines()[0] if text else type(error).__name__


def safe_load(path: Path, fmt: str, version: int, required: tuple[str, ...], what: str) -> dict:
    """A ``torch.load(weights_only=True)`` of a hacaudit file, checked for format and version."""
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds; all mean "not loadable safely"
        raise CheckpointError(f"{path} is not a hacaudit {what}: {_why_not_loadable(e)}") from None
    if not isinstance(state, dict) or state.get("format") != fmt:
        raise CheckpointError(f"{path} is not a hacaudit {what}")
    if state.get("version") != version:
        raise CheckpointError(f"{path} has {what} version {state.get('version')}; this hacaudit reads {version}")
    missing = [k for k in required if k not in state]
    if missing:
        raise CheckpointError(f"{path} is an incomplete hacaudit {what} (no {', '.join(missing)})")
    return state


def load_checkpoint(path: Path) -> tuple[TrainConfig, dict]:
    """The config and the state of a checkpoint (weights only; no code is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    state = safe_load(path, FORMAT, VERSION, ("config_json", "agent", "shapes", "progress"), "checkpoint")
    return TrainConfig.from_json(state["config_json"]), state
