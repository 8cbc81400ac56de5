"""Hostile and broken logs: the reader, ``report``, ``check`` and ``view`` never hang, never
print a traceback, never use unbounded memory, and either give a result (flagged as
partial wherever it differs from the intact log's) or exit 3 with one line.

The files are mutations of real logs (tests/hostile.py): truncations at many
offsets, bit flips, garbage appended, zeroed ranges, chunks with a wrong CRC or a
huge size, record lengths no file can hold, plus empty files, wrong magic,
another tool's MCAP and unknown schema versions.
"""

from __future__ import annotations

import gc
import json
import subprocess
import sys
import time
from pathlib import Path

import hostile
import pytest
from hacaudit_cli.main import app
from typer.testing import CliRunner

from hacaudit.errors import LogError
from hacaudit.recording import LogReader, McapRecorder

runner = CliRunner()
#: A hostile file may cost a command at most this many times the CPU time that the same
#: command takes on the intact logs, measured first in the same run (so the bound follows
#: the machine's speed; CPU time, not wall time, so other load does not count). The garbage
#: collector is paused while a command is timed: a full collection costs in proportion to the
#: whole test process's heap (after hundreds of tests, up to a second), not to the command.
CPU_FACTOR = 20.0
COUNTS: dict[str, int] = {}
BUDGET: dict[str, float] = {}  # command -> CPU seconds allowed on one file


@pytest.fixture(scope="module")
def logs(short_run) -> dict[str, bytes]:
    """The real logs of the session's short run (tests/conftest.py)."""
    out = short_run.outcome
    return {"train": out.train_log.read_bytes(), "eval": out.eval_log.read_bytes()}


@pytest.fixture(scope="module", autouse=True)
def cpu_budget(logs, tmp_path_factory) -> None:
    """Each command's CPU time on the intact logs (the larger, best of two), times CPU_FACTOR.

    The refusal path is run once first, untimed, so that its one-time imports are not charged
    to the first hostile file."""
    folder = tmp_path_factory.mktemp("intact")
    junk = folder / "junk.mcap"
    junk.write_bytes(b"not a log")
    for args in commands(junk).values():
        runner.invoke(app, args)
    for kind, data in logs.items():
        path = folder / f"{kind}.mcap"
        path.write_bytes(data)
        for cmd, args in commands(path).items():
            best = min(cpu_seconds(args)[1] for _ in range(2))
            BUDGET[cmd] = max(BUDGET.get(cmd, 0.0), best * CPU_FACTOR)


def commands(path: Path) -> dict[str, list[str]]:
    return {"report": ["report", str(path), "--format", "json"],
            "check": ["check", str(path), "--min-reach-rate", "0.1", "--format", "json"],
            "view": ["view", str(path), "--save", str(path.with_suffix(".rrd")), "--overwrite"]}


def cpu_seconds(args: list[str]):
    gc.disable()
    try:
        t0 = time.process_time()
        r = runner.invoke(app, args)
        return r, time.process_time() - t0
    finally:
        gc.enable()


def invoke(*args: str):
    r, cpu = cpu_seconds(list(args))
    assert cpu <= BUDGET[args[0]], (f"{args} took {cpu:.2f} s of CPU, over {CPU_FACTOR:g} times the "
                                    f"intact logs' ({BUDGET[args[0]] / CPU_FACTOR:.3f} s)")
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    return r


def one_line_error(output: str) -> bool:
    lines = [ln for ln in output.strip().splitlines() if not ln.startswith("warning:")]
    return len(lines) == 1 and lines[0].startswith("error:")


def summary(doc: dict, path: Path) -> dict:
    """A report's figures, with the file's folder left out of every field that names it."""
    return json.loads(json.dumps(doc).replace(str(path.parent), "DIR"))


def check_file(path: Path, intact: dict | None, view: bool) -> str:
    """Run the reader, report, check (and view) on one file; return how it came out."""
    # The reader: an event stream or a LogError, nothing else.
    try:
        reader = LogReader(path)
        for _ in reader.events():
            pass
        read_ok = True
    except LogError:
        read_ok = False
    cmds = commands(path)
    r = invoke(*cmds["report"])
    assert r.exit_code in (0, 3), r.output
    if r.exit_code == 3:
        assert one_line_error(r.stderr if r.stderr_bytes else r.output), r.output
        outcome = "refused"
    else:
        assert read_ok
        doc = json.loads(r.stdout)
        if doc["meta"]["truncated"]:
            outcome = "partial"
        else:
            # Not flagged: then it must be exactly the intact log's report.
            assert intact is not None and summary(doc, path) == intact, "an unflagged report differs from the intact log's"
            outcome = "intact"
    c = invoke(*cmds["check"])
    assert c.exit_code in (0, 1, 3), c.output
    assert (c.exit_code == 3) == (outcome == "refused")
    if view:
        v = invoke(*cmds["view"])
        assert v.exit_code in (0, 3), v.output
        assert (v.exit_code == 3) == (outcome == "refused")

    return outcome


