"""The records inside an MCAP chunk: its data decompressed within bounds, then sliced.

A chunk of a hacaudit log holds Schema, Channel and Message records (MCAP spec,
"Chunk"). mcap's readers turn each message into a record object through a stream
reader, which costs three times what the whole decode costs here, so the records of
a decompressed chunk are sliced with ``struct`` (:func:`chunk_items`), and the
reader hands each message's bytes straight to its channel's converter.
:func:`chunk_data` decompresses a chunk (mcap's :class:`~mcap.records.Chunk`, as
mcap's ``StreamReader`` gives it) no larger than :data:`MAX_CHUNK_BYTES` and checks
its size and CRC; :mod:`hacaudit.recording.prefix` uses it as well. :class:`BoundedFile`
keeps every read of a file within the file's size; :data:`BROKEN_RECORD_ERRORS` is what
a cut or damaged record raises, :func:`has_footer` whether a file was finished.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import zstandard
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.records import Chunk

from hacaudit.errors import LogError
from hacaudit.recording.format import (
    MAGIC,
    OP_CHANNEL,
    OP_FOOTER,
    OP_MESSAGE,
    OP_SCHEMA,
    RECORD_HEAD,
)

try:
    import lz4.frame as _lz4_frame
except ImportError:  # lz4 is optional: hacaudit writes zstd by default
    _lz4_frame = None

#: Largest record, and largest decompressed chunk, a log may hold. hacaudit writes
#: 1 MiB chunks; the limit keeps a damaged size field from costing unbounded memory.
MAX_CHUNK_BYTES = 256 * 2**20

#: What a converter returns for a message it leaves out.
SKIP = object()

_OP_MESSAGE = OP_MESSAGE
_OP_SCHEMA = OP_SCHEMA
_OP_CHANNEL = OP_CHANNEL
_unpack_op_len = RECORD_HEAD.unpack_from
_unpack_u16 = struct.Struct("<H").unpack_from
_unpack_u16_u16 = struct.Struct("<HH").unpack_from
_unpack_u32 = struct.Struct("<I").unpack_from
# In a Message record: channel_id u16, sequence u32, log_time u64, publish_time u64, data.
_MESSAGE_DATA_OFFSET = 2 + 4 + 8 + 8


# Footer record: opcode 0x02, u64 length 20, summary_start u64, summary_offset_start u64, crc u32.
_FOOTER_TAIL_SIZE = 1 + 8 + 20 + len(MAGIC)

# What mcap (and the decompressors) raise on a cut or damaged record. A killed writer
# leaves a partial record, which shows up as any of these, even a bare struct.error.
BROKEN_RECORD_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,  # includes mcap's CRCValidationError and UnicodeDecodeError
    EOFError,
    OverflowError,
    zstandard.ZstdError,
    RuntimeError,  # lz4.frame on damaged data
    MemoryError,  # a damaged length that still fits the file but not in memory
)



def has_footer(path: Path) -> bool:
    """Whether the file ends with a Footer record and the closing magic."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        if size < len(MAGIC) + _FOOTER_TAIL_SIZE:
            return False
        f.seek(size - _FOOTER_TAIL_SIZE)
        tail = f.read(_FOOTER_TAIL_SIZE)
    opcode, length = _unpack_op_len(tail, 0)
    return opcode == OP_FOOTER and length == 20 and tail.endswith(MAGIC)


class BrokenChunk(ValueError):
    """A chunk whose data does not decompress to its recorded size or CRC."""


