"""Sensitivity (Appendix D.2): how far goals and plans move when a logged state is perturbed.

Summarised from ``/probe`` messages (:class:`~hacaudit.events.ProbeResult`, written by
:func:`hacaudit.runs.probe.probe`): in the log itself, or in a probe log read by
:func:`read_probe_log`. Unlike the other figures it folds messages, not episodes.
"""

from __future__ import annotations

import math
import os
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from hacaudit.audit.engine.figures.base import Bar, Compared, Gated, json_at
from hacaudit.audit.engine.intervals import Estimate, from_json
from hacaudit.audit.engine.report import SensitivityAtScale, SensitivityReport, Share
from hacaudit.audit.engine.stats import describe
from hacaudit.audit.engine.tables import fmt_pct, fmt_short
from hacaudit.errors import LogError
from hacaudit.events import ProbeResult, RunStarted
from hacaudit.recording import TOPICS, LogReader
from hacaudit.run_files import PROBE_SUFFIX

#: Topic of the sensitivity probes (Appendix D.2) that ``hacaudit probe`` writes.
PROBE_TOPIC = TOPICS[ProbeResult]


def companion_path(log_path: str | os.PathLike[str]) -> Path:
    """Where ``hacaudit probe`` writes by default, and where ``report`` looks: ``RUN.probe.mcap``."""
    return Path(log_path).with_suffix(PROBE_SUFFIX)


SENSITIVITY_DEFINITION = (
    "hacaudit probe perturbs the goal dims of sampled logged states by Gaussian noise of std "
    "noise scale x threshold (other dims as logged) and re-queries the top policy; "
    "goal change = max over goal dims of |goal state change| / threshold; perturbation = the same "
    "for the state; per unit = goal change / perturbation (probes with perturbation 0 left out); "
    "plan change = max over the goals both plans have and the goal dims; a plan moved beyond the "
    "thresholds when that change is >= 1 or the plans differ in length (a missing goal is a change; "
    "probe logs older than schema 1.2 lack the lengths and compare the shorter length only); "
    "reward change = max over the goals both plans have of |minimum reward change|, env units"
)


class Sensitivity:
    """Running sensitivity figures, per noise scale, of ``ProbeResult`` messages or events.

    Memory: 24 bytes per probe (the per-unit, goal-change and plan-change values, for
    their medians) plus the set of probed sample indexes.
    """

    name = "sensitivity"
    gates = (Gated("sensitivity", lambda doc, arg: plans_moved(doc, arg), False, True,
                   "share of probes whose plan moved beyond the thresholds, sensitivity@SCALE"),)
    compared = (Compared("plans moved beyond the thresholds by the probe @0.5",
                         lambda doc: plans_moved(doc, "0.5"), "estimate", "sensitivity@0.5"),)
    #: judged at the probed noise scale nearest 0.5 (the summary writes the scale it used)
    verdicts = (Bar("sensitivity@0.5", "<=", 0.2, "plan moved @0.5"),)

    @staticmethod
    def sentence(doc: dict) -> str | None:
        return sensitivity_sentence(doc)

    def __init__(self) -> None:
        # scale -> [per_unit, goal, plan, goal beyond, plan beyond, length changed, reward change,
        #           probes with lengths]
        self.scales: dict[float, list] = {}
        self.samples: set[int] = set()
        self.probes = 0

    def add(self, m: Any) -> None:
        """Fold one probe (a ``/probe`` protobuf message or a :class:`ProbeResult`)."""
        acc = self.scales.get(m.noise_scale)
        if acc is None:
            acc = self.scales[float(m.noise_scale)] = [array("d"), array("d"), array("d"), 0, 0, 0,
                                                       array("d"), 0]
        self.probes += 1
        self.samples.add(int(m.step))
        if m.perturbation > 0:
            acc[0].append(m.goal_change / m.perturbation)
        acc[1].append(m.goal_change)
        acc[2].append(m.plan_change)
        acc[3] += bool(m.beyond_threshold)
        known = m.plan_goals_original > 0 or m.plan_goals_perturbed > 0  # schema 1.2 probe logs
        longer = known and m.plan_goals_original != m.plan_goals_perturbed
        acc[4] += bool(m.plan_change >= 1.0 or longer)
        acc[5] += bool(longer)
        acc[7] += bool(known)
        if known:
            acc[6].append(m.plan_reward_change)

    def report(self, source: str, *, truncated: bool = False, where: str = "") -> SensitivityReport:
        """The figures, ``source`` being ``"log"`` or a probe log's path."""
        if not self.probes:
            return SensitivityReport(False, f"no probe data (no {PROBE_TOPIC} topic in {where or source})")

        def dist(a: array):
            return describe(np.frombuffer(a, dtype=np.float64) if a else np.zeros(0))

        per_scale = tuple(
            SensitivityAtScale(scale, len(acc[1]), dist(acc[0]), dist(acc[1]), dist(acc[2]),
                               Share.of(acc[3], len(acc[1])), Share.of(acc[4], len(acc[1])),
                               Share.of(acc[5], acc[7]), dist(acc[6]))
            for scale, acc in sorted(self.scales.items())
        )
        origin = f"the log's {PROBE_TOPIC} topic" if source == "log" else source
        note = (f"{self.probes:,} probes of {len(self.samples):,} logged states at "
                f"{len(per_scale)} noise scale(s), from {origin}")
        if truncated:
            note += " (the probe log is truncated: its complete chunks are used)"
        return SensitivityReport(True, note, source=source, samples=len(self.samples),
                                 probes=self.probes, per_scale=per_scale,
                                 definition=SENSITIVITY_DEFINITION)


