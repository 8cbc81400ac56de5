"""Read a hacaudit MCAP log back into events.

:class:`LogReader` reads the file linearly, in file order (not log-time order), with
mcap's ``StreamReader(validate_crcs=True)``. That is what lets it read a log whose
writer was killed: such a file has no summary or footer, and ends in a partial
record. The reader yields every message of every complete chunk, stops cleanly at
the first broken record and sets :attr:`LogReader.truncated`. The recorder ends a
chunk after every episode, so every finished episode is there.

Speed: chunks are taken whole from the ``StreamReader`` (``emit_chunks=True``),
decompressed and CRC-checked here, and their records are sliced with ``struct``
instead of building one mcap record object per message; message-index records are
skipped unread (the linear scan does not need them). Messages are parsed with the
protobuf classes of :mod:`hacaudit.recording.schema` (upb) and converted by its
explicit per-class decoders.

Every failure to open a log is a :class:`~hacaudit.errors.LogError` with a one-line
message: missing file, not an MCAP file, an MCAP file that is not a hacaudit log,
an unknown schema major version, or a log that ends before its ``RunStarted``.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from hacaudit.errors import ConfigError, LogError
from hacaudit.events import SCHEMA_VERSION, EpisodeSummary, Event, RunStarted
from hacaudit.recording.codec import DECODERS
from hacaudit.recording.prefix import (
    Prefix,
    define_record,
    parse_chunk_record,
    parse_metadata_record,
)
from hacaudit.recording.schema import (
    EVENT_BY_MESSAGE_NAME,
    MESSAGE_CLASSES,
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    TOPICS,
)
from hacaudit.recording.writer import EPISODES_METADATA, METADATA_NAME

try:
    import lz4.frame as _lz4_frame
except ImportError:  # lz4 is optional: hacaudit writes zstd by default
    _lz4_frame = None

#: Schema major versions this reader decodes.
KNOWN_MAJOR_VERSIONS = frozenset({int(SCHEMA_VERSION.split(".")[0])})

#: Largest decompressed chunk the reader accepts. hacaudit writes 1 MiB chunks; the
#: limit keeps a damaged size field from costing unbounded memory.
MAX_CHUNK_BYTES = 256 * 2**20

_MAGIC = b"\x89MCAP0\r\n"
# Footer record: opcode 0x02, u64 length 20, summary_start u64, summary_offset_start u64, crc u32.
_FOOTER_TAIL_SIZE = 1 + 8 + 20 + len(_MAGIC)

# What mcap (and the decompressors) raise on a cut or damaged record. A killed writer
# leaves a partial record, which shows up as any of these, even a bare struct.error.
_BROKEN_RECORD_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,  # includes mcap's CRCValidationError and UnicodeDecodeError
    EOFError,
    OverflowError,
    zstandard.ZstdError,
    RuntimeError,  # lz4.frame on damaged data
    MemoryError,  # a damaged length that still fits the file but not in memory
)

_OP_MESSAGE = int(Opcode.MESSAGE)
_OP_SCHEMA = int(Opcode.SCHEMA)
_OP_CHANNEL = int(Opcode.CHANNEL)
_OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
_OP_CHUNK_INDEX = int(Opcode.CHUNK_INDEX)
_OP_METADATA_INDEX = int(Opcode.METADATA_INDEX)
_unpack_4q = struct.Struct("<QQQQ").unpack_from

_unpack_op_len = struct.Struct("<BQ").unpack_from
_unpack_u16 = struct.Struct("<H").unpack_from
_unpack_u16_u16 = struct.Struct("<HH").unpack_from
_unpack_u32 = struct.Struct("<I").unpack_from
# In a Message record: channel_id u16, sequence u32, log_time u64, publish_time u64, data.
_MESSAGE_DATA_OFFSET = 2 + 4 + 8 + 8


class _BrokenChunk(ValueError):
    """A chunk whose data does not decompress to its recorded size or CRC."""


class _BoundedFile:
    """A binary file whose reads never ask for more than the bytes left in it.

    A damaged or hostile file can declare any record or field length (up to 2**64);
    ``file.read(n)`` allocates ``n`` bytes before it reads, so one such length would
    cost unbounded memory (or a MemoryError). Clamped, the read comes back short,
    which mcap reports as a cut record, and memory stays within the file's size.
    """

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self._size = size

    def read(self, n: int = -1) -> bytes:
        left = self._size - self._f.tell()
        if n is None or n < 0 or n > left:
            n = max(left, 0)
        return self._f.read(n)

    def tell(self) -> int:
        return self._f.tell()


class _LinearReader(StreamReader):
    """mcap's StreamReader that skips MessageIndex records without parsing them.

    A linear scan never needs message indexes, and mcap parses each into a list of
    (time, offset) tuples, which costs about as much as reading the message itself.
    ``_read_record(opcode, length)`` is StreamReader's per-record hook (mcap 1.2 to
    1.6); should a later mcap drop it, this override is simply never called and the
    reader stays correct, only slower.
    """

    def _read_record(self, opcode: int, length: int) -> Any:
        if opcode == _OP_MESSAGE_INDEX:
            self._stream.read(length)
            return None
        return super()._read_record(opcode, length)


def _read_str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = _unpack_u32(buf, pos)
    pos += 4
    return str(buf[pos : pos + n], "utf-8"), pos + n


def _parse_schema(buf: bytes, pos: int) -> tuple[int, str, str]:
    """(id, name, encoding) of a Schema record body inside a chunk."""
    (schema_id,) = _unpack_u16(buf, pos)
    name, pos = _read_str(buf, pos + 2)
    encoding, _ = _read_str(buf, pos)
    return schema_id, name, encoding


def _parse_channel(buf: bytes, pos: int) -> tuple[int, int, str, str]:
    """(id, schema id, topic, message encoding) of a Channel record body inside a chunk."""
    channel_id, schema_id = _unpack_u16_u16(buf, pos)
    topic, pos = _read_str(buf, pos + 4)
    encoding, _ = _read_str(buf, pos)
    return channel_id, schema_id, topic, encoding


def _has_footer(path: Path) -> bool:
    """Whether the file ends with a Footer record and the closing magic."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        if size < len(_MAGIC) + _FOOTER_TAIL_SIZE:
            return False
        f.seek(size - _FOOTER_TAIL_SIZE)
        tail = f.read(_FOOTER_TAIL_SIZE)
    opcode, length = _unpack_op_len(tail, 0)
    return opcode == int(Opcode.FOOTER) and length == 20 and tail.endswith(_MAGIC)


