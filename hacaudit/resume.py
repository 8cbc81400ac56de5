"""Resume states: all a training run needs to go on exactly where it was.

``hacaudit train`` writes ``resume.pt`` into the run folder every
``resume_every_episodes`` episodes, at an episode boundary (after learning and
evaluation), atomically. It holds the config, both levels' networks and
optimisers, both replay buffers, the trainer's counters and every random
generator's state, and ``log_events``: how many events ``train.mcap`` held when
it was saved (the log is synced first, so the file never lacks one of them).

``hacaudit train --resume RUN`` (:func:`hacaudit.run.resume`) loads it, keeps the
first ``log_events`` events of the log, and trains on. Training is deterministic
for a seed, so the resumed run writes the same events an uninterrupted one would.

Like a checkpoint, the file holds only tensors, numbers, strings, lists and
dicts, and is loaded with ``torch.load(weights_only=True)``: it never unpickles code.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hacaudit.checkpoint import CheckpointError, atomic_save, safe_load
from hacaudit.config import TrainConfig

RESUME_STATE = "resume.pt"
FORMAT = "hacaudit-resume"
VERSION = 1


def resume_state(cfg: TrainConfig, trainer, log_events: int) -> dict:
    """The state of ``trainer`` (a :class:`~hacaudit.algo.hac_general.HACGeneral`) at a boundary."""
    agent = trainer.agent
    return {
        "format": FORMAT,
        "version": VERSION,
        "config_json": cfg.to_json(),
        "agent": agent.state_dict(),
        "buffers": {
            name: {k: torch.from_numpy(v) if not isinstance(v, int) else v
                   for k, v in learner.buffer.state_dict().items()}
            for name, learner in (("top", agent.top), ("bottom", agent.bottom))
        },
        "trainer": trainer.state_dict(),
        "log_events": int(log_events),
    }


def save_resume_state(path: Path, state: dict) -> None:
    """Write atomically: a kill leaves the previous resume state, never half of one."""
    atomic_save(path, state, "resume state")


def load_resume_state(path: Path) -> tuple[TrainConfig, dict]:
    """The config and state of a resume file (weights only; no code is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no resume state {path}: the run stopped before its first one was saved, "
                              "or resume_every_episodes was 0")
    state = safe_load(path, FORMAT, VERSION, ("config_json", "agent", "buffers", "trainer", "log_events"),
                      "resume state")
    return TrainConfig.from_json(state["config_json"]), state


def restore(trainer, state: dict) -> None:
    """Put ``state`` back into a freshly built trainer and its agent."""
    agent = trainer.agent
    try:
        agent.load_state_dict(state["agent"])
        agent.top.buffer.load_state_dict(state["buffers"]["top"])
        agent.bottom.buffer.load_state_dict(state["buffers"]["bottom"])
        trainer.load_state_dict(state["trainer"])
    except (KeyError, ValueError, RuntimeError, TypeError) as e:
        raise CheckpointError(f"the resume state does not fit this run: {type(e).__name__}: {e}") from None
