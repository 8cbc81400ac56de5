"""HAC-General with Teacher (the paper's Algorithm 1 and Appendix B), two levels.

Read top to bottom: :meth:`HACGeneral.train` runs episodes; an episode is a
sequence of top-level decisions; each decision is a *window* of at most H env
steps, acted by the bottom level (:meth:`_agent_window`) or, with probability
C, by the teacher (:meth:`_teacher_window`). After each window the three kinds
of transition are stored (:meth:`_store_window`); after each episode both levels
take gradient steps and, now and then, the agent is evaluated.

This module does no I/O: everything it does is told to an ``EventSink``.
"""

from __future__ import annotations

import math

import numpy as np

from hacaudit.agent.hierarchy import Goal, HierarchicalAgent
from hacaudit.algo.evaluate import evaluate_during_training
from hacaudit.algo.progress import TrainProgress
from hacaudit.algo.transitions import (
    Window,
    achieved_goal,
    bottom_transitions,
    hindsight_goal,
    window_reached,
    with_goal,
)
from hacaudit.config import TrainConfig
from hacaudit.envs.goals import goal_distance, goal_reached
from hacaudit.errors import NonFiniteError
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EventSink,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Mode,
    Plan,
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
        p = self.progress
        obs, _ = self.env.reset(seed=int(self.env_rng.integers(2**31)))
        state = np.asarray(obs, dtype=np.float64)
        self._ep = dict(ret=0.0, t=0, goals=0, reached=0, agent=0, teacher=0, random=0)
        done = terminated = truncated = False
        goal_index = 0
        while not done:
            if self._must_stop_now():
                truncated = True
                break
            use_teacher = self.teacher is not None and self.rng.random() < self.teacher_prob
            if use_teacher:
                w, goal, test, terminated, truncated = self._teacher_window(state, goal_index)
            else:
                w, goal, test, terminated, truncated = self._agent_window(state, goal_index)
            self._store_window(w, goal, test, Actor.TEACHER if use_teacher else Actor.AGENT, goal_index)
            state = w.states[-1]
            goal_index += 1
            done = terminated or truncated
        e = self._ep
        p.episodes += 1
        self.sink.emit(
            EpisodeSummary(
                step=p.env_steps, episode=p.episodes - 1, mode=Mode.TRAIN, episode_return=e["ret"],
                length=e["t"], goals=e["goals"], goals_reached=e["reached"], agent_steps=e["agent"],
                teacher_steps=e["teacher"], random_steps=e["random"], terminated=terminated,
                truncated=truncated,
            )
        )

    def _env_step(self, state, norm_action, actor: Actor, goal_index: int, goal: Goal | None):
        """One env step; returns (next_state, reward, terminated, truncated, event)."""
        p, e = self.progress, self._ep
        action = self.agent.env_action(norm_action)
        obs, reward, terminated, truncated, _ = self.env.step(action.astype(np.float32))
        next_state = np.asarray(obs, dtype=np.float64)
        reward = float(reward)
        if not (math.isfinite(reward) and np.isfinite(next_state).all()):
            raise NonFiniteError(
                f"the env returned a non-finite {'reward' if not math.isfinite(reward) else 'observation'} "
                f"at env step {p.env_steps} (episode {p.episodes}); nothing from that step was stored"
            )
        event = EnvStep(
            step=p.env_steps, episode=p.episodes, t=e["t"], state=state, action=action, reward=reward,
            next_state=next_state, terminated=bool(terminated), truncated=bool(truncated), actor=actor,
            goal_index=goal_index,
            goal_state=goal.state if goal is not None else np.zeros(0),
            goal_reward=goal.reward if goal is not None else math.nan,
        )
        p.env_steps += 1
        e["t"] += 1
        e["ret"] += reward
        e[{Actor.AGENT: "agent", Actor.TEACHER: "teacher", Actor.RANDOM: "random"}[actor]] += 1
        self._maybe_plan(next_state)
        return next_state, reward, bool(terminated), bool(truncated), event

    def _maybe_plan(self, state: np.ndarray) -> None:
        every = self.cfg.plan.every_train_steps
        p = self.progress
        if every and p.env_steps % every == 0:
            plan = self.agent.plan(state, self.cfg.plan.max_goals, self.cfg.plan.stop_when_stable)
            self.sink.emit(
                Plan(step=p.env_steps, episode=p.episodes, mode=Mode.TRAIN, state=state,
                     goal_states=plan.goal_states, goal_rewards=plan.goal_rewards, stop=plan.stop,
                     end=plan.end)
            )

    def _agent_window(self, state: np.ndarray, goal_index: int):
        """The top level picks a goal; the bottom level has H steps to reach it."""
        hac, agent, rng = self.hac, self.agent, self.rng
        test = rng.random() < hac.subgoal_test_prob
        goal = agent.propose(state, hac.top_noise, rng)
        self.sink.emit(
            GoalProposed(step=self.progress.env_steps, episode=self.progress.episodes,
                         goal_index=goal_index, level=1, state=state, goal_state=goal.state,
                         goal_reward=goal.reward, proposer=Actor.AGENT, subgoal_test=test)
        )
        states, actions, rewards = [state], [], []
        collected = 0.0
        terminated = truncated = False
        for _ in range(hac.H):
            if self._must_stop_now():
                truncated = True
                break
            if not test and self.random_prob > 0 and rng.random() < self.random_prob:
                a, actor = rng.uniform(-1.0, 1.0, size=agent.bottom_out), Actor.RANDOM
            else:
                noise = 0.0 if test else hac.bottom_noise
                a, actor = agent.act(state, goal, goal.reward - collected, noise, rng), Actor.AGENT
            state, r, terminated, truncated, ev = self._env_step(state, a, actor, goal_index, goal)
            self.sink.emit(ev)
            states.append(state)
            actions.append(a)
            rewards.append(r)
            collected += r
            if terminated or truncated:
                break
            if goal_reached(state[self.dims], goal.state, self.thr, collected, goal.reward):
                break
        w = Window(np.array(states), np.array(actions), np.array(rewards), terminated)
        return w, goal, test, terminated, truncated

    def _teacher_window(self, state: np.ndarray, goal_index: int):
        """The teacher acts for randint(0.75 H, H) steps; where it ends becomes the goal."""
        hac, agent, rng = self.hac, self.agent, self.rng
        n = int(rng.integers(math.ceil(hac.teacher_min_frac * hac.H), hac.H + 1))
        start_step = self.progress.env_steps
        states, actions, rewards, events = [state], [], [], []
        terminated = truncated = False
        for _ in range(n):
            if self._must_stop_now():
                truncated = True
                break
            a = agent.norm_env_action(self.teacher(state))
            state, r, terminated, truncated, ev = self._env_step(state, a, Actor.TEACHER, goal_index, None)
            events.append(ev)
            states.append(state)
            actions.append(a)
            rewards.append(r)
            if terminated or truncated:
                break
        w = Window(np.array(states), np.array(actions), np.array(rewards), terminated)
        goal = agent.clip_goal(*achieved_goal(w, self.dims, hac.reduce_fraction))
        # The goal is known only now: announce it, then the steps taken under it.
        self.sink.emit(
            GoalProposed(step=start_step, episode=self.progress.episodes, goal_index=goal_index,
                         level=1, state=w.states[0], goal_state=goal.state, goal_reward=goal.reward,
                         proposer=Actor.TEACHER, subgoal_test=False)
        )
        for ev in events:
            self.sink.emit(with_goal(ev, goal))
        return w, goal, False, terminated, truncated

    # ---- storing transitions ---------------------------------------------------------

    def _store_window(self, w: Window, goal: Goal, test: bool, proposer: Actor, goal_index: int) -> None:
        hac, agent, p = self.hac, self.agent, self.progress
        if w.n == 0:
            return
        reached, per_dim, reward_met = window_reached(w, self.dims, self.thr, goal.state, goal.reward)
        window_reward = float(w.rewards.sum())
        e = self._ep
        e["goals"] += 1
        e["reached"] += int(reached)
        self.sink.emit(
            GoalOutcome(step=p.env_steps, episode=p.episodes, goal_index=goal_index, level=1,
                        proposer=proposer, goal_state=goal.state, goal_reward=goal.reward,
                        reached=reached, reached_dims=per_dim, reward_met=reward_met,
                        state_reached=w.states[-1][self.dims].copy(), reward_collected=window_reward,
                        steps_used=w.n)
        )

        demo = proposer == Actor.TEACHER
        self._store_bottom(w, goal, goal_index, demo)

        # Top level: subgoal testing (A.3), then the hindsight action transition (A.1).
        s0, s1 = agent.top_input(w.states[0]), agent.top_input(w.states[-1])
        top_discount = 0.0 if w.terminated else hac.top.gamma
        if test and not reached:
            agent.top.buffer.add(s0, agent.action_from_goal(goal.state, goal.reward),
                                 hac.subgoal_penalty, s1, 0.0)
            self.sink.emit(
                SubgoalPenalty(step=p.env_steps, episode=p.episodes, goal_index=goal_index,
                               goal_state=goal.state, goal_reward=goal.reward, penalty=hac.subgoal_penalty)
            )
        credited = goal
        if not reached:
            credited = agent.clip_goal(*achieved_goal(w, self.dims, hac.reduce_fraction))
            self.sink.emit(
                HindsightAction(step=p.env_steps, episode=p.episodes, goal_index=goal_index,
                                original_state=goal.state, original_reward=goal.reward,
                                hindsight_state=credited.state, hindsight_reward=credited.reward,
                                distance=goal_distance(goal.state, credited.state, self.thr))
            )
        top_t = (s0, agent.action_from_goal(credited.state, credited.reward),
                 window_reward * self.cfg.env.reward_scale, s1, top_discount)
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
        e = self._ep
        plan = (
            (1, self.agent.top, math.ceil(hac.top_updates_per_goal * e["goals"]) + hac.updates_per_episode),
            (0, self.agent.bottom, math.ceil(hac.bottom_updates_per_step * e["t"]) + hac.updates_per_episode),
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
