"""Shares and means with their n and a confidence interval, from streamed per-episode sums.

Goals and plans of one episode are not independent draws: consecutive plans are made
a step apart and mostly agree. So every estimate here treats the **episode as the
unit of sampling** (a cluster) and the items inside it (goals, plans) as correlated:

* :class:`ClusterSums` keeps, per figure, five running sums over episodes of
  ``n_e`` (items counted in episode ``e``) and ``y_e`` (their total: successes for a
  share, the summed value for a mean): ``sum n``, ``sum y``, ``sum n^2``, ``sum y^2``,
  ``sum n y``, plus the number of episodes with an item. That is 48 bytes per figure
  cell, whatever the length of the log.
* The estimate is the ratio ``R = sum y / sum n``; its variance is the usual
  linearised (cluster-robust) one, ``E / (E - 1) * sum (y_e - R n_e)^2 / (sum n)^2``.
* A **share** gets a Wilson score interval on the effective sample size
  ``n / deff``, where the design effect ``deff`` is that variance over the binomial
  one, floored at 1 (items are never treated as more informative than independent
  ones). A share of 100 % thus still gets a lower bound below 1.
* A **mean** gets a Student-t interval with ``E - 1`` degrees of freedom.
* A **mean of per-episode shares** (the headline reach rate: each episode's reached /
  goals, averaged over episodes) is a share too (:func:`share_of_episodes`): a Wilson
  interval on an effective n whose variance is floored by the binomial one, so that
  100 % of goals in a few episodes still has a lower bound below 1 (a t-interval of
  per-episode rates that never vary would have zero width).
* Below :data:`MIN_ITEMS` items or :data:`MIN_EPISODES` episodes the estimate says
  ``enough = False`` and carries no value: the report prints "not enough data".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

from hacaudit.audit.engine.stats import t_quantile

#: Fewest items (goals, plans) for a share or mean to be given.
MIN_ITEMS = 20
#: Fewest episodes contributing items (the sampling units) for a share or mean.
MIN_EPISODES = 3


@dataclass(frozen=True)
class Estimate:
    """A share or a mean, its n, and a two-sided interval at ``confidence``.

    ``value``, ``low`` and ``high`` are ``None`` when ``enough`` is False.
    """

    value: float | None
    n: int  #: items counted (goals, plans)
    episodes: int  #: episodes that contributed an item
    low: float | None
    high: float | None
    confidence: float
    enough: bool
    total: float = 0.0  #: sum of the items (successes, for a share)
    kind: str = "share"  #: "share" (Wilson on n_eff) or "mean" (Student-t on se)
    n_eff: float = 0.0  #: share: n / design effect, the n of the Wilson interval
    se: float | None = None  #: mean: cluster-robust standard error


class ClusterSums:
    """Running per-episode sums of one share or mean (see the module docstring)."""

    __slots__ = ("e", "n", "y", "nn", "yy", "ny")

    def __init__(self) -> None:
        self.e = 0
        self.n = 0.0
        self.y = 0.0
        self.nn = 0.0
        self.yy = 0.0
        self.ny = 0.0

    def add(self, n: float, y: float) -> None:
        """Fold one episode: ``n`` items whose values sum to ``y`` (no-op for ``n == 0``)."""
        if n <= 0:
            return
        self.e += 1
        self.n += n
        self.y += y
        self.nn += n * n
        self.yy += y * y
        self.ny += n * y

    def ratio_variance(self) -> float | None:
        """The cluster-robust variance of ``y / n`` (``None`` with fewer than 2 episodes)."""
        if self.e < 2 or self.n <= 0:
            return None
        r = self.y / self.n
        ss = max(0.0, self.yy - 2.0 * r * self.ny + r * r * self.nn)
        return self.e / (self.e - 1) * ss / (self.n * self.n)

    def share(self, confidence: float = 0.95) -> Estimate:
        """The share ``y / n`` of 0/1 items with a Wilson interval on the effective n."""
        n, e = int(round(self.n)), self.e
        if n < MIN_ITEMS or e < MIN_EPISODES:
            return Estimate(None, n, e, None, None, confidence, False, self.y)
        p = self.y / self.n
        var = self.ratio_variance() or 0.0
        binom = p * (1 - p) / self.n
        deff = max(1.0, var / binom) if binom > 0 else 1.0
        low, high = wilson(p, self.n / deff, confidence)
        return Estimate(p, n, e, low, high, confidence, True, self.y, "share", self.n / deff)

    def mean(self, confidence: float = 0.95) -> Estimate:
        """The mean ``y / n`` with a cluster-robust Student-t interval."""
        n, e = int(round(self.n)), self.e
        if n < MIN_ITEMS or e < MIN_EPISODES:
            return Estimate(None, n, e, None, None, confidence, False, self.y, "mean")
        m = self.y / self.n
        se = math.sqrt(self.ratio_variance() or 0.0)
        half = t_quantile(0.5 + confidence / 2, e - 1) * se
        return Estimate(m, n, e, m - half, m + half, confidence, True, self.y, "mean", se=se)


def share_of_episodes(rates, goals, confidence: float = 0.95) -> Estimate:
    """The mean of per-episode shares ``rates`` (episode ``e`` reached ``rates[e]`` of its
    ``goals[e]`` items) as a share with a bounded interval of positive width.

    The estimate is the plain mean ``m`` over the ``E`` episodes. Were the items
    independent draws of one share, its variance would be the binomial one,
    ``m (1 - m) sum(1 / n_e) / E^2``, that of ``n_b = E^2 / sum(1 / n_e)`` items (the
    goals, when every episode has as many). The observed variance of the mean,
    ``s^2 / E``, scaled by ``(t(E - 1) / z)^2`` so that few episodes widen it as Student's
    t would, gives the design effect over the binomial one, floored at 1 (episodes never
    count as more informative than independent items): the interval is Wilson's on
    ``n_b / deff`` items. Needs 2 episodes (``enough`` False below, as ``check`` asks).
    ``n`` and ``episodes`` are the episodes; ``total`` the sum of the rates.
    """
    import numpy as np

    r = np.asarray(rates, dtype=np.float64)
    n = np.asarray(goals, dtype=np.float64)
    e = int(r.size)
    if e < 2 or n.size != e or np.any(n <= 0):
        return Estimate(None, e, e, None, None, confidence, False, float(r.sum()), "share")
    m = float(r.mean())
    inv = float(np.sum(1.0 / n))
    n_b = e * e / inv
    binom = m * (1.0 - m) * inv / (e * e)
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    seen = float(r.var(ddof=1)) / e * (t_quantile(0.5 + confidence / 2, e - 1) / z) ** 2
    deff = max(1.0, seen / binom) if binom > 0 else 1.0
    low, high = wilson(m, n_b / deff, confidence)
    return Estimate(m, e, e, low, high, confidence, True, float(r.sum()), "share", n_b / deff)


def standard_error(e: Estimate) -> float:
    """The standard error of an estimate, for a difference of two (``compare``, drop rules):
    a mean's own; a share's from its effective n, never below the Wilson interval's half
    width over z (so a share of 0 or 1 still has one: the binomial's would be 0)."""
    if e.kind != "share":
        return e.se or 0.0
    if not e.n_eff or e.value is None:
        return 0.0
    low, high = wilson(e.value, e.n_eff, 0.95)
    wald = math.sqrt(e.value * (1.0 - e.value) / e.n_eff)
    return max(wald, (high - low) / 2 / NormalDist().inv_cdf(0.975))


def from_json(d: dict | None) -> Estimate:
    """An :class:`Estimate` back from its JSON form (``None`` or ``{}``: no data)."""
    if not d:
        return Estimate(None, 0, 0, None, None, 0.95, False)
    return Estimate(d.get("value"), int(d.get("n", 0)), int(d.get("episodes", 0)), d.get("low"),
                    d.get("high"), d.get("confidence", 0.95), bool(d.get("enough")),
                    d.get("total", 0.0), d.get("kind", "share"), d.get("n_eff", 0.0), d.get("se"))


def mean_of_json(d: dict | None) -> Estimate:
    """A per-episode mean (a :class:`~hacaudit.audit.engine.stats.Distribution`'s JSON form) as an
    estimate with episodes as the items: Student's t on ``std / sqrt(n)``."""
    d = d or {}
    n, mean, std = int(d.get("n") or 0), d.get("mean"), d.get("std")
    if n < 2 or mean is None or std is None:
        return Estimate(None, n, n, None, None, 0.95, False, kind="mean")
    return Estimate(mean, n, n, None, None, 0.95, True, kind="mean", se=std / math.sqrt(n))


def wilson(p: float, n: float, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided Wilson score interval of a share ``p`` observed on ``n`` items."""
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    z2 = z * z
    den = 1 + z2 / n
    centre = (p + z2 / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def bound(est: Estimate, confidence: float, side: str) -> float | None:
    """A one-sided bound (``side`` "lower" or "upper") of an estimate at ``confidence``.

    Recomputed from the estimate's own figures (value, effective n or standard
    error), so a report's JSON is enough to gate on at any level.
    """
    if not est.enough or est.value is None:
        return None
    two = 2 * confidence - 1
    if est.kind == "share":
        low, high = wilson(est.value, est.n_eff, two)
    else:
        half = t_quantile(confidence, est.episodes - 1) * (est.se or 0.0)
        low, high = est.value - half, est.value + half
    return low if side == "lower" else high


__all__ = ["MIN_EPISODES", "MIN_ITEMS", "ClusterSums", "Estimate", "bound", "from_json", "mean_of_json",
           "share_of_episodes", "standard_error", "wilson"]
