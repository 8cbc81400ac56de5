"""Plan stability: how consecutive plans of an episode agree, and revisions after surprises.

See :func:`hacaudit.audit.engine.metrics.consecutive_plan_distances` for the pairs compared.
Memory: a few running sums per goal position.
"""

from __future__ import annotations

import numpy as np

from hacaudit.audit.engine import metrics
from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, json_at
from hacaudit.audit.engine.intervals import ClusterSums, from_json
from hacaudit.audit.engine.report import Revisions, StabilityAtJ, StabilityReport
from hacaudit.audit.engine.tables import Section, Table, est_share, interval_words, num, pct

DEFINITION = (
    "consecutive plans of an episode: goal j vs goal j while the same goal is in force, "
    "goal j+1 vs goal j across one goal change; distance = max over goal dims of "
    "|difference| / threshold; a state jump is a step moving more than 1 threshold in some dim"
)


class _Stab:
    """Running sums for distances per goal position j (and, per j, the per-episode sums of
    the share beyond the thresholds, for its interval)."""

    def __init__(self) -> None:
        self.n = np.zeros(0, dtype=np.int64)
        self.sum = np.zeros(0)
        self.beyond = np.zeros(0, dtype=np.int64)
        self.max = np.zeros(0)
        self.clusters: list[ClusterSums] = []

    def add(self, dist: np.ndarray) -> None:
        """``dist``: (pairs, J) distances of one episode, NaN where not compared."""
        if dist.size == 0:
            return
        J = dist.shape[1]
        while len(self.clusters) < J:
            self.clusters.append(ClusterSums())
        valid = ~np.isnan(dist)
        n, beyond = valid.sum(axis=0), (dist >= 1.0).sum(axis=0)
        for j, (nj, bj) in enumerate(zip(n.tolist(), beyond.tolist())):
            self.clusters[j].add(nj, bj)
        if J > self.n.size:
            grow = J - self.n.size
            self.n = np.concatenate([self.n, np.zeros(grow, dtype=np.int64)])
            self.sum = np.concatenate([self.sum, np.zeros(grow)])
            self.beyond = np.concatenate([self.beyond, np.zeros(grow, dtype=np.int64)])
            self.max = np.concatenate([self.max, np.full(grow, -np.inf)])
        self.n[:J] += n
        self.sum[:J] += np.where(valid, dist, 0.0).sum(axis=0)
        self.beyond[:J] += beyond
        self.max[:J] = np.maximum(self.max[:J], np.where(valid, dist, -np.inf).max(axis=0))

    def report(self, confidence: float) -> tuple[StabilityAtJ, ...]:
        out = []
        for j in range(self.n.size):
            n = int(self.n[j])
            if n:
                out.append(StabilityAtJ(j + 1, n, float(self.sum[j] / n), float(self.beyond[j] / n),
                                        float(self.max[j]), self.clusters[j].share(confidence)))
        return tuple(out)


class _Rev:
    """Running sums of one kind of revision; :meth:`end_episode` folds the episode's pairs
    into the per-episode sums of the interval."""

    def __init__(self) -> None:
        self.n = 0
        self.sum = 0.0
        self.beyond = 0
        self.clusters = ClusterSums()
        self._episode = [0, 0]  # pairs, pairs beyond, in the episode being added

    def add(self, d: np.ndarray) -> None:
        d = d[~np.isnan(d)]
        b = int((d >= 1.0).sum())
        self.n += int(d.size)
        self.sum += float(d.sum())
        self.beyond += b
        self._episode[0] += int(d.size)
        self._episode[1] += b

    def end_episode(self) -> None:
        self.clusters.add(*self._episode)
        self._episode = [0, 0]

    def report(self, confidence: float) -> Revisions:
        if self.n == 0:
            return Revisions(0, None, None)
        return Revisions(self.n, self.sum / self.n, self.beyond / self.n, self.clusters.share(confidence))


