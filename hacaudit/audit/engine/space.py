"""The goal space the audit uses, and where each part of it came from.

:func:`audit_space` takes it from ``RunStarted.goal_space`` (schema 1.6), else from the
older fields (``goal_dims``, ``thresholds``) and the run's config (``hac.H``,
``env.rest_dims``), and checks it: a goal space no log can have (thresholds that are not
positive, goal dims outside the observation, a terminal box of the wrong size) ends the
audit with one line. Where neither gives H, :func:`infer_H` infers it once over the whole
log, before any figure is computed, and the report says so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from hacaudit.errors import LogError


@dataclass(frozen=True)
class AuditSpace:
    """The goal space the figures use, and where each part came from."""

    env_id: str
    goal_dims: tuple[int, ...]
    goal_dim_names: tuple[str, ...]
    thresholds: np.ndarray
    H: int | None
    H_source: str  #: "goal space", "config", "argument", "inferred" or "unknown"
    reward_goals: bool
    rest_dims: tuple[int, ...]
    terminal_low: tuple[float, ...]
    terminal_high: tuple[float, ...]
    n_obs: int | None  #: observation dims, when the goal space gives them
    source: str  #: "log" (RunStarted.goal_space) or "inferred" (older fields, config, the log's windows)

    def describe(self) -> dict[str, Any]:
        """The goal space as JSON-ready data (the report's ``meta.goal_space``)."""
        return {"source": self.source, "env_id": self.env_id, "goal_dims": list(self.goal_dims),
                "goal_dim_names": list(self.goal_dim_names),
                "thresholds": [float(t) for t in self.thresholds], "H": self.H, "H_source": self.H_source,
                "reward_goals": self.reward_goals, "rest_dims": list(self.rest_dims),
                "terminal_low": list(self.terminal_low), "terminal_high": list(self.terminal_high)}


def _config_value(config_json: str, *keys: str) -> Any:
    try:
        v = json.loads(config_json)
        for k in keys:
            v = v[k]
    except (ValueError, KeyError, TypeError):
        return None
    return v


def _config_H(config_json: str) -> int | None:
    h = _config_value(config_json, "hac", "H")
    return int(h) if isinstance(h, (int, float)) and not isinstance(h, bool) and h >= 1 else None


def _config_rest_dims(config_json: str, n_goal_dims: int) -> tuple[int, ...]:
    """The env spec's rest dims in the log's config; none where it names none or names them wrongly."""
    dims = _config_value(config_json, "env", "rest_dims")
    if not isinstance(dims, list) or not all(isinstance(i, int) and 0 <= i < n_goal_dims for i in dims):
        return ()
    return tuple(dims)


def _check_thresholds(where: str, dims: tuple[int, ...], thr: np.ndarray, what: str) -> None:
    if len(set(dims)) != len(dims) or any(d < 0 for d in dims):
        raise LogError(f"{where}: {what} goal dims {dims} are not distinct non-negative observation dims")
    if thr.size != len(dims):
        raise LogError(f"{where}: {what} has {thr.size} thresholds for {len(dims)} goal dims")
    if not np.all(np.isfinite(thr) & (thr > 0)):
        raise LogError(f"{where}: {what} thresholds {tuple(float(t) for t in thr)} must be positive and finite")


def audit_space(run: Any, where: str, H: int | None = None) -> AuditSpace:
    """The goal space of the log whose ``RunStarted`` is ``run`` (``H``: given by the caller).

    Raises :class:`LogError` for a goal space no log can have: thresholds that are not
    positive and finite or not one per goal dim, repeated goal dims, goal dims outside
    the observation box, rest dims or a terminal box that do not fit the goal dims, or
    ``RunStarted.goal_dims``/``thresholds`` that disagree with its ``goal_space``.
    """
    gs = getattr(run, "goal_space", None)
    if gs is None:
        dims = tuple(int(d) for d in run.goal_dims)
        thr = np.asarray(run.thresholds, dtype=np.float64)
        _check_thresholds(where, dims, thr, "RunStarted")
        h_cfg = _config_H(run.config_json)
        h, src = (H, "argument") if H is not None else ((h_cfg, "config") if h_cfg is not None else (None, "unknown"))
        return AuditSpace(run.env_id, dims, (), thr, h, src, True, _config_rest_dims(run.config_json, len(dims)),
                          (), (), None, "inferred")
    dims = tuple(int(d) for d in gs.goal_dims)
    thr = np.asarray(gs.thresholds, dtype=np.float64)
    _check_thresholds(where, dims, thr, "RunStarted.goal_space")
    low, high = np.asarray(gs.observation_low), np.asarray(gs.observation_high)
    n_obs = int(low.size) if low.size or high.size else None
    if n_obs is not None and high.size != n_obs:
        raise LogError(f"{where}: RunStarted.goal_space has {low.size} observation_low values and "
                       f"{high.size} observation_high values")
    if n_obs is not None and dims and max(dims) >= n_obs:
        raise LogError(f"{where}: RunStarted.goal_space goal dim {max(dims)} is outside the observation "
                       f"({n_obs} dims)")
    if run.goal_dims and tuple(int(d) for d in run.goal_dims) != dims:
        raise LogError(f"{where}: RunStarted.goal_dims {tuple(run.goal_dims)} disagree with its "
                       f"goal_space.goal_dims {dims}")
    rthr = np.asarray(run.thresholds, dtype=np.float64)
    if rthr.size and (rthr.shape != thr.shape or not np.array_equal(rthr, thr)):
        raise LogError(f"{where}: RunStarted.thresholds {tuple(rthr.tolist())} disagree with its "
                       f"goal_space.thresholds {tuple(thr.tolist())}")
    if gs.goal_dim_names and len(gs.goal_dim_names) != len(dims):
        raise LogError(f"{where}: RunStarted.goal_space has {len(gs.goal_dim_names)} goal dim names "
                       f"for {len(dims)} goal dims")
    if any(not 0 <= i < len(dims) for i in gs.rest_dims) or len(set(gs.rest_dims)) != len(gs.rest_dims):
        raise LogError(f"{where}: RunStarted.goal_space rest dims {tuple(gs.rest_dims)} are not distinct "
                       f"positions in its {len(dims)} goal dims")
    tl, th = np.asarray(gs.terminal_low), np.asarray(gs.terminal_high)
    if tl.size != th.size or (tl.size and tl.size != len(dims)):
        raise LogError(f"{where}: RunStarted.goal_space terminal box needs one low and one high value "
                       f"per goal dim ({len(dims)}), or none")
    if any(h < 1 for h in gs.horizons):
        raise LogError(f"{where}: RunStarted.goal_space horizons {tuple(gs.horizons)} must be at least 1")
    h, src = (H, "argument") if H is not None else (
        (int(gs.horizons[0]), "goal space") if gs.horizons else (None, "unknown"))
    return AuditSpace(gs.env_id or run.env_id, dims, tuple(gs.goal_dim_names), thr, h, src,
                      bool(gs.reward_goals), tuple(int(i) for i in gs.rest_dims),
                      tuple(float(v) for v in tl), tuple(float(v) for v in th), n_obs, "log")


def infer_H(messages) -> int | None:
    """H inferred once over the whole log: the longest goal window (a ``GoalOutcome``'s step
    less its ``GoalProposed``'s, else its ``steps_used``), from ``(topic, message)`` pairs of
    the ``/goal/proposed`` and ``/goal/outcome`` topics; None without any window."""
    started: dict[tuple[int, int], int] = {}
    longest = 0
    for topic, m in messages:
        key = (int(m.episode), int(m.goal_index))
        if topic == "/goal/proposed":
            started.setdefault(key, int(m.step))
        else:
            t0 = started.get(key)
            longest = max(longest, int(m.step) - t0 if t0 is not None else int(m.steps_used))
    return longest or None


#: What makes two reports' figures comparable, in the order a refusal names them.
SPACE_FIELDS = ("env_id", "goal_dims", "thresholds", "H", "reward_goals")


def space_of(meta: dict) -> dict[str, Any]:
    """The goal space of a report's ``meta`` (JSON data: ``to_json_dict(report)["meta"]``, or a
    baseline report's): env id, goal dims, thresholds, H and, where the log gave its goal space,
    whether goals carry a minimum reward. Reports written before the goal space (no
    ``meta.goal_space``) give the first four."""
    gs = meta.get("goal_space") or {}
    out: dict[str, Any] = {"env_id": meta.get("env_id"), "goal_dims": list(meta.get("goal_dims") or ()),
                           "thresholds": [float(t) for t in meta.get("thresholds") or ()], "H": meta.get("H")}
    if gs.get("source") == "log":
        out["reward_goals"] = bool(gs.get("reward_goals"))
    return out


def space_differences(a: dict, b: dict) -> list[str]:
    """The fields of :data:`SPACE_FIELDS` in which the goal spaces of two reports' ``meta``
    differ, each as ``"name A vs B"`` (a field one of them does not give, or gives as unknown,
    is not compared).

    >>> a = {"env_id": "E", "goal_dims": [0, 1], "thresholds": [0.05, 0.05], "H": 20}
    >>> space_differences(a, {**a, "thresholds": [0.01, 0.02], "H": None})
    ['thresholds [0.05, 0.05] vs [0.01, 0.02]']
    """
    sa, sb = space_of(a), space_of(b)
    return [f"{k} {sa[k]} vs {sb[k]}" for k in SPACE_FIELDS
            if sa.get(k) is not None and sb.get(k) is not None and sa[k] != sb[k]]


__all__ = ["SPACE_FIELDS", "AuditSpace", "audit_space", "infer_H", "space_differences", "space_of"]
