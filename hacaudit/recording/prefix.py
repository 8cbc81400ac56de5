"""Copy the first events of a log into a new one, chunk by chunk, without decoding them.

``hacaudit train --resume`` keeps the first ``log_events`` events of ``train.mcap``
(those from before the resume state) and goes on writing after them. The resume
state is saved right after a sync, which ends a chunk, so the kept events are the
messages of the log's first chunks: :func:`copy_prefix` copies those chunks and their
message indexes byte for byte (each chunk is still decompressed once, to check its
CRC, to find the channels it defines and to read the episode numbers of its
``EpisodeSummary`` messages for the episode index). Should the count fall inside a
chunk (a log written some other way), that chunk's first messages are handed back
to be written one by one.

The records are read with mcap's public record classes (``Chunk.read``,
``Schema.read``, ``Channel.read``) and decompressed by :mod:`hacaudit.recording.chunks`.
The one private use of mcap left in hacaudit is here: mcap's ``Writer`` has no public
way to continue a file (to start after records already in its stream, with their
chunk, schema, channel and metadata indexes and statistics in the summary it writes at
``finish()``), so :func:`continue_writer` sets those name-mangled attributes of the
``Writer`` (mcap 1.2 to 1.6; the constraints pin 1.6.0). :func:`can_continue` says
whether this mcap has them, and the caller falls back to decoding and re-encoding every
kept event when it does not (``McapRecorder._keep_by_decoding``; it gives the same log,
about ten times slower: ``benchmarks/bench_resume.py``).
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, ChunkIndex, MetadataIndex, Schema

from hacaudit.errors import LogError
from hacaudit.events import EpisodeSummary
from hacaudit.recording.chunks import BrokenChunk, chunk_data
from hacaudit.recording.format import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    RECORD_HEAD,
)
from hacaudit.recording.schema import MESSAGE_CLASSES, TOPICS

_MAGIC = MAGIC
_OP_HEADER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = OP_HEADER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_METADATA = OP_CHUNK, OP_MESSAGE_INDEX, OP_METADATA
_op_len = RECORD_HEAD
_u16 = struct.Struct("<H").unpack_from
_u32 = struct.Struct("<I").unpack_from
_u64 = struct.Struct("<Q").unpack_from
_chunk_head = struct.Struct("<QQQI")
_WRITER_STATE = ("_Writer__chunk_indices", "_Writer__channels", "_Writer__schemas",
                 "_Writer__metadata_indexes", "_Writer__statistics")
_SUMMARY_TOPIC = TOPICS[EpisodeSummary]


def _str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = _u32(buf, pos)
    return str(buf[pos + 4 : pos + 4 + n], "utf-8"), pos + 4 + n


def _record(cls: type, body: bytes) -> Any:
    """An mcap record of class ``cls`` (Chunk, Schema, Channel) from its body."""
    return cls.read(ReadDataStream(io.BytesIO(body)))


def _chunk(record: bytes) -> Chunk:
    """A whole Chunk record (opcode, length, body) as mcap's :class:`Chunk`."""
    op, length = _op_len.unpack_from(record, 0)
    if op != _OP_CHUNK or len(record) != 9 + length:
        raise ValueError(f"not a whole chunk record (opcode {op:#x}, {len(record)} bytes)")
    return _record(Chunk, record[9:])


@dataclass
class Prefix:
    """What :func:`copy_prefix` copied, for the writer and recorder to go on from."""

    events: int = 0  #: messages copied
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    channel_counts: dict[int, int] = field(default_factory=dict)  #: messages per channel id
    start_time: int | None = None
    end_time: int = 0
    #: (episode, first log time, last log time) of each finished episode copied
    episodes: list[tuple[int, int, int]] = field(default_factory=list)
    open_span: tuple[int, int] | None = None  #: log times since the last summary copied
    copied_from: list[tuple[int, int]] = field(default_factory=list)  #: (offset, length) in the source
    #: messages of a chunk cut by the count: (event class, log time, data), to write one by one
    rest: list[tuple[type, int, bytes]] = field(default_factory=list)


def can_continue(writer: Any) -> bool:
    """Whether this mcap ``Writer`` has the state :func:`continue_writer` sets."""
    return all(hasattr(writer, a) for a in _WRITER_STATE)


def continue_writer(writer: Any, p: Prefix) -> None:
    """Give ``writer`` (not started: the prefix was written to its stream) the prefix's state."""
    writer._Writer__chunk_indices.extend(p.chunk_indexes)
    writer._Writer__metadata_indexes.extend(p.metadata_indexes)
    writer._Writer__schemas.update(sorted(p.schemas.items()))
    writer._Writer__channels.update(sorted(p.channels.items()))
    st = writer._Writer__statistics
    st.schema_count += len(p.schemas)
    st.channel_count += len(p.channels)
    st.chunk_count += len(p.chunk_indexes)
    st.metadata_count += len(p.metadata_indexes)
    copied = p.events - len(p.rest)
    st.message_count += copied
    for cid, n in p.channel_counts.items():
        st.channel_message_counts[cid] += n
    if copied:
        st.message_start_time = p.start_time or 0
        st.message_end_time = p.end_time


