"""The viewers hacaudit starts, each bound to the address you mean (loopback by default).

``hacaudit view --serve``: a gRPC proxy and a web viewer; ``hacaudit view`` (``--spawn``)
and ``eval --rerun spawn``: a native viewer (:func:`spawn_viewer`).

rerun-sdk's ``serve_grpc`` and ``serve_web_viewer`` listen on every interface
(0.0.0.0) and take no bind address, so anyone on the network could watch the
recording or push into its proxy. :func:`start_server` runs the ``rerun``
binary that rerun-sdk ships (``rerun --serve-web --bind ADDR``) as a child
process instead: both of its ports listen on ``ADDR`` only, loopback unless the
caller asks for more. The recording is then sent to that proxy with
``connect_grpc``, and the child holds it for late viewers until it is stopped.

rerun-sdk's ``spawn`` has the same flaw (its viewer listens on 0.0.0.0) and a second
one: a viewer that cannot open a window exits, and the SDK's sender then waits for it
forever. :func:`spawn_viewer` starts ``rerun --bind ADDR --port PORT`` itself and returns
once the viewer listens, or raises as soon as it has stopped; :func:`has_display` lets a
caller refuse before anything starts where no window can open.
"""

from __future__ import annotations

import ipaddress
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from hacaudit.errors import ConfigError, HacauditError

#: Where ``--serve`` listens unless ``--bind`` says otherwise.
DEFAULT_BIND = "127.0.0.1"
_WILDCARDS = frozenset({"0.0.0.0", "::"})
_START_TIMEOUT_S = 60.0
_SPAWN_TIMEOUT_S = 20.0
#: The variables a native window needs on Linux and the BSDs (the viewer's windowing library
#: reads them; without one of them it exits).
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")


class ServeError(HacauditError):
    """The viewer server could not be started."""


def is_loopback(addr: str) -> bool:
    """Whether ``addr`` (an IP address) reaches only this machine."""
    return ipaddress.ip_address(addr).is_loopback


def check_bind(addr: str) -> str:
    """``addr`` as an IP address string, or a :class:`ConfigError` saying what is wrong."""
    try:
        return str(ipaddress.ip_address(addr.strip().strip("[]")))
    except ValueError:
        raise ConfigError(f"bind address {addr!r} is not an IP address (e.g. 127.0.0.1, 0.0.0.0, ::)") \
            from None


def check_port(option: str, port: int) -> int:
    """``port`` if a TCP port (1 to 65535), else a :class:`ConfigError` naming ``option``."""
    if not 1 <= port <= 65535:
        raise ConfigError(f"{option} must be a TCP port from 1 to 65535, not {port}")
    return port


def check_ports(grpc_port: int, web_port: int) -> None:
    """``--serve``'s two ports: each a TCP port, and not the same one."""
    check_port("--grpc-port", grpc_port)
    check_port("--web-port", web_port)
    if grpc_port == web_port:
        raise ConfigError(f"--grpc-port and --web-port must differ (both are {grpc_port})")


