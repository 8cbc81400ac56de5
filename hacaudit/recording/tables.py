"""One topic of a log as a column table (pyarrow), for pandas, polars and DuckDB.

:func:`topic_table` (and :meth:`LogReader.table <hacaudit.recording.LogReader.table>`)
builds one column per field of the topic's protobuf message, in the schema's field
order, with the type the schema gives it:

* ``int32``/``int64``/``uint*`` -> the same integer type, ``double``/``float`` ->
  ``float64``/``float32``, ``bool`` -> ``bool``, ``string`` -> ``string``;
* an enum (who acted, train or eval, why a plan stopped) -> a dictionary-encoded
  string: the value's name without its prefix, lower case (``ACTOR_TEACHER`` ->
  ``"teacher"``), as in :mod:`hacaudit.events`;
* a repeated field (a state, a goal) -> a list column of its element type;
* a map (``RunStarted.versions``) -> a ``map<string, string>`` column.

``Plan.goal_states`` stays flat, as logged: the plan's goals one after another,
``goal_dims`` values each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from hacaudit.recording.schema import MESSAGE_CLASSES, TOPICS

if TYPE_CHECKING:
    import pyarrow as pa

    from hacaudit.recording.reader import LogReader

_EVENT_BY_TOPIC = {topic: cls for cls, topic in TOPICS.items()}


def _is_repeated(field: Any) -> bool:
    rep = getattr(field, "is_repeated", None)  # protobuf >= 5.29
    if rep is not None:
        return bool(rep)
    return field.label == field.LABEL_REPEATED


def _scalar_type(field: Any) -> pa.DataType:
    import pyarrow as pa

    t = field.type
    fd = type(field)
    types = {
        fd.TYPE_DOUBLE: pa.float64(), fd.TYPE_FLOAT: pa.float32(),
        fd.TYPE_INT64: pa.int64(), fd.TYPE_SINT64: pa.int64(), fd.TYPE_SFIXED64: pa.int64(),
        fd.TYPE_INT32: pa.int32(), fd.TYPE_SINT32: pa.int32(), fd.TYPE_SFIXED32: pa.int32(),
        fd.TYPE_UINT64: pa.uint64(), fd.TYPE_FIXED64: pa.uint64(),
        fd.TYPE_UINT32: pa.uint32(), fd.TYPE_FIXED32: pa.uint32(),
        fd.TYPE_BOOL: pa.bool_(), fd.TYPE_STRING: pa.string(), fd.TYPE_BYTES: pa.binary(),
    }
    if t in types:
        return types[t]
    raise TypeError(f"field {field.full_name} has a type a table cannot hold ({t})")


def _enum_names(enum_type: Any) -> dict[int, str]:
    values = list(enum_type.values)
    prefix = _common_prefix([v.name for v in values])
    return {v.number: v.name[len(prefix):].lower() for v in values}


def _common_prefix(names: list[str]) -> str:
    if len(names) < 2:
        return ""
    first = names[0]
    n = 0
    while all(len(s) > n and s[n] == first[n] for s in names):
        n += 1
    return first[: first.rfind("_", 0, n) + 1]  # cut at a word boundary


def _column(field: Any) -> tuple[Callable[[Any], Any], Callable[[list], pa.Array]]:
    """(what to take from each message, how to turn the values into an array)."""
    import pyarrow as pa

    name = field.name
    if field.message_type is not None and field.message_type.GetOptions().map_entry:
        key_t, val_t = (_scalar_type(f) for f in field.message_type.fields)
        return (lambda m: list(getattr(m, name).items()),
                lambda values: pa.array(values, type=pa.map_(key_t, val_t)))
    if field.enum_type is not None:
        names = _enum_names(field.enum_type)
        dictionary = pa.array(list(names.values()), type=pa.string())
        index = {num: i for i, num in enumerate(names)}
        if _is_repeated(field):
            raise TypeError(f"field {field.full_name}: repeated enums are not supported")
        return (lambda m: index.get(getattr(m, name)),
                lambda values: pa.DictionaryArray.from_arrays(pa.array(values, type=pa.int32()),
                                                              dictionary))
    if field.message_type is not None:  # a part of a message (RunStarted.goal_space): a struct column
        if _is_repeated(field):
            raise TypeError(f"field {field.full_name}: repeated messages are not supported")
        subs = [(f.name, *_column(f)) for f in field.message_type.fields]

        def take(m: Any) -> dict | None:
            if not m.HasField(name):
                return None
            part = getattr(m, name)
            return {n: get(part) for n, get, _ in subs}

        def build(values: list) -> pa.Array:
            arrays = [make([None if v is None else v[n] for v in values]) for n, _, make in subs]
            return pa.StructArray.from_arrays(arrays, names=[n for n, _, _ in subs],
                                              mask=pa.array([v is None for v in values]))

        return take, build
    t = _scalar_type(field)
    if _is_repeated(field):
        return (lambda m: list(getattr(m, name)),
                lambda values: pa.array(values, type=pa.list_(t)))
    return (lambda m: getattr(m, name), lambda values: pa.array(values, type=t))


def topic_table(reader: LogReader, topic: str | type,
                messages: Iterable[tuple[str, Any]] | None = None) -> pa.Table:
    """The messages of ``topic`` (a topic or an event class) in ``reader``'s log, as a table.

    :param messages: the ``(topic, message)`` pairs to use instead of reading the whole
        log (e.g. those of some episodes only).

    An empty topic gives a table with the columns and no rows. A topic that is not
    one of hacaudit's is a ``ValueError`` naming the topics there are.
    """
    import pyarrow as pa

    if isinstance(topic, type):
        if topic not in TOPICS:
            raise ValueError(f"not a hacaudit event class: {topic.__qualname__}")
        topic = TOPICS[topic]
    if topic not in _EVENT_BY_TOPIC:
        raise ValueError(f"unknown topic {topic!r}: one of {', '.join(sorted(_EVENT_BY_TOPIC))}")
    descriptor = MESSAGE_CLASSES[_EVENT_BY_TOPIC[topic]].DESCRIPTOR
    fields = list(descriptor.fields)
    columns = [_column(f) for f in fields]
    values: list[list] = [[] for _ in fields]
    getters = [c[0] for c in columns]
    source = reader.messages(topic) if messages is None else messages
    for t, m in source:
        if t != topic:
            continue
        for getter, out in zip(getters, values):
            out.append(getter(m))
    arrays = [make(v) for (_, make), v in zip(columns, values)]
    meta = {b"hacaudit.topic": topic.encode(), b"hacaudit.message": descriptor.full_name.encode()}
    return pa.Table.from_arrays(arrays, names=[f.name for f in fields]).replace_schema_metadata(meta)


__all__ = ["topic_table"]
