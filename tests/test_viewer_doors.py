"""The viewer never hangs: no display, no viewer at --connect, and where a viewer listens.

Each test waits for the command to end (a thread joined within the stated bound, or a
child process's own exit), never for a fixed time. A viewer that hacaudit spawns is
replaced by a stand-in (``RERUN_CLI_PATH``): a script that notes its arguments and its
pid, then runs rerun-sdk's own binary as a headless gRPC server (``--serve-grpc``) on
the address it was given, so the test reads where it really listens (/proc/net/tcp).
"""

from __future__ import annotations

import os
import signal
import stat
import sys
import threading
from pathlib import Path

import pytest
from cli_helpers import invoke, one_line_error
from samples import MOUNTAINCAR

pytest.importorskip("rerun")
from test_serve import free_port, listening_addresses  # noqa: E402

LOG = MOUNTAINCAR / "eval.mcap"
CKPT = MOUNTAINCAR / "checkpoint.pt"
CONNECT_BOUND_S = 10.0  # the bound for giving up on a viewer that is not there


def no_display(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)


def invoke_within(bound_s: float, *args):
    """``invoke(*args)`` in a thread; the result, or None when it has not ended within ``bound_s``."""
    box = []
    t = threading.Thread(target=lambda: box.append(invoke(*args)), daemon=True)
    t.start()
    t.join(bound_s)
    return box[0] if box else None


@pytest.mark.parametrize("extra", [[], ["--spawn"]], ids=["default", "--spawn"])
def test_view_without_a_display_says_so_in_one_line(monkeypatch, extra):
    no_display(monkeypatch)
    r = invoke_within(60, "view", LOG, "--episodes", "0", *extra)
    assert r is not None, "view waited for a viewer that cannot open"
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert "display" in r.stderr and "--save" in r.stderr and "--serve" in r.stderr


def test_eval_rerun_spawn_without_a_display_writes_nothing(monkeypatch, tmp_path):
    no_display(monkeypatch)
    out = tmp_path / "eval.mcap"
    r = invoke_within(60, "eval", CKPT, "--episodes", "1", "--out", out, "--rerun", "spawn", "-q")
    assert r is not None
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert "display" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_connect_to_nothing_gives_up_within_the_bound():
    port = free_port()  # closed again: nothing listens there
    r = invoke_within(CONNECT_BOUND_S, "view", LOG, "--episodes", "0", "--connect", f"127.0.0.1:{port}")
    assert r is not None, f"view --connect to nothing did not end within {CONNECT_BOUND_S:.0f} s"
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert f"127.0.0.1:{port}" in r.stderr


def test_eval_rerun_to_nothing_writes_no_log(tmp_path):
    port = free_port()
    out = tmp_path / "eval.mcap"
    r = invoke_within(CONNECT_BOUND_S, "eval", CKPT, "--episodes", "1", "--out", out,
                      "--rerun", f"127.0.0.1:{port}", "-q")
    assert r is not None
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("target", ["bogus::", "127.0.0.1:99999", "rerun+http://h:1/nope", ":9876", "hôst:1"])
def test_a_bad_viewer_address_is_one_line(tmp_path, target):
    r = invoke("view", LOG, "--episodes", "0", "--connect", target)
    assert r.exit_code == 2 and one_line_error(r), r.output
    out = tmp_path / "eval.mcap"
    r = invoke("eval", CKPT, "--episodes", "1", "--out", out, "--rerun", target, "-q")
    assert r.exit_code == 2 and one_line_error(r), r.output
    assert not out.exists()  # and so the next run does not find a partial log in its way


@pytest.mark.parametrize("port", ["99999", "0", "-1"])
def test_serve_ports_out_of_range_are_one_line(port):
    for option in ("--web-port", "--grpc-port"):
        r = invoke("view", LOG, "--episodes", "0", "--serve", option, port)
        assert r.exit_code == 2 and one_line_error(r), r.output
        assert option in r.stderr


# --------------------------------------------------------------------------- spawned viewers
@pytest.fixture
def stand_in_viewer(tmp_path, monkeypatch):
    """RERUN_CLI_PATH pointing at a stand-in viewer; yields the file it writes its argv into."""
    from hacaudit.viz.serve import rerun_binary

    real = rerun_binary()
    noted = tmp_path / "argv.txt"
    script = tmp_path / "rerun-stand-in"
    script.write_text(
        f"#!{sys.executable}\n"
        "import os, sys\n"
        f"open({str(noted)!r}, 'w').write(str(os.getpid()) + '\\n' + '\\n'.join(sys.argv[1:]))\n"
        f"os.execv({real!r}, [{real!r}, '--serve-grpc', *sys.argv[1:]])\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("RERUN_CLI_PATH", str(script))
    monkeypatch.setenv("DISPLAY", ":hacaudit-test")  # a display is said to be there
    yield noted
    if noted.exists():
        pid = int(noted.read_text().splitlines()[0])
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass


@pytest.mark.parametrize("bind", [None, "127.0.0.2"])
def test_a_spawned_viewer_listens_on_loopback_unless_bind_says_otherwise(stand_in_viewer, bind):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux's /proc/net/tcp")
    port = free_port()
    extra = ["--bind", bind] if bind else []
    r = invoke_within(120, "view", LOG, "--episodes", "0", "--grpc-port", port, *extra)
    assert r is not None
    assert r.exit_code == 0, r.output
    expected = bind or "127.0.0.1"
    argv = stand_in_viewer.read_text().splitlines()[1:]
    assert argv[argv.index("--bind") + 1] == expected and argv[argv.index("--port") + 1] == str(port)
    assert listening_addresses(port) == {expected}
    assert f"{expected}:{port}" in r.stdout
