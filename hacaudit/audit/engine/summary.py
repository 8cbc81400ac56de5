"""The verdict that opens every report: what the run is, and one line per gateable figure.

Each line is a gate rule (:mod:`hacaudit.audit.engine.policy`) decided on the report's JSON,
with the question ``noninferior``: a figure is **trusted** only when its one-sided 95%
bound clears the bar (the lower bound of a figure where higher is better, the upper one
otherwise), so a badge in the HTML page, a line of the text report and ``hacaudit
check --rule`` on the same bar can never disagree. The other verdicts are **not
trusted** (the bound misses the bar), **not enough data** (the estimate has too few
goals, plans or episodes to be given) and **does not apply** (nothing to measure: no
plans in the log, no probe).

The bars are the run's own where its config sets one (``eval.min_reach_rate``,
``eval.min_nontrivial_reach_rate``, ``eval.min_reliability_k2``, ``eval.min_reliability_k3``:
the bars a run is solved by) and :data:`DEFAULT_BARS` otherwise. Every line also gives
the figure's two-sided 95% interval ``[a, b]`` and its n.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

from hacaudit.audit.engine.figures import declared_verdicts
from hacaudit.audit.engine.policy import GATE_FIGURES, Rule, evaluate
from hacaudit.audit.engine.report import Report, to_json_dict

TRUSTED, NOT_TRUSTED, NOT_ENOUGH, DOES_NOT_APPLY = "trusted", "not trusted", "not enough data", "does not apply"

#: (figure, comparison, bar, label, the run's config field that replaces the bar when above 0):
#: what the figure modules declare (their ``verdicts``), in report order.
DEFAULT_BARS: tuple[tuple[str, str, float, str, str], ...] = tuple(
    (b.figure, b.op, b.bar, b.label, b.config_field) for b in declared_verdicts())
#: The level of the bound a verdict is decided on (one-sided), and of the interval shown.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Verdict:
    """One figure judged against its bar."""

    figure: str  #: a gate figure (``check --rule FIGURE OP BAR`` gives the same answer)
    label: str
    status: str  #: trusted, not trusted, not enough data, does not apply
    value: float | None
    low: float | None  #: the two-sided 95% interval
    high: float | None
    n: int
    op: str  #: ">=" (higher is better) or "<="
    bar: float
    bar_from: str  #: "the run's eval.FIELD" or "hacaudit's default"
    bound: float | None  #: the one-sided 95% bound the status was decided on


@dataclass(frozen=True)
class RunSummary:
    """What opens a report: the run in one line, whether it is solved, each figure's verdict."""

    run: str
    solved: bool | None  #: by the run's own bars (None: no evaluation result in the log)
    missed: tuple[str, ...]
    verdicts: tuple[Verdict, ...]

    def count(self, status: str) -> int:
        return sum(v.status == status for v in self.verdicts)


def _bars(config_json: str) -> dict[str, float]:
    """The run's own bars, by config field (those above 0)."""
    try:
        ev = json.loads(config_json).get("eval", {})
    except (ValueError, AttributeError):
        return {}
    return {k: float(v) for k, v in ev.items() if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0}


def _applies(figure: str, doc: dict) -> bool:
    if figure.startswith("reliability@"):
        k = int(figure.split("@")[1])
        per_k = (doc.get("reliability") or {}).get("per_k") or []
        return k <= len(per_k) and bool((doc.get("reliability") or {}).get("plans"))
    if figure.startswith("sensitivity@"):
        return bool((doc.get("sensitivity") or {}).get("available"))
    if figure == "reach_nontrivial":
        return "agent" in ((doc.get("goal_lead") or {}).get("by_proposer") or {})
    return True


def _sensitivity_scale(doc: dict) -> str | None:
    """The probed noise scale nearest 0.5, as written after ``sensitivity@``."""
    scales = [s.get("noise_scale") for s in (doc.get("sensitivity") or {}).get("per_scale") or []]
    scales = [s for s in scales if isinstance(s, (int, float))]
    return f"{min(scales, key=lambda s: abs(s - 0.5)):g}" if scales else None


def verdicts(doc: dict, config_json: str = "{}") -> tuple[Verdict, ...]:
    """Each figure of :data:`DEFAULT_BARS` judged on the report's JSON ``doc``."""
    own = _bars(config_json)
    out = []
    for figure, op, bar, label, field in DEFAULT_BARS:
        if figure.startswith("sensitivity@"):
            scale = _sensitivity_scale(doc)
            figure = f"sensitivity@{scale}" if scale else figure
            label = f"plan moved @{scale}" if scale else label
        bar_from = "hacaudit's default"
        if field and field in own:
            bar, bar_from = own[field], f"the run's eval.{field}"
        if not _applies(figure, doc):
            out.append(Verdict(figure, label, DOES_NOT_APPLY, None, None, None, 0, op, bar, bar_from, None))
            continue
        base, _, arg = figure.partition("@")
        est = GATE_FIGURES[base].get(doc, arg or None)
        (result,) = evaluate([Rule(label, figure, op, bar, "noninferior")], doc, CONFIDENCE)
        if not est.enough:
            status = NOT_ENOUGH if est.n else DOES_NOT_APPLY
        else:
            status = TRUSTED if result.passed else NOT_TRUSTED
        low, high = _interval(est)
        out.append(Verdict(figure, label, status, est.value, low, high, est.n, op, bar, bar_from, result.bound))
    return tuple(out)


