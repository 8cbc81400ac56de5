"""What a training run's folder says about it, read from its logs alone.

A run folder (as ``hacaudit train`` and ``hacaudit sweep`` write it) holds
``train.mcap`` and ``eval.mcap``. :func:`summarize_run` reads them into a
:class:`RunSummary`: the config (hence the algorithm), why training stopped,
where it was solved, its learning curve (the ``EvalResult`` records of the
training log), who took its training steps (the ``EpisodeSummary`` records of its
training episodes) and the final evaluation. Nothing is recomputed from the policy.

A run is **finished** when its training log ends with a ``RunEnded`` record for a
reason other than an interruption or a fault ("solved", "env steps", "wall time")
and its evaluation log holds an ``EvalResult``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from hacaudit.errors import LogError
from hacaudit.events import EpisodeSummary, EvalResult, Mode, RunEnded
from hacaudit.run_files import EVAL_LOG, HELD_OUT_LOG, TRAIN_LOG

FINISHED_REASONS = ("solved", "env steps", "wall time")


@dataclass(frozen=True)
class CurvePoint:
    """One evaluation during training: a point of the learning curve."""

    step: int  #: training env steps of the evaluated weights
    mean_return: float
    episodes: int
    mean_reach_rate: float


@dataclass(frozen=True)
class TrainSteps:
    """Who took a run's training env steps, summed over its training episodes.

    hacaudit's budgets and step counts include the teacher's steps; the paper's code
    counted the agent's alone, so a budget compares with its figures by ``agent``.
    """

    agent: int  #: steps the bottom policy acted
    teacher: int  #: steps of teacher windows
    random: int  #: uniformly random steps (exploration without a teacher)

    @property
    def total(self) -> int:
        return self.agent + self.teacher + self.random

    @property
    def agent_share(self) -> float | None:
        return self.agent / self.total if self.total else None

    @classmethod
    def of(cls, summaries: list[EpisodeSummary]) -> TrainSteps:
        """The sums over the training episodes of ``summaries`` (evaluation ones are skipped)."""
        train = [e for e in summaries if e.mode == Mode.TRAIN]
        return cls(agent=sum(e.agent_steps for e in train), teacher=sum(e.teacher_steps for e in train),
                   random=sum(e.random_steps for e in train))


@dataclass(frozen=True)
class Explanation:
    """The explanation figures of a run's final evaluation (``hacaudit report`` of eval.mcap).

    Each is ``None`` where the log has no data for it (or too little for the report to
    give a value): the agent's own goals only.
    """

    nontrivial_reach: float | None  #: reach of goals at least one threshold away when proposed
    not_trivial: float | None  #: share of goals not already satisfied at proposal
    reliability_k2: float | None  #: goal 2 of a plan realised, in order and in time
    reliability_k3: float | None  #: likewise goal 3
    horizon_median: float | None  #: env steps a plan explains before it first breaks, or to a foretold end (median)
    goal_moved: float | None  #: probes at noise 0.25 thresholds whose first goal moved >= 1 threshold
    horizon_to_goal_median: float | None = None  #: the same, to the last goal alone (median)
    #: the items behind each share above, by field name (goals, plans, probes), so that an
    #: interval over runs is never narrower than their pooled binomial one
    items: dict[str, int] = field(default_factory=dict)


def explanation_of(eval_log: Path) -> Explanation:
    """The explanation figures of an evaluation log (its companion probe log, if any, for
    sensitivity). A LogError if the log cannot be read."""
    from hacaudit.audit.engine.aggregate import audit_log

    r = audit_log(eval_log, companion=True)
    lead = r.goal_lead.by_proposer.get("agent")
    at = {a.k: a.realised.value for a in r.reliability.per_k}
    at_n = {a.k: a.realised.n for a in r.reliability.per_k}
    probe = next((s.goal_beyond for s in r.sensitivity.per_scale
                  if abs(s.noise_scale - 0.25) < 1e-9), None) if r.sensitivity.available else None
    moved = probe.share if probe is not None else None
    items = {"reliability_k2": at_n.get(2, 0), "reliability_k3": at_n.get(3, 0),
             "goal_moved": probe.total if probe is not None else 0}
    if lead:
        items.update(nontrivial_reach=lead.reach_nontrivial.n, not_trivial=lead.trivial.n)
    return Explanation(
        nontrivial_reach=lead.reach_nontrivial.value if lead else None,
        not_trivial=(1.0 - lead.trivial.value) if lead and lead.trivial.value is not None else None,
        reliability_k2=at.get(2), reliability_k3=at.get(3),
        horizon_median=r.plan_horizon.steps.median, goal_moved=moved,
        horizon_to_goal_median=r.plan_horizon.to_last_goal.median, items=items)


@dataclass(frozen=True)
class RunSummary:
    """A run as its logs tell it."""

    folder: Path
    env_id: str
    algorithm: str  #: hac-general-teacher, hac-general or hac
    seed: int
    config_json: str
    solved_return: float  #: the env's solved threshold, from the logged config
    ended: RunEnded | None  #: the training log's last record, None if it has none
    curve: tuple[CurvePoint, ...] = field(default=())  #: one point per evaluated step
    final: EvalResult | None = None  #: eval.mcap's result, None without one
    explanation: Explanation | None = None  #: eval.mcap's explanation figures, None without one
    #: held_out.mcap's explanation figures and its result (None without one)
    held_out: tuple[Explanation, EvalResult] | None = None
    train_steps: TrainSteps | None = None  #: who took the training steps (None: not read)

    @property
    def finished(self) -> bool:
        return self.ended is not None and self.ended.reason in FINISHED_REASONS and self.final is not None

    @property
    def solved(self) -> bool:
        return self.ended is not None and self.ended.reason == "solved"

    @property
    def solved_at_step(self) -> int | None:
        if not self.solved or self.ended is None or self.ended.solved_at_step < 0:
            return None
        return self.ended.solved_at_step


def learning_curve(evals: list[EvalResult]) -> tuple[CurvePoint, ...]:
    """One point per training step from a training log's evaluations, in step order.

    A training log holds a quick screen after every few episodes and, when the
    screen passes, a full evaluation at the same step right after it (and, where that one
    cleared the bars and the run asked for it, a confirmation on other episodes). The
    last screen or full evaluation at a step is that step's point: a confirmation judges
    the same weights on other episodes, so it is no point of its own.

    >>> e = lambda s, r, n: EvalResult(step=s, episodes=n, mean_return=r, std_return=0.0,
    ...                                mean_reach_rate=1.0, solved=False, train_steps=s)
    >>> [(p.step, p.mean_return) for p in learning_curve([e(10, 1.0, 5), e(20, 9.0, 5), e(20, 8.0, 100)])]
    [(10, 1.0), (20, 8.0)]
    """
    by_step: dict[int, CurvePoint] = {}
    for ev in evals:
        if ev.confirmation:
            continue
        step = int(ev.train_steps or ev.step)
        by_step[step] = CurvePoint(step, float(ev.mean_return), int(ev.episodes), float(ev.mean_reach_rate))
    return tuple(by_step[s] for s in sorted(by_step))


def last_eval_result(log: Path) -> EvalResult | None:
    """The last EvalResult of an evaluation log (None: it holds none); a LogError if the log
    does not read."""
    from hacaudit.recording import LogReader

    return next(reversed([e for e in LogReader(log).events(EvalResult) if isinstance(e, EvalResult)]), None)


def summarize_run(folder: Path, *, explain: bool = False) -> RunSummary:
    """The summary of the run in ``folder``; a LogError if its training log is missing or unreadable.

    A missing or unreadable ``eval.mcap`` only leaves ``final`` (and ``explanation``) as
    None. With ``explain``, the evaluation log is also audited for its explanation figures
    (a full read of it), and so is a held-out evaluation beside it (``held_out.mcap``).
    """
    from hacaudit.algo.registry import algorithm_name
    from hacaudit.config import TrainConfig
    from hacaudit.recording import LogReader

    folder = Path(folder)
    log = LogReader(folder / TRAIN_LOG)
    meta = log.metadata
    try:
        cfg = TrainConfig.from_json(meta.config_json)
    except Exception as e:  # a log from another version of hacaudit
        raise LogError(f"{folder / TRAIN_LOG}: its config does not load: {e}") from None
    evals: list[EvalResult] = []
    episodes: list[EpisodeSummary] = []
    ended: RunEnded | None = None
    for ev in log.events([EvalResult, RunEnded, EpisodeSummary]):
        if isinstance(ev, EvalResult):
            evals.append(ev)
        elif isinstance(ev, EpisodeSummary):
            episodes.append(ev)
        elif isinstance(ev, RunEnded):
            ended = ev
    final: EvalResult | None = None
    explanation: Explanation | None = None
    if (folder / EVAL_LOG).is_file():
        try:
            final = last_eval_result(folder / EVAL_LOG)
            explanation = explanation_of(folder / EVAL_LOG) if explain else None
        except LogError:
            final = explanation = None
    held_out = None
    if explain and (folder / HELD_OUT_LOG).is_file():
        try:
            held = last_eval_result(folder / HELD_OUT_LOG)
            held_out = None if held is None else (explanation_of(folder / HELD_OUT_LOG), held)
        except LogError:
            held_out = None
    return RunSummary(
        folder=folder, env_id=cfg.env.env_id, algorithm=algorithm_name(cfg), seed=cfg.seed,
        config_json=meta.config_json, solved_return=float(cfg.env.solved_return), ended=ended,
        curve=learning_curve(evals), final=final, explanation=explanation, held_out=held_out,
        train_steps=TrainSteps.of(episodes),
    )


def same_config(requested_json: str, logged_json: str) -> bool:
    """Whether a logged config is the requested one.

    Goal-space fields the request leaves empty (derived at training time) are
    taken from the log, so a derived env still matches its request. A field the log
    lacks (added to the config after the run) counts at its default, which by the
    project's rule keeps the old behaviour: a run logged before a new switch existed is
    the same as one with the switch at its default, and a sweep resumes past it.
    """
    from hacaudit.config import TrainConfig
    from hacaudit.config.data import merge_tables

    req, got = json.loads(requested_json), json.loads(logged_json)
    if not isinstance(got, dict) or not isinstance(req, dict):
        return req == got
    got = merge_tables(json.loads(TrainConfig().to_json()), got)
    renv, genv = req.get("env", {}), got.get("env", {})
    for key in ("goal_dims", "goal_low", "goal_high", "thresholds"):
        if not renv.get(key) and key in genv:
            renv[key] = genv[key]
    return req == got


def find_runs(paths: list[Path]) -> list[Path]:
    """Run folders named by ``paths``: a log in a run folder (its train.mcap, eval.mcap...),
    a run folder, or any folder below which run folders lie (searched recursively, but not
    inside a run folder). Sorted, without repeats.
    """
    found: set[Path] = set()
    for p in paths:
        p = Path(p)
        if p.is_file():
            if not (p.parent / TRAIN_LOG).is_file():
                raise LogError(f"{p} is not in a run folder (no {TRAIN_LOG} beside it)")
            found.add(p.parent)
        elif p.is_dir():
            below = {t.parent for t in p.rglob(TRAIN_LOG)}
            # not a folder inside another run folder: a run's own (ended-at-STEP/ keeps its
            # outputs from before its budget was raised) is not a run of the sweep
            found.update(f for f in below if not any(a in below for a in f.parents))
        else:
            raise LogError(f"no such log or folder: {p}")
    return sorted(found)
