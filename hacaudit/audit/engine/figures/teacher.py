"""The teacher's share of env steps, over the whole log and per tenth of its step range.

An episode counts in the tenth of the log's step range that holds its midpoint. 24
bytes per episode (its end step, length and teacher steps).
"""

from __future__ import annotations

from array import array

import numpy as np

from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, json_at
from hacaudit.audit.engine.intervals import ClusterSums
from hacaudit.audit.engine.report import Share, TeacherDecile, TeacherReport
from hacaudit.audit.engine.tables import Section, Table, est_share, fmt_pct, interval_words, pct


def deciles(ends: np.ndarray, lengths: np.ndarray, teacher: np.ndarray) -> tuple[TeacherDecile, ...]:
    """Teacher steps / env steps per tenth of the step range (episodes by their midpoint)."""
    if ends.size == 0:
        return ()
    starts = ends - lengths
    lo, hi = int(starts.min()), int(ends.max())
    span = max(hi - lo, 1)
    idx = np.clip((((starts + ends) / 2.0 - lo) / span * 10).astype(np.int64), 0, 9)
    steps = np.bincount(idx, weights=lengths, minlength=10)
    teach = np.bincount(idx, weights=teacher, minlength=10)
    edges = [lo + round(span * i / 10) for i in range(11)]
    return tuple(TeacherDecile(i, edges[i], edges[i + 1], Share.of(int(teach[i]), int(steps[i])))
                 for i in range(10))


class Teacher:
    """Accumulator of :class:`~hacaudit.audit.engine.report.TeacherReport`."""

    name = "teacher"
    gates = ()
    verdicts = ()
    compared = (Compared("teacher share of env steps", lambda doc: json_at(doc, "teacher", "teacher", "share"),
                         "plain"),)

    @staticmethod
    def sentence(doc: dict) -> str | None:
        if not isinstance(doc.get("teacher"), dict):
            return None
        s = json_at(doc, "teacher", "teacher", "share")
        whose = ("the agent's own goals are what is audited." if s == 0 else
                 "part of what is audited is the teacher's.")
        est = json_at(doc, "teacher", "estimate")
        took = interval_words(est) if isinstance(est, dict) and s != 0 else fmt_pct(s)
        return f"The teacher took {took} of the env steps: {whose}"

    def __init__(self) -> None:
        self.ends, self.lengths, self.teacher = array("q"), array("q"), array("q")
        self.agent_steps = 0
        self.random_steps = 0
        self.share = ClusterSums()

    def add(self, v: EpisodeView) -> None:
        s = v.summary
        self.ends.append(s.step)
        self.lengths.append(v.T)
        self.teacher.append(s.teacher_steps)
        self.agent_steps += s.agent_steps
        self.random_steps += s.random_steps
        self.share.add(v.T, s.teacher_steps)

    def end_steps(self) -> np.ndarray:
        return np.frombuffer(self.ends, dtype=np.int64) if self.ends else np.zeros(0, np.int64)

    def result(self, ctx: Context) -> TeacherReport:
        def a(x: array) -> np.ndarray:
            return np.frombuffer(x, dtype=np.int64) if x else np.zeros(0, np.int64)

        ends, lengths, teach = a(self.ends), a(self.lengths), a(self.teacher)
        return TeacherReport(teacher=Share.of(int(teach.sum()), int(lengths.sum())),
                             agent_steps=self.agent_steps, random_steps=self.random_steps,
                             deciles=deciles(ends, lengths, teach),
                             estimate=self.share.share(ctx.confidence))

    def plot(self, report, plt) -> list:
        dec = report.teacher.deciles
        if not dec or not report.teacher.teacher.count:
            return []
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.bar([x.index + 1 for x in dec], [x.teacher.share or 0.0 for x in dec])
        ax.set_xlabel("tenth of the log")
        ax.set_ylabel("teacher share of env steps")
        ax.set_ylim(0, 1)
        return [("teacher_share.png", fig)]

    def sections(self, te: TeacherReport) -> list[Section]:
        sec = Section("Teacher")
        s = te.teacher
        sec.tables.append(Table(["", ""], [
            ["teacher share of env steps",
             est_share(te.estimate) if te.estimate else f"{pct(s.share)} ({s.count:,}/{s.total:,})"],
            ["agent steps", f"{te.agent_steps:,}"], ["random steps", f"{te.random_steps:,}"]]))
        if s.count:
            sec.tables.append(Table(["tenth of the log", "steps", "teacher share"], [
                [f"{d.index + 1}", f"{d.first_step:,}–{d.last_step:,}", pct(d.teacher.share)]
                for d in te.deciles]))
        return [sec]


__all__ = ["Teacher", "deciles"]
