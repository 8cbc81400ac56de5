"""The protobuf side of the log format: message classes, MCAP schema data, topics.

The message classes are built at run time from the serialized ``FileDescriptorSet``
``schemas/hacaudit.binpb`` (package ``hacaudit_schemas``); there is no generated
``_pb2.py`` because protoc-generated modules pin the protobuf runtime version.

Each event class has

* a topic (:data:`TOPICS`), one MCAP channel per topic;
* a protobuf message ``hacaudit.v1.<ClassName>``, which is also the MCAP schema
  name of its channel (the protobuf convention Foxglove and Rerun follow); every
  schema record carries the same data, :func:`schema_data`;
* an encoder and a decoder built from the message's descriptor,
  :mod:`hacaudit.recording.codec`.
"""

from __future__ import annotations

from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import Message

from hacaudit.events import (
    EnvStep,
    EpisodeSummary,
    EvalResult,
    GoalOutcome,
    GoalProposed,
    HindsightAction,
    HindsightGoal,
    Plan,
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


#: The protobuf class of ``hacaudit.v1.GoalSpace``, a part of ``RunStarted`` (schema 1.6).
GOAL_SPACE_CLASS: type[Message] = message_factory.GetMessageClass(
    _POOL.FindMessageTypeByName(f"{PACKAGE}.GoalSpace"))

#: Message name (= MCAP schema name) -> event class.
EVENT_BY_MESSAGE_NAME: dict[str, type] = {name: cls for cls, name in MESSAGE_NAMES.items()}

__all__ = [
    "EVENT_BY_MESSAGE_NAME",
    "EVENT_TYPES",
    "GOAL_SPACE_CLASS",
    "MESSAGE_CLASSES",
    "MESSAGE_ENCODING",
    "MESSAGE_NAMES",
    "PACKAGE",
    "SCHEMA_ENCODING",
    "TOPICS",
    "schema_data",
    "schema_dir",
]