def copy_prefix(src: str | os.PathLike[str], out: IO[bytes], n_events: int,
                skip_metadata: frozenset[str] = frozenset()) -> Prefix:
    """Copy the records of ``src`` that hold its first ``n_events`` messages into ``out``.

    ``out`` is an empty binary file; it gets the magic, the header, the metadata
    records among the kept chunks (except those named in ``skip_metadata``) and the
    chunks with their message indexes. A :class:`LogError` if ``src`` holds fewer
    messages (or is not an MCAP file).
    """
    src = Path(src)
    p = Prefix()
    zstd = zstandard.ZstdDecompressor()
    with open(src, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(len(_MAGIC)) != _MAGIC:
            raise LogError(f"{src} is not an MCAP file (bad magic)")
        out.write(_MAGIC)
        pending: bytes | None = None  # a chunk record waiting for its message indexes
        pending_counts: dict[int, int] = {}
        pending_index: list[bytes] = []
        cut = False  # the file ends inside a record (or between records): a killed log
        while p.events < n_events:
            head = f.read(9)
            if len(head) < 9:
                cut = True
                break
            op, length = _op_len.unpack(head)
            if f.tell() + length > size:
                cut = True
                break  # a cut record: the end of a killed log
            body = f.read(length)
            if op == _OP_MESSAGE_INDEX and pending is not None:
                (cid,) = _u16(body, 0)
                (nbytes,) = _u32(body, 2)
                pending_counts[cid] = nbytes // 16
                pending_index.append(head + body)
                continue
            if pending is not None:  # the chunk's indexes are complete
                _take_chunk(p, pending, pending_counts, pending_index, out, n_events, zstd, src)
                pending, pending_counts, pending_index = None, {}, []
                if p.events >= n_events:
                    break
            if op == _OP_HEADER:
                out.write(head + body)
            elif op == _OP_CHUNK:
                pending = head + body
                p.copied_from.append((f.tell() - 9 - length, 9 + length))
            elif op == _OP_METADATA:
                name, _ = _str(body, 0)
                if name not in skip_metadata:
                    p.metadata_indexes.append(MetadataIndex(offset=out.tell(), length=9 + length, name=name))
                    out.write(head + body)
            elif op in (_OP_SCHEMA, _OP_CHANNEL):
                _define(p, op, body)
                out.write(head + body)
            else:  # DataEnd, summary: the data section is over
                break
        if pending is not None and p.events < n_events:
            # after a cut, the last chunk may be whole while its message indexes are not
            _take_chunk(p, pending, pending_counts, pending_index, out, n_events, zstd, src,
                        indexes_may_be_cut=cut)
    if p.events < n_events:
        raise LogError(f"{src} holds {p.events} events, fewer than the {n_events} its resume "
                       "state was saved after: it cannot be continued")
    return p


def _define(p: Prefix, op: int, body: bytes) -> None:
    """A Schema or Channel record's body, into ``p.schemas`` / ``p.channels``."""
    if op == _OP_SCHEMA:
        schema = _record(Schema, body)
        p.schemas[schema.id] = schema
    else:
        channel = _record(Channel, body)
        p.channels[channel.id] = channel


def _take_chunk(p: Prefix, record: bytes, counts: dict[int, int], index: list[bytes],
                out: IO[bytes], n_events: int, zstd: Any, src: Path, indexes_may_be_cut: bool = False) -> None:
    """Copy one chunk (and its indexes) whole, or hand back its first messages.

    With ``indexes_may_be_cut`` (the file ended after the chunk), the chunk's messages are
    counted from the chunk itself: where its message indexes do not cover them all, the
    chunk is not copied whole and its messages are handed back instead, all of them that
    the prefix needs (the indexes would hide the others from a reader).
    """
    chunk = _chunk(record)
    start, end = chunk.message_start_time, chunk.message_end_time
    try:
        buf = chunk_data(chunk, zstd, src)
    except BrokenChunk:
        raise LogError(f"{src}: a chunk among the events to keep is damaged (CRC or size)") from None
    n = sum(counts.values())
    whole = p.events + n <= n_events
    if indexes_may_be_cut and _messages_by_channel(buf) != counts:
        whole = False
    here = Prefix()  # what this chunk defines
    if not whole or any(c not in p.channels for c in counts):
        _scan_definitions(here, buf)
        channels = {**p.channels, **here.channels}
        schemas = {**p.schemas, **here.schemas}
        if any(c not in channels or channels[c].schema_id not in schemas for c in counts):
            # defined in an earlier chunk that held none of its messages (a chunk can end
            # between a channel's registration and its first message): look there
            _rescan(p, src, zstd)
        p.channels.update(here.channels)
        p.schemas.update(here.schemas)
    if not whole:
        rest = _first_messages(buf, n_events - p.events)
        # This chunk is not copied: what it defines is defined again as its messages are
        # written one by one (with the same ids, the next free ones).
        from hacaudit.recording.schema import EVENT_BY_MESSAGE_NAME

        names = {cid: p.schemas[ch.schema_id].name for cid, ch in p.channels.items()}
        p.rest = [(EVENT_BY_MESSAGE_NAME[names[cid]], t, data) for cid, t, data in rest]
        for cid in here.channels:
            del p.channels[cid]
        for sid in here.schemas:
            del p.schemas[sid]
        p.events += len(rest)  # n_events, unless the chunk holds fewer than are missing
        return
    offset = out.tell()
    out.write(record)
    index_start = out.tell()
    offsets = {}
    for rec in index:
        offsets[_u16(rec, 9)[0]] = out.tell()
        out.write(rec)
    p.chunk_indexes.append(ChunkIndex(
        message_start_time=start, message_end_time=end, chunk_start_offset=offset,
        chunk_length=len(record), message_index_offsets=offsets,
        message_index_length=out.tell() - index_start, compression=chunk.compression,
        compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size))
    for cid, c in counts.items():
        p.channel_counts[cid] = p.channel_counts.get(cid, 0) + c
    p.events += n
    p.start_time = start if p.start_time is None else min(p.start_time, start)
    p.end_time = max(p.end_time, end)
    # The episode index: the recorder ends a chunk at every summary, so a chunk's
    # times belong to the span of the next summary at or after it.
    lo, hi = p.open_span or (start, end)
    lo, hi = min(lo, start), max(hi, end)
    summary_cid = _summary_channel(p)
    summaries = _summaries(buf, index, summary_cid) if summary_cid in counts else []
    if summaries:
        for ep in summaries:
            p.episodes.append((ep, lo, hi))
        p.open_span = None
    else:
        p.open_span = (lo, hi)


def _messages_by_channel(buf: bytes) -> dict[int, int]:
    """How many messages of each channel a decompressed chunk holds."""
    counts: dict[int, int] = {}
    pos = 0
    while pos < len(buf):
        op, length = _op_len.unpack_from(buf, pos)
        if op == _OP_MESSAGE:
            (cid,) = _u16(buf, pos + 9)
            counts[cid] = counts.get(cid, 0) + 1
        pos += 9 + length
    return counts


def _first_messages(buf: bytes, want: int) -> list[tuple[int, int, bytes]]:
    """(channel id, log time, data) of the first ``want`` messages of a decompressed chunk."""
    rest: list[tuple[int, int, bytes]] = []
    pos = 0
    while pos < len(buf) and len(rest) < want:
        op, length = _op_len.unpack_from(buf, pos)
        body = pos + 9
        if op == _OP_MESSAGE:
            (cid,) = _u16(buf, body)
            (t,) = _u64(buf, body + 6)
            rest.append((cid, t, bytes(buf[body + 22 : body + length])))
        pos = body + length
    return rest


def _summaries(buf: bytes, index: list[bytes], summary_cid: int | None) -> list[int]:
    """The episodes of a chunk's ``EpisodeSummary`` messages, in file order, found through
    the chunk's message index records."""
    episodes = []
    for rec in index:
        if _u16(rec, 9)[0] != summary_cid:
            continue
        entries = rec[9 + 6 :]
        for i in range(0, len(entries), 16):
            _t, off = struct.unpack_from("<QQ", entries, i)
            (mlen,) = _u64(buf, off + 1)
            msg = MESSAGE_CLASSES[EpisodeSummary].FromString(buf[off + 9 + 22 : off + 9 + mlen])
            episodes.append(int(msg.episode))
    return episodes


def _scan_definitions(p: Prefix, buf: bytes) -> None:
    """Every Schema and Channel record of a decompressed chunk, into ``p``."""
    pos = 0
    while pos < len(buf):
        op, length = _op_len.unpack_from(buf, pos)
        if op in (_OP_SCHEMA, _OP_CHANNEL):
            _define(p, op, buf[pos + 9 : pos + 9 + length])
        pos += 9 + length


def _rescan(p: Prefix, src: Path, zstd: Any) -> None:
    with open(src, "rb") as f:
        for offset, length in p.copied_from[:-1]:
            f.seek(offset)
            _scan_definitions(p, chunk_data(_chunk(f.read(length)), zstd, src))


def _summary_channel(p: Prefix) -> int | None:
    for cid, ch in p.channels.items():
        if ch.topic == _SUMMARY_TOPIC:
            return cid
    return None


__all__ = ["Prefix", "can_continue", "continue_writer", "copy_prefix"]
