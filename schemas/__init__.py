"""hacaudit's protobuf schema, shipped as data.

``hacaudit.proto`` is the readable source; ``hacaudit.binpb`` is its serialized
``google.protobuf.FileDescriptorSet``, which :mod:`hacaudit.recording.schema`
loads at run time and which every MCAP log embeds as its schema data. No
generated ``_pb2.py`` exists on purpose: protoc-generated modules check the
protobuf runtime version, a descriptor set does not.

Regenerate the ``.binpb`` after editing the ``.proto`` with ``python schemas/build.py``.
"""

from __future__ import annotations

from pathlib import Path

#: The folder holding ``hacaudit.proto`` and ``hacaudit.binpb``.
SCHEMA_DIR: Path = Path(__file__).resolve().parent

#: The proto source.
PROTO_PATH: Path = SCHEMA_DIR / "hacaudit.proto"

#: The serialized FileDescriptorSet of :data:`PROTO_PATH`.
DESCRIPTOR_SET_PATH: Path = SCHEMA_DIR / "hacaudit.binpb"


def descriptor_set_bytes() -> bytes:
    """The serialized ``FileDescriptorSet`` of ``hacaudit.proto`` (the ``.binpb`` file)."""
    return DESCRIPTOR_SET_PATH.read_bytes()


__all__ = ["DESCRIPTOR_SET_PATH", "PROTO_PATH", "SCHEMA_DIR", "descriptor_set_bytes"]