def _interval(est) -> tuple[float | None, float | None]:
    """The estimate's two-sided 95% interval (a per-episode mean's is recomputed: its JSON
    form carries no interval)."""
    if not est.enough:
        return None, None
    if est.low is not None and est.high is not None:
        return est.low, est.high
    from hacaudit.audit.engine.intervals import bound

    return bound(est, 0.975, "lower"), bound(est, 0.975, "upper")


def run_line(meta: dict, config_json: str, algorithm: str | None) -> str:
    """``MountainCarContinuous-v0, eval log, hac-general-teacher, seed 1: 100 episodes, 6,790 env steps``."""
    algo = f", {algorithm}" if algorithm else ""
    cut = f" (truncated: {meta.get('incomplete_episodes', 0)} incomplete left out)" if meta.get("truncated") else ""
    return (f"{meta.get('env_id')}, {meta.get('kind')} log{algo}, seed {meta.get('seed')}: "
            f"{meta.get('episodes', 0):,} episodes, {meta.get('env_steps', 0):,} env steps{cut}")


def summarise(doc: dict, config_json: str, algorithm: str | None) -> RunSummary:
    """The summary of a report's JSON ``doc`` (of a log whose config is ``config_json``)."""
    ev = doc.get("evals") or {}
    solved = ev.get("last_solved") if ev.get("results") else None
    return RunSummary(run_line(doc.get("meta") or {}, config_json, algorithm), solved,
                      tuple(ev.get("last_missed") or ()), verdicts(doc, config_json))


#: What "solved" is judged on, said wherever it is printed: the trainer's rule, on point
#: estimates, against the run's own bars (never the verdicts' bounds).
SOLVED_BY = "the run's own bars, point estimates"


def solved_line(s: RunSummary) -> str:
    """``solved (the run's own bars, point estimates): yes``, or ``no; missed ...``."""
    head = f"solved ({SOLVED_BY}):"
    if s.solved is None:
        return f"{head} not known (the log has no evaluation result)"
    if s.solved:
        return f"{head} yes"
    return f"{head} no; missed " + "; ".join(s.missed) if s.missed else f"{head} no"


def counts_line(s: RunSummary) -> str:
    """``verdicts (one-sided 95% bound against the bar): 5 trusted, 1 does not apply``."""
    parts = [f"{s.count(st)} {st}" for st in (TRUSTED, NOT_TRUSTED, NOT_ENOUGH, DOES_NOT_APPLY) if s.count(st)]
    return f"verdicts (one-sided {CONFIDENCE:.0%} bound vs bar): {', '.join(parts) or 'none'}"


def legend_line() -> str:
    return f"[a, b]: the two-sided {CONFIDENCE:.0%} interval; *: the run's own bar, else hacaudit's"


def with_summary(report: Report, config_json: str) -> Report:
    """``report`` with its :class:`~hacaudit.audit.engine.summary.RunSummary` (computed again: a
    report whose sensitivity was replaced by a probe log's is judged on the probe's)."""
    from hacaudit.audit.engine.summary import summarise

    doc = to_json_dict(dataclasses.replace(report, summary=None))
    return dataclasses.replace(report, summary=summarise(doc, config_json, _algorithm(config_json)))


def _algorithm(config_json: str) -> str | None:
    from hacaudit.algo.registry import algorithm_name
    from hacaudit.config import TrainConfig

    try:
        return algorithm_name(TrainConfig.from_json(config_json))
    except (ValueError, KeyError, TypeError):
        return None


def missed_bars_of(result, run) -> list[str] | None:
    """The bars of the run's own config that ``result`` misses (what "solved" means, as
    ``train`` says it: :func:`hacaudit.solved.missed_bars`); ``None`` when the log's
    config cannot be read as a config of its env (a log written by hand)."""
    from hacaudit.config import TrainConfig
    from hacaudit.recording.codec import from_message
    from hacaudit.solved import missed_bars

    try:
        cfg = TrainConfig.from_json(run.config_json)
    except (ValueError, KeyError, TypeError):  # an older or hand-written config: the log's own flag stands
        return None
    if cfg.env.env_id != run.env_id:
        return None
    return missed_bars(from_message(result), cfg.env.solved_return, cfg.eval)


__all__ = ["CONFIDENCE", "DEFAULT_BARS", "DOES_NOT_APPLY", "NOT_ENOUGH", "NOT_TRUSTED", "TRUSTED",
           "SOLVED_BY", "RunSummary", "Verdict", "counts_line", "legend_line", "missed_bars_of", "solved_line", "summarise", "verdicts", "with_summary"]
