"""The episode index of a complete log: which chunks hold which episodes.

The recorder writes, at ``close()``, a metadata record
(:data:`~hacaudit.recording.format.EPISODES_METADATA`) with every finished episode's
number and the span of log times of its messages. Together with the chunk index of
the MCAP summary it says which chunks to read for a few episodes of a long log.
Both are read with mcap's public reader (:class:`mcap.reader.SeekingReader`).
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TypeVar

import numpy as np
from mcap.reader import SeekingReader
from mcap.records import Channel, DataEnd, Footer, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

from hacaudit.recording.chunks import BROKEN_RECORD_ERRORS, MAX_CHUNK_BYTES, BoundedFile
from hacaudit.recording.format import EPISODES_METADATA, MAGIC, RECORD_HEAD, decode_episode_index

T = TypeVar("T")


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


def record_at(f: IO[bytes], offset: int) -> object:
    """The one record that starts at ``offset`` of the MCAP file ``f`` (a chunk whole)."""
    f.seek(offset, io.SEEK_SET)
    return next(StreamReader(f, skip_magic=True, emit_chunks=True, record_size_limit=MAX_CHUNK_BYTES).records)


_FOOTER_AND_MAGIC = 9 + 20 + 8  # Footer record (opcode, length, 20-byte body), closing magic
_DATA_END = 9 + 4  # DataEnd record: opcode, length, data section CRC
_op_len = RECORD_HEAD.unpack


def opened(path: Path, read: Callable[[IO[bytes]], T], failed: T) -> T:
    """``read`` of the file at ``path`` (reads bounded by the file's size, records by
    :data:`MAX_CHUNK_BYTES`), or ``failed`` when a record is cut or damaged."""
    try:
        with open(path, "rb") as f:
            return read(BoundedFile(f, os.fstat(f.fileno()).st_size))
    except BROKEN_RECORD_ERRORS:
        return failed


def summary_of(path: Path) -> Summary | None:
    """The summary of the complete log at ``path`` (``None``: none, or damaged)."""
    return opened(path, read_summary, None)


def intact(path: Path) -> bool:
    """Whether the records of the complete log at ``path`` are whole (:func:`data_section_intact`)."""
    return opened(path, data_section_intact, False)


def index_of(path: Path, summary: Summary) -> EpisodeIndex | None:
    """The episode index of the complete log at ``path`` (``None``: none, or damaged)."""
    return opened(path, lambda f: read_index(f, summary), None)


def data_section_intact(f: BoundedFile) -> bool:
    """Whether the records of the complete log ``f`` follow one another from the magic to
    its DataEnd record, each where the length of the one before ends it.

    A read through the chunk index skips the message indexes between the chunks; this is
    how a damaged length there (which a linear read stops at) is still found. mcap writes
    no data section CRC by default (``DataEnd.data_section_crc`` is 0), so the check is on
    the records' lengths: 9 bytes read per record.
    """
    footer = record_at(f, f.size - _FOOTER_AND_MAGIC)
    if not isinstance(footer, Footer) or footer.summary_start < len(MAGIC) + _DATA_END:
        return False
    end = footer.summary_start - _DATA_END
    pos = len(MAGIC)
    while pos < end:
        f.seek(pos, io.SEEK_SET)
        head = f.read(9)
        if len(head) < 9:
            return False
        pos += 9 + _op_len(head)[1]
    return pos == end and isinstance(record_at(f, end), DataEnd)


def read_summary(f: IO[bytes]) -> Summary | None:
    """The summary section of the complete log ``f`` (``None`` when it has none).
    Raises what mcap raises on a damaged summary."""
    return SeekingReader(f, record_size_limit=MAX_CHUNK_BYTES).get_summary()


def read_index(f: IO[bytes], summary: Summary) -> EpisodeIndex | None:
    """The episode index of the complete log ``f`` whose summary is ``summary``, or
    ``None`` when it has none. Raises what mcap raises on a damaged record."""
    if not summary.chunk_indexes:
        return None
    found = next((m for m in summary.metadata_indexes if m.name == EPISODES_METADATA), None)
    if found is None:
        return None
    record = record_at(f, found.offset)
    if not isinstance(record, Metadata):
        return None
    decoded = decode_episode_index(record.metadata)
    if decoded is None:
        return None
    eps, lo, hi = decoded
    c = np.array(sorted((ci.chunk_start_offset, ci.chunk_length, ci.message_start_time, ci.message_end_time)
                        for ci in summary.chunk_indexes), dtype=np.int64).reshape(-1, 4)
    return EpisodeIndex(
        episodes=eps, first_ns=lo, last_ns=hi, chunk_start=c[:, 0], chunk_length=c[:, 1],
        chunk_first_ns=c[:, 2], chunk_last_ns=c[:, 3],
        schemas=[summary.schemas[k] for k in sorted(summary.schemas)],
        channels=[summary.channels[k] for k in sorted(summary.channels)],
    )


__all__ = ["EpisodeIndex", "index_of", "intact", "record_at", "summary_of"]
