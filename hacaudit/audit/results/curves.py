"""Learning curves (the paper's Figure 5): evaluation return over env steps, per algorithm.

The points come from the training logs alone: each ``EvalResult`` of a
``train.mcap`` (the quick screens every few episodes and the full evaluations)
is a point of its run's curve (:func:`hacaudit.audit.results.runs.learning_curve`).

Runs are put on a common grid of env steps. At grid step ``x`` a run's value is
its last evaluation at or before ``x``:

* before its first evaluation a run has no value (it is left out there);
* a run that was **solved** stopped training there: it is carried forward at the
  return of its solving evaluation to the end of the grid;
* a run that stopped unsolved (out of budget) counts up to the env step where it
  stopped, and is left out after it.

``n`` says how many runs each mean covers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hacaudit.algo.registry import names as algorithm_names
from hacaudit.audit.results.runs import RunSummary

CARRY_RULE = "a solved run stays at the return of its solving evaluation; an unsolved run ends where it stopped"


@dataclass(frozen=True)
class AlgorithmCurve:
    """Mean and spread over the runs of one algorithm on one env, on a grid of env steps."""

    algorithm: str
    runs: int
    solved: int
    steps: np.ndarray  #: (k,) env steps of the grid
    mean: np.ndarray  #: (k,) mean over the runs with a value (NaN where none has one)
    std: np.ndarray  #: (k,) population std over the same runs
    low: np.ndarray  #: (k,) min over the same runs
    high: np.ndarray  #: (k,) max
    n: np.ndarray  #: (k,) runs with a value


@dataclass(frozen=True)
class EnvCurves:
    env_id: str
    solved_return: float
    curves: tuple[AlgorithmCurve, ...]


def run_values(summary: RunSummary, grid: np.ndarray) -> np.ndarray:
    """The run's value at each grid step (NaN where it has none), by the carry rule above.

    >>> from hacaudit.audit.results.runs import CurvePoint
    >>> from hacaudit.events import RunEnded
    >>> s = RunSummary(folder=Path("."), env_id="E", algorithm="hac", seed=0, config_json="{}",
    ...                solved_return=90.0,
    ...                ended=RunEnded(step=30, reason="env steps", message="", episodes=3,
    ...                               solved_at_step=-1, wall_s=1.0),
    ...                curve=(CurvePoint(10, 1.0, 5, 1.0), CurvePoint(20, 2.0, 5, 1.0)))
    >>> run_values(s, np.array([0, 10, 15, 25, 30, 40])).tolist()
    [nan, 1.0, 1.0, 2.0, 2.0, nan]
    """
    out = np.full(len(grid), np.nan)
    if not summary.curve:
        return out
    steps = np.array([p.step for p in summary.curve])
    values = np.array([p.mean_return for p in summary.curve])
    idx = np.searchsorted(steps, grid, side="right") - 1
    has = idx >= 0
    out[has] = values[idx[has]]
    if not summary.solved:
        end = max(int(steps[-1]), summary.ended.step if summary.ended else 0)
        out[grid > end] = np.nan
    return out


def grid_for(summaries: list[RunSummary], points: int) -> np.ndarray:
    """``points`` evenly spaced env steps from 0 to the furthest step any run reached."""
    last = 0
    for s in summaries:
        if s.curve:
            last = max(last, s.curve[-1].step)
        if s.ended is not None:
            last = max(last, s.ended.step)
    return np.unique(np.linspace(0, max(last, 1), max(points, 2)).round().astype(np.int64))


def learning_curves(summaries: list[RunSummary], points: int = 200) -> list[EnvCurves]:
    """Curves per env (sorted by id) and algorithm (in the paper's order, then by name)."""
    by_env: dict[str, list[RunSummary]] = {}
    for s in summaries:
        by_env.setdefault(s.env_id, []).append(s)
    order = {a: i for i, a in enumerate(algorithm_names())}
    out = []
    for env_id in sorted(by_env):
        runs = by_env[env_id]
        grid = grid_for(runs, points)
        by_algo: dict[str, list[RunSummary]] = {}
        for s in runs:
            by_algo.setdefault(s.algorithm, []).append(s)
        curves = []
        for algo in sorted(by_algo, key=lambda a: (order.get(a, len(order)), a)):
            group = by_algo[algo]
            values = np.array([run_values(s, grid) for s in group])
            curves.append(_band(algo, group, grid, values))
        solved_return = max((s.solved_return for s in runs), default=math.inf)
        out.append(EnvCurves(env_id, solved_return, tuple(curves)))
    return out


def _band(algo: str, group: list[RunSummary], grid: np.ndarray, values: np.ndarray) -> AlgorithmCurve:
    have = ~np.isnan(values)
    n = have.sum(axis=0)
    safe = np.where(have, values, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, safe.sum(axis=0) / np.maximum(n, 1), np.nan)
        var = np.where(n > 0, (np.where(have, values - mean, 0.0) ** 2).sum(axis=0) / np.maximum(n, 1), np.nan)
    low = np.where(n > 0, np.where(have, values, np.inf).min(axis=0), np.nan)
    high = np.where(n > 0, np.where(have, values, -np.inf).max(axis=0), np.nan)
    return AlgorithmCurve(algo, len(group), sum(s.solved for s in group), grid, mean, np.sqrt(var), low, high, n)


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 4)


