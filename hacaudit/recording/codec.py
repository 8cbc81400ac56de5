"""Events to protobuf messages and back, driven by the schema's descriptors.

One encoder and one decoder per event class, built once at import by walking the
dataclass's fields next to its message's descriptor (the field names agree, see
``tests/test_recording.py``). What a field's descriptor says decides how it is
converted:

* a scalar (number, bool, string) passes as it is;
* an enum decodes to the :mod:`hacaudit.events` enum of the same name; an unknown
  number raises ``ValueError``, except for an enum with an ``UNKNOWN`` member, which
  a later minor version may extend and so reads unknown numbers as ``UNKNOWN``;
* ``repeated double`` / ``repeated bool`` are numpy arrays (``float64`` / ``bool``),
  written through ``tolist()``; a repeated integer is a tuple;
* a map is a ``dict``.

The one field whose shape the schema cannot say is ``Plan.goal_states``: a 2-D array
written flat, row-major, with its column count in the message-only field
``goal_dims`` (so a plan of 0 goals keeps its shape). Its hooks are
:func:`_encode_plan_goals` and :func:`_decode_plan_goals`.

Speed: each converter is compiled once, from this walk, into one expression that
reads and converts every field (what a converter written by hand would be); a message
is parsed by upb, and
``np.array(repeated[:])`` (a slice to a list first) is about 3x faster than
``np.array(repeated)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message

from hacaudit import events as ev
from hacaudit.events import Event, Plan
from hacaudit.recording.schema import EVENT_TYPES, GOAL_SPACE_CLASS, MESSAGE_CLASSES

_REPEATED_INTS = frozenset({
    FieldDescriptor.TYPE_INT32, FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_UINT32,
    FieldDescriptor.TYPE_UINT64, FieldDescriptor.TYPE_SINT32, FieldDescriptor.TYPE_SINT64,
})


def _is_repeated(field: FieldDescriptor) -> bool:
    rep = getattr(field, "is_repeated", None)  # protobuf >= 5.29
    if rep is not None:
        return bool(rep)
    return field.label == field.LABEL_REPEATED


def _is_map(field: FieldDescriptor) -> bool:
    return field.message_type is not None and field.message_type.GetOptions().map_entry


# --------------------------------------------------------------------------- per-field conversions


def _to_list(a: Any) -> list:
    try:
        return a.tolist()
    except AttributeError:
        return list(a)


def _to_bool_list(a: Any) -> list:
    return np.asarray(a, dtype=bool).tolist()


def _to_array(rep: Any) -> np.ndarray:
    # A repeated double slices to a list of floats (or []), which numpy makes float64.
    return np.array(rep[:])


def _to_bool_array(rep: Any) -> np.ndarray:
    return np.array(rep[:], dtype=bool)


def _enum_decoder(field: FieldDescriptor) -> Callable[[int], Any]:
    enum_cls = getattr(ev, field.enum_type.name)
    members = {m.value: m for m in enum_cls}
    fallback = getattr(enum_cls, "UNKNOWN", None)
    if fallback is not None:
        return lambda v: members.get(v, fallback)

    def member(v: int) -> Any:
        try:
            return members[v]
        except KeyError:
            return enum_cls(v)  # raises ValueError naming the unknown value

    return member


def _field_encoder(field: FieldDescriptor) -> Callable[[Any], Any] | None:
    """How a dataclass value becomes what the message's constructor takes (None: as it is)."""
    if _is_map(field):
        return dict
    if not _is_repeated(field):
        return None
    if field.type == FieldDescriptor.TYPE_BOOL:
        return _to_bool_list
    if field.type in _REPEATED_INTS:
        return list
    return _to_list


def _field_decoder(field: FieldDescriptor) -> Callable[[Any], Any] | None:
    """How a message's value becomes the dataclass's (None: as it is)."""
    if _is_map(field):
        return dict
    if field.type == FieldDescriptor.TYPE_ENUM:
        return _enum_decoder(field)
    if not _is_repeated(field):
        return None
    if field.type == FieldDescriptor.TYPE_BOOL:
        return _to_bool_array
    if field.type in _REPEATED_INTS:
        return tuple
    return _to_array


# --------------------------------------------------------------------------- Plan's goal states


def _encode_plan_goals(goal_states: Any, goal_rewards: Any) -> dict[str, Any]:
    """``goal_states`` flattened row-major with its column count in ``goal_dims``."""
    g = np.asarray(goal_states, dtype=np.float64)
    if g.ndim != 2:
        raise ValueError(f"Plan.goal_states must have shape (n_goals, n_goal_dims), got {g.shape}")
    return {"goal_states": g.ravel().tolist(), "goal_dims": g.shape[1],
            "goal_rewards": np.asarray(goal_rewards).ravel().tolist()}


def _decode_plan_goals(flat: Any, dims: int, n_goals: int) -> np.ndarray:
    if dims > 0:
        return np.array(flat[:]).reshape(-1, dims)
    return np.zeros((n_goals, 0))


