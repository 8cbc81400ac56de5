"""TensorBoard scalars of a run, for dashboards that live there. MCAP stays the source of truth.

:class:`TensorBoardSink` is an :class:`~hacaudit.events.EventSink`: hand it to
``hacaudit.runs.train(watchers=...)`` and it writes, on the training env-step clock,

* per training episode: ``train/episode_return``, ``train/episode_length``,
  ``train/goal_reach_rate`` (all goals), ``train/agent_goal_reach_rate`` (the
  agent's own goals, teacher windows left out) and ``train/teacher_share``
  (share of the episode's steps acted by the teacher);
* per round of updates at level L (0 bottom, 1 top): ``levelL/critic_loss``,
  ``levelL/actor_loss``, ``levelL/q_mean``, ``levelL/q_min``, ``levelL/q_max``;
* per evaluation: ``eval/mean_return``, ``eval/std_return``, ``eval/reach_rate``,
  ``eval/episodes``, at the training step of the weights evaluated.

It needs the ``tensorboard`` package (``pip install "hacaudit[tensorboard]"``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from hacaudit.errors import ConfigError
from hacaudit.events import Actor, EpisodeSummary, EvalResult, GoalOutcome, Mode, TrainMetrics

INSTALL_HINT = 'pip install "hacaudit[tensorboard]" (or pip install tensorboard)'


def tensorboard_available() -> bool:
    return importlib.util.find_spec("tensorboard") is not None


class TensorBoardSink:
    """Writes the usual training scalars into a TensorBoard log folder."""

    def __init__(self, logdir: str | Path) -> None:
        if not tensorboard_available():
            raise ConfigError(f"TensorBoard logging needs the tensorboard package: {INSTALL_HINT}")
        self.logdir = Path(logdir)
        if self.logdir.exists() and not self.logdir.is_dir():
            raise ConfigError(f"the TensorBoard folder {self.logdir} exists and is not a folder")
        self._writer = None  # made at the first event, so a run that fails early writes nothing
        self._agent_goals = 0
        self._agent_reached = 0

    @property
    def writer(self):
        if self._writer is None:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(log_dir=str(self.logdir))
        return self._writer

    def emit(self, event) -> None:
        if not isinstance(event, (GoalOutcome, EpisodeSummary, TrainMetrics, EvalResult)):
            return
        w = self.writer
        if isinstance(event, GoalOutcome):
            if event.proposer == Actor.AGENT:
                self._agent_goals += 1
                self._agent_reached += int(event.reached)
        elif isinstance(event, EpisodeSummary):
            if event.mode != Mode.TRAIN:
                self._agent_goals = self._agent_reached = 0
                return
            s = event.step
            w.add_scalar("train/episode_return", event.episode_return, s)
            w.add_scalar("train/episode_length", event.length, s)
            if event.goals:
                w.add_scalar("train/goal_reach_rate", event.goals_reached / event.goals, s)
            if self._agent_goals:
                w.add_scalar("train/agent_goal_reach_rate", self._agent_reached / self._agent_goals, s)
            if event.length:
                w.add_scalar("train/teacher_share", event.teacher_steps / event.length, s)
            self._agent_goals = self._agent_reached = 0
        elif isinstance(event, TrainMetrics):
            s, p = event.step, f"level{event.level}"
            w.add_scalar(f"{p}/critic_loss", event.critic_loss, s)
            w.add_scalar(f"{p}/actor_loss", event.actor_loss, s)
            w.add_scalar(f"{p}/q_mean", event.q_mean, s)
            w.add_scalar(f"{p}/q_min", event.q_min, s)
            w.add_scalar(f"{p}/q_max", event.q_max, s)
        elif isinstance(event, EvalResult) and event.confirmation:
            # the same weights as the full evaluation at this step, on other episodes
            w.add_scalar("eval_confirm/mean_return", event.mean_return, event.train_steps)
            w.add_scalar("eval_confirm/reach_rate", event.mean_reach_rate, event.train_steps)
        elif isinstance(event, EvalResult):
            s = event.train_steps
            w.add_scalar("eval/mean_return", event.mean_return, s)
            w.add_scalar("eval/std_return", event.std_return, s)
            w.add_scalar("eval/reach_rate", event.mean_reach_rate, s)
            if event.nontrivial_goals:  # goals not satisfied at proposal (schema 1.3)
                w.add_scalar("eval/nontrivial_reach_rate", event.nontrivial_reach_rate, s)
            if event.goals:
                w.add_scalar("eval/nontrivial_share", event.nontrivial_share, s)
            for k in (2, 3):  # plan reliability, where the evaluation made plans (schema 1.4)
                if len(event.plan_goals_evaluated) >= k and event.plan_goals_evaluated[k - 1]:
                    w.add_scalar(f"eval/reliability_k{k}", event.reliability(k), s)
            w.add_scalar("eval/episodes", event.episodes, s)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.flush()
            self._writer.close()
            self._writer = None
