"""Read a hacaudit MCAP log back into events.

:class:`LogReader` reads the file linearly, in file order (not log-time order), with
mcap's ``StreamReader(validate_crcs=True)``, whose ``record_size_limit`` refuses any
record over :data:`~hacaudit.recording.chunks.MAX_CHUNK_BYTES`. That is what lets it read a log whose
writer was killed: such a file has no summary or footer, and ends in a partial
record. The reader yields every message of every complete chunk, stops cleanly at
the first broken record and sets :attr:`LogReader.truncated`. The recorder ends a
chunk after every episode, so every finished episode is there.

Speed: chunks are taken whole from the ``StreamReader`` (``emit_chunks=True``) and
sliced by :mod:`hacaudit.recording.chunks`; messages are parsed with the protobuf
classes of :mod:`hacaudit.recording.schema` (upb) and converted by
:mod:`hacaudit.recording.codec`. A selection of episodes of a complete log reads only
their chunks (:mod:`hacaudit.recording.episodes`).

Every failure to open a log is a :class:`~hacaudit.errors.LogError` with a one-line
message: missing file, not an MCAP file, an MCAP file that is not a hacaudit log,
an unknown schema major version, or a log that ends before its ``RunStarted``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

from hacaudit.errors import ConfigError, LogError
from hacaudit.events import SCHEMA_VERSION, EpisodeSummary, Event, RunStarted
from hacaudit.recording.chunks import BROKEN_RECORD_ERRORS as _BROKEN
from hacaudit.recording.chunks import (
    MAX_CHUNK_BYTES,
    SKIP,
    BoundedFile,
    Channels,
    chunk_data,
    chunk_items,
    has_footer,
)
from hacaudit.recording.codec import DECODERS
from hacaudit.recording.episodes import EpisodeIndex, index_of, intact, record_at, summary_of
from hacaudit.recording.format import MAGIC, METADATA_NAME
from hacaudit.recording.schema import (
    EVENT_BY_MESSAGE_NAME,
    MESSAGE_CLASSES,
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    TOPICS,
)

#: Schema major versions this reader decodes.
KNOWN_MAJOR_VERSIONS = frozenset({int(SCHEMA_VERSION.split(".")[0])})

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


# Converter factories: once per channel, the function applied to each message's bytes.
def _event_conv(event_type: type, topic: str) -> Callable[[bytes], Any]:
    decode = DECODERS[event_type]
    parse = MESSAGE_CLASSES[event_type].FromString
    return lambda data: decode(parse(data))


def _message_conv(event_type: type, topic: str) -> Callable[[bytes], Any]:
    parse = MESSAGE_CLASSES[event_type].FromString
    return lambda data: (topic, parse(data))


_UNREAD = object()
_WITH_EPISODE = frozenset(t for t, c in MESSAGE_CLASSES.items()
                          if "episode" in c.DESCRIPTOR.fields_by_name)


def _episode_set(episodes: Iterable[int] | None) -> frozenset[int] | None:
    return None if episodes is None else frozenset(int(e) for e in episodes)


def _only_episodes(conv: Callable[[bytes], Any], episodes: frozenset[int]) -> Callable[[bytes], Any]:
    def keep(data: bytes) -> Any:
        item = conv(data)
        m = item[1] if type(item) is tuple else item
        return item if m.episode in episodes else SKIP

    return keep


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
            magic = f.read(len(MAGIC))
        if not magic:
            raise LogError(f"{self.path} is empty, not an MCAP log")
        if magic != MAGIC:
            raise LogError(f"{self.path} is not an MCAP file (bad magic)")
        self.truncated: bool = not has_footer(self.path)
        self.stop_reason: str | None = None
        self.library: str | None = None
        self.schema_version: str = ""
        self.kind: str = ""
        self._index: Any = _UNREAD
        self._summary_read: Any = _UNREAD
        self._intact_read: Any = _UNREAD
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
        with an episode index (:data:`~hacaudit.recording.format.EPISODES_METADATA`)
        is then read through its chunk index: only the chunks of those episodes are
        read, so 5 episodes of a long log cost about what they cost in a short one.
        Other logs (older, or truncated) are read whole, with the same result.
        """
        return self._iter(_message_conv, _topic_set(topics), _episode_set(episodes))

    def episode_index(self) -> EpisodeIndex | None:
        """The log's episode index and chunk index, or ``None`` when it has none
        (a log from before the index, or a truncated one). Read once, then cached."""
        if self._index is _UNREAD:
            summary = self._summary()
            self._index = None if summary is None else self._read_index(summary)
        return self._index

    def _summary(self) -> Summary | None:
        """The MCAP summary of a complete log (``None`` when truncated, damaged or absent)."""
        if self._summary_read is _UNREAD:
            self._summary_read = None if self.truncated else summary_of(self.path)
        return self._summary_read

    def _intact(self) -> bool:
        if self._intact_read is _UNREAD:
            self._intact_read = intact(self.path)
        return self._intact_read

    def _read_index(self, summary: Summary) -> EpisodeIndex | None:
        return index_of(self.path, summary)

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
            records = StreamReader(BoundedFile(f, size), validate_crcs=True, emit_chunks=True,
                                   record_size_limit=MAX_CHUNK_BYTES).records
            good_end = 0
            while True:
                try:
                    rec = next(records)
                    if type(rec) is Chunk:
                        rec = chunk_data(rec, zstd, self.path)
                except StopIteration:
                    return
                except _BROKEN as exc:
                    self.truncated = True
                    self.stop_reason = (
                        f"broken or incomplete record after byte {good_end}: "
                        f"{type(exc).__name__}: {exc}"
                    )
                    return
                good_end = f.tell()
                yield rec

    def _indexed_records(self, schemas: list[Schema], channels: list[Channel],
                         chunks: list[tuple[int, int]], *, whole: bool) -> Iterator[Any]:
        """The summary's schemas and channels, then the chunks at ``chunks`` (offset, length),
        never the message indexes. A damaged chunk ends a ``whole`` read (every chunk) as it
        ends a linear one (``truncated``), and a selection with a :class:`LogError`."""
        yield from schemas
        yield from channels
        zstd = zstandard.ZstdDecompressor()
        with open(self.path, "rb") as f:
            bounded = BoundedFile(f, os.fstat(f.fileno()).st_size)
            for start, length in chunks:
                try:
                    chunk = record_at(bounded, start)
                    if type(chunk) is not Chunk or bounded.tell() != start + length:
                        raise ValueError(f"no chunk of {length} bytes where the chunk index has one")
                    data = chunk_data(chunk, zstd, self.path)
                except _BROKEN as exc:
                    what = f"the chunk at byte {start} is damaged: {type(exc).__name__}: {exc}"
                    if not whole:
                        raise LogError(f"{self.path}: {what}") from None
                    self.truncated = True
                    self.stop_reason = what
                    return
                yield data

    def _chosen_records(self, episodes: frozenset[int] | None) -> Iterator[Any]:
        """The records a read goes through: those of the chunks of ``episodes`` when the log
        has an episode index, every chunk by the chunk index when it is complete, else
        every record in file order."""
        if episodes is not None:
            idx = self.episode_index()
            if idx is not None:
                return self._indexed_records(idx.schemas, idx.channels, idx.chunks_of(episodes), whole=False)
            return self._records()
        summary = self._summary()
        if summary is None or not summary.chunk_indexes or not self._intact():
            return self._records()
        chunks = sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)
        return self._indexed_records([summary.schemas[k] for k in sorted(summary.schemas)],
                                     [summary.channels[k] for k in sorted(summary.channels)], chunks, whole=True)

    def _iter(
        self,
        make_conv: Callable[[type, str], Callable[[bytes], Any]],
        topics: frozenset[str] | None,
        episodes: frozenset[int] | None = None,
    ) -> Iterator[Any]:
        def make(name: str, schema_encoding: str, topic: str, encoding: str) -> Callable[[bytes], Any] | None:
            event_type = EVENT_BY_MESSAGE_NAME.get(name)
            if (
                event_type is None
                or schema_encoding != SCHEMA_ENCODING
                or encoding != MESSAGE_ENCODING
                or (topics is not None and topic not in topics)
            ):
                return None  # not ours (or filtered out): skipped
            if episodes is None or event_type is RunStarted:
                return make_conv(event_type, topic)
            if event_type in _WITH_EPISODE:
                return _only_episodes(make_conv(event_type, topic), episodes)
            return None  # a message of no episode

        ch = Channels(make, self.path)
        for rec in self._chosen_records(episodes):
            if type(rec) is bytes:
                yield from chunk_items(rec, ch)
            elif isinstance(rec, Message):  # unchunked file
                item = ch.decode(rec.channel_id, rec.data)
                if item is not SKIP:
                    yield item
            elif isinstance(rec, Schema):
                ch.add_schema(rec.id, rec.name, rec.encoding)
            elif isinstance(rec, Channel):
                ch.add_channel(rec.id, rec.schema_id, rec.topic, rec.message_encoding)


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