def chunk_data(chunk: Chunk, zstd: zstandard.ZstdDecompressor, path: Any) -> bytes:
    """The decompressed data of ``chunk``, checked against its size and CRC."""
    compression = chunk.compression
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise BrokenChunk(
            f"a chunk declares {chunk.uncompressed_size:,} bytes, over the reader's limit of "
            f"{MAX_CHUNK_BYTES:,} (hacaudit writes 1 MiB chunks)"
        )
    if compression == "zstd":
        buf = zstd.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif compression == "":
        buf = chunk.data
    elif compression == "lz4":
        if _lz4_frame is None:
            raise LogError(f"{path} has lz4 chunks: pip install lz4 to read it")
        buf = _lz4_frame.decompress(chunk.data)
    else:
        raise LogError(f"{path} uses an unknown chunk compression {compression!r}")
    if len(buf) != chunk.uncompressed_size:
        raise BrokenChunk(f"chunk decompressed to {len(buf)} bytes, expected {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(buf) != chunk.uncompressed_crc:
        raise BrokenChunk("chunk CRC mismatch")
    return buf


class BoundedFile:
    """A binary file whose reads never ask for more than the bytes left in it.

    A damaged or hostile file can declare any record or field length (up to 2**64);
    ``file.read(n)`` allocates ``n`` bytes before it reads, so one such length would
    cost unbounded memory (or a MemoryError). Clamped, the read comes back short,
    which mcap reports as a cut record, and memory stays within the file's size.
    """

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self._size = size
        self.size = size  #: the file's size

    def read(self, n: int = -1) -> bytes:
        left = self._size - self._f.tell()
        if n is None or n < 0 or n > left:
            n = max(left, 0)
        return self._f.read(n)

    def tell(self) -> int:
        return self._f.tell()

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return self._f.seek(offset, whence)


def _read_str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = _unpack_u32(buf, pos)
    pos += 4
    return str(buf[pos : pos + n], "utf-8"), pos + n


class Channels:
    """What one read knows of a log's schemas and channels: each channel's converter.

    ``make(schema_name, schema_encoding, topic, message_encoding)`` gives a channel's
    converter (message bytes -> item, or :data:`SKIP`), or ``None`` to skip it.
    """

    def __init__(self, make: Callable[[str, str, str, str], Callable[[bytes], Any] | None], path: Any):
        self.schemas: dict[int, tuple[str, str]] = {}  # id -> (name, encoding)
        self.convs: dict[int, Callable[[bytes], Any] | None] = {}  # channel id -> converter
        self._make = make
        self._path = path

    def add_schema(self, schema_id: int, name: str, encoding: str) -> None:
        self.schemas[schema_id] = (name, encoding)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, encoding: str) -> None:
        name, schema_encoding = self.schemas.get(schema_id, ("", ""))
        self.convs[channel_id] = self._make(name, schema_encoding, topic, encoding)

    def decode_failed(self, exc: Exception, channel_id: int) -> LogError:
        return LogError(f"{self._path}: a message on channel {channel_id} does not decode: {exc}")

    def decode(self, channel_id: int, data: bytes) -> Any:
        """The item of one message (``SKIP`` when its channel is skipped)."""
        conv = self.convs.get(channel_id)
        if conv is None:
            return SKIP
        try:
            return conv(data)
        except (DecodeError, ValueError) as exc:
            raise self.decode_failed(exc, channel_id) from None


def chunk_items(buf: bytes, ch: Channels) -> Iterator[Any]:
    """The items of a decompressed chunk's messages, in order; its Schema and Channel
    records go into ``ch`` as they come."""
    n = len(buf)
    pos = 0
    convs = ch.convs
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
                        raise ch.decode_failed(exc, _unpack_u16(buf, body)[0]) from None
                    if item is not SKIP:
                        yield item
            elif op == _OP_CHANNEL:
                channel_id, schema_id = _unpack_u16_u16(buf, body)
                topic, p = _read_str(buf, body + 4)
                encoding, _ = _read_str(buf, p)
                ch.add_channel(channel_id, schema_id, topic, encoding)
            elif op == _OP_SCHEMA:
                (schema_id,) = _unpack_u16(buf, body)
                name, p = _read_str(buf, body + 2)
                encoding, _ = _read_str(buf, p)
                ch.add_schema(schema_id, name, encoding)
    except (struct.error, UnicodeDecodeError) as exc:
        # The chunk passed its CRC, so this is a writer bug, not a cut file.
        raise LogError(f"{ch._path}: a chunk holds a malformed record: {exc}") from None
    if pos != n:
        raise LogError(f"{ch._path}: a chunk's records overrun its data")


__all__ = ["BROKEN_RECORD_ERRORS", "MAX_CHUNK_BYTES", "SKIP", "BoundedFile", "BrokenChunk", "has_footer", "Channels", "chunk_data", "chunk_items"]
