"""The comparison table of a sweep (the paper's Figure 5 in numbers), as Markdown, from logs alone.

Every figure comes from the runs' logs (:mod:`hacaudit.audit.results.runs`): the
``RunEnded`` record of each ``train.mcap`` (why it stopped, where it was solved,
its training wall time) and the ``EvalResult`` of each ``eval.mcap`` (the final
deterministic evaluation). The same logs always give the same text.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence

from hacaudit.audit.results.curves import CARRY_RULE
from hacaudit.audit.results.runs import RunSummary
from hacaudit.audit.results.words import (
    algorithm_order,
    bars,
    held_out_sentence,
    labelled,
    learners,
    plan_terms,
    reach_bar,
)


def _median_range(values: Sequence[float], fmt: str) -> str:
    if not values:
        return "—"
    med = statistics.median(values)
    if len(values) == 1:
        return format(med, fmt)
    return f"{format(med, fmt)} ({format(min(values), fmt)} – {format(max(values), fmt)})"


def _mean_std(values: Sequence[float], fmt: str) -> str:
    if not values:
        return "—"
    if len(values) == 1:
        return format(values[0], fmt)
    return f"{format(statistics.fmean(values), fmt)} ± {format(statistics.pstdev(values), fmt)}"


def _iqm(values: Sequence[float], fmt: str, unit: str = "", *, scale: float = 1.0,
         items: Sequence[int] | None = None) -> str:
    """IQM [95% stratified bootstrap interval] (n runs), or a dash without values; each
    figure times ``scale``. With ``items`` (the goals behind each value, a share), the
    interval is never narrower than their pooled Wilson one
    (:func:`~hacaudit.audit.results.seeds.iqm_interval`)."""
    from hacaudit.audit.results.seeds import iqm_interval

    kept = [(v, n) for v, n in zip(values, items if items is not None else [None] * len(values)) if v is not None]
    if not kept:
        return "—"
    e = iqm_interval([[v for v, _ in kept]], items=[[n for _, n in kept]] if items is not None else None)

    def f(x: float) -> str:
        return format(x * scale, fmt)

    if e.low is None:
        return f"{f(e.value)}{unit} (n = 1)"
    if unit == "%" and scale == 100.0:  # a share: its ends keep the digits that keep them off the point
        from hacaudit.audit.engine.tables import interval_end

        return f"{f(e.value)}{unit} [{interval_end(e.low)}, {interval_end(e.high)}] (n = {e.n})"
    return f"{f(e.value)}{unit} [{f(e.low)}, {f(e.high)}] (n = {e.n})"


def explanation_row(algorithm: str, runs: Sequence[RunSummary], held_out: bool = False) -> list[str]:
    """One row of the explanation table: each figure's IQM over the runs that have it (of
    their held-out evaluations with ``held_out``)."""
    ex = ([r.held_out[0] for r in runs if r.held_out is not None] if held_out
          else [r.explanation for r in runs if r.explanation is not None])

    def share(name: str) -> str:  # a share over runs: floored by the items behind it where all have some
        kept = [x for x in ex if getattr(x, name) is not None]
        counts = [x.items.get(name, 0) for x in kept]
        return _iqm([getattr(x, name) for x in kept], ".1f", "%", scale=100.0,
                    items=counts if counts and all(n > 0 for n in counts) else None)

    horizon = _iqm([x.horizon_median for x in ex if x.horizon_median is not None], ".0f", "")
    return [algorithm, share("nontrivial_reach"), share("not_trivial"), share("reliability_k2"),
            share("reliability_k3"), horizon, share("goal_moved")]


def held_out_row(algorithm: str, runs: Sequence[RunSummary], threshold: float) -> list[str]:
    """One row of the held-out table: how many runs' held-out mean return is at the solved
    return or above, the IQMs of that return and of the goal reach, then the explanation
    figures of those episodes."""
    res = [r.held_out[1] for r in runs if r.held_out is not None]
    at = sum(float(e.mean_return) >= threshold for e in res)
    return [algorithm, f"{at} / {len(res)}", _iqm([float(e.mean_return) for e in res], ".1f"),
            _iqm([float(e.mean_reach_rate) for e in res], ".1f", "%", scale=100.0, items=[e.goals for e in res]),
            *explanation_row(algorithm, runs, held_out=True)[1:]]


def _H(runs: Sequence[RunSummary]) -> str:
    """The runs' steps per goal (``hac.H`` of their logged configs)."""
    values = sorted({json.loads(r.config_json).get("hac", {}).get("H") for r in runs} - {None})
    return ", ".join(str(h) for h in values) or "?"