def _topic_set(topics: str | type | Iterable[str | type] | None) -> frozenset[str] | None:
    if topics is None:
        return None
    if isinstance(topics, (str, type)):
        topics = [topics]
    out = set()
    for t in topics:
        if isinstance(t, type):
            if t not in TOPICS:
                raise ValueError(f"not a hacaudit event class: {t.__qualname__}")
            out.add(TOPICS[t])
        else:
            out.add(t)
    return frozenset(out)


# Converter factories: build, once per channel, the function applied to each
# message's bytes.
def _event_conv(event_type: type, topic: str) -> Callable[[bytes], Any]:
    decode = DECODERS[event_type]
    parse = MESSAGE_CLASSES[event_type].FromString
    return lambda data: decode(parse(data))


def _message_conv(event_type: type, topic: str) -> Callable[[bytes], Any]:
    parse = MESSAGE_CLASSES[event_type].FromString
    return lambda data: (topic, parse(data))


_UNREAD = object()
_SKIP = object()
_WITH_EPISODE = frozenset(t for t, c in MESSAGE_CLASSES.items()
                          if "episode" in c.DESCRIPTOR.fields_by_name)


def _episode_set(episodes: Iterable[int] | None) -> frozenset[int] | None:
    return None if episodes is None else frozenset(int(e) for e in episodes)


def _only_episodes(conv: Callable[[bytes], Any], episodes: frozenset[int]) -> Callable[[bytes], Any]:
    def keep(data: bytes) -> Any:
        item = conv(data)
        m = item[1] if type(item) is tuple else item
        return item if m.episode in episodes else _SKIP

    return keep


