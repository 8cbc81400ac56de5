"""Mutated and hostile log files, made from real hacaudit logs (for tests/test_hostile_logs.py).

Each maker returns ``(name, bytes)`` pairs; all are deterministic for a seed.
MCAP records are ``opcode u8, length u64, body``; a chunk's body starts with
start time u64, end time u64, uncompressed size u64, uncompressed CRC u32.
"""

from __future__ import annotations

import random
import struct

from mcap.writer import Writer

MAGIC = b"\x89MCAP0\r\n"
OP_CHUNK = 0x06


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of every top-level record of a well-formed MCAP file."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data) - len(MAGIC):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length))
        pos += 9 + length
    return out


def truncations(data: bytes, rng: random.Random, n: int) -> list[tuple[str, bytes]]:
    fixed = [0, 1, 7, 8, 9, 17, 30, len(data) - 1, len(data) - 8, len(data) - 9]
    cuts = sorted(set(fixed + [rng.randrange(len(data)) for _ in range(n - len(fixed))]))
    return [(f"cut@{c}", data[:c]) for c in cuts]


def bit_flips(data: bytes, rng: random.Random, n: int) -> list[tuple[str, bytes]]:
    out = []
    for i in range(n):
        b = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            pos = rng.randrange(len(b))
            b[pos] ^= 1 << rng.randrange(8)
        out.append((f"flip{i}", bytes(b)))
    return out


def garbage_appended(data: bytes, rng: random.Random, n: int) -> list[tuple[str, bytes]]:
    out = [(f"tail{i}", data + rng.randbytes(rng.randint(1, 5000))) for i in range(n)]
    # a record header that claims 2**62 bytes, then nothing
    out.append(("tail-huge-record", data + struct.pack("<BQ", OP_CHUNK, 2**62)))
    return out


def zeroed_ranges(data: bytes, rng: random.Random, n: int) -> list[tuple[str, bytes]]:
    out = []
    for i in range(n):
        b = bytearray(data)
        start = rng.randrange(len(b))
        end = min(len(b), start + rng.randint(1, 4096))
        b[start:end] = bytes(end - start)
        out.append((f"zeros{i}", bytes(b)))
    return out


def chunk_mutations(data: bytes, limit: int = 8) -> list[tuple[str, bytes]]:
    """Per chunk: a wrong CRC, a huge uncompressed size, a huge record length."""
    out = []
    chunks = [r for r in records(data) if r[1] == OP_CHUNK][:limit]
    for k, (pos, _, _) in enumerate(chunks):
        body = pos + 9
        crc_at, size_at = body + 24, body + 16
        b = bytearray(data)
        (crc,) = struct.unpack_from("<I", b, crc_at)
        struct.pack_into("<I", b, crc_at, crc ^ 0x5A5A5A5A)
        out.append((f"chunk{k}-crc", bytes(b)))
        b = bytearray(data)
        struct.pack_into("<Q", b, size_at, 2**62)
        out.append((f"chunk{k}-size", bytes(b)))
        # the length prefixes inside the chunk: its compression string and its records
        comp_at = body + 28
        (comp_len,) = struct.unpack_from("<I", data, comp_at)
        b = bytearray(data)
        struct.pack_into("<I", b, comp_at, 2**32 - 1)
        out.append((f"chunk{k}-compression-len", bytes(b)))
        for huge in (2**31, 2**40):
            b = bytearray(data)
            struct.pack_into("<Q", b, comp_at + 4 + comp_len, huge)
            out.append((f"chunk{k}-records-len{huge}", bytes(b)))
    return out


def record_lengths(data: bytes, limit: int = 12) -> list[tuple[str, bytes]]:
    """The length field of each of the first records set to values no file can hold."""
    out = []
    for k, (pos, _, _) in enumerate(records(data)[:limit]):
        for huge in (2**64 - 1, 2**40, 2**31, 2 * len(data)):
            b = bytearray(data)
            struct.pack_into("<Q", b, pos + 1, huge)
            out.append((f"rec{k}-len{huge}", bytes(b)))
    return out


def foreign_files(rng: random.Random) -> list[tuple[str, bytes]]:
    """Files that are not hacaudit logs at all."""
    import io

    def mcap(build) -> bytes:
        buf = io.BytesIO()
        w = Writer(buf)
        w.start(profile="ros2", library="another-tool 1.0")
        build(w)
        w.finish()
        return buf.getvalue()

    def json_channel(w):
        sid = w.register_schema(name="Pose", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/pose", message_encoding="json", schema_id=sid)
        for i in range(100):
            w.add_message(cid, log_time=i, data=b'{"x": %d}' % i, publish_time=i)

    def metadata_only(w):
        w.add_metadata("hacaudit", {"schema_version": "1.1", "kind": "eval"})

    def lookalike(w):
        # hacaudit's metadata and topic names, but messages that are not its protobuf
        w.add_metadata("hacaudit", {"schema_version": "1.1", "kind": "eval"})
        sid = w.register_schema(name="hacaudit.v1.RunStarted", encoding="protobuf", data=b"\x00\x01")
        cid = w.register_channel(topic="/run/started", message_encoding="protobuf", schema_id=sid)
        w.add_message(cid, log_time=0, data=rng.randbytes(64), publish_time=0)

    return [
        ("empty", b""),
        ("magic-only", MAGIC),
        ("wrong-magic", b"\x89MCAP1\r\n" + rng.randbytes(2000)),
        ("text", b"step,reward\n0,1.0\n" * 50),
        ("random", rng.randbytes(4096)),
        ("magic-then-garbage", MAGIC + rng.randbytes(4096)),
        ("other-tool-json", mcap(json_channel)),
        ("other-tool-metadata-only", mcap(metadata_only)),
        ("lookalike-protobuf", mcap(lookalike)),
    ]


def all_mutations(data: bytes, seed: int, per_kind: int = 40) -> list[tuple[str, bytes]]:
    rng = random.Random(seed)
    return [
        *truncations(data, rng, per_kind),
        *bit_flips(data, rng, per_kind),
        *garbage_appended(data, rng, per_kind // 4),
        *zeroed_ranges(data, rng, per_kind // 4),
        *chunk_mutations(data),
        *record_lengths(data),
    ]
