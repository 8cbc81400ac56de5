"""A live progress bar fed by the run's events (an EventSink)."""

from __future__ import annotations

import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hacaudit.events import EpisodeSummary, EvalResult, Mode


class ProgressSink:
    """Shows episodes, env steps/s, last return, goal-reach rate and teacher share.

    The bar appears with the first event, so a command can make the bar of a later phase
    (the final evaluation) before the first phase has ended.
    """

    def __init__(self, total: int, description: str, *, per_episode: bool = False,
                 console: Console | None = None):
        """``total`` env steps, or episodes when ``per_episode``."""
        self.console = console or Console(stderr=True)
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[stats]}"),
            TimeElapsedColumn(),
            console=self.console,
            transient=False,
        )
        self.description, self.total = description, total
        self.task = None
        self.per_episode = per_episode
        self.start = 0.0
        self.steps = 0
        self.episodes = 0
        self.teacher = 0
        self.eval_line = ""

    def emit(self, event) -> None:
        if self.task is None:
            self.task = self.progress.add_task(self.description, total=self.total, stats="")
            self.start = time.perf_counter()
            self.progress.start()
        if isinstance(event, EpisodeSummary):
            self.episodes += 1
            self.steps += event.length
            self.teacher += event.teacher_steps
            rate = self.steps / max(time.perf_counter() - self.start, 1e-9)
            reach = event.goals_reached / max(event.goals, 1)
            share = self.teacher / max(self.steps, 1)
            stats = (
                f"ep {self.episodes}  {rate:,.0f} steps/s  return {event.episode_return:7.1f}  "
                f"reach {reach:4.0%}"
            )
            if event.mode == Mode.TRAIN:
                stats += f"  teacher {share:4.0%}"
            done = self.episodes if self.per_episode else self.steps
            self.progress.update(self.task, completed=done, stats=stats + self.eval_line)
        elif isinstance(event, EvalResult):
            which = "confirm" if event.confirmation else "eval"
            self.eval_line = f"  | {which} {event.mean_return:.1f}, reach {event.mean_reach_rate:.0%}"

    def close(self) -> None:
        if self.task is not None:
            self.progress.stop()
