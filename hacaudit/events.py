"""Typed events: everything the agent and the trainer do, as plain data.

The algorithm never writes files. It hands these events to an :class:`EventSink`
(the MCAP recorder, the progress bar, a list in a test) and the log is built from
them. The reader in :mod:`hacaudit.recording.reader` decodes a log back into the
very same classes, so code that audits a log and code that watches a live run
see one vocabulary.

Conventions shared by every event:

* ``step`` is the global env-step clock of the run (training steps in a training
  log, evaluation steps in an evaluation log). It is the log time of the event.
* ``episode`` counts episodes from 0 within the log.
* ``goal_index`` counts the top-level goals of an episode from 0.
* States and goal states are float arrays in the env's own units; rewards are
  env rewards (not scaled).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol, Union

import numpy as np

from hacaudit.goal_space import COMPARED_FIELDS, GoalSpace  # noqa: F401  (re-exported: the vocabulary)

#: Version of the event vocabulary and of ``schemas/hacaudit.proto``. A reader
#: refuses logs whose major version it does not know.
SCHEMA_VERSION = "1.6"


class Actor(enum.IntEnum):
    """Who chose an env action or a goal."""

    AGENT = 0
    TEACHER = 1
    RANDOM = 2


class Mode(enum.IntEnum):
    """Whether an episode or plan belongs to training or to evaluation."""

    TRAIN = 0
    EVAL = 1


class PlanStop(enum.IntEnum):
    """Why plan generation stopped (Appendix E)."""

    MAX_GOALS = 0  #: the requested number of goals was produced
    STABILISED = 1  #: the next goal state was within the thresholds of the previous one


class PlanEnd(enum.IntEnum):
    """How a plan ended: why the planner stopped adding goals (schema 1.2)."""

    UNKNOWN = 0  #: not logged (logs of schema 1.1 and older)
    MAX_GOALS = 1  #: the requested number of goals was produced
    FIXED_POINT = 2  #: Appendix E at a real fixed point: the goal repeats, and so does the next query
    ENDS_EPISODE = 3  #: the goal lies in the region the env spec says ends the episode
    FIXED_K = 4  #: a fixed number of goals was asked for (no stopping rule)


@dataclass(frozen=True, slots=True)
class RunStarted:
    """Run metadata: the first message of every log."""

    step: int
    kind: str  #: "train" or "eval"
    config_json: str  #: the full frozen config, as JSON
    seed: int
    versions: dict[str, str]  #: package name -> version
    wall_time_unix: float  #: metadata only; never used for ordering
    env_id: str
    goal_dims: tuple[int, ...]
    thresholds: np.ndarray
    schema_version: str = SCHEMA_VERSION
    goal_space: GoalSpace | None = None  #: schema 1.6; None in older logs


@dataclass(frozen=True, slots=True)
class EnvStep:
    """One env transition."""

    step: int
    episode: int
    t: int  #: step within the episode, from 0
    state: np.ndarray  #: observation before the action
    action: np.ndarray
    reward: float
    next_state: np.ndarray
    terminated: bool
    truncated: bool
    actor: Actor
    goal_index: int  #: the top-level goal in force
    goal_state: np.ndarray  #: goal state in force (goal dims only)
    goal_reward: float  #: desired minimum reward of the goal in force


@dataclass(frozen=True, slots=True)
class GoalProposed:
    """A top-level decision: a goal for the bottom level, or a teacher window."""

    step: int
    episode: int
    goal_index: int
    level: int  #: level whose action this goal is (1 = top)
    state: np.ndarray  #: state when the goal was chosen
    goal_state: np.ndarray
    goal_reward: float
    proposer: Actor
    subgoal_test: bool  #: the bottom level acts without noise for this goal


@dataclass(frozen=True, slots=True)
class GoalOutcome:
    """How a goal ended."""

    step: int
    episode: int
    goal_index: int
    level: int
    proposer: Actor
    goal_state: np.ndarray
    goal_reward: float
    reached: bool
    reached_dims: np.ndarray  #: bool per goal dim: |s_i - g_i| < threshold_i
    reward_met: bool  #: reward collected >= goal_reward
    state_reached: np.ndarray  #: goal dims of the state where the window ended
    reward_collected: float
    steps_used: int


@dataclass(frozen=True, slots=True)
class HindsightAction:
    """A missed goal replaced in the top level's transition by what was achieved."""

    step: int
    episode: int
    goal_index: int
    original_state: np.ndarray
    original_reward: float
    hindsight_state: np.ndarray
    hindsight_reward: float
    distance: float  #: max over dims of |original - hindsight| / threshold


