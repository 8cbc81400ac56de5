"""Hand-made events for the recording tests: one of every type, and random env steps; a window's
outcome as the trainer's episode record decides it."""

from __future__ import annotations

import numpy as np

from hacaudit import __version__
from hacaudit.episode_record import EpisodeRecord
from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    GoalSpace,
    HindsightAction,
    HindsightGoal,
    Mode,
    Plan,
    PlanStop,
    ProbeResult,
    RunEnded,
    RunStarted,
    SubgoalPenalty,
    TrainMetrics,
)


def run_started(**kw) -> RunStarted:
    base = dict(
        step=0,
        kind="train",
        config_json='{"env": "MountainCarContinuous-v0", "h": 20}',
        seed=7,
        versions={"hacaudit": __version__, "numpy": np.__version__},
        wall_time_unix=1_700_000_000.25,
        env_id="MountainCarContinuous-v0",
        goal_dims=(0, 1),
        thresholds=np.array([0.05, 0.01]),
    )
    base.update(kw)
    return RunStarted(**base)


def env_step(step: int, episode: int, t: int, rng: np.random.Generator) -> EnvStep:
    return EnvStep(
        step=step,
        episode=episode,
        t=t,
        state=rng.standard_normal(2).astype(np.float32),
        action=rng.uniform(-1, 1, 1),
        reward=float(rng.standard_normal()),
        next_state=rng.standard_normal(2),
        terminated=False,
        truncated=True,
        actor=Actor.TEACHER,
        goal_index=t // 5,
        goal_state=rng.standard_normal(2),
        goal_reward=-0.25,
    )


def goal_space(**kw) -> GoalSpace:
    """A goal space with every field set to a distinct, non-default value."""
    base = dict(
        env_id="MountainCarContinuous-v0",
        observation_low=np.array([-1.2, -0.07]),
        observation_high=np.array([0.6, 0.07]),
        goal_dims=(0, 1),
        goal_dim_names=("position", "velocity"),
        thresholds=np.array([0.05, 0.01]),
        horizons=(20,),
        reward_goals=True,
        rest_dims=(1,),
        terminal_low=np.array([0.45, -np.inf]),
        terminal_high=np.array([np.inf, np.inf]),
    )
    base.update(kw)
    return GoalSpace(**base)


def one_of_each() -> list:
    """One event of every type, every field set to a distinct, non-default value."""
    rng = np.random.default_rng(1)
    return [
        run_started(step=3, goal_space=goal_space()),
        EnvStep(
            step=11,
            episode=2,
            t=5,
            state=np.array([-0.5, 0.01], dtype=np.float32),
            action=np.array([0.75]),
            reward=-0.125,
            next_state=np.array([-0.49, 0.011]),
            terminated=True,
            truncated=False,
            actor=Actor.RANDOM,
            goal_index=4,
            goal_state=np.array([0.45, 0.04]),
            goal_reward=1.5,
        ),
        GoalProposed(
            step=12,
            episode=2,
            goal_index=5,
            level=1,
            state=np.array([-0.4, 0.02]),
            goal_state=np.array([0.1, 0.03]),
            goal_reward=-2.0,
            proposer=Actor.TEACHER,
            subgoal_test=True,
        ),
        GoalOutcome(
            step=13,
            episode=2,
            goal_index=5,
            level=1,
            proposer=Actor.AGENT,
            goal_state=np.array([0.1, 0.03]),
            goal_reward=-2.0,
            reached=False,
            reached_dims=np.array([True, False]),
            reward_met=True,
            state_reached=np.array([0.2, 0.01]),
            reward_collected=-1.75,
            steps_used=20,
        ),
        HindsightAction(
            step=14,
            episode=2,
            goal_index=5,
            original_state=np.array([0.1, 0.03]),
            original_reward=-2.0,
            hindsight_state=np.array([0.2, 0.01]),
            hindsight_reward=-2.625,
            distance=2.0,
        ),
        HindsightGoal(
            step=15,
            episode=2,
            goal_index=6,
            k=3,
            goal_state=np.array([0.3, -0.02]),
            goal_reward=-0.5,
            transitions=4,
        ),
        SubgoalPenalty(
            step=16,
            episode=2,
            goal_index=7,
            goal_state=np.array([0.5, 0.07]),
            goal_reward=3.0,
            penalty=-200.0,
        ),
        Plan(
            step=17,
            episode=2,
            mode=Mode.EVAL,
            state=np.array([-0.3, 0.0]),
            goal_states=rng.standard_normal((3, 2)),
            goal_rewards=np.array([-1.0, 0.5, 2.0]),
            stop=PlanStop.STABILISED,
        ),
        Plan(  # a plan of no goals keeps its (0, n_goal_dims) shape
            step=17,
            episode=2,
            mode=Mode.TRAIN,
            state=np.array([-0.3, 0.0]),
            goal_states=np.zeros((0, 2)),
            goal_rewards=np.zeros(0),
            stop=PlanStop.MAX_GOALS,
        ),
        TrainMetrics(
            step=18,
            level=2,
            updates=40,
            critic_loss=0.5,
            actor_loss=-3.25,
            q_mean=-4.0,
            q_min=-19.5,
            q_max=0.125,
        ),
        EpisodeSummary(
            step=19,
            episode=2,
            mode=Mode.EVAL,
            episode_return=93.5,
            length=120,
            goals=6,
            goals_reached=4,
            agent_steps=70,
            teacher_steps=45,
            random_steps=5,
            terminated=True,
            truncated=False,
        ),
        RunEnded(step=97, reason="non-finite", message="a NaN at step 96", episodes=7,
                 solved_at_step=-1, wall_s=12.5),
        # a probe (written by hacaudit probe into a companion log)
        ProbeResult(
            step=19,
            source_step=11,
            episode=2,
            noise_scale=0.5,
            state=np.array([-0.5, 0.01]),
            perturbed_state=np.array([-0.47, 0.0125]),
            goal_state=np.array([-0.3, 0.02]),
            goal_reward=-1.5,
            perturbed_goal_state=np.array([-0.2, 0.03]),
            perturbed_goal_reward=-1.25,
            goal_change=2.0,
            plan_goals=3,
            plan_change=4.5,
            beyond_threshold=True,
            perturbation=0.6,
        ),
        EvalResult(
            step=20,
            episodes=3,
            mean_return=91.0,
            std_return=1.5,
            mean_reach_rate=0.75,
            solved=True,
            returns=np.array([90.0, 92.5, 90.5]),
            confirmation=True,
            first_seed=1_000_100,
        ),
    ]


def window_outcome(w, dims, thr, goal_state, goal_reward):
    """The GoalOutcome of ``w`` under the goal, as the trainer's EpisodeRecord decides it."""
    space = GoalSpace("Line-v0", np.zeros(0), np.zeros(0), tuple(int(d) for d in dims), (), thr, (w.n,), True)
    rec = EpisodeRecord(space, 0, 0, w.states[0], Mode.TRAIN, numpy_window_sums=True)
    rec.open_goal(goal_state, goal_reward, Actor.AGENT)
    for a, r, s in zip(w.actions, w.rewards, w.states[1:]):
        rec.env_step(a, float(r), s, False, False, Actor.AGENT)
    return rec.close_goal()
