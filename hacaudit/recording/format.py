"""The MCAP format facts of a hacaudit log, declared once.

The reader, the writer, the prefix copier and the episode index all import these
from here, so none of them imports another for a constant:

* the file's magic bytes and the MCAP record opcodes hacaudit reads by hand;
* the names of hacaudit's metadata records and what the ``hacaudit`` one holds;
* the step clock (:data:`STEP_NS`): an event's log time is its env step times 1 ms;
* the episode index's encoding (:func:`encode_episode_index`, :func:`decode_episode_index`).

docs/log_format.md gives the same facts for people writing a log without hacaudit.
"""

from __future__ import annotations

import struct

import numpy as np
from mcap.opcode import Opcode

#: The 8 bytes every MCAP file starts and ends with.
MAGIC = b"\x89MCAP0\r\n"

#: MCAP record opcodes (the spec's; mcap's :class:`~mcap.opcode.Opcode` has the same values).
OP_HEADER = int(Opcode.HEADER)
OP_FOOTER = int(Opcode.FOOTER)
OP_SCHEMA = int(Opcode.SCHEMA)
OP_CHANNEL = int(Opcode.CHANNEL)
OP_MESSAGE = int(Opcode.MESSAGE)
OP_CHUNK = int(Opcode.CHUNK)
OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
OP_METADATA = int(Opcode.METADATA)

#: A record's head: opcode (u8) and body length (u64), little-endian.
RECORD_HEAD = struct.Struct("<BQ")

#: Nanoseconds of MCAP log time per env step: one env step is 1 ms on the step clock.
STEP_NS = 1_000_000

#: Name of the MCAP metadata record every hacaudit log holds before its first chunk:
#: ``{"schema_version": "1.6", "kind": "train" | "eval"}``. A reader requires it.
METADATA_NAME = "hacaudit"

#: Name of the metadata record of each resume of a training run (``hacaudit train --resume``).
RESUMED_METADATA = "hacaudit.resumed"

#: Name of the metadata record holding the episode index, written when the log is closed:
#: ``{"version": "1", "episodes": "0,1,...", "first_ns": "...", "last_ns": "..."}``,
#: comma-separated integers: each episode's number and the first and last log time
#: of the messages written since the previous episode's summary, its summary included.
EPISODES_METADATA = "hacaudit.episodes"

#: The version of the episode index's encoding that this code writes and reads.
EPISODES_INDEX_VERSION = "1"


def step_time(step: int) -> int:
    """The MCAP log time (ns) of an event at env step ``step``."""
    return int(step) * STEP_NS


def encode_episode_index(episodes: list[int], first_ns: list[int], last_ns: list[int]) -> dict[str, str]:
    """The :data:`EPISODES_METADATA` record's data for these episodes and their time spans."""
    def join(v: list[int]) -> str:
        return ",".join(map(str, v))

    return {"version": EPISODES_INDEX_VERSION, "episodes": join(episodes), "first_ns": join(first_ns),
            "last_ns": join(last_ns)}


def decode_episode_index(data: dict[str, str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(episodes, first_ns, last_ns)`` of an :data:`EPISODES_METADATA` record's data, or
    ``None`` for another version or lists of different lengths (the log is then read whole)."""
    if data.get("version") != EPISODES_INDEX_VERSION:
        return None

    def ints(text: str) -> np.ndarray:
        return np.array(text.split(",") if text else [], dtype=np.int64)

    try:
        eps, lo, hi = (ints(data.get(k, "")) for k in ("episodes", "first_ns", "last_ns"))
    except ValueError:
        return None
    if not (len(eps) == len(lo) == len(hi)):
        return None
    return eps, lo, hi


__all__ = [
    "EPISODES_INDEX_VERSION",
    "EPISODES_METADATA",
    "MAGIC",
    "METADATA_NAME",
    "OP_CHANNEL",
    "OP_CHUNK",
    "OP_FOOTER",
    "OP_HEADER",
    "OP_MESSAGE",
    "OP_MESSAGE_INDEX",
    "OP_METADATA",
    "OP_SCHEMA",
    "RECORD_HEAD",
    "RESUMED_METADATA",
    "STEP_NS",
    "decode_episode_index",
    "encode_episode_index",
    "step_time",
]
