"""The protobuf side of the log format: message classes, MCAP schema data, topics, converters.

The message classes are built at run time from the serialized ``FileDescriptorSet``
``schemas/hacaudit.binpb`` (package ``hacaudit_schemas``); there is no generated
``_pb2.py`` because protoc-generated modules pin the protobuf runtime version.

Each event class has

* a topic (:data:`TOPICS`), one MCAP channel per topic;
* a protobuf message ``hacaudit.v1.<ClassName>``, which is also the MCAP schema
  name of its channel (the protobuf convention Foxglove and Rerun follow); every
  schema record carries the same data, :func:`schema_data`;
* an explicit encoder (event -> message) and decoder (message -> event). They run
  once per env step during training, so they are written out field by field
  instead of walking descriptors.

Arrays are encoded as ``repeated double`` and decode as ``float64`` arrays
(``bool`` for ``GoalOutcome.reached_dims``); ``Plan.goal_states`` is flattened
row-major with its column count in ``goal_dims``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import Message

from hacaudit.events import (
    Actor,
    EnvStep,
    EpisodeSummary,
    EvalResult,
    Event,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Mode,
    Plan,
    PlanEnd,
    PlanStop,
    ProbeResult,
    RunEnded,
    RunStarted,
    SubgoalPenalty,
    TrainMetrics,
)

#: Protobuf package of every hacaudit message.
PACKAGE = "hacaudit.v1"
#: MCAP schema encoding and channel message encoding.
SCHEMA_ENCODING = "protobuf"
MESSAGE_ENCODING = "protobuf"

#: Event class -> MCAP topic.
TOPICS: dict[type, str] = {
    RunStarted: "/run",
    EnvStep: "/env/step",
    GoalProposed: "/goal/proposed",
    GoalOutcome: "/goal/outcome",
    HindsightAction: "/hindsight/action",
    HindsightGoal: "/hindsight/goal",
    SubgoalPenalty: "/subgoal/penalty",
    Plan: "/plan",
    TrainMetrics: "/train/metrics",
    EpisodeSummary: "/episode",
    EvalResult: "/eval",
    ProbeResult: "/probe",
    RunEnded: "/run/end",
}

#: Every event class, in schema order.
EVENT_TYPES: tuple[type, ...] = tuple(TOPICS)


def schema_dir() -> Path:
    """The folder with ``hacaudit.proto`` / ``hacaudit.binpb``.

    The installed ``hacaudit_schemas`` package when there is one, else ``schemas/``
    of the source tree this module sits in (a checkout that was not pip-installed).
    """
    try:
        import hacaudit_schemas
    except ImportError:
        return Path(__file__).resolve().parents[2] / "schemas"
    return hacaudit_schemas.SCHEMA_DIR


def _load_descriptor_set() -> bytes:
    try:
        import hacaudit_schemas
    except ImportError:
        return (schema_dir() / "hacaudit.binpb").read_bytes()
    return hacaudit_schemas.descriptor_set_bytes()


_FDS_BYTES: bytes = _load_descriptor_set()
_POOL = descriptor_pool.DescriptorPool()
for _file in descriptor_pb2.FileDescriptorSet.FromString(_FDS_BYTES).file:
    _POOL.Add(_file)


def schema_data() -> bytes:
    """MCAP schema data: the serialized ``FileDescriptorSet`` (encoding ``"protobuf"``)."""
    return _FDS_BYTES


#: Event class -> fully qualified message name (= MCAP schema name).
MESSAGE_NAMES: dict[type, str] = {cls: f"{PACKAGE}.{cls.__name__}" for cls in EVENT_TYPES}
#: Event class -> protobuf message class.
MESSAGE_CLASSES: dict[type, type[Message]] = {
    cls: message_factory.GetMessageClass(_POOL.FindMessageTypeByName(name))
    for cls, name in MESSAGE_NAMES.items()
}


# --------------------------------------------------------------------------- encoders
# event -> protobuf message. Arrays go through ``tolist()`` (fast for small arrays);
# plain sequences are accepted too.


def _fl(a: Any) -> list:
    try:
        return a.tolist()
    except AttributeError:
        return list(a)


def _flat(a: Any) -> list:
    try:
        return a.ravel().tolist()
    except AttributeError:
        return np.ravel(a).tolist()


_RunStartedMsg = MESSAGE_CLASSES[RunStarted]
_EnvStepMsg = MESSAGE_CLASSES[EnvStep]
_GoalProposedMsg = MESSAGE_CLASSES[GoalProposed]
_GoalOutcomeMsg = MESSAGE_CLASSES[GoalOutcome]
_HindsightActionMsg = MESSAGE_CLASSES[HindsightAction]
_HindsightGoalMsg = MESSAGE_CLASSES[HindsightGoal]
_SubgoalPenaltyMsg = MESSAGE_CLASSES[SubgoalPenalty]
_PlanMsg = MESSAGE_CLASSES[Plan]
_TrainMetricsMsg = MESSAGE_CLASSES[TrainMetrics]
_EpisodeSummaryMsg = MESSAGE_CLASSES[EpisodeSummary]
_EvalResultMsg = MESSAGE_CLASSES[EvalResult]
_ProbeResultMsg = MESSAGE_CLASSES[ProbeResult]
_RunEndedMsg = MESSAGE_CLASSES[RunEnded]


def _enc_run_started(e: RunStarted) -> Message:
    return _RunStartedMsg(
        step=e.step,
        kind=e.kind,
        config_json=e.config_json,
        seed=e.seed,
        versions=dict(e.versions),
        wall_time_unix=e.wall_time_unix,
        env_id=e.env_id,
        goal_dims=list(e.goal_dims),
        thresholds=_fl(e.thresholds),
        schema_version=e.schema_version,
    )


def _enc_env_step(e: EnvStep) -> Message:
    return _EnvStepMsg(
        step=e.step,
        episode=e.episode,
        t=e.t,
        state=_fl(e.state),
        action=_fl(e.action),
        reward=e.reward,
        next_state=_fl(e.next_state),
        terminated=e.terminated,
        truncated=e.truncated,
        actor=e.actor,
        goal_index=e.goal_index,
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
    )


def _enc_goal_proposed(e: GoalProposed) -> Message:
    return _GoalProposedMsg(
        step=e.step,
        episode=e.episode,
        goal_index=e.goal_index,
        level=e.level,
        state=_fl(e.state),
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
        proposer=e.proposer,
        subgoal_test=e.subgoal_test,
    )


def _enc_goal_outcome(e: GoalOutcome) -> Message:
    return _GoalOutcomeMsg(
        step=e.step,
        episode=e.episode,
        goal_index=e.goal_index,
        level=e.level,
        proposer=e.proposer,
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
        reached=e.reached,
        reached_dims=np.asarray(e.reached_dims, dtype=bool).tolist(),
        reward_met=e.reward_met,
        state_reached=_fl(e.state_reached),
        reward_collected=e.reward_collected,
        steps_used=e.steps_used,
    )


def _enc_hindsight_action(e: HindsightAction) -> Message:
    return _HindsightActionMsg(
        step=e.step,
        episode=e.episode,
        goal_index=e.goal_index,
        original_state=_fl(e.original_state),
        original_reward=e.original_reward,
        hindsight_state=_fl(e.hindsight_state),
        hindsight_reward=e.hindsight_reward,
        distance=e.distance,
    )


def _enc_hindsight_goal(e: HindsightGoal) -> Message:
    return _HindsightGoalMsg(
        step=e.step,
        episode=e.episode,
        goal_index=e.goal_index,
        k=e.k,
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
        transitions=e.transitions,
    )


def _enc_subgoal_penalty(e: SubgoalPenalty) -> Message:
    return _SubgoalPenaltyMsg(
        step=e.step,
        episode=e.episode,
        goal_index=e.goal_index,
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
        penalty=e.penalty,
    )


def _enc_plan(e: Plan) -> Message:
    goal_states = np.asarray(e.goal_states, dtype=np.float64)
    if goal_states.ndim != 2:
        raise ValueError(
            f"Plan.goal_states must have shape (n_goals, n_goal_dims), got {goal_states.shape}"
        )
    return _PlanMsg(
        step=e.step,
        episode=e.episode,
        mode=e.mode,
        state=_fl(e.state),
        goal_states=goal_states.ravel().tolist(),
        goal_dims=goal_states.shape[1],
        goal_rewards=_flat(e.goal_rewards),
        stop=e.stop,
        end=e.end,
    )


def _enc_train_metrics(e: TrainMetrics) -> Message:
    return _TrainMetricsMsg(
        step=e.step,
        level=e.level,
        updates=e.updates,
        critic_loss=e.critic_loss,
        actor_loss=e.actor_loss,
        q_mean=e.q_mean,
        q_min=e.q_min,
        q_max=e.q_max,
    )


def _enc_episode_summary(e: EpisodeSummary) -> Message:
    return _EpisodeSummaryMsg(
        step=e.step,
        episode=e.episode,
        mode=e.mode,
        episode_return=e.episode_return,
        length=e.length,
        goals=e.goals,
        goals_reached=e.goals_reached,
        agent_steps=e.agent_steps,
        teacher_steps=e.teacher_steps,
        random_steps=e.random_steps,
        terminated=e.terminated,
        truncated=e.truncated,
    )


def _enc_eval_result(e: EvalResult) -> Message:
    return _EvalResultMsg(
        step=e.step,
        episodes=e.episodes,
        mean_return=e.mean_return,
        std_return=e.std_return,
        mean_reach_rate=e.mean_reach_rate,
        solved=e.solved,
        returns=_fl(e.returns),
        train_steps=e.train_steps,
    )


def _enc_probe_result(e: ProbeResult) -> Message:
    return _ProbeResultMsg(
        step=e.step,
        source_step=e.source_step,
        episode=e.episode,
        noise_scale=e.noise_scale,
        state=_fl(e.state),
        perturbed_state=_fl(e.perturbed_state),
        goal_state=_fl(e.goal_state),
        goal_reward=e.goal_reward,
        perturbed_goal_state=_fl(e.perturbed_goal_state),
        perturbed_goal_reward=e.perturbed_goal_reward,
        goal_change=e.goal_change,
        plan_goals=e.plan_goals,
        plan_change=e.plan_change,
        beyond_threshold=e.beyond_threshold,
        perturbation=e.perturbation,
        plan_goals_original=e.plan_goals_original,
        plan_goals_perturbed=e.plan_goals_perturbed,
        plan_reward_change=e.plan_reward_change,
    )


def _enc_run_ended(e: RunEnded) -> Message:
    return _RunEndedMsg(
        step=e.step,
        reason=e.reason,
        message=e.message,
        episodes=e.episodes,
        solved_at_step=e.solved_at_step,
        wall_s=e.wall_s,
    )


#: Event class -> encoder (event -> protobuf message).
ENCODERS: dict[type, Callable[[Any], Message]] = {
    RunStarted: _enc_run_started,
    EnvStep: _enc_env_step,
    GoalProposed: _enc_goal_proposed,
    GoalOutcome: _enc_goal_outcome,
    HindsightAction: _enc_hindsight_action,
    HindsightGoal: _enc_hindsight_goal,
    SubgoalPenalty: _enc_subgoal_penalty,
    Plan: _enc_plan,
    TrainMetrics: _enc_train_metrics,
    EpisodeSummary: _enc_episode_summary,
    EvalResult: _enc_eval_result,
    ProbeResult: _enc_probe_result,
    RunEnded: _enc_run_ended,
}


def encode(event: Event) -> bytes:
    """The serialized protobuf message of an event (what an MCAP message holds)."""
    return ENCODERS[type(event)](event).SerializeToString()


# --------------------------------------------------------------------------- decoders
# protobuf message -> event. ``np.array(repeated[:])`` (slice to a list first) is
# about 3x faster than ``np.array(repeated)``. Arrays decode as float64.

_ACTORS = {a.value: a for a in Actor}
_MODES = {m.value: m for m in Mode}
_STOPS = {s.value: s for s in PlanStop}
_ENDS = {s.value: s for s in PlanEnd}


def _arr(rep: Any) -> np.ndarray:
    # A repeated double slices to a list of floats (or []), which numpy makes float64.
    return np.array(rep[:])


def _actor(v: int) -> Actor:
    try:
        return _ACTORS[v]
    except KeyError:
        return Actor(v)  # raises ValueError naming the unknown value


def _mode(v: int) -> Mode:
    try:
        return _MODES[v]
    except KeyError:
        return Mode(v)


def _stop(v: int) -> PlanStop:
    try:
        return _STOPS[v]
    except KeyError:
        return PlanStop(v)


def _end(v: int) -> PlanEnd:
    return _ENDS.get(v, PlanEnd.UNKNOWN)  # a reason a later minor version adds reads as unknown


def _dec_run_started(m: Any) -> RunStarted:
    return RunStarted(
        step=m.step,
        kind=m.kind,
        config_json=m.config_json,
        seed=m.seed,
        versions=dict(m.versions),
        wall_time_unix=m.wall_time_unix,
        env_id=m.env_id,
        goal_dims=tuple(m.goal_dims),
        thresholds=_arr(m.thresholds),
        schema_version=m.schema_version,
    )


def _dec_env_step(m: Any) -> EnvStep:
    return EnvStep(
        m.step,
        m.episode,
        m.t,
        _arr(m.state),
        _arr(m.action),
        m.reward,
        _arr(m.next_state),
        m.terminated,
        m.truncated,
        _actor(m.actor),
        m.goal_index,
        _arr(m.goal_state),
        m.goal_reward,
    )


def _dec_goal_proposed(m: Any) -> GoalProposed:
    return GoalProposed(
        m.step,
        m.episode,
        m.goal_index,
        m.level,
        _arr(m.state),
        _arr(m.goal_state),
        m.goal_reward,
        _actor(m.proposer),
        m.subgoal_test,
    )


def _dec_goal_outcome(m: Any) -> GoalOutcome:
    return GoalOutcome(
        m.step,
        m.episode,
        m.goal_index,
        m.level,
        _actor(m.proposer),
        _arr(m.goal_state),
        m.goal_reward,
        m.reached,
        np.array(m.reached_dims[:], dtype=bool),
        m.reward_met,
        _arr(m.state_reached),
        m.reward_collected,
        m.steps_used,
    )


def _dec_hindsight_action(m: Any) -> HindsightAction:
    return HindsightAction(
        m.step,
        m.episode,
        m.goal_index,
        _arr(m.original_state),
        m.original_reward,
        _arr(m.hindsight_state),
        m.hindsight_reward,
        m.distance,
    )


def _dec_hindsight_goal(m: Any) -> HindsightGoal:
    return HindsightGoal(
        m.step,
        m.episode,
        m.goal_index,
        m.k,
        _arr(m.goal_state),
        m.goal_reward,
        m.transitions,
    )


def _dec_subgoal_penalty(m: Any) -> SubgoalPenalty:
    return SubgoalPenalty(
        m.step,
        m.episode,
        m.goal_index,
        _arr(m.goal_state),
        m.goal_reward,
        m.penalty,
    )


def _dec_plan(m: Any) -> Plan:
    goal_rewards = _arr(m.goal_rewards)
    dims = m.goal_dims
    if dims > 0:
        goal_states = _arr(m.goal_states).reshape(-1, dims)
    else:
        goal_states = np.zeros((len(goal_rewards), 0))
    return Plan(
        m.step,
        m.episode,
        _mode(m.mode),
        _arr(m.state),
        goal_states,
        goal_rewards,
        _stop(m.stop),
        _end(m.end),
    )


def _dec_train_metrics(m: Any) -> TrainMetrics:
    return TrainMetrics(
        m.step,
        m.level,
        m.updates,
        m.critic_loss,
        m.actor_loss,
        m.q_mean,
        m.q_min,
        m.q_max,
    )


def _dec_episode_summary(m: Any) -> EpisodeSummary:
    return EpisodeSummary(
        m.step,
        m.episode,
        _mode(m.mode),
        m.episode_return,
        m.length,
        m.goals,
        m.goals_reached,
        m.agent_steps,
        m.teacher_steps,
        m.random_steps,
        m.terminated,
        m.truncated,
    )


def _dec_eval_result(m: Any) -> EvalResult:
    return EvalResult(
        m.step,
        m.episodes,
        m.mean_return,
        m.std_return,
        m.mean_reach_rate,
        m.solved,
        _arr(m.returns),
        m.train_steps,
    )


def _dec_probe_result(m: Any) -> ProbeResult:
    return ProbeResult(
        m.step,
        m.source_step,
        m.episode,
        m.noise_scale,
        _arr(m.state),
        _arr(m.perturbed_state),
        _arr(m.goal_state),
        m.goal_reward,
        _arr(m.perturbed_goal_state),
        m.perturbed_goal_reward,
        m.goal_change,
        m.plan_goals,
        m.plan_change,
        m.beyond_threshold,
        m.perturbation,
        m.plan_goals_original,
        m.plan_goals_perturbed,
        m.plan_reward_change,
    )


def _dec_run_ended(m: Any) -> RunEnded:
    return RunEnded(m.step, m.reason, m.message, m.episodes, m.solved_at_step, m.wall_s)


#: Event class -> decoder (protobuf message -> event).
DECODERS: dict[type, Callable[[Any], Any]] = {
    RunStarted: _dec_run_started,
    EnvStep: _dec_env_step,
    GoalProposed: _dec_goal_proposed,
    GoalOutcome: _dec_goal_outcome,
    HindsightAction: _dec_hindsight_action,
    HindsightGoal: _dec_hindsight_goal,
    SubgoalPenalty: _dec_subgoal_penalty,
    Plan: _dec_plan,
    TrainMetrics: _dec_train_metrics,
    EpisodeSummary: _dec_episode_summary,
    EvalResult: _dec_eval_result,
    ProbeResult: _dec_probe_result,
    RunEnded: _dec_run_ended,
}

#: Message name (= MCAP schema name) -> event class.
EVENT_BY_MESSAGE_NAME: dict[str, type] = {name: cls for cls, name in MESSAGE_NAMES.items()}

_DECODER_BY_MESSAGE_CLASS: dict[type, Callable[[Any], Any]] = {
    MESSAGE_CLASSES[cls]: dec for cls, dec in DECODERS.items()
}


def from_message(msg: Message) -> Event:
    """The event of a hacaudit protobuf message."""
    return _DECODER_BY_MESSAGE_CLASS[type(msg)](msg)


def decode(event_type: type, data: bytes) -> Event:
    """Parse serialized protobuf bytes of ``event_type``'s message into an event."""
    return DECODERS[event_type](MESSAGE_CLASSES[event_type].FromString(data))


__all__ = [
    "DECODERS",
    "ENCODERS",
    "EVENT_BY_MESSAGE_NAME",
    "EVENT_TYPES",
    "MESSAGE_CLASSES",
    "MESSAGE_ENCODING",
    "MESSAGE_NAMES",
    "PACKAGE",
    "SCHEMA_ENCODING",
    "TOPICS",
    "decode",
    "encode",
    "from_message",
    "schema_data",
    "schema_dir",
]
