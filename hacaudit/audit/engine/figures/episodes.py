"""Returns and episode lengths, and how they moved over the log.

Every complete episode counts. The trend averages the first and last tenth of the
episodes (rounded up) and gives the least-squares slope per episode. 16 bytes per
episode (its return and length, for the quartiles and the trend).
"""

from __future__ import annotations

import math
from array import array

import numpy as np

from hacaudit.audit.engine.figures.base import Compared, Context, EpisodeView, Gated, json_at
from hacaudit.audit.engine.intervals import mean_of_json
from hacaudit.audit.engine.report import EpisodesReport, Trend
from hacaudit.audit.engine.stats import describe, slope
from hacaudit.audit.engine.tables import Section, Table, fmt_short, num

#: Fewest episodes for a trend to be shown (a tenth of fewer is one or two episodes: noise).
MIN_TREND_EPISODES = 20


def trend_shown(n: int) -> bool:
    """Whether a trend over ``n`` episodes is worth a line of the report."""
    return n >= MIN_TREND_EPISODES


def trend(values: np.ndarray) -> Trend:
    """The first and last tenth's means and the slope per episode of a per-episode figure."""
    n = int(values.size)
    if n == 0:
        return Trend(0, None, None, None)
    tenth = max(1, math.ceil(n / 10))
    return Trend(tenth, float(values[:tenth].mean()), float(values[-tenth:].mean()), slope(values))


class Episodes:
    """Accumulator of :class:`~hacaudit.audit.engine.report.EpisodesReport`."""

    name = "episodes"
    gates = (Gated("return", lambda doc, _arg: mean_of_json(json_at(doc, "episodes", "returns")), True, False,
                   "mean episode return"),)
    verdicts = ()
    compared = (
        Compared("return (mean per episode)", lambda doc: json_at(doc, "episodes", "returns"), "welch", "return"),
        Compared("episode length (mean)", lambda doc: json_at(doc, "episodes", "lengths"), "welch"),
    )

    @staticmethod
    def sentence(doc: dict) -> str | None:
        if not isinstance(doc.get("episodes"), dict):
            return None
        return (f"Mean return {fmt_short(json_at(doc, 'episodes', 'returns', 'mean'))} over "
                f"{fmt_short(json_at(doc, 'episodes', 'returns', 'n'))} episodes (slope "
                f"{fmt_short(json_at(doc, 'episodes', 'return_trend', 'slope_per_episode'))} per episode).")

    def __init__(self) -> None:
        self.returns = array("d")
        self.lengths = array("d")
        self.terminated = 0
        self.truncated = 0

    def add(self, v: EpisodeView) -> None:
        s = v.summary
        self.returns.append(s.episode_return)
        self.lengths.append(v.T)
        self.terminated += bool(s.terminated)
        self.truncated += bool(s.truncated)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(returns, lengths) in episode order."""
        r = np.frombuffer(self.returns, dtype=np.float64) if self.returns else np.zeros(0)
        n = np.frombuffer(self.lengths, dtype=np.float64) if self.lengths else np.zeros(0)
        return r, n

    def result(self, ctx: Context) -> EpisodesReport:
        returns, lengths = self.arrays()
        return EpisodesReport(returns=describe(returns), return_trend=trend(returns),
                              lengths=describe(lengths), length_trend=trend(lengths),
                              terminated=self.terminated, truncated=self.truncated)

    def plot(self, report, plt) -> list:
        s = report.series
        if not s.returns.size:
            return []
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(s.end_steps, s.returns, ".", ms=3)
        ax.set_xlabel("env step (episode end)")
        ax.set_ylabel("episode return")
        ax.set_title("Returns")
        return [("returns.png", fig)]

    def sections(self, ep: EpisodesReport) -> list[Section]:
        sec = Section("Returns and episode lengths")
        heads = ["", "n", "mean", "median", "q1", "q3", "min", "max"]
        sec.tables.append(Table(heads, [
            [label, f"{d.n:,}"] + [fmt(x) for x in (d.mean, d.median, d.q1, d.q3, d.min, d.max)]
            for label, d, fmt in (("return", ep.returns, lambda x: num(x, 2)),
                                  ("length", ep.lengths, lambda x: num(x, 1)))]))
        rt, lt = ep.return_trend, ep.length_trend
        if trend_shown(ep.returns.n):
            sec.tables.append(Table(["trend", "first 10%", "last 10%", "slope / episode"], [
                ["return", num(rt.first_tenth_mean, 2), num(rt.last_tenth_mean, 2),
                 num(rt.slope_per_episode, 4)],
                ["length", num(lt.first_tenth_mean, 1), num(lt.last_tenth_mean, 1),
                 num(lt.slope_per_episode, 4)],
            ], caption=f"{rt.tenth} episodes at each end"))
        else:
            sec.notes.append(f"no trend: {ep.returns.n} episodes (a trend is shown from {MIN_TREND_EPISODES})")
        sec.notes.append(f"{ep.terminated:,} terminated, {ep.truncated:,} truncated "
                         "(time limit or budget)")
        return [sec]


__all__ = ["MIN_TREND_EPISODES", "Episodes", "trend", "trend_shown"]
