"""How a results section says what its runs were, in words, from their logged configs.

The sentences under each env's heading of docs/results.md: the solved bars the runs trained
to (return and reach, non-trivial goals, plans, a confirming evaluation, a confidence
margin), the goal-picker's plan terms, the learners, the held-out episodes; and the row
names, which give a run's learner where one algorithm's runs differ in it. Used by
:mod:`hacaudit.audit.results.section`, which lays out the tables.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from typing import Any

from hacaudit.algo.registry import names as algorithm_names
from hacaudit.audit.results.runs import RunSummary


def algorithm_order(algorithm: str) -> tuple[int, str]:
    """The paper's order of algorithms; a row named for its learner too goes with its algorithm."""
    known, name = algorithm_names(), algorithm.split(" (")[0]
    return (known.index(name) if name in known else len(known), algorithm)


def algorithms_by(runs: Sequence[RunSummary], label: Callable[[dict], Any]) -> dict[Any, list[str]]:
    """The runs' algorithms (in the paper's order) grouped by ``label`` of a run's config (as
    a dict); runs whose label is empty or None are left out."""
    by: dict[Any, list[str]] = {}
    for r in sorted(runs, key=lambda r: algorithm_order(r.algorithm)):
        key = label(json.loads(r.config_json))
        if key and r.algorithm not in by.setdefault(key, []):
            by[key].append(r.algorithm)
    return by


def reach_bar(runs: Sequence[RunSummary]) -> str:
    """The runs' goal-reach bar (``eval.min_reach_rate`` of their logged configs)."""
    bars = sorted({json.loads(r.config_json).get("eval", {}).get("min_reach_rate", 0.95) for r in runs})
    return " / ".join(f"{b:.0%}" for b in bars)


Clause = tuple[str, str]  #: (whose runs: "every algorithm" or "A, B", what they were solved only when)


def clauses(runs: Sequence[RunSummary], label: Callable[[dict], Any], said: Callable[[Any], str]) -> list[Clause]:
    """One clause per value of ``label`` (of a run's config, as for :func:`algorithms_by`),
    said by ``said``, with the algorithms whose runs have it ("every algorithm" where all the
    runs do); none when no run has one."""
    labels = [label(json.loads(r.config_json)) for r in runs]
    return [("every algorithm" if labels.count(key) == len(runs) else ", ".join(algos), said(key))
            for key, algos in sorted(algorithms_by(runs, label).items())]


def sentences(clauses: Sequence[Clause]) -> str:
    """One sentence per group of runs ("Runs of A were solved only when X; and Y."), in the
    order the groups first appear."""
    by: dict[str, list[str]] = {}
    for who, clause in clauses:
        by.setdefault(who, []).append(clause)
    return "".join(f" Runs of {who} were solved only when "
                   + ("; ".join(cs[:-1]) + "; and " + cs[-1] if len(cs) > 1 else cs[0]) + "."
                   for who, cs in by.items())


def eval_key(name: str, default: float) -> Callable[[dict], Any]:
    """A run config's ``eval.NAME`` (``default`` where the config predates the key)."""
    return lambda cfg: cfg.get("eval", {}).get(name, default)


def plan_bars_of(cfg: dict) -> tuple[float, float] | None:
    ev = cfg.get("eval", {})
    b = (ev.get("min_reliability_k2", 0.0), ev.get("min_reliability_k3", 0.0))
    return b if max(b) > 0 else None


def plan_bars_said(b: tuple[float, float]) -> str:
    return "their plans came true too: " + " and ".join(
        f"goal {k} {v:.0%} of the time" for k, v in zip((2, 3), b) if v > 0) + " (plan reliability)"


#: The solved bars beyond return and reach that a section names, each as (the run config's
#: value, how the page says it), in the order the page says them.
BARS: dict[str, tuple[Callable[[dict], Any], Callable[[Any], str]]] = {
    "nontrivial": (eval_key("min_nontrivial_reach_rate", 0.0),  # eval.min_nontrivial_reach_rate
                   lambda bar: f"{bar:.0%} of their goals not satisfied at proposal were reached too"),
    "share": (eval_key("min_nontrivial_share", 0.0),  # eval.min_nontrivial_share
              lambda bar: f"at least {bar:.0%} of their goals were not satisfied at proposal"),
    "plans": (plan_bars_of, plan_bars_said),  # eval.min_reliability_k2 / k3
    "confirm": (eval_key("confirm_episodes", 0),  # eval.confirm_episodes
                lambda n: f"the same weights cleared every bar again on {n:,} other episodes (a confirming evaluation)"),
    "confidence": (eval_key("return_confidence", 0.0),  # eval.return_confidence
                   lambda c: f"the mean return less its one-sided {c:.0%} margin cleared the return bar"),
}