def _budget(runs: Sequence[RunSummary]) -> str:
    steps = sorted({json.loads(r.config_json).get("max_env_steps") for r in runs} - {None})
    return ", ".join(f"{s:,}" for s in steps) or "?"


def algorithm_row(algorithm: str, runs: Sequence[RunSummary]) -> list[str]:
    """One row of the comparison table."""
    solved = [r for r in runs if r.solved]
    steps = [float(r.solved_at_step) for r in solved if r.solved_at_step is not None]
    walls = [float(r.ended.wall_s) for r in solved if r.ended is not None]
    finals = [r.final for r in runs if r.final is not None]
    returns = [f.mean_return for f in finals]
    reach = [f.mean_reach_rate * 100 for f in finals]
    return [
        algorithm,
        _H(runs),
        _budget(runs),
        f"{len(solved)} / {len(runs)}",
        _median_range(steps, ",.0f"),
        _median_range(walls, ".0f"),
        _mean_std(returns, ".1f"),
        _iqm(returns, ".1f"),
        _mean_std(reach, ".1f") + ("%" if reach else ""),
    ]


def run_row(r: RunSummary) -> list[str]:
    """One row of the per-run table."""
    e, f = r.ended, r.final
    return [
        r.algorithm, str(r.seed), e.reason if e else "no RunEnded",
        f"{e.step:,}" if e else "—",
        f"{r.solved_at_step:,}" if r.solved_at_step is not None else "—",
        f"{e.wall_s:.0f}" if e else "—",
        _agent_steps(r),
        f"{f.mean_return:.2f} ± {f.std_return:.2f}" if f else "—",
        f"{f.mean_reach_rate:.1%}" if f else "—",
        str(f.episodes) if f else "—",
    ]