@dataclass
class EpisodeIndex:
    """A complete log's episode index (:data:`EPISODES_METADATA`) and chunk index."""

    episodes: np.ndarray  #: episode numbers, in order
    first_ns: np.ndarray  #: first log time of each episode's messages
    last_ns: np.ndarray  #: last log time (its summary's)
    chunk_start: np.ndarray  #: per chunk: file offset, length, first and last log time
    chunk_length: np.ndarray
    chunk_first_ns: np.ndarray
    chunk_last_ns: np.ndarray
    schemas: list[Schema]
    channels: list[Channel]

    def chunks_of(self, episodes: frozenset[int]) -> list[tuple[int, int]]:
        """(offset, length) of every chunk whose times meet those of ``episodes``, in file
        order, and the first chunk (``RunStarted``, alone in it)."""
        mask = np.isin(self.episodes, np.fromiter(episodes, dtype=np.int64, count=len(episodes)))
        take = np.zeros(len(self.chunk_start), dtype=bool)
        take[np.argmin(self.chunk_start)] = True
        for lo, hi in zip(self.first_ns[mask], self.last_ns[mask]):
            take |= (self.chunk_first_ns <= hi) & (self.chunk_last_ns >= lo)
        order = np.argsort(self.chunk_start[take], kind="stable")
        return list(zip(self.chunk_start[take][order].tolist(), self.chunk_length[take][order].tolist()))


def _ints(text: str) -> np.ndarray:
    return np.array(text.split(",") if text else [], dtype=np.int64)


def _read_index(path: Path) -> EpisodeIndex | None:
    """The episode index of a complete log, or ``None`` (none written, or unreadable).

    The summary section is parsed here with ``struct`` (a long log has thousands of
    chunk indexes, which mcap's reader would each turn into an object with a dict).
    """
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(size - _FOOTER_TAIL_SIZE)
            tail = f.read(_FOOTER_TAIL_SIZE)
            (summary_start,) = struct.unpack_from("<Q", tail, 9)
            if summary_start == 0 or summary_start >= size:
                return None
            f.seek(summary_start)
            buf = f.read(size - _FOOTER_TAIL_SIZE - summary_start)
            p = Prefix()  # collects the summary's schemas and channels
            chunks: list[tuple[int, int, int, int]] = []
            found: tuple[int, int] | None = None
            pos = 0
            while pos < len(buf):
                op, length = _unpack_op_len(buf, pos)
                body = pos + 9
                if op == _OP_CHUNK_INDEX:
                    start_t, end_t, offset, clen = _unpack_4q(buf, body)
                    chunks.append((offset, clen, start_t, end_t))
                elif op == _OP_METADATA_INDEX:
                    offset, mlen = struct.unpack_from("<QQ", buf, body)
                    name, _ = _read_str(buf, body + 16)
                    if name == EPISODES_METADATA:
                        found = (offset, mlen)
                elif op in (_OP_SCHEMA, _OP_CHANNEL):
                    define_record(p, op, buf[body : body + length])
                pos = body + length
            if found is None or not chunks:
                return None
            f.seek(found[0])
            data = parse_metadata_record(f.read(found[1]))
    except _BROKEN_RECORD_ERRORS:
        return None
    if data.get("version") != "1":
        return None
    eps, lo, hi = _ints(data.get("episodes", "")), _ints(data.get("first_ns", "")), _ints(data.get("last_ns", ""))
    if not (len(eps) == len(lo) == len(hi)):
        return None
    c = np.array(sorted(chunks), dtype=np.int64).reshape(-1, 4)
    return EpisodeIndex(
        episodes=eps, first_ns=lo, last_ns=hi, chunk_start=c[:, 0], chunk_length=c[:, 1],
        chunk_first_ns=c[:, 2], chunk_last_ns=c[:, 3],
        schemas=[p.schemas[k] for k in sorted(p.schemas)],
        channels=[p.channels[k] for k in sorted(p.channels)],
    )


