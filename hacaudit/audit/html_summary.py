"""The sentences under the HTML report's verdicts: one per area the report document has, in
plain words without a judgement of their own (the verdicts are the report's summary,
:mod:`hacaudit.audit.summary`, shown above them). The verdict each area once had by the
rules of thumb below is still returned, for callers that sort by it."""

from __future__ import annotations

from typing import Any

from hacaudit.audit.html_format import (
    fmt_num,
    fmt_pct,
    interval_text,
    is_interval,
    is_num,
    is_summary,
    point_of,
)

#: What the summary calls good, doubtful and poor: (good at least, poor below).
REACH_RULE = (0.9, 0.7)
RELIABLE_SHARE = 0.8  #: a plan goal "holds" when at least this share of them is realised

def _get(d: Any, *path: Any) -> Any:
    for p in path:
        if isinstance(d, dict):
            d = d.get(p)
        elif isinstance(d, list) and isinstance(p, int) and -len(d) <= p < len(d):
            d = d[p]
        else:
            return None
    return d


def _verdict(value: float | None, good: float, poor: float, higher_is_better: bool = True) -> str:
    if not is_num(value):
        return "none"
    v = value if higher_is_better else -value
    g, p = (good, poor) if higher_is_better else (-good, -poor)
    return "good" if v >= g else ("poor" if v < p else "doubtful")


