"""What "solved" means: one rule, said the same way by ``train``, ``eval`` and ``report``.

An evaluation solves its env when its mean return reaches the env's solved return and each
of the run's own bars (``eval.min_*`` of its config) is cleared, all on point estimates.
Pure functions of an :class:`~hacaudit.events.EvalResult` and an
:class:`~hacaudit.config.EvalConfig`: the trainer stops on them and the audit repeats them,
so neither imports the other.
"""

from __future__ import annotations

import math
import statistics

import numpy as np

from hacaudit.config import EvalConfig
from hacaudit.events import EvalResult


def passes(result: EvalResult, solved_return: float, bars: EvalConfig, *, confident: bool = False) -> bool:
    """Whether an evaluation solves the env (``bars``): its mean return (``confident``: less
    the margin of ``bars.return_confidence``, :func:`return_bound`), its goal reach rate,
    the reach rate of its goals not satisfied at proposal, their share of its goals and the
    reliability of its plans at goals 2 and 3 are high enough. A bar above 0 on a figure the
    evaluation could not measure (NaN: no such goal) fails. This is what "solved" means,
    wherever hacaudit says it (:func:`missed_bars` says which bar a run missed)."""
    return not missed_bars(result, solved_return, bars, confident=confident)


def missed_bars(result: EvalResult, solved_return: float, bars: EvalConfig, *,
                confident: bool = False) -> list[str]:
    """The bars of :func:`passes` that ``result`` misses, each in words with its figure and
    the config field that sets it; empty when it is solved.

    >>> r = EvalResult(step=0, episodes=4, mean_return=95.0, std_return=0.0, mean_reach_rate=0.0,
    ...                solved=True, returns=np.array([95.0] * 4))
    >>> missed_bars(r, 90.0, EvalConfig())
    ['goal reach 0.0% < 95% (eval.min_reach_rate)']
    """
    def pct(x: float) -> str:
        return "not measured (no such goal)" if math.isnan(x) else f"{x:.1%}"

    ret = return_bound(result, bars.return_confidence) if confident else result.mean_return
    what = f"{bars.return_confidence:.0%} lower bound of the mean return" if confident else "mean return"
    missed = [] if ret >= solved_return else [f"{what} {ret:.2f} < {solved_return:g} (the env's solved return)"]
    if not result.mean_reach_rate >= bars.min_reach_rate:
        missed.append(f"goal reach {pct(result.mean_reach_rate)} < {bars.min_reach_rate:.0%} (eval.min_reach_rate)")
    for value, bar, name, field in (
            (result.nontrivial_reach_rate, bars.min_nontrivial_reach_rate,
             "reach of the goals not satisfied at proposal", "min_nontrivial_reach_rate"),
            (result.nontrivial_share, bars.min_nontrivial_share,
             "share of goals not satisfied at proposal", "min_nontrivial_share"),
            (result.reliability(2), bars.min_reliability_k2, "plan goal 2 realised", "min_reliability_k2"),
            (result.reliability(3), bars.min_reliability_k3, "plan goal 3 realised", "min_reliability_k3")):
        if bar > 0 and not value >= bar:  # NaN >= bar is False
            missed.append(f"{name} {pct(value)} < {bar:.0%} (eval.{field})")
    return missed


def return_bound(result: EvalResult, level: float) -> float:
    """The one-sided lower confidence bound of an evaluation's mean return at ``level``:
    mean - z s / sqrt(n), with s the standard deviation (n - 1) of its episodes' returns;
    the mean itself at level 0 or with fewer than two episodes.

    >>> r = EvalResult(step=0, episodes=4, mean_return=-190.0, std_return=0.0, mean_reach_rate=1.0,
    ...                solved=True, returns=np.array([-170.0, -190.0, -190.0, -210.0]))
    >>> round(return_bound(r, 0.95), 2)  # s = 16.33, z = 1.645
    -203.43
    >>> return_bound(r, 0.0)
    -190.0
    """
    returns = np.asarray(result.returns, dtype=np.float64)
    if level <= 0 or returns.size < 2:
        return result.mean_return
    z = statistics.NormalDist().inv_cdf(level)
    return result.mean_return - z * float(returns.std(ddof=1)) / math.sqrt(returns.size)


__all__ = ["missed_bars", "passes", "return_bound"]