@dataclass(frozen=True, slots=True)
class HindsightGoal:
    """A bottom-level window relabelled with a goal it did achieve."""

    step: int
    episode: int
    goal_index: int
    k: int  #: window step whose next state became the goal (0-based)
    goal_state: np.ndarray
    goal_reward: float
    transitions: int  #: transitions relabelled (k + 1)


@dataclass(frozen=True, slots=True)
class SubgoalPenalty:
    """A tested goal that the bottom level missed, stored with the penalty."""

    step: int
    episode: int
    goal_index: int
    goal_state: np.ndarray
    goal_reward: float
    penalty: float


@dataclass(frozen=True, slots=True)
class Plan:
    """The agent's intended future from one state, made without the env."""

    step: int
    episode: int
    mode: Mode
    state: np.ndarray
    goal_states: np.ndarray  #: shape (n_goals, n_goal_dims)
    goal_rewards: np.ndarray  #: shape (n_goals,)
    stop: PlanStop
    end: PlanEnd = PlanEnd.UNKNOWN  #: how the plan ended (schema 1.2)


@dataclass(frozen=True, slots=True)
class TrainMetrics:
    """One round of gradient updates at one level."""

    step: int
    level: int
    updates: int
    critic_loss: float
    actor_loss: float
    q_mean: float
    q_min: float
    q_max: float


@dataclass(frozen=True, slots=True)
class EpisodeSummary:
    """The end of an episode. The recorder flushes the log after it."""

    step: int
    episode: int
    mode: Mode
    episode_return: float
    length: int
    goals: int
    goals_reached: int
    agent_steps: int
    teacher_steps: int
    random_steps: int
    terminated: bool
    truncated: bool


@dataclass(frozen=True, slots=True)
class EvalResult:
    """A deterministic evaluation of the agent, without the teacher."""

    step: int  #: log time (the clock of the log it is written to)
    episodes: int
    mean_return: float
    std_return: float
    mean_reach_rate: float  #: mean over episodes of goals reached / goals
    solved: bool  #: mean_return >= the env's solved threshold
    returns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    train_steps: int = 0  #: training env steps of the evaluated weights
    goals: int = 0  #: goals proposed over the episodes (schema 1.3; 0 in older logs)
    #: of them, goals at least one threshold from the state they were proposed from: not
    #: satisfied at proposal (the report's goal lead >= 1; schema 1.3)
    nontrivial_goals: int = 0
    nontrivial_reached: int = 0  #: of those, goals reached (schema 1.3)
    #: plan goals 1, 2, ... of the plans made at each step that count for reliability, by
    #: position (the report's rule: the goal's window fits in the episode or it
    #: terminated); empty when the evaluation made no plans (schema 1.4)
    plan_goals_evaluated: tuple[int, ...] = ()
    #: of those, goals realised in order and in time (schema 1.4)
    plan_goals_realised: tuple[int, ...] = ()
    #: a confirming evaluation: the weights of the full evaluation just before it at the
    #: same training step, on other episodes (``eval.confirm_episodes``; schema 1.5)
    confirmation: bool = False
    #: env seed of episode 0: episode i used seed ``first_seed + i`` (schema 1.5; 0 in
    #: older logs, whose evaluations used the run's ``eval.seed_offset`` + i)
    first_seed: int = 0

    @property
    def nontrivial_reach_rate(self) -> float:
        """Reached / goals not satisfied at proposal, pooled over the episodes (NaN: none)."""
        return self.nontrivial_reached / self.nontrivial_goals if self.nontrivial_goals else math.nan

    @property
    def nontrivial_share(self) -> float:
        """Goals not satisfied at proposal / goals proposed, pooled over the episodes (NaN: no
        goal counted, as in logs of schema 1.2 and older)."""
        return self.nontrivial_goals / self.goals if self.goals else math.nan

    def reliability(self, k: int) -> float:
        """Plan goal ``k`` (1-based) realised / evaluated, pooled over the episodes, as
        ``hacaudit report`` gives it (NaN: no plans made, or no goal ``k`` evaluated)."""
        if not 1 <= k <= len(self.plan_goals_evaluated) or not self.plan_goals_evaluated[k - 1]:
            return math.nan
        return self.plan_goals_realised[k - 1] / self.plan_goals_evaluated[k - 1]


