"""HAC-General with Teacher (the paper's Algorithm 1 and Appendix B), two levels.

Read top to bottom: :meth:`HACGeneral.train` runs episodes; an episode is a
sequence of top-level decisions; each decision is a *window* of at most H env
steps, acted by the bottom level (:meth:`_agent_window`) or, with probability
C, by the teacher (:meth:`_teacher_window`). After each window the three kinds
of transition are stored (:meth:`_store_window`); after each episode both levels
take gradient steps and, now and then, the agent is evaluated.

This module does no I/O: everything it does is told to an ``EventSink``. The
per-episode events (goals, plans, env steps, outcomes, the summary) are built by
:class:`~hacaudit.episode_record.EpisodeRecord`, the writer hacaudit's evaluation and
the public recorder use too; the learning events (hindsight actions and goals, subgoal
penalties, metrics) are built here.
"""

from __future__ import annotations

import math

import numpy as np

from hacaudit.agent.hierarchy import Goal, HierarchicalAgent
from hacaudit.algo.evaluate import episode_space, evaluate_during_training
from hacaudit.algo.progress import TrainProgress
from hacaudit.algo.transitions import Window, achieved_goal, bottom_transitions, hindsight_goal
from hacaudit.config import TrainConfig
from hacaudit.envs.goals import goal_distance
from hacaudit.episode_record import EpisodeRecord
from hacaudit.errors import NonFiniteError
from hacaudit.events import (
    Actor,
    EventSink,
    GoalOutcome,
    HindsightAction,
    HindsightGoal,
    Mode,
    SubgoalPenalty,
    TrainMetrics,
)