class LogReader:
    """A hacaudit MCAP log, opened for reading.

    Opening reads only the start of the file: it checks that the file is MCAP, that
    it is a hacaudit log of a known schema major version, and decodes its
    ``RunStarted`` (:attr:`metadata`). :meth:`events` and :meth:`messages` then read
    the whole file, each call anew, in file order.

    Attributes:
        path: the log file.
        metadata: the log's :class:`~hacaudit.events.RunStarted` event.
        schema_version: schema version from the ``hacaudit`` metadata record.
        kind: ``"train"`` or ``"eval"``, from the same record.
        library: the MCAP header's library string (``"hacaudit 0.1.0"``).
        truncated: ``True`` when the file has no valid footer (a killed writer) or a
            read stopped at a broken record. Known from the file's tail at opening;
            set as well by a read that hits a broken record.
        stop_reason: why the last read stopped early, or ``None``.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise LogError(f"no such log: {self.path}")
        if self.path.is_dir():
            raise LogError(f"{self.path} is a directory, not a log")
        with open(self.path, "rb") as f:
            magic = f.read(len(_MAGIC))
        if not magic:
            raise LogError(f"{self.path} is empty, not an MCAP log")
        if magic != _MAGIC:
            raise LogError(f"{self.path} is not an MCAP file (bad magic)")
        self.truncated: bool = not _has_footer(self.path)
        self.stop_reason: str | None = None
        self.library: str | None = None
        self.schema_version: str = ""
        self.kind: str = ""
        self._index: Any = _UNREAD
        self._open()

    # ------------------------------------------------------------------ public
    def events(self, topics: str | type | Iterable[str | type] | None = None, *,
               episodes: Iterable[int] | None = None) -> Iterator[Event]:
        """Decoded events, in file order; ``topics`` (topics or event classes) filters.

        ``episodes``: only the events of these episodes (see :meth:`messages`).
        """
        return self._iter(_event_conv, _topic_set(topics), _episode_set(episodes))

    def messages(
        self, topics: str | type | Iterable[str | type] | None = None, *,
        episodes: Iterable[int] | None = None,
    ) -> Iterator[tuple[str, Any]]:
        """``(topic, protobuf message)`` pairs in file order, without building events.

        ``episodes``: only the messages of these episodes (those whose ``episode`` field
        is one of them), and ``RunStarted``; messages of no episode (training metrics,
        evaluation results, the end of the run) are left out. A complete log written
        with an episode index (:data:`~hacaudit.recording.writer.EPISODES_METADATA`)
        is then read through its chunk index: only the chunks of those episodes are
        read, so 5 episodes of a long log cost about what they cost in a short one.
        Other logs (older, or truncated) are read whole, with the same result.
        """
        return self._iter(_message_conv, _topic_set(topics), _episode_set(episodes))

    def episode_index(self) -> EpisodeIndex | None:
        """The log's episode index and chunk index, or ``None`` when it has none
        (a log from before the index, or a truncated one). Read once, then cached."""
        if self._index is _UNREAD:
            self._index = None if self.truncated else _read_index(self.path)
        return self._index

    def episode_numbers(self) -> list[int]:
        """The episodes whose ``EpisodeSummary`` is in the log, in order (from the
        episode index when there is one, else by reading the ``/episode`` topic)."""
        idx = self.episode_index()
        if idx is not None:
            return list(idx.episodes)
        return [m.episode for _, m in self.messages(TOPICS[EpisodeSummary])]

    def table(self, topic: str | type) -> Any:
        """One topic's messages as a ``pyarrow.Table``: a column per protobuf field.

        Repeated fields are list columns, enums are strings (``"agent"``, ``"eval"``...);
        see :mod:`hacaudit.recording.tables`. ``topic``: a topic (``"/goal/outcome"``)
        or an event class (``GoalOutcome``). For pandas: ``log.table(GoalOutcome).to_pandas()``.
        """
        from hacaudit.recording.tables import topic_table

        return topic_table(self, topic)

    def __iter__(self) -> Iterator[Event]:
        return self.events()

    def __repr__(self) -> str:
        flag = ", truncated" if self.truncated else ""
        return (
            f"LogReader({str(self.path)!r}, kind={self.kind!r}, schema={self.schema_version}{flag})"
        )

    # ------------------------------------------------------------------ opening
    def _open(self) -> None:
        meta: Metadata | None = None
        for rec in self._records():
            if isinstance(rec, Header):
                self.library = rec.library
            elif isinstance(rec, Metadata):
                if rec.name == METADATA_NAME:
                    meta = rec
                    break
            else:
                break  # data before the hacaudit metadata record: not our log
        if meta is None:
            if self.library is None:
                raise LogError(f"{self.path} is a broken MCAP file (no readable header)")
            if self.library.startswith("hacaudit") and self.truncated:
                raise LogError(f"{self.path} ends before its run metadata (killed at start?)")
            raise LogError(
                f"{self.path} is an MCAP file but not a hacaudit log "
                f"(no {METADATA_NAME!r} metadata record; written by {self.library!r})"
            )
        self._check_metadata(meta)
        run_events = self._iter(_event_conv, frozenset({TOPICS[RunStarted]}))
        first = next(run_events, None)
        run_events.close()
        if first is None:
            raise LogError(f"{self.path} has no RunStarted event (killed before its first flush?)")
        self.metadata: RunStarted = first

    def _check_metadata(self, meta: Metadata) -> None:
        version = meta.metadata.get("schema_version", "")
        try:
            major = int(version.split(".")[0])
        except ValueError:
            raise LogError(f"{self.path} has a malformed schema version {version!r}") from None
        if major not in KNOWN_MAJOR_VERSIONS:
            known = ", ".join(f"{m}.x" for m in sorted(KNOWN_MAJOR_VERSIONS))
            raise LogError(
                f"{self.path} uses schema version {version}; this hacaudit reads {known}"
            )
        self.schema_version = version
        self.kind = meta.metadata.get("kind", "")

    # ------------------------------------------------------------------ reading
    def _records(self) -> Iterator[Any]:
        """Top-level records in file order; a chunk comes as its decompressed bytes.

        Stops (and sets ``truncated``) at the first record that is cut or damaged.
        """
        zstd = zstandard.ZstdDecompressor()
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            records = _LinearReader(_BoundedFile(f, size), validate_crcs=True, emit_chunks=True).records
            good_end = 0
            while True:
                try:
                    rec = next(records)
                    if type(rec) is Chunk:
                        rec = self._chunk_bytes(rec, zstd)
                except StopIteration:
                    return
                except _BROKEN_RECORD_ERRORS as exc:
                    self.truncated = True
                    self.stop_reason = (
                        f"broken or incomplete record after byte {good_end}: "
                        f"{type(exc).__name__}: {exc}"
                    )
                    return
                good_end = f.tell()
                yield rec

    def _chunk_bytes(self, chunk: Chunk, zstd: zstandard.ZstdDecompressor) -> bytes:
        compression = chunk.compression
        if chunk.uncompressed_size > MAX_CHUNK_BYTES:
            raise _BrokenChunk(
                f"a chunk declares {chunk.uncompressed_size:,} bytes, over the reader's limit of "
                f"{MAX_CHUNK_BYTES:,} (hacaudit writes 1 MiB chunks)"
            )
        if compression == "zstd":
            buf = zstd.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif compression == "":
            buf = chunk.data
        elif compression == "lz4":
            if _lz4_frame is None:
                raise LogError(f"{self.path} has lz4 chunks: pip install lz4 to read it")
            buf = _lz4_frame.decompress(chunk.data)
        else:
            raise LogError(f"{self.path} uses an unknown chunk compression {compression!r}")
        if len(buf) != chunk.uncompressed_size:
            raise _BrokenChunk(
                f"chunk decompressed to {len(buf)} bytes, expected {chunk.uncompressed_size}"
            )
        if chunk.uncompressed_crc and zlib.crc32(buf) != chunk.uncompressed_crc:
            raise _BrokenChunk("chunk CRC mismatch")
        return buf

    def _indexed_records(self, idx: EpisodeIndex, episodes: frozenset[int]) -> Iterator[Any]:
        """The summary's schemas and channels, then the chunks that hold ``episodes``."""
        yield from idx.schemas
        yield from idx.channels
        zstd = zstandard.ZstdDecompressor()
        with open(self.path, "rb") as f:
            for start, length in idx.chunks_of(episodes):
                f.seek(start)
                record = f.read(length)
                try:
                    chunk = parse_chunk_record(record)
                    yield self._chunk_bytes(chunk, zstd)
                except _BROKEN_RECORD_ERRORS as exc:
                    raise LogError(f"{self.path}: the chunk at byte {start} is damaged: "
                                   f"{type(exc).__name__}: {exc}") from None

    def _iter(
        self,
        make_conv: Callable[[type, str], Callable[[bytes], Any]],
        topics: frozenset[str] | None,
        episodes: frozenset[int] | None = None,
    ) -> Iterator[Any]:
        schemas: dict[int, tuple[str, str]] = {}  # id -> (name, encoding)
        convs: dict[int, Callable[[bytes], Any] | None] = {}  # channel id -> converter

        def add_channel(channel_id: int, schema_id: int, topic: str, encoding: str) -> None:
            name, schema_encoding = schemas.get(schema_id, ("", ""))
            event_type = EVENT_BY_MESSAGE_NAME.get(name)
            if (
                event_type is None
                or schema_encoding != SCHEMA_ENCODING
                or encoding != MESSAGE_ENCODING
                or (topics is not None and topic not in topics)
            ):
                convs[channel_id] = None  # not ours (or filtered out): skipped
            elif episodes is None or event_type is RunStarted:
                convs[channel_id] = make_conv(event_type, topic)
            elif event_type in _WITH_EPISODE:
                convs[channel_id] = _only_episodes(make_conv(event_type, topic), episodes)
            else:
                convs[channel_id] = None  # a message of no episode

        records = self._records()
        if episodes is not None:
            idx = self.episode_index()
            if idx is not None:
                records = self._indexed_records(idx, episodes)

        def decode_failed(exc: Exception, channel_id: int) -> LogError:
            return LogError(
                f"{self.path}: a message on channel {channel_id} does not decode: {exc}"
            )

        for rec in records:
            if type(rec) is bytes:
                buf = rec
                n = len(buf)
                pos = 0
                try:
                    while pos < n:
                        op, length = _unpack_op_len(buf, pos)
                        body = pos + 9
                        pos = body + length
                        if op == _OP_MESSAGE:
                            conv = convs.get(_unpack_u16(buf, body)[0])
                            if conv is not None:
                                try:
                                    item = conv(buf[body + _MESSAGE_DATA_OFFSET : pos])
                                except (DecodeError, ValueError) as exc:
                                    raise decode_failed(exc, _unpack_u16(buf, body)[0]) from None
                                if item is not _SKIP:
                                    yield item
                        elif op == _OP_CHANNEL:
                            add_channel(*_parse_channel(buf, body))
                        elif op == _OP_SCHEMA:
                            schema_id, name, encoding = _parse_schema(buf, body)
                            schemas[schema_id] = (name, encoding)
                except (struct.error, UnicodeDecodeError) as exc:
                    # The chunk passed its CRC, so this is a writer bug, not a cut file.
                    raise LogError(
                        f"{self.path}: a chunk holds a malformed record: {exc}"
                    ) from None
                if pos != n:
                    raise LogError(f"{self.path}: a chunk's records overrun its data")
            elif isinstance(rec, Message):  # unchunked file
                conv = convs.get(rec.channel_id)
                if conv is not None:
                    try:
                        item = conv(rec.data)
                    except (DecodeError, ValueError) as exc:
                        raise decode_failed(exc, rec.channel_id) from None
                    if item is not _SKIP:
                        yield item
            elif isinstance(rec, Schema):
                schemas[rec.id] = (rec.name, rec.encoding)
            elif isinstance(rec, Channel):
                add_channel(rec.id, rec.schema_id, rec.topic, rec.message_encoding)


def check_episodes(reader: LogReader, selected: Iterable[int], option: str = "--episodes") -> list[int]:
    """The selected episodes that the log lacks; a :class:`ConfigError` (exit 2) naming the
    log's range when it holds none of them."""
    idx = reader.episode_index()
    present = idx.episodes if idx is not None else np.array(reader.episode_numbers(), dtype=np.int64)
    wanted = np.array(sorted(set(selected)), dtype=np.int64)
    missing = wanted[~np.isin(wanted, present)].tolist()
    if len(missing) == len(wanted):
        span = f"{present.min()}-{present.max()}" if len(present) else "none complete"
        raise ConfigError(f"{reader.path}: no episode matches {option} "
                          f"(the log holds episodes {span})")
    return missing


def iter_events(
    path: str | os.PathLike[str], topics: str | type | Iterable[str | type] | None = None
) -> Iterator[Event]:
    """Decoded events of the log at ``path``, in file order (see :class:`LogReader`)."""
    return LogReader(path).events(topics)


__all__ = ["KNOWN_MAJOR_VERSIONS", "EpisodeIndex", "check_episodes", "LogReader", "iter_events"]