def _reach(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    reach = doc.get("reach")
    if isinstance(reach, dict):
        m = _get(reach, "per_episode", "mean")
        v = _verdict(m, *REACH_RULE)
        nontrivial = _get(doc, "goal_lead", "by_proposer", "agent", "reach_nontrivial")
        trivial = _get(doc, "goal_lead", "by_proposer", "agent", "trivial")
        lead = (f" Of the goals not already satisfied when proposed, {interval_text(nontrivial)} were "
                f"reached; {fmt_pct(point_of(trivial))} of goals were satisfied at proposal."
                if is_interval(nontrivial) else "")
        found.append(("reach", v, f"Goals: a mean of {fmt_pct(m)} of each episode's goals were "
                                f"reached, over {fmt_num(_get(reach, 'per_episode', 'n'))} episodes.{lead}"))


def _reward(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    reward = doc.get("reward")
    if isinstance(reward, dict):
        m = _get(reward, "met", "share")
        v = _verdict(m, *REACH_RULE)
        found.append(("reward", v, f"Desired rewards: {fmt_pct(m)} of goals collected at least their minimum "
                                 f"(median margin {fmt_num(_get(reward, 'margin', 'median'))})."))


def _reliability(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    rel = doc.get("reliability")
    if isinstance(rel, dict):
        per_k = rel.get("per_k") if isinstance(rel.get("per_k"), list) else []
        # (k, realised interval): judged on the interval's lower bound, so that few plans
        # cannot make a plan look reliable; "not enough data" ends the run of trusted goals
        rows = [(r.get("k"), r.get("realised")) for r in per_k if isinstance(r, dict)]
        held = 0
        for k, iv in rows:
            if is_interval(iv) and iv.get("enough", True) and is_num(iv.get("low")) \
                    and iv["low"] >= RELIABLE_SHARE:
                held = k
            else:
                break
        first = point_of(rows[0][1]) if rows else None
        after = next((iv for k, iv in rows if k == held + 1), None)
        v = "none" if not rows else ("good" if held >= 2 else "doubtful" if held == 1 else "poor")
        upto = "goal 1 of a plan was" if held == 1 else f"goals 1 to {held} of a plan were each"
        nxt = f"; goal {held + 1}: {interval_text(after)}" if is_interval(after) else ""
        if not rows:
            sentence = "Plan reliability cannot be judged: the log has no plans."
        elif held:
            sentence = (f"Plans: {upto} realised, in order and in time, at least {RELIABLE_SHARE:.0%} of "
                        f"the time with 95% confidence. Goal 1: {interval_text(rows[0][1])}{nxt}.")
        else:
            sentence = (f"Plans: goal 1 was realised in order and in time in {fmt_pct(first)} of plans "
                        f"({interval_text(rows[0][1])}).")
        found.append(("reliability", v, sentence))


def _plan_horizon(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    hz = doc.get("plan_horizon")
    if isinstance(hz, dict) and is_summary(hz.get("steps")):
        left, goal = hz.get("steps_left"), hz.get("to_last_goal")
        room = (f"; the median plan had {fmt_num(left['median'])} steps left in its episode"
                if is_summary(left) else "")
        alone = (f"; to their last goal alone, {fmt_num(goal['median'])}" if is_summary(goal) else "")
        found.append(("plan_horizon", "info", f"Plans explain a median of {fmt_num(hz['steps']['median'])} env "
                                            f"steps ahead before their first goal that fails, or to the "
                                            f"episode's end where it ended, or stayed, at their stable last goal (quartiles "
                                            f"{fmt_num(hz['steps']['q1'])} to {fmt_num(hz['steps']['q3'])}, "
                                            f"{fmt_num(hz.get('plans'))} plans{alone}{room})."
                                            + _moving_fixed_points(hz)))


def _moving_fixed_points(hz: dict[str, Any]) -> str:
    """A sentence on the plans that ended at a fixed point in motion, where there are any."""
    by_end = hz.get("end_outcomes_by_end")
    if not isinstance(by_end, dict) or not isinstance(by_end.get("fixed_point_moving"), dict):
        return ""
    moving = by_end["fixed_point_moving"]
    n = sum(v for v in moving.values() if is_num(v))
    stable = sum(v for c in by_end.values() if isinstance(c, dict) for v in c.values() if is_num(v))
    if not n or not stable:
        return ""
    return (f" {fmt_num(n)} of the {fmt_num(stable)} plans that ended at a stable goal ({fmt_pct(n / stable)}) "
            f"ended at a fixed point in motion, a goal that the world cannot hold; "
            f"{fmt_num(moving.get('came_true', 0))} of those came true.")


def _stability(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    st = doc.get("stability")
    if isinstance(st, dict):
        b = _get(st, "same_goal", 0, "beyond")
        v = _verdict(b, 0.2, 0.5, higher_is_better=False)
        found.append(("stability", v, "Plan stability: "
                                    f"while the same goal is in force, the next plan's first goal moved by "
                                    f"a threshold or more {fmt_pct(b)} of the time."))


def _plan_length(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    pl = doc.get("plan_length")
    if isinstance(pl, dict) and is_num(pl.get("plans")):
        limit = pl.get("max_goals")
        share = 1.0 - limit / pl["plans"] if is_num(limit) and pl["plans"] else None
        found.append(("plan_length", "info", f"Plans hold {fmt_num(pl.get('mean'))} goals on average; "
                                           f"{fmt_pct(share)} of them stopped before the goal limit "
                                           "(at a fixed point, or a goal that ends the episode)."))


def _sensitivity(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    sens = doc.get("sensitivity")
    if isinstance(sens, dict):
        if not sens.get("available"):
            found.append(("sensitivity", "none", "Sensitivity: "
                                               f"{sens.get('note') or 'no probe data'}."))
        else:
            rows = [r for r in sens.get("per_scale") or [] if isinstance(r, dict)]
            last = rows[-1] if rows else {}
            moved = next((x for x in (_get(last, "goal_beyond", "share"), last.get("goal_beyond"),
                                      last.get("beyond")) if is_num(x)), None)
            v = _verdict(moved, 0.2, 0.5, higher_is_better=False)
            found.append(("sensitivity", v, "Sensitivity to small changes of the state: at the largest noise scale "
                                          f"({fmt_num(last.get('noise_scale', last.get('scale')))}), {fmt_pct(moved)} of goals moved a threshold or more."))


def _hindsight(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    hs = doc.get("hindsight")
    if isinstance(hs, dict):
        s = _get(hs, "replaced", "share")
        found.append(("hindsight", _verdict(s, 0.1, 0.3, higher_is_better=False),
                    f"{fmt_pct(s)} of goals were replaced by what was reached (hindsight actions)."))


def _teacher(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    te = doc.get("teacher")
    if isinstance(te, dict):
        s = _get(te, "teacher", "share")
        found.append(("teacher", "info", f"The teacher took {fmt_pct(s)} of the env steps: "
                                       + ("the agent's own goals are what is audited." if is_num(s) and s == 0
                                          else "part of what is audited is the teacher's.")))


def _episodes(doc: dict[str, Any], found: list[tuple[str, str, str]]) -> None:
    ep = doc.get("episodes")
    if isinstance(ep, dict):
        found.append(("episodes", "info", f"Mean return {fmt_num(_get(ep, 'returns', 'mean'))} over "
                                        f"{fmt_num(_get(ep, 'returns', 'n'))} episodes (slope "
                                        f"{fmt_num(_get(ep, 'return_trend', 'slope_per_episode'))} per episode)."))


#: One function per area, in the order of the summary; each appends its sentence when the
#: document has the area.
_AREAS = (_reach, _reward, _reliability, _plan_horizon, _stability, _plan_length, _sensitivity, _hindsight, _teacher, _episodes)


def summary(doc: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(section, verdict, sentence) for each area the document has."""
    out: list[tuple[str, str, str]] = []
    for area in _AREAS:
        area(doc, out)
    return out