def _agent_steps(r: RunSummary) -> str:
    """The env steps the run's agent took itself, and their share of its training steps."""
    t = r.train_steps
    return "—" if t is None or t.agent_share is None else f"{t.agent:,} ({t.agent_share:.0%})"


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    right = [h not in ("algorithm", "stopped") for h in headers]
    lines = ["| " + " | ".join(headers) + " |",
             "|" + "|".join("---:" if r else "---" for r in right) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


#: How the page says where each env's section came from.
_SECTION_SOURCE = "Generated from these runs' logs by `{command}`."


def _header() -> list[str]:
    return [
        "# Results",
        "",
        "Each env's section is generated from its runs' logs by the command it names; do not edit",
        "by hand. `benchmarks/make_results.py` writes the sections of the envs its runs are of and",
        "keeps the page's other sections as they are, so one env's results can be brought up to",
        "date without the other's runs. Every number is read from the runs' `train.mcap`",
        "(`RunEnded`: why training stopped, where it was solved, its wall time) and `eval.mcap`",
        "(the final deterministic evaluation, without the teacher), and where a run has one",
        "`held_out.mcap` (its checkpoint evaluated again on held-out env seeds). Re-running the",
        "script on the same logs gives the same section. A row is an algorithm; where runs of",
        "one algorithm trained with different learners, each learner has its own row, named for it.",
        "",
        "- **Solved**: training stopped at a full evaluation (100 episodes by default) with a mean",
        "  return at or above the env's threshold **and** a mean goal-reach rate at or above the",
        "  run's `eval.min_reach_rate` (given per env below; 95% unless the env's defaults differ),",
        "  and the other bars a section names (where a run asked for a confirming evaluation, the",
        "  same weights cleared them all again on episodes no evaluation of the run had seen).",
        "- **Env steps to solve** count every env step of training, teacher steps included. The",
        "  per-run table says how many of them the agent took itself (the rest are teacher",
        "  windows, or random steps without a teacher): the paper's code counted only those.",
        "- **Wall time to solve** is the training process's time up to that evaluation (it includes",
        "  the in-training evaluations, not the final one), measured while other work shared the",
        "  machine: compare it within a sweep, not across machines.",
        "- **Final return** and **goal reach**: the final evaluation of each run (of its last",
        "  weights, solved or not): mean ± std over runs, and for the return the interquartile",
        "  mean (IQM: the mean of the middle half of the runs) with its 95% stratified bootstrap",
        "  interval (`hacaudit/audit/results/seeds.py`; with 5 runs it covers the true IQM about 90% of",
        "  the time, `tests/test_seeds.py`).",
        "- **Explanations**: `hacaudit report` of each run's final evaluation, the agent's own goals:",
        "  reach of goals at least one threshold away when proposed, the share of goals that were not",
        "  already satisfied, plan reliability at goals 2 and 3 (in order, in time, window inside the",
        "  episode or the episode terminated), the median plan horizon in env steps (to the episode's end",
        "  where a plan's stable last goal is where the episode ended), and (with a probe log) the share",
        "  of probes at noise 0.25 thresholds that moved the first goal by a threshold or more; IQM [95%",
        "  interval] over the runs that have the figure (for a share, at least as wide as the pooled",
        "  Wilson interval of the goals, plans or probes behind it, where the logs count them). See",
        "  docs/auditing.md for each definition.",
        "- **Held out**: for the runs with a `held_out.mcap`, the same figures on those episodes,",
        "  after how many runs' mean return there is at the solved return or above, and the IQMs",
        "  of that return and of the goal reach (whose interval reaches at least as far as the pooled",
        "  Wilson interval of the runs' goals, so that runs all at one reach still get a width). The",
        "  final evaluation replays the episodes of the",
        "  full evaluation that training stopped on, so for a solved run its figures are at least",
        "  the bars by selection; the held-out ones are the figures to trust.",
        f"- **Curves**: mean ± std over runs of the in-training evaluations; {CARRY_RULE}.",
    ]


def env_section(env_id: str, runs: Sequence[RunSummary], figure: str | None = None, command: str = "") -> list[str]:
    """One env's section of the results page: the comparison table, the explanation tables,
    the figure (a file name beside the page), the per-run table; it names ``command``."""
    runs = sorted(runs, key=lambda r: (algorithm_order(r.algorithm), r.seed))
    algos = sorted({r.algorithm for r in runs}, key=algorithm_order)
    threshold = runs[0].solved_return
    out = [f"## {env_id}", ""]
    if command:
        out += [_SECTION_SOURCE.format(command=command), ""]
    out += [f"Solved at a mean return of {threshold:g} and a mean goal reach of {reach_bar(runs)}."
            + bars(runs) + plan_terms(runs) + learners(runs) + " "
            + (f"Budget per run: {_budget(runs)} env steps." if len({_budget([r]) for r in runs}) == 1
               else "Budgets differ by algorithm (their column)."),
            ""]
    out += _table(
        ["algorithm", "H", "budget (env steps)", "runs solved", "env steps to solve, median (range)",
         "wall s to solve, median (range)", "final return", "final return, IQM [95%]", "goal reach"],
        [algorithm_row(a, [r for r in runs if r.algorithm == a]) for a in algos],
    )
    heads = ["algorithm", "non-trivial reach", "goals not trivial", "reliability k = 2",
             "reliability k = 3", "plan horizon (steps)", "first goal moved at 0.25"]
    if any(r.explanation is not None for r in runs):
        out += ["", "Explanations (final evaluation):", ""]
        out += _table(heads, [explanation_row(a, [r for r in runs if r.algorithm == a]) for a in algos])
    held = [r for r in runs if r.held_out is not None]
    if held:
        out += ["", held_out_sentence(held), ""]
        out += _table(["algorithm", f"return ≥ {threshold:g} (runs)", "return, IQM [95%]", "goal reach",
                       *heads[1:]],
                      [held_out_row(a, [r for r in held if r.algorithm == a], threshold)
                       for a in algos if any(r.algorithm == a for r in held)])
    if figure:
        out += ["", f"![Learning curves on {env_id}]({figure})"]
    out += ["", "Per run:", ""]
    out += _table(["algorithm", "seed", "stopped", "env steps", "solved at", "wall s", "the agent's steps",
                   "final return", "goal reach", "eval episodes"], [run_row(r) for r in runs])
    return out


def sections_of(page: str) -> dict[str, str]:
    """The env sections of a results page (env id -> its text, from its ``## `` heading up
    to the next one); the header before the first is not a section."""
    out: dict[str, str] = {}
    env_id = None
    for line in page.splitlines(keepends=True):
        if line.startswith("## "):
            env_id = line[3:].strip()
            out[env_id] = ""
        if env_id is not None:
            out[env_id] += line
    return out


def results_markdown(summaries: Sequence[RunSummary], figures: dict[str, str], command: str = "",
                     keep: str = "") -> str:
    """The results page: per env (in id order) its section (:func:`env_section`). The
    sections of envs that ``summaries`` has no run of are taken from ``keep``, an earlier
    page, as they are."""
    by_env: dict[str, list[RunSummary]] = {}
    for s in labelled(summaries):
        by_env.setdefault(s.env_id, []).append(s)
    sections = {env_id: text.rstrip("\n") + "\n" for env_id, text in sections_of(keep).items()}
    for env_id, runs in by_env.items():
        sections[env_id] = "\n".join(env_section(env_id, runs, figures.get(env_id), command)) + "\n"
    return "\n".join(["\n".join(_header()) + "\n", *(sections[e] for e in sorted(sections))])
