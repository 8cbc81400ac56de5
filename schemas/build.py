"""Regenerate ``hacaudit.binpb`` from ``hacaudit.proto`` (a dev tool).

Usage::

    pip install grpcio-tools      # dev only; not a runtime dependency
    python schemas/build.py       # rewrites schemas/hacaudit.binpb
    python schemas/build.py --check   # exit 1 if the .binpb is stale

The output is protoc's ``--descriptor_set_out`` with ``--include_imports`` and
without source info, so it is deterministic for a given protoc and ``.proto``;
``tests/test_recording.py`` regenerates it and compares byte for byte.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

SCHEMA_DIR = Path(__file__).resolve().parent
PROTO_NAME = "hacaudit.proto"
OUT_NAME = "hacaudit.binpb"


def compile_descriptor_set(schema_dir: Path = SCHEMA_DIR) -> bytes:
    """Run ``grpc_tools.protoc`` on ``hacaudit.proto`` and return the descriptor set bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / OUT_NAME
        cmd = [
            sys.executable,
            "-m",
            "grpc_tools.protoc",
            f"--proto_path={schema_dir}",
            "--include_imports",
            f"--descriptor_set_out={out}",
            str(schema_dir / PROTO_NAME),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"protoc failed ({proc.returncode}): {proc.stderr.strip()}")
        return out.read_bytes()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="only check that the .binpb is current"
    )
    args = parser.parse_args(argv)
    data = compile_descriptor_set()
    target = SCHEMA_DIR / OUT_NAME
    if args.check:
        if not target.exists() or target.read_bytes() != data:
            print(f"{target} is stale: run python schemas/build.py", file=sys.stderr)
            return 1
        print(f"{target} is current ({len(data)} bytes)")
        return 0
    target.write_bytes(data)
    print(f"wrote {target} ({len(data)} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
