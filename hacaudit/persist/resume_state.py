"""Resume states: all a training run needs to go on exactly where it was.

``hacaudit train`` writes ``resume.pt`` into the run folder every
``resume_every_episodes`` episodes, at an episode boundary (after learning and
evaluation), atomically. It holds the config, both levels' networks and
optimisers, both replay buffers, the trainer's counters and every random
generator's state, and ``log_events``: how many events ``train.mcap`` held when
it was saved (the log is synced first, so the file never lacks one of them).

``hacaudit train --resume RUN`` (:func:`hacaudit.runs.resume`) loads it, keeps the
first ``log_events`` events of the log, and trains on. Training is deterministic
for a seed, so the resumed run writes the same events an uninterrupted one would.

Like a checkpoint, the file holds only tensors, numbers, strings, lists and
dicts, and is loaded with ``torch.load(weights_only=True)``: it never unpickles code.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hacaudit.algo.progress import load_trainer_state, trainer_state
from hacaudit.config import TrainConfig
from hacaudit.persist.checkpoint import CheckpointError, atomic_save, safe_load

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
        "buffers": {name: _tensors(buf.state_dict()) for name, buf in _buffers(agent).items()},
        "trainer": trainer_state(trainer),
        "log_events": int(log_events),
    }


def _buffers(agent) -> dict:
    """Every replay buffer of the agent by name: both levels', and their demonstration buffers."""
    out = {}
    for level, learner in (("top", agent.top), ("bottom", agent.bottom)):
        out[level] = learner.buffer
        if getattr(learner, "demos", None) is not None:
            out[f"{level}_demos"] = learner.demos
    return out


def _tensors(state: dict) -> dict:
    return {k: v if isinstance(v, int) else torch.from_numpy(v) for k, v in state.items()}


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
        buffers = _buffers(agent)
        if set(buffers) != set(state["buffers"]):
            raise ValueError(f"the state holds buffers {sorted(state['buffers'])}, the run has {sorted(buffers)}")
        for name, buf in buffers.items():
            buf.load_state_dict(state["buffers"][name])
        load_trainer_state(trainer, state["trainer"])
    except (KeyError, ValueError, RuntimeError, TypeError) as e:
        raise CheckpointError(f"the resume state does not fit this run: {type(e).__name__}: {e}") from None
