"""hacaudit view --serve: both served ports listen on loopback unless --bind says otherwise.

The test starts the real command, waits for its "serving" line, and reads the kernel's
table of listening TCP sockets (/proc/net/tcp) for the two ports. Only loopback
addresses are used (127.0.0.1 and, for --bind, 127.0.0.2, also loopback on Linux).
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import invoke, one_line_error
from samples import MOUNTAINCAR

from hacaudit.viz.serve import check_bind, is_loopback, sharing_notice

pytest.importorskip("rerun")
LOG = MOUNTAINCAR / "eval.mcap"
TCP_LISTEN = "0A"


def listening_addresses(port: int) -> set[str]:
    """IPv4 addresses with a socket listening on ``port`` (from /proc/net/tcp)."""
    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, state = fields[1], fields[3]
        hex_ip, hex_port = local.split(":")
        if state == TCP_LISTEN and int(hex_port, 16) == port:
            out.add(socket.inet_ntoa(bytes.fromhex(hex_ip)[::-1]))
    return out


def free_port(addr: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((addr, 0))
        return s.getsockname()[1]


def serve(*extra: str, sigint_ignored: bool = False) -> tuple[subprocess.Popen, list[str]]:
    """Start ``hacaudit view LOG --serve ...`` and return once it says it is serving.

    ``sigint_ignored``: start it as a shell starts a background job, with SIGINT ignored.
    """
    cmd = [sys.executable, "-c", "from hacaudit_cli.main import run; run()",
           "view", str(LOG), "--episodes", "0", "--serve", *extra]
    disposition = signal.SIG_IGN if sigint_ignored else signal.SIG_DFL
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, disposition))
    lines = []
    for line in proc.stdout:  # waits for progress, not for a fixed time
        lines.append(line)
        if line.startswith("serving"):
            return proc, lines
    proc.wait()
    raise AssertionError(f"view --serve ended without serving: {lines} {proc.stderr.read()}")


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str]:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.parametrize("bind", [None, "127.0.0.2"])
def test_served_ports_listen_only_where_asked(bind):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux's /proc/net/tcp")
    grpc, web = free_port(), free_port()
    extra = ["--grpc-port", str(grpc), "--web-port", str(web)] + (["--bind", bind] if bind else [])
    proc, lines = serve(*extra)
    try:
        expected = bind or "127.0.0.1"
        assert listening_addresses(grpc) == {expected}
        assert listening_addresses(web) == {expected}
        said = "".join(lines)
        assert f"rerun+http://{expected}:{grpc}/proxy" in said
        assert f"http://{expected}:{web}/" in said
        # the recording reached the proxy: a client can connect to it
        with socket.create_connection((expected, grpc), timeout=5):
            pass
    finally:
        code, err = stop(proc)
    assert code == 0, err
    assert "warning: sharing" not in err  # loopback is not sharing
    # the server went with the command
    assert listening_addresses(grpc) == set() and listening_addresses(web) == set()


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT while a shell's background job ignores it"])
def test_the_server_stops_with_the_command_however_it_is_stopped(how):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux's /proc/net/tcp")
    grpc, web = free_port(), free_port()
    sig = signal.SIGTERM if how == "SIGTERM" else signal.SIGINT
    proc, _ = serve("--grpc-port", str(grpc), "--web-port", str(web), sigint_ignored=sig == signal.SIGINT)
    try:
        assert listening_addresses(grpc) == {"127.0.0.1"}
    finally:
        code, err = stop(proc, sig)
    assert code == 0, err
    assert listening_addresses(grpc) == set() and listening_addresses(web) == set()


def test_a_taken_port_is_one_line_and_exit_2():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = invoke("view", LOG, "--episodes", "0", "--serve", "--grpc-port", port,
                   "--web-port", free_port())
    assert r.exit_code == 2 and one_line_error(r)
    assert f"port {port}" in r.stderr and "--grpc-port" in r.stderr


def test_bind_needs_serve_and_an_address(tmp_path):
    r = invoke("view", LOG, "--save", tmp_path / "x.rrd", "--bind", "127.0.0.1")
    assert r.exit_code == 2 and one_line_error(r) and "--serve" in r.stderr
    r = invoke("view", LOG, "--serve", "--bind", "localhost:80")
    assert r.exit_code == 2 and one_line_error(r) and "not an IP address" in r.stderr
    assert not (tmp_path / "x.rrd").exists()


def test_sharing_is_said_in_one_line_for_other_addresses():
    assert sharing_notice("127.0.0.1") is None and sharing_notice("::1") is None
    for addr in ("0.0.0.0", "::", "192.168.1.20"):
        note = sharing_notice(check_bind(addr))
        assert note and "\n" not in note and "anyone" in note
    assert "every interface" in sharing_notice("0.0.0.0")
    assert is_loopback("127.0.0.2") and not is_loopback("10.0.0.1")