class Stability:
    """Accumulator of :class:`~hacaudit.audit.engine.report.StabilityReport`."""

    name = "stability"
    gates = ()
    verdicts = ()
    compared = (
        Compared("plan stability, goal 1 (threshold units)", lambda doc: json_at(doc, "stability", "same_goal", 0, "mean"),
                 "plain"),
        Compared("plan stability, goal 1 moved a threshold or more",
                 lambda doc: from_json(json_at(doc, "stability", "same_goal", 0, "beyond_ci")), "estimate"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        if not isinstance(doc.get("stability"), dict):
            return None
        moved = json_at(doc, "stability", "same_goal", 0, "beyond_ci")
        if not isinstance(moved, dict) or not moved.get("n"):
            return None  # no two plans in a row under one goal (no plans): plan reliability says so
        return ("Plan stability: while the same goal is in force, the next plan's first goal moved by a "
                f"threshold or more in {interval_words(moved)} of the pairs of plans.")

    def __init__(self) -> None:
        self.same, self.change = _Stab(), _Stab()
        self.missed, self.reached, self.jump, self.steady = _Rev(), _Rev(), _Rev(), _Rev()

    def add(self, v: EpisodeView) -> None:
        if not v.has_plans:
            return
        times, G = v.plan_times, v.goal_states
        starts = np.fromiter((p.time for p in v.proposals), dtype=np.int64, count=len(v.proposals))
        gidx = np.fromiter((p.goal_index for p in v.proposals), dtype=np.int64, count=len(v.proposals))
        force = metrics.goal_in_force(times, starts, gidx, v.T)
        same, same_rows, change, change_rows = metrics.consecutive_plan_distances(G, force, v.thresholds)
        self.same.add(same)
        self.change.add(change)
        jc = np.concatenate([[0], np.cumsum(metrics.state_jumps(v.states, v.thresholds))])

        def jumped(rows: np.ndarray) -> np.ndarray:
            return (jc[times[rows + 1]] - jc[times[rows]]) > 0

        if same.size:
            j = jumped(same_rows)
            self.steady.add(same[~j, 0])
            self.jump.add(same[j, 0])
        if change.size and change.shape[1]:
            reached_of = {o.goal_index: bool(o.reached) for o in v.outcomes}
            j = jumped(change_rows)
            ended = force[change_rows]
            self.missed.add(change[np.array([reached_of.get(int(g)) is False for g in ended], bool), 0])
            self.reached.add(change[np.array([reached_of.get(int(g)) is True for g in ended], bool), 0])
            self.jump.add(change[j, 0])
        for rev in (self.missed, self.reached, self.jump, self.steady):
            rev.end_episode()

    def result(self, ctx: Context) -> StabilityReport:
        c = ctx.confidence
        return StabilityReport(
            same_goal=self.same.report(c), goal_change=self.change.report(c),
            after_missed_goal=self.missed.report(c), after_reached_goal=self.reached.report(c),
            after_state_jump=self.jump.report(c), steady=self.steady.report(c), definition=DEFINITION)

    def sections(self, st: StabilityReport) -> list[Section]:
        sec = Section("Plan stability")

        def stab_rows(kind: str, items: tuple[StabilityAtJ, ...]) -> list[list[str]]:
            return [[kind, str(x.j), f"{x.pairs:,}", num(x.mean), est_share(x.beyond_ci), num(x.max)]
                    for x in items]

        rows = stab_rows("same goal in force", st.same_goal) + stab_rows("after a goal change",
                                                                        st.goal_change)
        if rows:
            sec.tables.append(Table(["pairs of plans", "goal j", "pairs", "mean dist.", ">= 1 thr.",
                                     "max"], rows, caption="distances in threshold units"))
        else:
            sec.notes.append("no consecutive plans under the same or the next goal to compare")
        sec.tables.append(Table(["first goal revised", "pairs", "mean dist.", ">= 1 thr."], [
            [label, f"{v.pairs:,}", num(v.mean), est_share(v.beyond_ci) if v.beyond_ci else pct(v.beyond)]
            for label, v in (
                ("after a missed goal", st.after_missed_goal),
                ("after a reached goal", st.after_reached_goal),
                ("after a state jump", st.after_state_jump),
                ("steady (same goal, no jump)", st.steady))]))
        sec.notes.append(f"definition: {st.definition}")
        return [sec]


__all__ = ["DEFINITION", "Stability"]