@dataclass(frozen=True, slots=True)
class ProbeResult:
    """One sensitivity probe (Appendix D.2): a logged state, perturbed, re-queried.

    Written by ``hacaudit probe`` into a companion log (topic ``/probe``). Distances
    are in units of the reach thresholds: the largest ``|difference| / threshold``
    over the goal dims.
    """

    step: int  #: log time: index of the probe sample (its scales share it)
    source_step: int  #: step of the logged EnvStep whose state was probed
    episode: int  #: episode of that EnvStep in the probed log
    noise_scale: float  #: perturbation std, in threshold units
    state: np.ndarray  #: the logged state
    perturbed_state: np.ndarray  #: the state probed (goal dims perturbed, others as logged)
    goal_state: np.ndarray  #: the top policy's goal state from ``state``
    goal_reward: float  #: its minimum reward
    perturbed_goal_state: np.ndarray  #: the top policy's goal state from ``perturbed_state``
    perturbed_goal_reward: float  #: its minimum reward
    goal_change: float  #: max over goal dims of |goal change| / threshold
    plan_goals: int  #: plan goals compared (the shorter plan's length)
    plan_change: float  #: max over the compared plan goals and goal dims, threshold units
    beyond_threshold: bool  #: ``goal_change >= 1``: the goal moved out of its thresholds
    perturbation: float  #: max over goal dims of |state change| / threshold
    plan_goals_original: int = 0  #: goals of the plan from ``state`` (0: not logged, schema < 1.2)
    plan_goals_perturbed: int = 0  #: goals of the plan from ``perturbed_state`` (0: not logged)
    plan_reward_change: float = 0.0  #: max over the compared goals of |minimum reward change|


@dataclass(frozen=True, slots=True)
class RunEnded:
    """The last message of a training log: why and where training stopped."""

    step: int  #: training env steps done
    reason: str  #: "solved", "env steps", "wall time", "interrupted" or "non-finite"
    message: str  #: a sentence for people ("" when there is nothing to add)
    episodes: int
    solved_at_step: int  #: env steps at the solving evaluation, -1 if not solved
    wall_s: float  #: metadata only


Event = Union[
    RunStarted,
    EnvStep,
    GoalProposed,
    GoalOutcome,
    HindsightAction,
    HindsightGoal,
    SubgoalPenalty,
    Plan,
    TrainMetrics,
    EpisodeSummary,
    EvalResult,
    ProbeResult,
    RunEnded,
]


class EventSink(Protocol):
    """Anything that receives events. ``close`` is called once, at the end."""

    def emit(self, event: Event) -> None: ...

    def close(self) -> None: ...


class ListSink:
    """Keeps events in memory; for tests and small tools."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def emit(self, event: Event) -> None:
        self.events.append(event)

    def close(self) -> None:
        pass

    def of(self, kind: type) -> list:
        return [e for e in self.events if isinstance(e, kind)]


class FanOut:
    """Sends each event to several sinks, in order."""

    def __init__(self, *sinks: EventSink) -> None:
        self.sinks = [s for s in sinks if s is not None]

    def emit(self, event: Event) -> None:
        for sink in self.sinks:
            sink.emit(event)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()