class HACGeneral:
    """Trainer of a :class:`HierarchicalAgent` with HAC-General (with teacher)."""

    agent_class: type[HierarchicalAgent] = HierarchicalAgent  #: the agent this trainer trains

    def __init__(
        self,
        cfg: TrainConfig,
        agent: HierarchicalAgent,
        env,
        eval_env,
        teacher,
        sink: EventSink,
        clock=None,
        on_boundary=None,
    ):
        self.cfg = cfg
        self.hac = cfg.hac
        self.agent = agent
        self.env = env
        self.eval_env = eval_env
        self.teacher = teacher if cfg.teacher_enabled else None
        self.sink = sink
        self.clock = clock  # () -> seconds; only for the wall-time budget
        self.progress = TrainProgress()
        seeds = np.random.SeedSequence(cfg.seed).spawn(2)
        self.rng = np.random.default_rng(seeds[0])  # every random choice of the algorithm
        self.env_rng = np.random.default_rng(seeds[1])  # env reset seeds
        gs = agent.goal
        self.dims, self.thr = gs.dims, gs.thresholds
        self.space = episode_space(agent, cfg)  # the goal dims and thresholds every outcome is decided in
        self.rec: EpisodeRecord | None = None  # the episode being played (its events' writer)
        self.random_prob = (
            self.hac.random_action_prob if self.teacher is not None else self.hac.random_action_prob_no_teacher
        )
        self.teacher_prob = self.hac.teacher_prob if self.teacher is not None else 0.0
        self._start_wall = clock() if clock else 0.0
        self.stop_requested = False
        #: Called with the trainer between episodes, after learning and evaluation: the
        #: points where the whole training state can be saved and resumed exactly.
        self.on_boundary = on_boundary

    @property
    def wall_s(self) -> float:
        """Training wall time so far, across resumes (what ``max_wall_s`` limits)."""
        return self.clock() - self._start_wall if self.clock else 0.0

    def set_wall_s(self, seconds: float) -> None:
        """Go on from ``seconds`` of training wall time (a resumed run)."""
        if self.clock:
            self._start_wall = self.clock() - seconds

    # ---- the outer loop ------------------------------------------------------

    def train(self) -> TrainProgress:
        """Train until solved, out of env steps or out of wall time."""
        p = self.progress
        while not self._out_of_budget():
            self._episode()
            if self.stop_requested:
                continue
            self._update()
            if p.episodes % self.cfg.eval.every_episodes == 0 and self._evaluate_and_maybe_stop():
                break
            if self.on_boundary is not None and not self._must_stop_now():
                # not after an episode the step budget cut short: a run with a larger
                # budget has no such boundary, so a raised budget could not go on from it
                self.on_boundary(self)
        return p

    def _out_of_budget(self) -> bool:
        p = self.progress
        if self.stop_requested:
            p.stop_reason = p.stop_reason or "interrupted"
            return True
        if p.env_steps >= self.cfg.max_env_steps:
            p.stop_reason = "env steps"
            return True
        if self.clock and self.clock() - self._start_wall >= self.cfg.max_wall_s:
            p.stop_reason = "wall time"
            return True
        return False

    def _must_stop_now(self) -> bool:
        """Checked before every env step: the step budget is spent or a stop was requested."""
        return self.stop_requested or self.progress.env_steps >= self.cfg.max_env_steps

    # ---- one episode -------------------------------------------------------------

    def _episode(self) -> None:
        """One episode, its events written by an :class:`EpisodeRecord` (the log format's one
        writer of per-episode events); the learning events are the trainer's own."""
        p = self.progress
        obs, _ = self.env.reset(seed=int(self.env_rng.integers(2**31)))
        rec = self.rec = EpisodeRecord(self.space, p.episodes, p.env_steps, np.asarray(obs, dtype=np.float64),
                                       Mode.TRAIN, numpy_window_sums=True)
        while not rec.done and not self._must_stop_now():
            use_teacher = self.teacher is not None and self.rng.random() < self.teacher_prob
            w, goal, test = self._teacher_window() if use_teacher else self._agent_window()
            self._store_window(w, goal, test, Actor.TEACHER if use_teacher else Actor.AGENT)
        p.episodes += 1
        self.sink.emit(rec.summary())

    def _env_step(self, norm_action, actor: Actor) -> None:
        """One env step, told to the episode's record; a plan made from where it led goes out
        before its ``EnvStep`` (a teacher's steps are held until its goal is named)."""
        p = self.progress
        action = self.agent.env_action(norm_action)
        obs, reward, terminated, truncated, _ = self.env.step(action.astype(np.float32))
        next_state = np.asarray(obs, dtype=np.float64)
        reward = float(reward)
        if not (math.isfinite(reward) and np.isfinite(next_state).all()):
            raise NonFiniteError(
                f"the env returned a non-finite {'reward' if not math.isfinite(reward) else 'observation'} "
                f"at env step {p.env_steps} (episode {p.episodes}); nothing from that step was stored"
            )
        event = self.rec.env_step(action, reward, next_state, bool(terminated), bool(truncated), actor)
        p.env_steps += 1
        self._maybe_plan()
        if event is not None:
            self.sink.emit(event)

    def _maybe_plan(self) -> None:
        every = self.cfg.plan.every_train_steps
        if every and self.progress.env_steps % every == 0:
            plan = self.agent.plan(self.rec.state, self.cfg.plan.max_goals, self.cfg.plan.stop_when_stable)
            self.sink.emit(self.rec.plan(plan.goal_states, plan.goal_rewards, plan.stop, plan.end))

    def _agent_window(self) -> tuple[Window, Goal, bool]:
        """The top level picks a goal; the bottom level has H steps to reach it."""
        hac, agent, rng, rec = self.hac, self.agent, self.rng, self.rec
        test = rng.random() < hac.subgoal_test_prob
        goal = agent.propose(rec.state, hac.top_noise, rng)
        self.sink.emit(rec.open_goal(goal.state, goal.reward, Actor.AGENT, subgoal_test=test))
        actions = []
        for _ in range(hac.H):
            if self._must_stop_now():
                break
            if not test and self.random_prob > 0 and rng.random() < self.random_prob:
                a, actor = rng.uniform(-1.0, 1.0, size=agent.bottom_out), Actor.RANDOM
            else:
                noise = 0.0 if test else hac.bottom_noise
                a, actor = agent.act(rec.state, goal, goal.reward - rec.collected, noise, rng), Actor.AGENT
            self._env_step(a, actor)
            actions.append(a)
            if rec.goal_over(hac.H):  # reached, or the episode ended
                break
        return self._window(actions), goal, test

    def _teacher_window(self) -> tuple[Window, Goal, bool]:
        """The teacher acts for randint(0.75 H, H) steps; where it ends becomes the goal."""
        hac, agent, rng, rec = self.hac, self.agent, self.rng, self.rec
        n = int(rng.integers(math.ceil(hac.teacher_min_frac * hac.H), hac.H + 1))
        rec.open_window(Actor.TEACHER)
        actions = []
        for _ in range(n):
            if self._must_stop_now():
                break
            a = agent.norm_env_action(self.teacher(rec.state))
            self._env_step(a, Actor.TEACHER)
            actions.append(a)
            if rec.done:
                break
        w = self._window(actions)
        goal = agent.clip_goal(*achieved_goal(w, self.dims, hac.reduce_fraction))
        # The goal is known only now: its GoalProposed, then the steps taken under it.
        for event in rec.name_goal(goal.state, goal.reward):
            self.sink.emit(event)
        return w, goal, False

    def _window(self, actions: list) -> Window:
        """The goal in force's window so far, with the (normalised) actions taken in it."""
        states, rewards = self.rec.window()
        return Window(states, np.array(actions), rewards, self.rec.terminated)

    # ---- storing transitions ---------------------------------------------------------

    def _store_window(self, w: Window, goal: Goal, test: bool, proposer: Actor) -> None:
        """The window's outcome (decided by the record), then its transitions at both levels."""
        if w.n == 0:  # stopped before the window's first step: no outcome, nothing to learn
            self.rec.drop_goal()
            return
        outcome = self.rec.close_goal()
        self.sink.emit(outcome)
        demo = proposer == Actor.TEACHER
        self._store_bottom(w, goal, outcome.goal_index, demo)
        self._store_top(w, goal, test, outcome, demo)

    def _store_top(self, w: Window, goal: Goal, test: bool, outcome: GoalOutcome, demo: bool) -> None:
        """Top level: subgoal testing (A.3), then the hindsight action transition (A.1)."""
        hac, agent, p = self.hac, self.agent, self.progress
        s0, s1 = agent.top_input(w.states[0]), agent.top_input(w.states[-1])
        top_discount = 0.0 if w.terminated else hac.top.gamma
        if test and not outcome.reached:
            agent.top.buffer.add(s0, agent.action_from_goal(goal.state, goal.reward),
                                 hac.subgoal_penalty, s1, 0.0)
            self.sink.emit(
                SubgoalPenalty(step=p.env_steps, episode=p.episodes, goal_index=outcome.goal_index,
                               goal_state=goal.state, goal_reward=goal.reward, penalty=hac.subgoal_penalty)
            )
        credited = goal
        if not outcome.reached:
            credited = agent.clip_goal(*achieved_goal(w, self.dims, hac.reduce_fraction))
            self.sink.emit(
                HindsightAction(step=p.env_steps, episode=p.episodes, goal_index=outcome.goal_index,
                                original_state=goal.state, original_reward=goal.reward,
                                hindsight_state=credited.state, hindsight_reward=credited.reward,
                                distance=goal_distance(goal.state, credited.state, self.thr))
            )
        # the window's reward as its outcome says (summed as numpy sums the window)
        top_t = (s0, agent.action_from_goal(credited.state, credited.reward),
                 outcome.reward_collected * self.cfg.env.reward_scale, s1, top_discount)
        agent.top.buffer.add(*top_t)
        if demo and agent.top.demos is not None:  # the teacher's goal, for cloning
            agent.top.demos.add(*top_t)

    def _store_bottom(self, w: Window, goal: Goal, goal_index: int, demo: bool = False) -> None:
        """Bottom level: the goal in force, then hindsight goals (Appendix A.2).

        A goal without a reward condition (NaN reward: the HAC baseline) is relabelled
        with goals without one. ``demo``: the window was the teacher's (kept for cloning too).
        """
        hac, p = self.hac, self.progress
        self._add_bottom(bottom_transitions(w, self.dims, self.thr, goal.state, goal.reward, hac.bottom.gamma,
                                            terminal_reward=hac.bottom_terminal_reward), demo)
        ks = list(self.rng.integers(0, w.n, size=hac.hindsight_goals))
        if hac.final_hindsight_goal:
            ks.append(w.n - 1)
        for k in ks:
            g_state, g_reward = hindsight_goal(w, int(k), self.dims, hac.reduce_fraction)
            if math.isnan(goal.reward):
                g_reward = math.nan
            self._add_bottom(
                bottom_transitions(w, self.dims, self.thr, g_state, g_reward, hac.bottom.gamma, upto=int(k) + 1,
                                   terminal_reward=hac.bottom_terminal_reward), demo
            )
            self.sink.emit(
                HindsightGoal(step=p.env_steps, episode=p.episodes, goal_index=goal_index, k=int(k),
                              goal_state=g_state, goal_reward=g_reward, transitions=int(k) + 1)
            )

    def _add_bottom(self, t, demo: bool = False) -> None:
        """Store bottom-level transitions; ``demo``: the teacher's, kept for cloning too."""
        agent = self.agent
        batch = (
            agent.bottom_inputs(t.states, t.goal_state, t.remaining),
            t.actions,
            t.rewards,
            agent.bottom_inputs(t.next_states, t.goal_state, t.next_remaining),
            t.discounts,
        )
        agent.bottom.buffer.add_batch(*batch)
        if demo and agent.bottom.demos is not None:
            agent.bottom.demos.add_batch(*batch)

    # ---- learning and evaluation ------------------------------------------------------

    def _update(self) -> None:
        p, hac = self.progress, self.hac
        if p.env_steps < hac.warmup_steps:
            return
        rec = self.rec
        plan = (
            (1, self.agent.top, math.ceil(hac.top_updates_per_goal * rec.goals) + hac.updates_per_episode),
            (0, self.agent.bottom, math.ceil(hac.bottom_updates_per_step * rec.T) + hac.updates_per_episode),
        )
        for _, learner, _ in plan:
            learner.snapshot()
        for level, learner, n in plan:
            m = learner.train(n)
            if m and not all(math.isfinite(v) for v in m.values()):
                for _, other, _ in plan:
                    other.restore()
                raise NonFiniteError(
                    f"a non-finite loss or Q value at level {level} after env step {p.env_steps}; "
                    "the weights were rolled back to before this round of updates"
                )
            if m:
                self.sink.emit(TrainMetrics(step=p.env_steps, level=level, **m))

    def _evaluate_and_maybe_stop(self) -> bool:
        """Quick screen; if it passes, a full evaluation. True when training should stop."""
        return evaluate_during_training(self.agent, self.eval_env, self.cfg, self.progress, self.sink)