@pytest.mark.parametrize("kind", ["train", "eval"])
@pytest.mark.slow
def test_mutated_logs(logs, kind, tmp_path):
    data = logs[kind]
    (tmp_path / "intact").mkdir()
    (tmp_path / "mutated").mkdir()
    base = tmp_path / "intact" / "log.mcap"
    base.write_bytes(data)
    intact = summary(json.loads(invoke("report", str(base), "--format", "json").stdout), base)
    outcomes: dict[str, int] = {}
    mutations = hostile.all_mutations(data, seed=7 if kind == "train" else 8)
    for i, (name, blob) in enumerate(mutations):
        path = tmp_path / "mutated" / "log.mcap"
        path.write_bytes(blob)
        try:
            outcome = check_file(path, intact, view=i % 4 == 0)
        except AssertionError as e:
            raise AssertionError(f"{kind} mutation {name}: {e}") from None
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
        path.unlink()
    COUNTS[kind] = len(mutations)
    # Every kind of outcome occurs, so the suite exercises each path.
    assert set(outcomes) == {"refused", "partial", "intact"}, outcomes
    print(f"{kind}: {len(mutations)} mutated files: {outcomes}")


def test_foreign_files_are_refused_in_one_line(tmp_path):
    import random

    files = hostile.foreign_files(random.Random(3))
    for name, blob in files:
        path = tmp_path / f"{name}.mcap"
        path.write_bytes(blob)
        assert check_file(path, None, view=True) == "refused", name
    COUNTS["foreign"] = len(files)


@pytest.mark.parametrize("version, readable", [("2.0", False), ("0.9", False), ("abc", False),
                                               ("", False), ("1.9", True)])
def test_schema_versions(logs, tmp_path, monkeypatch, version, readable):
    """Another major version is refused in one line; a newer minor version is read."""
    import hacaudit.recording.writer as writer

    src = tmp_path / "src.mcap"
    src.write_bytes(logs["eval"])
    events = list(LogReader(src).events())
    monkeypatch.setattr(writer, "SCHEMA_VERSION", version)
    path = tmp_path / "v.mcap"
    with McapRecorder(path) as rec:
        for e in events:
            rec.emit(e)
    outcome = check_file(path, None, view=False) if not readable else None
    if readable:
        r = invoke("report", str(path), "--format", "json")
        assert r.exit_code == 0 and json.loads(r.stdout)["meta"]["schema_version"] == version
    else:
        assert outcome == "refused"


HUGE = ["rec1-len18446744073709551615", "rec2-len1099511627776", "rec1-len2147483648", "rec3-len2147483648",
        "chunk0-size", "chunk0-compression-len", "chunk0-records-len2147483648", "chunk1-records-len2147483648",
        "tail-huge-record"]


@pytest.mark.slow
def test_huge_lengths_stay_within_bounded_memory(logs, tmp_path):
    """Lengths of 2**31..2**64 in a record or a chunk: ``hacaudit report`` stays under 1 GiB of
    address space and either reports (flagged as truncated) or exits 3."""
    by_name = dict(hostile.all_mutations(logs["train"], seed=7))
    code = (
        "import resource, runpy, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))\n"
        "sys.argv = ['hacaudit', 'report', sys.argv[1], '--format', 'json']\n"
        "runpy.run_module('hacaudit_cli.main', run_name='__main__')\n"
    )
    for name in HUGE:
        path = tmp_path / f"{name}.mcap"
        path.write_bytes(by_name[name])
        p = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
        assert p.returncode in (0, 3), f"{name}: {p.stderr[-500:]}"
        assert "Traceback" not in p.stderr and "MemoryError" not in p.stderr, p.stderr[-500:]
        if p.returncode == 0:
            assert json.loads(p.stdout)["meta"]["truncated"], name
    # The limit is real: a plain 2 GiB allocation fails under it.
    p = subprocess.run([sys.executable, "-c", "import resource\n"
                        "resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))\n"
                        "b = bytearray(2 << 30)"], capture_output=True, text=True)
    assert p.returncode != 0 and "MemoryError" in p.stderr