def read_probe_log(path: str | os.PathLike[str], run: RunStarted | None = None) -> SensitivityReport:
    """The sensitivity figures of the ``/probe`` topic of the log at ``path``.

    With ``run`` (the audited log's ``RunStarted``), a probe log of another env, goal
    dims or thresholds is refused. Raises :class:`~hacaudit.errors.LogError`.
    """
    reader = LogReader(path)
    meta = reader.metadata
    if run is not None and (
        meta.env_id != run.env_id
        or tuple(meta.goal_dims) != tuple(run.goal_dims)
        or np.shape(meta.thresholds) != np.shape(run.thresholds)
        or not np.allclose(meta.thresholds, run.thresholds)
    ):
        raise LogError(
            f"{path} probes {meta.env_id} (goal dims {tuple(meta.goal_dims)}, thresholds "
            f"{tuple(float(t) for t in meta.thresholds)}), not the audited log's {run.env_id} "
            f"(goal dims {tuple(run.goal_dims)}, thresholds {tuple(float(t) for t in run.thresholds)})"
        )
    acc = Sensitivity()
    for _topic, m in reader.messages(PROBE_TOPIC):
        acc.add(m)
    return acc.report(str(path), truncated=reader.truncated)


def plans_moved(doc: dict, arg: str | None) -> Estimate:
    """The share of probes at noise scale ``arg`` whose plan moved beyond the thresholds, from a
    report's JSON (a Wilson interval on the probes: 20 at least)."""
    from hacaudit.audit.engine.policy import PolicyError

    try:
        scale = float(arg)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise PolicyError(f"needs a noise scale after '@', got {arg!r}") from None
    for s in json_at(doc, "sensitivity", "per_scale") or []:
        if math.isclose(s["noise_scale"], scale):
            share = s["plan_beyond"]
            n, p = share["total"], share["share"]
            enough = n >= 20 and p is not None
            return Estimate(p if enough else None, n, n, None, None, 0.95, enough, share["count"], "share", float(n))
    return from_json(None)


def sensitivity_sentence(doc: dict) -> str | None:
    sens = doc.get("sensitivity")
    if not isinstance(sens, dict):
        return None
    if not sens.get("available"):
        return f"Sensitivity: {sens.get('note') or 'no probe data'}."
    rows = [r for r in sens.get("per_scale") or [] if isinstance(r, dict)]
    last = rows[-1] if rows else {}
    moved = next((x for x in (json_at(last, "goal_beyond", "share"), last.get("goal_beyond"), last.get("beyond"))
                  if isinstance(x, (int, float)) and not isinstance(x, bool)), None)
    return ("Sensitivity to small changes of the state: at the largest noise scale "
            f"({fmt_short(last.get('noise_scale', last.get('scale')))}), {fmt_pct(moved)} of goals moved a "
            "threshold or more.")

__all__ = ["PROBE_TOPIC", "SENSITIVITY_DEFINITION", "Sensitivity", "companion_path", "read_probe_log"]
