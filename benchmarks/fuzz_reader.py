"""Coverage-guided fuzzing of the log reader with atheris, for a fixed time.

    pip install atheris
    python benchmarks/fuzz_reader.py                 # 60 s
    python benchmarks/fuzz_reader.py --seconds 600 --keep-crashes crashes/

The target opens each input as a log with :class:`hacaudit.recording.LogReader`
and decodes every event. Any outcome but events or a ``LogError`` (another
exception, a hang past ``--timeout`` s, more than ``--rss-mb`` of memory) is a
finding: libFuzzer stops and writes the input. The seeds are real logs written
here (zstd, and uncompressed with the chunk CRCs zeroed, so that mutations get
past the CRC into the record parsing).

Prints the executions, their rate, the coverage reached and the findings (0
expected), and exits 1 if there was one.
"""

from __future__ import annotations

import argparse
import os
import re
import struct
import subprocess
import sys
import tempfile
from pathlib import Path


def target() -> None:
    """The fuzzing process (run as ``fuzz_reader.py --target CORPUS...``)."""
    import atheris

    with atheris.instrument_imports(include=["hacaudit", "mcap"]):
        from hacaudit.errors import LogError
        from hacaudit.recording import LogReader

    fd, scratch = tempfile.mkstemp(suffix=".mcap")
    os.close(fd)

    def one_input(data: bytes) -> None:
        with open(scratch, "wb") as f:
            f.write(data)
        try:
            for _ in LogReader(scratch).events():
                pass
        except LogError:
            pass

    atheris.Setup([a for a in sys.argv if a != "--target"], one_input)
    atheris.Fuzz()


def write_seeds(folder: Path) -> list[Path]:
    """Small real logs: the start of a training run and of an evaluation (zstd), and the
    training run's start uncompressed with its chunk CRCs zeroed."""
    from hacaudit import runs
    from hacaudit.config import EvalConfig, PlanConfig, TrainConfig
    from hacaudit.recording import LogReader, McapRecorder

    cfg = TrainConfig(seed=0, max_env_steps=120, eval=EvalConfig(episodes=1, every_episodes=1000),
                      plan=PlanConfig(every_train_steps=40))
    runs.train(cfg, folder / "run", final_eval=False, warn=None)
    runs.evaluate_checkpoint(folder / "run" / "checkpoint.pt", folder / "run" / "eval.mcap", episodes=1)
    seeds = []
    for name, source, compression in (("train", "train.mcap", "zstd"), ("eval", "eval.mcap", "zstd"),
                                      ("plain", "train.mcap", "none")):
        events = list(LogReader(folder / "run" / source).events())
        path = folder / f"{name}.mcap"
        with McapRecorder(path, compression=compression, chunk_size=2048) as rec:
            for e in events[:40]:
                rec.emit(e)
        seeds.append(path)
    data = bytearray(seeds[-1].read_bytes())
    pos = 8
    while pos + 9 <= len(data) - 8:  # zero every chunk's uncompressed CRC
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x06:
            struct.pack_into("<I", data, pos + 9 + 24, 0)
        pos += 9 + length
    seeds[-1].write_bytes(bytes(data))
    return seeds


def main() -> None:
    if "--target" in sys.argv:
        target()
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=int, default=60)
    ap.add_argument("--timeout", type=int, default=10, help="seconds one input may take")
    ap.add_argument("--rss-mb", type=int, default=2048, help="memory one process may use")
    ap.add_argument("--keep-crashes", type=Path, default=None)
    args = ap.parse_args()
    try:
        import atheris  # noqa: F401
    except ImportError:
        sys.exit("fuzz_reader needs atheris: pip install atheris")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        seeds = write_seeds(tmp)
        corpus = tmp / "corpus"
        corpus.mkdir()
        for i, s in enumerate(seeds):
            (corpus / f"seed{i}").write_bytes(s.read_bytes())
        crashes = args.keep_crashes or tmp / "crashes"
        crashes.mkdir(parents=True, exist_ok=True)
        max_len = max(s.stat().st_size for s in seeds) * 2
        print(f"seeds: {', '.join(f'{s.name} {s.stat().st_size:,} B' for s in seeds)}; "
              f"load before {os.getloadavg()[0]:.2f}", flush=True)
        cmd = [sys.executable, __file__, "--target", str(corpus), f"-max_total_time={args.seconds}",
               f"-timeout={args.timeout}", f"-rss_limit_mb={args.rss_mb}", f"-max_len={max_len}",
               f"-artifact_prefix={crashes}/", "-print_final_stats=1"]
        p = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": "0"})
        log = p.stderr
        runs = re.search(r"Done (\d+) runs in (\d+) second", log)
        cov = re.findall(r"cov: (\d+) ft: (\d+)", log)
        findings = sorted(x.name for x in crashes.iterdir())
        if runs:
            n, secs = int(runs.group(1)), int(runs.group(2))
            print(f"executions: {n:,} in {secs} s ({n / max(secs, 1):,.0f}/s)")
        else:
            print("the fuzzer did not finish normally; its last lines:")
            print("\n".join(log.strip().splitlines()[-25:]))
        if cov:
            print(f"coverage: {cov[-1][0]} edges, {cov[-1][1]} features")
        print(f"findings: {len(findings)}{' ' + ', '.join(findings) if findings else ''}; "
              f"load after {os.getloadavg()[0]:.2f}")
        if findings or not runs:
            if findings and args.keep_crashes is None:
                print("(rerun with --keep-crashes DIR to keep the inputs)")
            sys.exit(1)


if __name__ == "__main__":
    main()
