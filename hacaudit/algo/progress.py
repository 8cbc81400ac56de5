"""The counters of a training run, and what a trainer adds to a resume state."""

from __future__ import annotations

from dataclasses import dataclass

from hacaudit.events import EvalResult


@dataclass
class TrainProgress:
    """Counters of a training run (all that a resume would need besides the weights)."""

    env_steps: int = 0
    episodes: int = 0
    solved_at_step: int | None = None
    last_eval: EvalResult | None = None
    stop_reason: str = ""
    confirmations: int = 0  #: confirming evaluations run so far (each sees its own episodes)


def trainer_state(trainer) -> dict:
    """What ``trainer`` (a HACGeneral) adds to its agent's state for an exact resume: the
    counters and every random generator (the algorithm's, the env seeds', the replay
    sampling's and the learners' noise generators)."""
    p, agent = trainer.progress, trainer.agent
    return {
        "progress": {"env_steps": p.env_steps, "episodes": p.episodes,
                     "solved_at_step": -1 if p.solved_at_step is None else p.solved_at_step,
                     "confirmations": p.confirmations},
        "wall_s": trainer.wall_s,
        "rng": trainer.rng.bit_generator.state,
        "env_rng": trainer.env_rng.bit_generator.state,
        "replay_rng": {"top": agent.top.buffer.rng.bit_generator.state,
                       "bottom": agent.bottom.buffer.rng.bit_generator.state},
        "learner_rng": {"top": agent.top.generator_state(), "bottom": agent.bottom.generator_state()},
    }


def load_trainer_state(trainer, state: dict) -> None:
    """Undo :func:`trainer_state` (the agent's weights and buffers are loaded separately)."""
    prog, agent = state["progress"], trainer.agent
    trainer.progress = TrainProgress(
        env_steps=int(prog["env_steps"]), episodes=int(prog["episodes"]),
        solved_at_step=None if int(prog["solved_at_step"]) < 0 else int(prog["solved_at_step"]),
        confirmations=int(prog.get("confirmations", 0)),  # absent from states saved before it
    )
    trainer.set_wall_s(float(state["wall_s"]))
    trainer.rng.bit_generator.state = state["rng"]
    trainer.env_rng.bit_generator.state = state["env_rng"]
    agent.top.buffer.rng.bit_generator.state = state["replay_rng"]["top"]
    agent.bottom.buffer.rng.bit_generator.state = state["replay_rng"]["bottom"]
    agent.top.set_generator_state(state["learner_rng"]["top"])
    agent.bottom.set_generator_state(state["learner_rng"]["bottom"])