def bars(runs: Sequence[RunSummary], *names: str) -> str:
    """The sentences of the runs' solved bars ``names`` (all of them by default); empty where
    no run set one."""
    return sentences([c for name in (names or BARS) for c in clauses(runs, *BARS[name])])


def held_out_sentence(held: Sequence[RunSummary]) -> str:
    episodes = sorted({int(r.held_out[1].episodes) for r in held})
    per_run = " / ".join(f"{n:,}" for n in episodes)
    runs = f"{len(held)} run" + ("s" if len(held) != 1 else "")
    return (f"Returns and explanations on held-out episodes ({runs}, {per_run} episodes each, env seeds "
            "2**31 + i, which neither training nor its evaluations used). A run stops at an evaluation "
            "that clears its solved bars, so a figure a bar selects on (the return among them) is at least "
            "the bar on that evaluation's episodes; here it is measured on others (no probes: sensitivity "
            "is above):")


#: How the page names each of the goal-picker's plan terms (config.TOP_LEVEL_TERMS).
TERM_NAMES = {"smooth_weight": "smoothness", "consistency_weight": "plan consistency",
               "lead_weight": "goal lead"}


def learner_of(cfg: dict) -> tuple[str, str]:
    """What learns at the top and at the bottom level of a run (its config as a dict)."""
    hac = cfg.get("hac", {})
    return tuple(hac.get(level, {}).get("algo", "td3").upper() for level in ("top", "bottom"))


def labelled(runs: Sequence[RunSummary]) -> list[RunSummary]:
    """The runs, each named for its row of the page: its algorithm, and where runs of one
    algorithm and env trained with different learners, its learner too ("hac-general-teacher
    (SAC)"), so that no row, curve or IQM pools runs of two learners."""
    learners = [learner_of(json.loads(r.config_json)) for r in runs]
    seen: dict[tuple[str, str], set] = {}
    for r, learner in zip(runs, learners):
        seen.setdefault((r.env_id, r.algorithm), set()).add(learner)
    out = []
    for r, (top, bottom) in zip(runs, learners):
        if len(seen[(r.env_id, r.algorithm)]) > 1:
            name = top if top == bottom else f"{top} top, {bottom} bottom"
            r = dataclasses.replace(r, algorithm=f"{r.algorithm} ({name})")
        out.append(r)
    return out


def learners(runs: Sequence[RunSummary]) -> str:
    """What learns at each level (``hac.top.algo`` / ``hac.bottom.algo``), said per algorithm
    where the runs differ."""
    def learner(cfg: dict) -> str:
        top, bottom = learner_of(cfg)
        return f"{top} at both levels" if top == bottom else f"{top} at the top, {bottom} at the bottom"

    by = algorithms_by(runs, learner)
    if len(by) == 1:
        return f" Learner: {next(iter(by))}."
    return " Learners: " + "; ".join(f"{', '.join(a)}: {said}" for said, a in by.items()) + "."


def plan_terms(runs: Sequence[RunSummary]) -> str:
    """The goal-picker's plan terms the runs trained with (``hac.top`` weights above 0, see
    ``config.TOP_LEVEL_TERMS``), said per algorithm; empty when none had one."""
    from hacaudit.config import TOP_LEVEL_TERMS

    def terms(cfg: dict) -> str:
        top = cfg.get("hac", {}).get("top", {})
        return ", ".join(f"{TERM_NAMES.get(t, t)} (`hac.top.{t}` {top[t]:g})" for t in TOP_LEVEL_TERMS
                         if top.get(t, 0.0) > 0)
    return "".join(f" The goal-picker of {', '.join(a)} trained with the plan terms {on}."
                   for on, a in algorithms_by(runs, terms).items())
