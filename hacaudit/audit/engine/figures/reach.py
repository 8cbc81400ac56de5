"""Goal-reach rate (Appendix C) and desired-reward satisfaction, from ``GoalOutcome``.

The headline per-episode rate counts the agent's own goals: in a training log the
teacher's goals would lift it (its windows end where it stops, so they are
"reached" by construction). The teacher's and the pooled rates are given beside it.
Memory: 8 bytes per episode per rate, 8 per goal with a reward condition (margin).
"""

from __future__ import annotations

from array import array

import numpy as np

from hacaudit.audit.engine.figures.base import Bar, Compared, Context, EpisodeView, Gated, json_at
from hacaudit.audit.engine.figures.episodes import trend, trend_shown
from hacaudit.audit.engine.intervals import (
    ClusterSums,
    Estimate,
    from_json,
    mean_of_json,
    share_of_episodes,
)
from hacaudit.audit.engine.report import DimMiss, ReachReport, RewardReport, Share
from hacaudit.audit.engine.stats import describe, histogram
from hacaudit.audit.engine.tables import (
    Section,
    Table,
    est_share,
    fmt_pct,
    fmt_short,
    interval_end,
    interval_words,
    num,
    pct,
    share,
)

_HEADS = ["", "n", "mean", "median", "q1", "q3", "min", "max"]


def _counts(sums: ClusterSums) -> Share:
    """The pooled count of a share's per-episode sums: reached / goals."""
    return Share.of(int(sums.y), int(sums.n))


def _a(x: array) -> np.ndarray:
    return np.frombuffer(x, dtype=np.float64) if x else np.zeros(0)


