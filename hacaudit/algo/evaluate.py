"""Deterministic evaluation: no teacher, no noise, no subgoal tests.

Episode ``i`` resets the env with seed ``cfg.eval.seed_offset + i``, so two
evaluations of the same weights see the same episodes and give the same figures.
"""

from __future__ import annotations

import numpy as np

from hacaudit.config import TrainConfig
from hacaudit.envs.goals import goal_reached, reward_met
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    EventSink,
    GoalOutcome,
    GoalProposed,
    Mode,
    Plan,
)


def evaluate(
    agent,
    env,
    cfg: TrainConfig,
    episodes: int,
    train_steps: int = 0,
    sink: EventSink | None = None,
    plans: bool = False,
    stop_below: float | None = None,
) -> EvalResult:
    """Run ``episodes`` deterministic episodes; with a sink, record every step (and plans).

    With ``stop_below``, stop after the first episode whose return is below it
    (a cheap screen: the result then covers fewer episodes).
    """
    dims, thr = agent.goal.dims, agent.goal.thresholds
    H = cfg.hac.H
    returns, reach_rates = [], []
    t_global = 0
    # An episode's events are held until it ends, so that its plans (one per step)
    # can be made in one batch and slotted in before their steps. The log is
    # flushed at each episode end anyway: a crash loses at most this episode.
    episode_events = _EpisodeBuffer(agent, cfg, sink, plans)
    for ep in range(episodes):
        obs, _ = env.reset(seed=cfg.eval.seed_offset + ep)
        state = np.asarray(obs, dtype=np.float64)
        ep_ret, t, goals, reached_n = 0.0, 0, 0, 0
        terminated = truncated = False
        while not (terminated or truncated):
            goal = agent.propose(state)
            if sink is not None:
                episode_events.emit(GoalProposed(step=t_global, episode=ep, goal_index=goals, level=1, state=state,
                                       goal_state=goal.state, goal_reward=goal.reward,
                                       proposer=Actor.AGENT, subgoal_test=False))
            collected, used = 0.0, 0
            for _ in range(H):
                if sink is not None:
                    episode_events.plan_here(t_global, ep, state)
                a = agent.act(state, goal, goal.reward - collected)
                action = agent.env_action(a)
                obs, r, terminated, truncated, _ = env.step(action.astype(np.float32))
                nxt = np.asarray(obs, dtype=np.float64)
                r = float(r)
                if sink is not None:
                    episode_events.emit(EnvStep(step=t_global, episode=ep, t=t, state=state, action=action, reward=r,
                                      next_state=nxt, terminated=bool(terminated), truncated=bool(truncated),
                                      actor=Actor.AGENT, goal_index=goals, goal_state=goal.state,
                                      goal_reward=goal.reward))
                state = nxt
                collected += r
                ep_ret += r
                t += 1
                t_global += 1
                used += 1
                if terminated or truncated:
                    break
                if goal_reached(state[dims], goal.state, thr, collected, goal.reward):
                    break
            per_dim = np.abs(state[dims] - goal.state) < thr
            met = bool(reward_met(collected, goal.reward))
            reached = bool(per_dim.all() and met)
            if sink is not None:
                episode_events.emit(GoalOutcome(step=t_global, episode=ep, goal_index=goals, level=1,
                                      proposer=Actor.AGENT, goal_state=goal.state, goal_reward=goal.reward,
                                      reached=reached, reached_dims=per_dim, reward_met=met,
                                      state_reached=state[dims].copy(), reward_collected=collected,
                                      steps_used=used))
            goals += 1
            reached_n += int(reached)
        returns.append(ep_ret)
        reach_rates.append(reached_n / max(goals, 1))
        summary = EpisodeSummary(step=t_global, episode=ep, mode=Mode.EVAL, episode_return=ep_ret, length=t,
                                 goals=goals, goals_reached=reached_n, agent_steps=t, teacher_steps=0,
                                 random_steps=0, terminated=bool(terminated), truncated=bool(truncated))
        if sink is not None:
            episode_events.emit(summary)
            episode_events.release()
        if stop_below is not None and ep_ret < stop_below:
            break
    rets = np.array(returns)
    return EvalResult(
        step=t_global,
        episodes=len(rets),
        mean_return=float(rets.mean()),
        std_return=float(rets.std()),
        mean_reach_rate=float(np.mean(reach_rates)),
        solved=bool(rets.mean() >= cfg.env.solved_return),
        returns=rets,
        train_steps=train_steps,
    )


class _EpisodeBuffer:
    """Holds one episode's events; on release, makes its plans in one batch and emits all in order."""

    def __init__(self, agent, cfg: TrainConfig, sink: EventSink | None, plans: bool):
        self.agent, self.cfg, self.sink, self.plans = agent, cfg, sink, plans
        self.events: list = []  # events, and (step, episode, state) tuples where a plan goes
        self.plan_states: list[np.ndarray] = []

    def emit(self, event) -> None:
        self.events.append(event)

    def plan_here(self, step: int, episode: int, state: np.ndarray) -> None:
        if self.plans:
            self.events.append((step, episode, state))
            self.plan_states.append(state)

    def release(self) -> None:
        made = iter(())
        if self.plan_states:
            made = iter(self.agent.plan_batch(np.array(self.plan_states), self.cfg.plan.max_goals,
                                              self.cfg.plan.stop_when_stable))
        for item in self.events:
            if isinstance(item, tuple):
                step, episode, state = item
                pl = next(made)
                item = Plan(step=step, episode=episode, mode=Mode.EVAL, state=state,
                            goal_states=pl.goal_states, goal_rewards=pl.goal_rewards, stop=pl.stop,
                            end=pl.end)
            self.sink.emit(item)
        self.events.clear()
        self.plan_states.clear()
