"""Write hacaudit events into an MCAP file.

Layout of a log written by :class:`McapRecorder`:

* MCAP header: profile ``""``, library ``"hacaudit <version>"``.
* Metadata record ``"hacaudit"``: ``{"schema_version": SCHEMA_VERSION, "kind": "train"|"eval"}``,
  written when the :class:`~hacaudit.events.RunStarted` event arrives (which must be
  the first event), before any chunk.
* One channel per event type (topics in :data:`hacaudit.recording.schema.TOPICS`),
  message encoding ``"protobuf"``, registered the first time an event of the type
  arrives. Each channel has its own schema record named after its message type
  (``"hacaudit.v1.EnvStep"``...), whose data is the shared ``FileDescriptorSet``:
  that is the protobuf convention of MCAP, so Foxglove and Rerun can decode each
  channel.
* Times: ``log_time = publish_time = event.step * STEP_NS``. The step clock maps one
  env step to 1 ms (:data:`STEP_NS` = 1,000,000 ns), so a viewer's time axis in
  seconds reads as thousands of env steps. Times are *not* wall-clock times;
  ``RunStarted.wall_time_unix`` holds the wall clock.
* ``sequence`` is the 0-based index of the message within its channel.

Episode index: ``close()`` writes a metadata record ``hacaudit.episodes`` (see
:data:`EPISODES_METADATA`) listing every episode whose ``EpisodeSummary`` is in the
log and the span of log times of the messages written since the previous summary
(that episode's). A reader finds it through the summary's metadata index and reads
only the chunks of chosen episodes (:meth:`LogReader.messages(episodes=...)
<hacaudit.recording.reader.LogReader.messages>`). Logs without it (older ones, killed
ones) are read linearly, with the same result.

Durability: the file is flushed (the open chunk is written out and the file object
flushed to the OS) after ``RunStarted``, after every ``EpisodeSummary`` and after every
``EvalResult``, so a killed process leaves every finished episode readable by
:class:`~hacaudit.recording.reader.LogReader` (which then reports ``truncated``).
Flushing does not fsync: it survives the process dying, not the machine losing power.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from hacaudit import __version__
from hacaudit.errors import LogError, OutputExistsError, RecordingError
from hacaudit.events import SCHEMA_VERSION, EpisodeSummary, EvalResult, Event, RunStarted
from hacaudit.recording.codec import ENCODERS
from hacaudit.recording.format import (
    EPISODES_METADATA,
    METADATA_NAME,
    STEP_NS,
    encode_episode_index,
)
from hacaudit.recording.schema import (
    MESSAGE_CLASSES,
    MESSAGE_ENCODING,
    MESSAGE_NAMES,
    SCHEMA_ENCODING,
    TOPICS,
    schema_data,
)

#: MCAP header library string.
LIBRARY = f"hacaudit {__version__}"

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
    None: CompressionType.NONE,
}

# Event types after which the recorder flushes the file.
FLUSH_AFTER = (RunStarted, EpisodeSummary, EvalResult)


def end_chunk(writer: Writer, stream: IO[bytes]) -> None:
    """Write ``writer``'s open chunk (if it holds a message) to ``stream`` and flush ``stream``.

    The mcap ``Writer`` buffers messages in a chunk and writes it once it exceeds
    ``chunk_size``; ``Writer.flush()`` (mcap >= 1.5) ends it early.
    """
    writer.flush()
    stream.flush()


class _EpisodeIndex:
    """Each finished episode's number and the log-time span of its messages (see
    :data:`EPISODES_METADATA`); ``lo``/``hi`` cover the messages since the last summary."""

    _NONE = 2**64

    def __init__(self) -> None:
        self.episodes: list[int] = []
        self.first: list[int] = []
        self.last: list[int] = []
        self.lo, self.hi = self._NONE, -1

    def end(self, episode: int) -> None:
        self.episodes.append(int(episode))
        self.first.append(self.lo)
        self.last.append(self.hi)
        self.lo, self.hi = self._NONE, -1

    def record(self) -> dict[str, str]:
        return encode_episode_index(self.episodes, self.first, self.last)


class McapRecorder:
    """An :class:`~hacaudit.events.EventSink` that writes events into an MCAP log.

    :param path: the log to write; parent folders are created.
    :param overwrite: replace ``path`` if it exists; otherwise an existing path raises
        :class:`~hacaudit.errors.OutputExistsError`.
    :param chunk_size: MCAP chunk size in bytes (uncompressed); a chunk is also ended
        at every flush (episode end, evaluation).
    :param compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    :param keep_from: ``(log, n)``: start the file with the first ``n`` events of another
        log, copied chunk by chunk (:mod:`hacaudit.recording.prefix`); events emitted
        then follow them. ``hacaudit train --resume`` uses it.
    :param new_start: with ``keep_from``, the kept log's RunStarted is replaced by this one
        (a resumed run whose budget was raised: its config says the new budget). The kept
        events are then decoded and written again one by one, which is slower than the copy.

    The first event must be :class:`~hacaudit.events.RunStarted`, and only one may be
    emitted. ``close()`` writes the summary and indexes; the recorder is also a context
    manager that closes on exit.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        overwrite: bool = False,
        chunk_size: int = 1024 * 1024,
        compression: str | None = "zstd",
        keep_from: tuple[str | os.PathLike[str], int] | None = None,
        new_start: RunStarted | None = None,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"unknown compression {compression!r}: use 'zstd', 'lz4' or 'none'")
        self.path = Path(path)
        if self.path.is_dir():
            raise OutputExistsError(f"{self.path} is a directory, not a log file", replaceable=False)
        if self.path.exists() and not overwrite:
            raise OutputExistsError(f"{self.path} exists")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # a file where a folder should be, no permission, a full disk
            raise RecordingError(f"cannot create the folder of {self.path}: {e.strerror or e}") from None
        try:
            # "x" makes the no-overwrite check atomic against a concurrent writer.
            self._file: IO[bytes] = open(self.path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise OutputExistsError(f"{self.path} exists") from None
        except OSError as e:
            raise RecordingError(f"cannot write {self.path}: {e.strerror or e}") from None
        # Event type -> [channel id, next sequence, encoder, flush after it].
        self._channels: dict[type, list[Any]] = {}
        self._run_channel: int | None = None
        self._closed = False
        self.messages = 0  #: events written so far (RunStarted included)
        self._episodes = _EpisodeIndex()
        try:
            self._writer = Writer(
                self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression]
            )
            if keep_from is None:
                self._writer.start(profile="", library=LIBRARY)
            else:
                self._keep(*keep_from, new_start)
            self._file.flush()
        except OSError as e:
            self._file.close()
            raise RecordingError(f"cannot write {self.path}: {e.strerror or e}") from None
        except BaseException:
            self._file.close()
            raise

    # ------------------------------------------------------------------ EventSink
    def emit(self, event: Event) -> None:
        """Append one event to the log."""
        ch = self._channels.get(type(event))
        if ch is None:
            ch = self._first_of_type(event)
        self._append(ch, event.step, ch[2](event).SerializeToString(),
                     event.episode if type(event) is EpisodeSummary else None)

    def emit_encoded(self, cls: type, step: int, data: bytes) -> None:
        """Append one event already encoded by ``ENCODERS[cls]`` (see :class:`PipedRecorder`)."""
        ch = self._channels.get(cls)
        if ch is None:
            if self._run_channel is None or cls is RunStarted:
                raise ValueError("RunStarted must be emitted as an event, before any encoded one")
            ch = self._register(cls)
        self._append(ch, step, data,
                     MESSAGE_CLASSES[EpisodeSummary].FromString(data).episode if cls is EpisodeSummary else None)

    def _append(self, ch: list, step: int, data: bytes, summary_of: int | None) -> None:
        """Write one encoded message on channel ``ch`` at log time ``step``; ``summary_of``: the
        episode an EpisodeSummary ends (None for any other event)."""
        t = step * STEP_NS
        try:
            self._writer.add_message(ch[0], t, data, t, ch[1])
        except OSError as e:  # a full chunk goes to disk inside add_message
            raise self._write_failed(e) from None
        ch[1] += 1
        self.messages += 1
        idx = self._episodes
        if t < idx.lo:
            idx.lo = t
        if t > idx.hi:
            idx.hi = t
        if ch[3]:
            if summary_of is not None:
                idx.end(summary_of)
            self.flush()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write an MCAP metadata record (e.g. ``hacaudit.resumed``); events are unaffected."""
        if self._run_channel is None:
            raise ValueError("metadata comes after RunStarted")
        try:
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        except OSError as e:
            raise self._write_failed(e) from None

    def close(self) -> None:
        """Finish the file (summary, indexes, footer) and close it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._channels.clear()
        try:
            if self._run_channel is not None and self._episodes.episodes:
                self._writer.add_metadata(EPISODES_METADATA, self._episodes.record())
            self._writer.finish()
        except OSError as e:
            raise self._write_failed(e, "finishing") from None
        finally:
            try:
                self._file.close()
            except OSError:
                pass  # the error that matters was raised above

    # ------------------------------------------------------------------ extras
    def flush(self) -> None:
        """End the open chunk and flush the file to the OS (done after each episode)."""
        if self._closed:
            raise ValueError(f"recorder for {self.path} is closed")
        try:
            end_chunk(self._writer, self._file)
        except OSError as e:
            raise self._write_failed(e) from None

    def sync(self) -> int:
        """Flush, and return how many events the file now holds (for a resume state)."""
        self.flush()
        return self.messages

    def _write_failed(self, e: OSError, doing: str = "writing") -> RecordingError:
        return RecordingError(
            f"{doing} {self.path} failed: {e.strerror or e}; the log holds every episode flushed before"
        )

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"McapRecorder({str(self.path)!r}, {state})"

    # ------------------------------------------------------------------ internals
    def _keep(self, src: str | os.PathLike[str], n_events: int, new_start: RunStarted | None) -> None:
        """Start the file with the first ``n_events`` events of ``src`` (see ``keep_from``)."""
        from hacaudit.recording import prefix
        from hacaudit.recording.schema import EVENT_BY_MESSAGE_NAME

        if new_start is not None or not prefix.can_continue(self._writer):
            # a RunStarted to replace, or an mcap whose Writer we cannot continue
            self._keep_by_decoding(src, n_events, new_start)
            return
        p = prefix.copy_prefix(src, self._file, n_events, skip_metadata=frozenset({EPISODES_METADATA}))
        prefix.continue_writer(self._writer, p)
        for cid, ch in p.channels.items():
            cls = EVENT_BY_MESSAGE_NAME.get(p.schemas[ch.schema_id].name) if ch.schema_id in p.schemas else None
            if cls is None:
                continue
            entry = [cid, p.channel_counts.get(cid, 0), ENCODERS[cls], cls in FLUSH_AFTER]
            if cls is RunStarted:
                self._run_channel = cid
            else:
                self._channels[cls] = entry
        if self._run_channel is None:
            raise LogError(f"{src}: the events to keep hold no RunStarted")
        self.messages = p.events - len(p.rest)
        idx = self._episodes
        for ep, lo, hi in p.episodes:
            idx.lo, idx.hi = lo, hi
            idx.end(ep)
        if p.open_span is not None:
            idx.lo, idx.hi = p.open_span
        for cls, t, data in p.rest:  # a chunk the count cut: its first messages, one by one
            self.emit_encoded(cls, t // STEP_NS, data)

    def _keep_by_decoding(self, src: str | os.PathLike[str], n_events: int,
                          new_start: RunStarted | None = None) -> None:
        import itertools

        from hacaudit.recording.reader import LogReader

        self._writer.start(profile="", library=LIBRARY)
        kept = 0
        for event in itertools.islice(LogReader(src).events(), n_events):
            if new_start is not None and type(event) is RunStarted:
                event = new_start
            self.emit(event)
            kept += 1
        if kept < n_events:
            raise LogError(f"{src} holds {kept} events, fewer than the {n_events} its resume "
                           "state was saved after: it cannot be continued")

    def _first_of_type(self, event: Event) -> list[Any]:
        """Checks and registration for an event type not seen yet (off the hot path)."""
        if self._closed:
            raise ValueError(f"recorder for {self.path} is closed")
        cls = type(event)
        if cls not in ENCODERS:
            raise TypeError(f"not a hacaudit event: {cls.__qualname__}")
        # Encode once before registering anything, so that a malformed first event
        # leaves the file as it was.
        ENCODERS[cls](event).SerializeToString()
        if cls is RunStarted:
            if self._run_channel is not None:
                raise ValueError("a log holds one RunStarted event; got a second one")
            self._writer.add_metadata(
                METADATA_NAME, {"schema_version": SCHEMA_VERSION, "kind": str(event.kind)}
            )
        elif self._run_channel is None:
            raise ValueError(f"the first event of a log must be RunStarted, got {cls.__name__}")
        return self._register(cls)

    def _register(self, cls: type) -> list[Any]:
        schema_id = self._writer.register_schema(
            name=MESSAGE_NAMES[cls], encoding=SCHEMA_ENCODING, data=schema_data()
        )
        channel_id = self._writer.register_channel(
            topic=TOPICS[cls], message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
        ch = [channel_id, 0, ENCODERS[cls], cls in FLUSH_AFTER]
        if cls is RunStarted:
            # Not cached in _channels, so that a second RunStarted comes back here.
            self._run_channel = channel_id
        else:
            self._channels[cls] = ch
        return ch


__all__ = ["EPISODES_METADATA", "LIBRARY", "METADATA_NAME", "STEP_NS", "McapRecorder", "end_chunk"]