class Reach:
    """Accumulator of :class:`~hacaudit.audit.engine.report.ReachReport`."""

    name = "reach"
    gates = (Gated("reach", lambda doc, _arg: reach_estimate(doc), True, False,
                   "mean per-episode reach rate of the agent's goals"),)
    verdicts = (Bar("reach", ">=", 0.9, "goal reach", "min_reach_rate"),)
    compared = (
        Compared("reach rate (mean per episode)", lambda doc: reach_estimate(doc), "estimate", "reach"),
        Compared("reach rate (median per episode)", lambda doc: json_at(doc, "reach", "per_episode", "median"),
                 "plain"),
        Compared("goals reached (pooled)", lambda doc: json_at(doc, "reach", "goals", "share"), "plain"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        return reach_sentence(doc)

    def __init__(self) -> None:
        self.rates = {"agent": array("d"), "teacher": array("d"), "pooled": array("d")}
        self.agent_goals = array("d")  # the agent's goals per episode with one (the rates' n)
        self.no_goal_episodes = 0
        self.dims = np.zeros(0, dtype=np.int64)
        self.missed = np.zeros(0, dtype=np.int64)
        self.missed_sums: list[ClusterSums] = []
        self.reward_missed = 0  # goals missed with every goal dim reached: on the reward alone
        self.reward_missed_sums = ClusterSums()
        # per-episode sums of the pooled shares (their counts and their intervals, episodes
        # as clusters)
        self.goal_sums = ClusterSums()
        self.proposer_sums: dict[str, ClusterSums] = {}
        self.level_sums: dict[int, ClusterSums] = {}

    def add(self, v: EpisodeView) -> None:
        hits = {"agent": [0, 0], "teacher": [0, 0], "pooled": [0, 0]}
        episode: dict[tuple[str, object], list[int]] = {}  # this episode's (reached, goals)
        before = self.missed.copy()
        on_reward = 0
        for o in v.outcomes:
            proposer, reached, rdims = o.proposer, o.reached, o.reached_dims
            for key in ("pooled", "teacher" if proposer == "teacher" else "agent"):
                hits[key][0] += bool(reached)
                hits[key][1] += 1
            for key in (("proposer", proposer), ("level", int(o.level))):
                c = episode.setdefault(key, [0, 0])
                c[0] += bool(reached)
                c[1] += 1
            if self.dims.size != len(v.goal_dims):
                self.dims = np.asarray(v.goal_dims, dtype=np.int64)
                self.missed = np.zeros(self.dims.size, dtype=np.int64)
                before = self.missed.copy()
                self.missed_sums = [ClusterSums() for _ in self.dims]
            if len(rdims) == self.missed.size:
                self.missed += ~np.asarray(rdims, dtype=bool)
                on_reward += bool(not reached and len(rdims) and np.all(rdims))
        for key, (hit, n) in hits.items():
            if n:
                self.rates[key].append(hit / n)
        if hits["agent"][1]:
            self.agent_goals.append(hits["agent"][1])
        for sums, now, was in zip(self.missed_sums, self.missed, before):
            sums.add(hits["pooled"][1], int(now - was))
        self.no_goal_episodes += not hits["pooled"][1]
        self.reward_missed += on_reward
        self.reward_missed_sums.add(hits["pooled"][1], on_reward)
        self.goal_sums.add(hits["pooled"][1], hits["pooled"][0])
        for (name, key), (hit, n) in episode.items():
            sums = self.proposer_sums if name == "proposer" else self.level_sums
            sums.setdefault(key, ClusterSums()).add(n, hit)

    def agent_rates(self) -> np.ndarray:
        return _a(self.rates["agent"])

    def per_episode_ci(self, ctx: Context) -> Estimate:
        """The headline, the mean per-episode reach rate, as a share with its bounded interval
        (:func:`~hacaudit.audit.engine.intervals.share_of_episodes`)."""
        return share_of_episodes(self.agent_rates(), _a(self.agent_goals), ctx.confidence)

    def result(self, ctx: Context) -> ReachReport:
        rates = self.agent_rates()
        total, hit = int(self.goal_sums.n), int(self.goal_sums.y)
        return ReachReport(
            per_episode=describe(rates), per_episode_ci=self.per_episode_ci(ctx),
            per_episode_teacher=describe(_a(self.rates["teacher"])),
            per_episode_pooled=describe(_a(self.rates["pooled"])),
            histogram=histogram(rates, 10, 0.0, 1.0), episodes_without_goals=self.no_goal_episodes,
            goals=Share.of(hit, total),
            by_proposer={k: _counts(v) for k, v in sorted(self.proposer_sums.items())},
            by_level={k: _counts(v) for k, v in sorted(self.level_sums.items())},
            dims_missed=tuple(DimMiss(int(d), Share.of(int(c), total), m.share(ctx.confidence))
                              for d, c, m in zip(self.dims, self.missed, self.missed_sums)),
            trend=trend(rates), goals_ci=self.goal_sums.share(ctx.confidence),
            by_proposer_ci={k: v.share(ctx.confidence) for k, v in sorted(self.proposer_sums.items())},
            by_level_ci={k: v.share(ctx.confidence) for k, v in sorted(self.level_sums.items())},
            missed_on_reward=DimMiss(-1, Share.of(self.reward_missed, total),
                                     self.reward_missed_sums.share(ctx.confidence)))

    def plot(self, report, plt) -> list:
        return reach_plot(report, plt)

    def sections(self, rc: ReachReport) -> list[Section]:
        sec = Section("Goal-reach rate (Appendix C)")
        sec.tables.append(Table(_HEADS, [
            [label, f"{d.n:,}"] + [pct(x) for x in (d.mean, d.median, d.q1, d.q3, d.min, d.max)]
            for label, d in (("per-episode reach rate, agent's goals (headline)", rc.per_episode),
                             ("  teacher's goals", rc.per_episode_teacher),
                             ("  all goals pooled", rc.per_episode_pooled))]))
        counts = rc.histogram.counts
        top, edges = (max(counts) if counts else 0), rc.histogram.edges
        sec.tables.append(Table(["reach rate", "episodes", ""], [
            [f"{100 * edges[i]:.0f}–{100 * edges[i + 1]:.0f}%", str(c),
             "█" * (round(24 * c / top) if top else 0)] for i, c in enumerate(counts)
        ], caption="per-episode reach rates of the agent's goals (like Figure 8)"))
        def with_ci(s: Share, ci) -> str:
            return f"{share(s)}; {est_share(ci)}" if ci is not None else share(s)

        rows = [["all goals", with_ci(rc.goals, rc.goals_ci)]]
        rows += [[f"proposer: {k}", with_ci(v, rc.by_proposer_ci.get(k))] for k, v in rc.by_proposer.items()]
        rows += [[f"level {k}", with_ci(v, rc.by_level_ci.get(k))] for k, v in rc.by_level.items()]
        rows += [[f"missed in s[{dm.dim}]", est_share(dm.estimate) if dm.estimate else share(dm.missed)]
                 for dm in rc.dims_missed]
        if rc.missed_on_reward is not None:  # the other half of a goal: its minimum reward
            m = rc.missed_on_reward
            rows.append(["missed on the reward alone (every dim reached)",
                         est_share(m.estimate) if m.estimate else share(m.missed)])
        sec.tables.append(Table(["goals", "reached"], rows))
        t = rc.trend
        if trend_shown(rc.per_episode.n):
            sec.notes.append(f"trend: first {t.tenth} episodes {pct(t.first_tenth_mean)}, "
                             f"last {t.tenth} {pct(t.last_tenth_mean)}")
        if rc.episodes_without_goals:
            sec.notes.append(f"{rc.episodes_without_goals} episodes without a goal are left out")
        sec.notes.append(f"definition: {rc.definition}")
        return [sec]


def _pct0(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.0f}%"


def reach_plot(report, plt) -> list:
    """The per-episode reach rates of the agent's goals as a histogram (Figure 8)."""
    h, d = report.reach.histogram, report.reach.per_episode
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar(np.array(h.edges[:-1]) * 100, h.counts, width=10, align="edge", edgecolor="black")
    ax.set_xlabel("agent's goals reached in the episode (%)")
    ax.set_ylabel("episodes")
    ax.set_title(f"Goal-reach rate: median {_pct0(d.median)}, mean {_pct0(d.mean)} ({d.n} episodes)")
    return [("reach_rate_histogram.png", fig)]


class Reward:
    """Accumulator of :class:`~hacaudit.audit.engine.report.RewardReport` (goals with a minimum)."""

    name = "reward"
    gates = ()
    verdicts = ()
    compared = (
        Compared("reward minimum met", lambda doc: json_at(doc, "reward", "met", "share"), "plain"),
        Compared("reward margin (median)", lambda doc: json_at(doc, "reward", "margin", "median"), "plain"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        reward = doc.get("reward")
        if not isinstance(reward, dict):
            return None
        if not json_at(reward, "met", "total"):
            return "Desired rewards: no goal sets a minimum reward (state-only goals)."
        met = reward.get("met_ci")
        said = interval_words(met) if isinstance(met, dict) else fmt_pct(json_at(reward, "met", "share"))
        return (f"Desired rewards: {said} of goals collected at least their minimum (median margin "
                f"{fmt_short(json_at(reward, 'margin', 'median'))}).")

    def __init__(self) -> None:
        self.met = 0
        self.margins = array("d")
        self.met_sums = ClusterSums()

    def add(self, v: EpisodeView) -> None:
        met = n = 0
        for o in v.outcomes:
            margin = o.margin
            if margin == margin:  # NaN: a state-only goal (the HAC baseline), no reward condition
                met += bool(o.reward_met)
                n += 1
                self.margins.append(margin)
        self.met += met
        self.met_sums.add(n, met)

    def result(self, ctx: Context) -> RewardReport:
        return RewardReport(met=Share.of(self.met, len(self.margins)), margin=describe(_a(self.margins)),
                            met_ci=self.met_sums.share(ctx.confidence))

    def sections(self, rw: RewardReport) -> list[Section]:
        sec = Section("Desired-reward satisfaction")
        sec.tables.append(Table(["", ""], [
            ["reward minimum met", share(rw.met) + (f"; {est_share(rw.met_ci)}" if rw.met_ci else "")],
            ["margin (collected - desired), mean", num(rw.margin.mean)],
            ["margin, median", num(rw.margin.median)],
        ]))
        if rw.met.total == 0:
            sec.notes.append("no goal sets a minimum reward (state-only goals, e.g. the HAC baseline)")
        return [sec]


def reach_estimate(doc: dict) -> Estimate:
    """The gate's reach (from a report's JSON): its per-episode mean as a share with a bounded
    interval; a report written before that field gives the t on its per-episode rates."""
    ci = json_at(doc, "reach", "per_episode_ci")
    return from_json(ci) if ci else mean_of_json(json_at(doc, "reach", "per_episode"))


def reach_sentence(doc: dict) -> str | None:
    reach = doc.get("reach")
    if not isinstance(reach, dict):
        return None
    ci = reach.get("per_episode_ci")
    interval = f" [{interval_end(ci['low'])}, {interval_end(ci['high'])}]" if isinstance(ci, dict) and ci.get(
        "enough") else ""
    return (f"Goals: a mean of {fmt_pct(json_at(reach, 'per_episode', 'mean'))}{interval} of each episode's goals "
            f"were reached, over {fmt_short(json_at(reach, 'per_episode', 'n'))} episodes.")


__all__ = ["Reach", "Reward"]