def curves_json(envs: list[EnvCurves]) -> dict:
    """The curves as JSON-ready data (undefined values are null)."""
    return {
        "schema": "hacaudit.curves/1",
        "carry_rule": CARRY_RULE,
        "envs": [
            {
                "env_id": e.env_id,
                "solved_return": _num(e.solved_return),
                "algorithms": [
                    {
                        "algorithm": c.algorithm, "runs": c.runs, "solved": c.solved,
                        "steps": c.steps.tolist(), "mean": [_num(v) for v in c.mean],
                        "std": [_num(v) for v in c.std], "min": [_num(v) for v in c.low],
                        "max": [_num(v) for v in c.high], "n": c.n.tolist(),
                    }
                    for c in e.curves
                ],
            }
            for e in envs
        ],
    }


COLOURS = {"hac-general-teacher": "#1f77b4", "hac-general": "#ff7f0e", "hac": "#2ca02c"}
#: Colours of the other curves of a panel (hac-general-teacher+bc, a row named for its
#: learner), in the order they are drawn: none is one of the colours above.
OTHER_COLOURS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def curve_colours(algorithms: Sequence[str]) -> list[str | None]:
    """The colour of each curve of a panel: the paper's algorithms their own, the others the
    next of OTHER_COLOURS (None past the last: matplotlib's choice)."""
    others = iter(OTHER_COLOURS)
    return [COLOURS.get(a) or next(others, None) for a in algorithms]


def plot_curves(envs: list[EnvCurves], path: Path, title: str = "") -> Path:
    """One panel per env: mean return (line) and ±1 std (band, within min..max) per algorithm,
    and the solved threshold. Written without a timestamp, so equal data give equal bytes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(envs), figsize=(6.4 * len(envs), 4.2), squeeze=False)
    for ax, e in zip(axes[0], envs):
        for c, colour in zip(e.curves, curve_colours([c.algorithm for c in e.curves])):
            sparse = int((~np.isnan(c.mean)).sum()) < 3  # a lone point would not show as a line
            ax.plot(c.steps, c.mean, color=colour, lw=1.6, marker="o" if sparse else None,
                    label=f"{c.algorithm} ({c.solved}/{c.runs} solved)")
            lo = np.maximum(c.mean - c.std, c.low)
            hi = np.minimum(c.mean + c.std, c.high)
            ax.fill_between(c.steps, lo, hi, color=colour, alpha=0.2, lw=0)
        if math.isfinite(e.solved_return):
            ax.axhline(e.solved_return, color="k", ls="--", lw=1, label=f"solved ({e.solved_return:g})")
        ax.set_title(e.env_id)
        ax.set_xlabel("env steps (teacher steps count)")
        ax.set_ylabel("evaluation return (mean ± std over runs)")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(title or "Learning curves", fontsize=11)
    fig.text(0.5, 0.01, f"Carried forward: {CARRY_RULE}.", ha="center", fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path