def has_display(environ: dict[str, str] | None = None) -> bool:
    """Whether a native viewer window can open: always on macOS and Windows; elsewhere only
    when one of :data:`DISPLAY_VARIABLES` is set."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    env = os.environ if environ is None else environ
    return any(env.get(name) for name in DISPLAY_VARIABLES)


def sharing_notice(addr: str) -> str | None:
    """The one line said when ``addr`` is reachable from other machines, else ``None``."""
    if is_loopback(addr):
        return None
    where = "every interface" if addr in _WILDCARDS else addr
    return (f"sharing on {where}: anyone who can reach this machine can watch the recording "
            "and send data into its proxy")


def rerun_binary() -> str:
    """The ``rerun`` executable that rerun-sdk installs (``RERUN_CLI_PATH`` overrides it).

    Run directly, not through the ``rerun`` Python entry point, which would run it as a
    grandchild that outlives a stop.
    """
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli
    except ImportError:
        raise ServeError("rerun-sdk's viewer binary (rerun_cli) is not installed") from None
    folder = Path(rerun_cli.__file__).parent
    for cand in (folder / "Rerun.app" / "Contents" / "MacOS" / "Rerun", folder / "rerun",
                 folder / "rerun.exe"):
        if cand.exists():
            return str(cand)
    raise ServeError(f"rerun-sdk's viewer binary is missing from {folder}")


def _host_for_url(addr: str) -> str:
    if addr in _WILDCARDS:
        return "127.0.0.1" if addr == "0.0.0.0" else "::1"
    return f"[{addr}]" if ":" in addr else addr


def _port_free(addr: str, port: int) -> bool:
    family = socket.AF_INET6 if ":" in addr else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((addr, port))
        except OSError:
            return False
    return True


def _listening(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host.strip("[]"), port), timeout=0.5):
            return True
    except OSError:
        return False


@dataclass
class ServedViewer:
    """A running ``rerun --serve-web`` child: its URLs, and :meth:`stop`."""

    process: subprocess.Popen
    bind: str
    grpc_url: str  #: where an SDK sends (``connect_grpc``)
    web_url: str  #: the web viewer, already pointed at the proxy

    def wait(self) -> int:
        return self.process.wait()

    def stop(self) -> None:
        """End the child (idempotent)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_server(bind: str = DEFAULT_BIND, grpc_port: int = 9876, web_port: int = 9090) -> ServedViewer:
    """Start the gRPC proxy and web viewer on ``bind`` and return once both listen.

    A port already taken is a :class:`ConfigError` naming it; a child that dies before
    it listens is a :class:`ServeError` with the last line it printed.
    """
    bind = check_bind(bind)
    check_ports(grpc_port, web_port)
    for name, port in (("--grpc-port", grpc_port), ("--web-port", web_port)):
        if not _port_free(bind, port):
            raise ConfigError(f"port {port} on {bind} is taken: pick another with {name}")
    env = dict(os.environ, RERUN_ANALYTICS="0")  # no first-run banner, no usage data
    cmd = [rerun_binary(), "--serve-web", "--bind", bind, "--port", str(grpc_port),
           "--web-viewer-port", str(web_port), "--hide-welcome-screen"]
    log = tempfile.TemporaryFile(mode="w+")  # its log lines, read back only if it fails
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=log, env=env, start_new_session=True)
    host = _host_for_url(bind)
    served = ServedViewer(proc, bind, f"rerun+http://{host}:{grpc_port}/proxy", "")
    served.web_url = f"http://{host}:{web_port}/?url={served.grpc_url}"
    deadline = time.monotonic() + _START_TIMEOUT_S
    while not (_listening(host, grpc_port) and _listening(host, web_port)):
        if proc.poll() is not None:
            last = _last_line(log)
            log.close()
            raise ServeError(f"the Rerun server stopped (exit code {proc.returncode})"
                             + (f": {last}" if last else ""))
        if time.monotonic() > deadline:
            served.stop()
            raise ServeError(f"the Rerun server did not listen on {bind} within {_START_TIMEOUT_S:.0f} s")
        time.sleep(0.05)
    log.close()  # the child keeps its own descriptor of the (unlinked) file
    return served


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _last_line(log) -> str:
    """The last line a child wrote into ``log`` (a temporary file), without colour codes."""
    log.seek(0)
    lines = [_ANSI.sub("", line).strip() for line in log.read().splitlines()]
    lines = [line for line in lines if line]
    return lines[-1] if lines else ""


@dataclass
class SpawnedViewer:
    """A native viewer: where an SDK sends to it, and whether hacaudit started it."""

    grpc_url: str
    process: subprocess.Popen | None  #: None when a viewer was already listening there
    log: object | None = None  #: the child's stderr (a temporary file), for :meth:`why_stopped`

    def why_stopped(self) -> str | None:
        """``None`` while the viewer runs (or was not started here), else why it stopped."""
        if self.process is None or self.process.poll() is None:
            return None
        last = _last_line(self.log) if self.log is not None else ""
        return f"the Rerun viewer stopped (exit code {self.process.returncode})" + (f": {last}" if last else "")


def spawn_viewer(bind: str = DEFAULT_BIND, port: int = 9876,
                 timeout_s: float = _SPAWN_TIMEOUT_S) -> SpawnedViewer:
    """Start a native Rerun viewer listening on ``bind``:``port`` and return once it listens.

    A viewer already listening there is used as it is, as rerun-sdk's ``spawn`` does. The
    new viewer runs in a session of its own, so it stays open when the caller ends. A
    viewer that stops before it listens (no display, no GPU driver) is a
    :class:`ServeError` with the last line it printed; so is one that has not listened
    within ``timeout_s`` (it is stopped first).
    """
    bind = check_bind(bind)
    check_port("the viewer's port", port)
    host = _host_for_url(bind)
    url = f"rerun+http://{host}:{port}/proxy"
    if _listening(host, port):
        return SpawnedViewer(url, None)
    env = dict(os.environ, RERUN_ANALYTICS="0")
    cmd = [rerun_binary(), "--bind", bind, "--port", str(port)]
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=log, env=env, start_new_session=True)
    viewer = SpawnedViewer(url, proc, log)
    deadline = time.monotonic() + timeout_s
    while not _listening(host, port):
        why = viewer.why_stopped()
        if why:
            raise ServeError(why)
        if time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            raise ServeError(f"the Rerun viewer did not listen on {bind}:{port} within {timeout_s:.0f} s")
        time.sleep(0.05)
    return viewer


__all__ = ["DEFAULT_BIND", "DISPLAY_VARIABLES", "ServeError", "ServedViewer", "SpawnedViewer",
           "check_bind", "check_port", "check_ports", "has_display", "is_loopback", "sharing_notice",
           "spawn_viewer", "start_server"]
