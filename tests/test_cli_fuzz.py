"""Hostile values for every command's options, drawn by hypothesis.

Each run is a command with one to three of its options, each given a value from that
option's hostile pool: negative, huge, NaN and infinite numbers, empty strings, unicode,
bad viewer endpoints, ports out of range, folders where a file goes, files that exist,
paths under a file. Whatever comes of it, the rule is the same:

* no traceback, and an exit code the docs give (0 ok, 1 check failed, 2 usage, 3
  unreadable input, 5 an output not written);
* a refusal (2, 3 or 5) is one ``error:`` line on stderr and writes nothing: the folder
  the command runs in is as it was, files and bytes (``check``'s verdict line, on
  stdout, is the one thing a refusal prints besides).

Pools of options whose valid values would start long work (``train``'s budget, ``eval
--episodes``, ``view --serve``'s ports) hold invalid values only, so every run is quick.
The runs are derandomized (the same examples each time); the number tried is printed.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
from cli_helpers import invoke, is_one_line_error
from samples import LUNARLANDER, MOUNTAINCAR

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

EXAMPLES = 200
DOCUMENTED = {0, 1, 2, 3, 5}

NUMBER = ["-1", "-99999999999999999999", "99999999999999999999", "nan", "inf", "-inf", "1e400", "", "ü", "٣"]
SHARE = ["-0.1", "1.5", "nan", "inf", "-inf", "", "ü", "1e400"]
INT_INVALID = ["-1", "0", "nan", "", "ü", "1e400", "3.5", "٣"]
PORT = ["0", "-1", "65536", "99999", "", "ü", "nan"]
ENDPOINT = ["bogus::", ":0", "[::1", "http://", "rerun+http://h:1/nope", "ü:1", "127.0.0.1:99999", "", "serve"]
TEXT = ["", "ü∂\u202e", "日本語", "a" * 300, "\x00", "-", "--help-not"]
EPISODES = ["-1", "x-y", "5-2", "", "ü", "99999999999999999999", "0-99999999999999999999"]
PATHS = ["{dir}", "{existing}", "{under_file}", "{missing}/x/../../", "", "ü/∂.json"]
OUT_REFUSED = ["{dir}", "{existing}", "{under_file}"]  # for outputs of long commands

#: command -> (positional arguments, {option: pool}); {log}, {ckpt}... are files of the folder.
COMMANDS: dict[str, tuple[list[str], dict[str, list[str]]]] = {
    "report": (["{log}"], {"--format": ["yaml", "", "ü", "HTML"], "--out": PATHS, "--episodes": EPISODES,
                           "--probe": ["{missing}", "{dir}", "{existing}", ""]}),
    "check": (["{log}"], {"--min-reach-rate": SHARE, "--confidence": SHARE + ["0", "1"],
                          "--max-drop": ["-1", "nan", "", "ü"], "--baseline": ["{missing}", "{dir}", "{existing}", ""],
                          "--rule": ["", "reach >=", "ü >= 1", "reach >= nan", "reach drop <= -1", "nosuch >= 1"],
                          "--question": ["", "ü", "maybe"], "--junit": ["{dir}", "{under_file}"],
                          "--policy": ["{missing}", "{dir}", "{existing}"]}),
    "compare": (["{log}", "{log2}"], {"--confidence": SHARE + ["0", "1"], "--out": PATHS,
                                      "--format": ["yaml", "", "ü"]}),
    "view": (["{log}"], {"--connect": ENDPOINT, "--episodes": EPISODES, "--save": OUT_REFUSED + ["{missing}/x.txt/"],
                         "--bind": ["ü", "localhost:80", "", "999.1.1.1"]}),
    "view --serve": (["{log}", "--serve"], {"--web-port": PORT, "--grpc-port": PORT,
                                            "--bind": ["ü", "localhost:80", "", "999.1.1.1"]}),
    "explain": (["{ckpt}"], {"--state": ["nan,0", "", "ü", "1e400,0", "5,5", "-0.5", "-0.5,0,0", ","],
                             "--goals": ["0", "-1", "99999999999999999999", "", "ü"]}),
    "eval": (["{ckpt}"], {"--episodes": INT_INVALID, "--rerun": ENDPOINT, "--out": OUT_REFUSED,
                          "--seed-offset": ["-1", "", "ü", "nan"]}),
    "probe": (["{ckpt}", "{log}"], {"--samples": INT_INVALID, "--noise": ["", "nan", "-1", "ü", "0", ",", "inf"],
                                    "--seed": ["-1", "", "ü", "99999999999999999999"], "--out": OUT_REFUSED}),
    "train": ([], {"--seed": NUMBER[:2] + NUMBER[3:] + [str(2**32)], "--steps": INT_INVALID,
                   "--max-wall": ["0", "-1", "nan", "", "ü"], "--threads": INT_INVALID,
                   "--eval-episodes": INT_INVALID, "--env": TEXT + ["NoSuch-v0", "bogus:"],
                   "--set": ["", "ü=1", "hac.H=nan", "hac.H", "=1"], "--config": ["{missing}", "{dir}", "{existing}"]}),
}
#: a command whose drawn options might all be valid is given one that is not, so it ends quickly
ALWAYS = {"train": ["--steps", "-1"], "eval": ["--episodes", "0"], "view --serve": ["--web-port", "0"]}

TRIED: list[tuple[str, int]] = []


def snapshot(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): (hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir")
            for p in sorted(folder.rglob("*"))}


def restore(folder: Path, before: dict[str, str]) -> None:
    """Remove what a run that was allowed to write (exit 0 or 1) added."""
    for name in sorted(set(snapshot(folder)) - set(before), reverse=True):
        p = folder / name
        shutil.rmtree(p) if p.is_dir() else p.unlink()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copy(MOUNTAINCAR / "eval.mcap", root / "log.mcap")
    shutil.copy(MOUNTAINCAR / "checkpoint.pt", root / "checkpoint.pt")
    shutil.copy(LUNARLANDER / "eval.mcap", root / "log2.mcap")
    (root / "a-folder").mkdir()
    (root / "existing.txt").write_text("keep me")
    return root


def runs():
    def options(name):
        _, pool = COMMANDS[name]
        return st.lists(st.sampled_from(sorted(pool)), min_size=1, max_size=3, unique=True).flatmap(
            lambda opts: st.tuples(*[st.sampled_from(pool[o]).map(lambda v, o=o: (o, v)) for o in opts]))
    return st.sampled_from(sorted(COMMANDS)).flatmap(lambda name: st.tuples(st.just(name), options(name)))


def test_hostile_values_never_give_a_traceback(folder, monkeypatch):
    monkeypatch.chdir(folder)
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    where = {"log": "log.mcap", "log2": "log2.mcap", "ckpt": "checkpoint.pt", "dir": "a-folder",
             "existing": "existing.txt", "under_file": "existing.txt/out.json", "missing": "missing"}

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(runs())
    def one(run):
        name, opts = run
        positional, _ = COMMANDS[name]
        args = name.split()[:1] + [a.format(**where) for a in positional]
        for option, value in opts:
            args += [option, value.format(**where)]
        args += ALWAYS.get(name, [])
        before = snapshot(folder)
        r = invoke(*args)
        TRIED.append((name, r.exit_code))
        said = f"hacaudit {' '.join(map(repr, args))}: exit {r.exit_code}\n{r.output}"
        assert r.exception is None or isinstance(r.exception, SystemExit), said
        assert "Traceback" not in r.output, said
        assert r.exit_code in DOCUMENTED, said
        if r.exit_code in (0, 1):
            restore(folder, before)
            return
        assert is_one_line_error(r.stderr), said
        if not (name == "check" and r.stdout.startswith(("FAIL: not checked", "### ❌", '{"schema"'))):
            assert r.stdout == "", said
        assert snapshot(folder) == before, said

    one()
    print(f"\nfuzzed {len(TRIED)} runs: " + ", ".join(
        f"exit {c}: {sum(x == c for _, x in TRIED)}" for c in sorted({c for _, c in TRIED})))
    assert len(TRIED) >= EXAMPLES
    assert {c for _, c in TRIED} >= {2, 3}  # the pools do reach refusals of both kinds