# --------------------------------------------------------------------------- RunStarted's goal space

_GS_ARRAYS = ("observation_low", "observation_high", "thresholds", "terminal_low", "terminal_high")
_GS_TUPLES = ("goal_dims", "goal_dim_names", "horizons", "rest_dims")


def _encode_goal_space(gs: ev.GoalSpace | None) -> Message | None:
    """``RunStarted.goal_space`` as its message (None: the field stays unset)."""
    if gs is None:
        return None
    values: dict[str, Any] = {name: _to_list(getattr(gs, name)) for name in _GS_ARRAYS}
    values.update({name: list(getattr(gs, name)) for name in _GS_TUPLES})
    return GOAL_SPACE_CLASS(env_id=gs.env_id, reward_goals=bool(gs.reward_goals), **values)


def _decode_goal_space(m: Any) -> ev.GoalSpace | None:
    """The goal space of a ``RunStarted`` message; None where the field is unset (older logs)."""
    if not m.HasField("goal_space"):
        return None
    g = m.goal_space
    values: dict[str, Any] = {name: _to_array(getattr(g, name)) for name in _GS_ARRAYS}
    values.update({name: tuple(getattr(g, name)) for name in _GS_TUPLES})
    return ev.GoalSpace(env_id=g.env_id, reward_goals=bool(g.reward_goals), **values)


#: Fields converted by a hook of their own: (class, field) -> (encoder keywords, decoder argument).
_OWN_HOOKS: dict[tuple[type, str], tuple[str | None, str]] = {
    (Plan, "goal_states"): ("**_encode_plan_goals(e.goal_states, e.goal_rewards)",
                            "_decode_plan_goals(m.goal_states, m.goal_dims, len(m.goal_rewards))"),
    (Plan, "goal_rewards"): (None, "_to_array(m.goal_rewards)"),
    (ev.RunStarted, "goal_space"): ("goal_space=_encode_goal_space(e.goal_space)", "_decode_goal_space(m)"),
}


# --------------------------------------------------------------------------- building the converters
# Each converter is one expression, compiled once from the walk over the fields: the
# same code as a converter written out by hand, and as fast (it runs once per env step).


def _converters(cls: type) -> tuple[Callable[[Any], Message], Callable[[Any], Any]]:
    message_cls = MESSAGE_CLASSES[cls]
    by_name = message_cls.DESCRIPTOR.fields_by_name
    namespace: dict[str, Any] = {"M": message_cls, "C": cls, "_encode_plan_goals": _encode_plan_goals,
                                 "_decode_plan_goals": _decode_plan_goals, "_to_array": _to_array,
                                 "_encode_goal_space": _encode_goal_space,
                                 "_decode_goal_space": _decode_goal_space}
    enc, dec = [], []
    for f in dataclasses.fields(cls):
        name = f.name
        if (cls, name) in _OWN_HOOKS:
            own_enc, own_dec = _OWN_HOOKS[cls, name]
            if own_enc is not None:
                enc.append(own_enc)
            dec.append(own_dec)
            continue
        to_msg, to_event = _field_encoder(by_name[name]), _field_decoder(by_name[name])
        if to_msg is None:
            enc.append(f"{name}=e.{name}")
        else:
            namespace[f"enc_{name}"] = to_msg
            enc.append(f"{name}=enc_{name}(e.{name})")
        if to_event is None:
            dec.append(f"m.{name}")
        else:
            namespace[f"dec_{name}"] = to_event
            dec.append(f"dec_{name}(m.{name})")
    encoder = eval(f"lambda e: M({', '.join(enc)})", namespace)  # noqa: S307 (text built above)
    decoder = eval(f"lambda m: C({', '.join(dec)})", namespace)  # noqa: S307
    return encoder, decoder


_BUILT = {cls: _converters(cls) for cls in EVENT_TYPES}
#: Event class -> encoder (event -> protobuf message).
ENCODERS: dict[type, Callable[[Any], Message]] = {cls: built[0] for cls, built in _BUILT.items()}
#: Event class -> decoder (protobuf message -> event).
DECODERS: dict[type, Callable[[Any], Any]] = {cls: built[1] for cls, built in _BUILT.items()}

_DECODER_BY_MESSAGE_CLASS = {MESSAGE_CLASSES[cls]: dec for cls, dec in DECODERS.items()}


def encode(event: Event) -> bytes:
    """The serialized protobuf message of an event (what an MCAP message holds)."""
    return ENCODERS[type(event)](event).SerializeToString()


def from_message(msg: Message) -> Event:
    """The event of a hacaudit protobuf message."""
    return _DECODER_BY_MESSAGE_CLASS[type(msg)](msg)


def decode(event_type: type, data: bytes) -> Event:
    """Parse serialized protobuf bytes of ``event_type``'s message into an event."""
    return DECODERS[event_type](MESSAGE_CLASSES[event_type].FromString(data))


__all__ = ["DECODERS", "ENCODERS", "decode", "encode", "from_message"]
