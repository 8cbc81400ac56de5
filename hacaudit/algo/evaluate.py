"""Deterministic evaluation: no teacher, no noise, no subgoal tests.

Episode ``i`` resets the env with seed ``cfg.eval.seed_offset + i``, so two
evaluations of the same weights see the same episodes and give the same figures. A
confirming evaluation (``eval.confirm_episodes``) sees episodes no evaluation of the run
saw before: the n-th one of a run (n = 0, 1, ...) uses the seeds after the full
evaluation's and after those of the confirmations before it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hacaudit.config import EvalConfig, TrainConfig
from hacaudit.episode_record import EpisodeRecord, evaluation_result
from hacaudit.events import Actor, EvalResult, EventSink, GoalSpace, Mode
from hacaudit.solved import passes


def evaluate(
    agent,
    env,
    cfg: TrainConfig,
    episodes: int,
    train_steps: int = 0,
    sink: EventSink | None = None,
    plans: bool = False,
    stop_below: float | None = None,
    first_seed: int | None = None,
) -> EvalResult:
    """Run ``episodes`` deterministic episodes; with a sink, record every step (and plans).

    With ``stop_below``, stop after the first episode whose return is below it
    (a cheap screen: the result then covers fewer episodes). The agent plans from every
    step when ``plans`` is set (with a sink) or the plan-reliability bars of ``cfg.eval``
    ask for it; the result then counts its plan goals by position. Episode ``i`` uses env
    seed ``first_seed + i`` (default: ``cfg.eval.seed_offset``).
    """
    first_seed = cfg.eval.seed_offset if first_seed is None else int(first_seed)
    plans = plans and sink is not None
    positions = cfg.plan.max_goals if plans or cfg.eval.plan_positions else 0
    # An episode's events are held until it ends, so that its plans (one per step)
    # can be made in one batch and slotted in before their steps. The log is
    # flushed at each episode end anyway: a crash loses at most this episode.
    episode = _Episode(agent, env, cfg, None if sink is None else _EpisodeBuffer(sink, plans), positions,
                       first_seed)
    played = []
    for ep in range(episodes):
        played.append(episode.run(ep))
        if stop_below is not None and played[-1].episode_return < stop_below:
            break
    result = evaluation_result(played, episode.t_global, positions, first_seed)
    return dataclasses.replace(result, solved=bool(result.mean_return >= cfg.env.solved_return),
                               train_steps=train_steps)


def episode_space(agent, cfg: TrainConfig) -> GoalSpace:
    """The goal space an episode of ``agent`` is recorded in (:class:`EpisodeRecord`): its goal
    dims and thresholds (every outcome is decided with them), H, and whether goals carry a
    minimum reward. The log's full goal space (observation box, names) is the run's."""
    goal = agent.goal
    return GoalSpace(cfg.env.env_id, np.zeros(0), np.zeros(0), tuple(int(d) for d in goal.dims), (),
                     np.asarray(goal.thresholds, dtype=np.float64), (int(cfg.hac.H),),
                     bool(getattr(agent, "reward_goals", True)))


def evaluate_during_training(agent, eval_env, cfg: TrainConfig, progress, sink: EventSink) -> bool:
    """Quick screen; if it passes, a full evaluation. True when training should stop (solved).

    Both results are told to ``sink`` stamped with the training step (the
    screens are the learning curve); ``progress`` (a TrainProgress) is updated. With
    ``eval.confirm_episodes``, a full evaluation that clears the bars is followed by a
    confirming one on episodes the run has not evaluated on (told to ``sink`` too, marked
    ``confirmation``), and training stops only if that one clears them as well.
    """
    p = progress
    solved_at = cfg.env.solved_return
    screen = evaluate(agent, eval_env, cfg, episodes=cfg.eval.screen_episodes,
                      train_steps=p.env_steps, stop_below=solved_at)
    sink.emit(dataclasses.replace(screen, step=p.env_steps))
    if (not cfg.eval.stop_when_solved or screen.episodes < cfg.eval.screen_episodes
            or not passes(screen, solved_at, cfg.eval)):
        return False
    full = evaluate(agent, eval_env, cfg, episodes=cfg.eval.episodes, train_steps=p.env_steps)
    full = dataclasses.replace(full, step=p.env_steps)  # stamped on the training clock
    sink.emit(full)
    p.last_eval = full
    if not passes(full, solved_at, cfg.eval, confident=True):
        return False
    if cfg.eval.confirm_episodes:
        confirm = evaluate(agent, eval_env, cfg, episodes=cfg.eval.confirm_episodes, train_steps=p.env_steps,
                           first_seed=confirmation_seed(cfg.eval, p.confirmations))
        p.confirmations += 1
        sink.emit(dataclasses.replace(confirm, step=p.env_steps, confirmation=True))
        if not passes(confirm, solved_at, cfg.eval, confident=True):
            return False
    p.solved_at_step = p.env_steps
    p.stop_reason = "solved"
    return True


def confirmation_seed(bars: EvalConfig, n: int) -> int:
    """Env seed of episode 0 of a run's ``n``-th confirming evaluation (n = 0, 1, ...): the
    seeds after the full evaluation's, and after those of the confirmations before it.

    >>> bars = EvalConfig(episodes=100, confirm_episodes=50, seed_offset=1_000_000)
    >>> [confirmation_seed(bars, n) for n in range(3)]
    [1000100, 1000150, 1000200]
    """
    return bars.seed_offset + bars.episodes + n * bars.confirm_episodes


class _Episode:
    """One deterministic episode at a time; ``t_global`` counts env steps across them.

    With ``positions`` > 0 the agent plans from every step of the episode (one batch at
    its end), and the finished record counts its plan goals by the report's reliability rule.
    """

    def __init__(self, agent, env, cfg: TrainConfig, events: _EpisodeBuffer | None, positions: int,
                 first_seed: int):
        self.agent, self.env, self.cfg, self.events, self.positions = agent, env, cfg, events, positions
        self.first_seed = first_seed
        self.t_global = 0
        self.space = episode_space(agent, cfg)
        self.rec: EpisodeRecord | None = None  # the episode being played

    def run(self, ep: int) -> EpisodeRecord:
        """Play episode ``ep``; its finished record (return, goals, plan counts). Its events are
        built by :class:`~hacaudit.episode_record.EpisodeRecord`, the one writer of the format."""
        agent, events = self.agent, self.events
        obs, _ = self.env.reset(seed=self.first_seed + ep)
        state = np.asarray(obs, dtype=np.float64)
        rec = self.rec = EpisodeRecord(self.space, ep, self.t_global, state, Mode.EVAL, events=events is not None)
        while not rec.done:
            goal = agent.propose(state)
            self._emit(rec.open_goal(goal.state, goal.reward, Actor.AGENT))
            state = self._window(state, goal)
        made = self._plans()
        rec.finish(self.cfg.hac.H)
        if events is not None:
            events.emit(rec.summary())
            events.release(made)
        return rec

    def _emit(self, event) -> None:
        if event is not None:
            self.events.emit(event)

    def _plans(self) -> list:
        """The plan from each step's state, as ``Plan`` events (none without ``positions``)."""
        rec = self.rec
        if not self.positions or not rec.T:
            return []
        cfg = self.cfg
        made = self.agent.plan_batch(np.array(rec.states[:rec.T]), cfg.plan.max_goals, cfg.plan.stop_when_stable)
        return [rec.plan(p.goal_states, p.goal_rewards, p.stop, p.end, t) for t, p in enumerate(made)]

    def _window(self, state: np.ndarray, goal) -> np.ndarray:
        """At most H steps of the bottom level towards ``goal``; the state reached."""
        agent, events, rec = self.agent, self.events, self.rec
        for _ in range(self.cfg.hac.H):
            if events is not None:
                events.plan_here()
            action = agent.env_action(agent.act(state, goal, goal.reward - rec.collected))
            obs, r, terminated, truncated, _ = self.env.step(action.astype(np.float32))
            state = np.asarray(obs, dtype=np.float64)
            self._emit(rec.env_step(action, float(r), state, bool(terminated), bool(truncated), Actor.AGENT))
            self.t_global += 1
            if rec.goal_over(self.cfg.hac.H):
                break
        self._emit(rec.close_goal())
        return state


class _EpisodeBuffer:
    """Holds one episode's events; on release, slots its plans in before their steps and
    emits all in order."""

    _PLAN = object()  #: where the next plan goes

    def __init__(self, sink: EventSink, plans: bool):
        self.sink, self.plans = sink, plans
        self.events: list = []  # events, and _PLAN where a plan goes

    def emit(self, event) -> None:
        self.events.append(event)

    def plan_here(self) -> None:
        if self.plans:
            self.events.append(self._PLAN)

    def release(self, made: list) -> None:
        """Emit the held events, the ``Plan`` made before each step (``made``, in step order)
        where :meth:`plan_here` marked it."""
        made = iter(made)
        for item in self.events:
            self.sink.emit(next(made) if item is self._PLAN else item)
        self.events.clear()
