"""A live event sink: stream a running evaluation (or training) into Rerun.

:class:`RerunSink` is an :class:`~hacaudit.events.EventSink`. It gathers events with
the same :class:`~hacaudit.viz.collect.Collector` as :func:`~hacaudit.viz.convert_log`
and sends them with ``send_columns`` at the end of every episode (and at ``close``),
so the viewer shows each episode as soon as it ends, drawn exactly as
``hacaudit view`` draws it from the log.
"""

from __future__ import annotations

import ipaddress
import re
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hacaudit.errors import ConfigError, HacauditError
from hacaudit.events import EpisodeSummary, EvalResult, Event, RunStarted
from hacaudit.viz.collect import Collector
from hacaudit.viz.convert import blueprint_for, import_rerun, new_recording
from hacaudit.viz.scenes import scene_for
from hacaudit.viz.send import Sender

#: How long a viewer's address may take to accept a connection before it counts as absent.
CONNECT_TIMEOUT_S = 5.0
#: How long the data sent may take to reach a viewer (rerun-sdk gives up on a viewer that
#: went away within seconds; this bounds a viewer that stalls).
FLUSH_TIMEOUT_S = 120.0


class ViewerUnreachable(HacauditError):
    """No viewer takes the recording: nothing listens at its address, or it stopped taking data."""


def flush_to_viewer(rec: Any, where: str, timeout_s: float = FLUSH_TIMEOUT_S) -> None:
    """``rec.flush`` with a bound: a :class:`ViewerUnreachable` naming ``where`` when the
    data does not reach the viewer (rerun-sdk's own flush waits for ever)."""
    try:
        rec.flush(timeout_sec=timeout_s)
    except RuntimeError as e:
        raise ViewerUnreachable(f"the recording did not reach {where}: {e}") from None


def _stderr(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


class RerunSink:
    """Streams events into a Rerun recording, one batch per episode.

    :param connect: how to give the recording its sink, called with the new
        ``rr.RecordingStream`` and the blueprint once ``RunStarted`` arrives, e.g.
        ``lambda rec, bp: rec.spawn(default_blueprint=bp)``. See :func:`target_sink`.
    :param rec: alternatively, a recording stream whose sink is set already (the
        blueprint is then sent into it).
    :param warn: where one-line warnings go (default: stderr).
    """

    def __init__(self, connect: Callable[[Any, Any], None] | None = None, *, rec: Any = None,
                 warn: Callable[[str], None] = _stderr) -> None:
        if (connect is None) == (rec is None):
            raise ValueError("give RerunSink either connect or rec")
        import_rerun()
        self._connect = connect
        self._owns_rec = rec is None
        self.rec = rec
        self._warn = warn
        self._collector: Collector | None = None
        self._sender: Sender | None = None
        self.episodes = 0

    def emit(self, event: Event) -> None:
        if self._collector is None:
            if isinstance(event, RunStarted):
                self._start(event)
            return
        self._collector.add_event(event)
        if isinstance(event, (EpisodeSummary, EvalResult)):
            self.episodes += isinstance(event, EpisodeSummary)
            self._flush()

    def _start(self, meta: RunStarted) -> None:
        scene, why = scene_for(meta.env_id, tuple(meta.goal_dims), meta.goal_space)
        if why:
            self._warn(why)
        bp = blueprint_for(scene)
        if self.rec is None:
            self.rec = new_recording(meta, extra="live")
            self._connect(self.rec, bp)
        else:
            self.rec.send_blueprint(bp, make_active=True, make_default=True)
        self.rec.send_recording_name(f"{meta.kind} {meta.env_id} (live)")
        self._sender = Sender(self.rec, scene, tuple(meta.goal_dims), meta.thresholds)
        self._sender.send_static(meta, None)
        self._collector = Collector(meta.goal_dims)

    def _flush(self) -> None:
        if self._collector is None or self._sender is None:
            return
        cols = self._collector.take()
        if not cols.is_empty():
            self._sender.send(cols)

    def close(self) -> None:
        if self._collector is not None:
            self._flush()
        if self.rec is not None:
            flush_to_viewer(self.rec, "its Rerun sink")
            if self._owns_rec:
                self.rec.disconnect()  # a file gets its footer; a viewer keeps what it got


def target_sink(target: str) -> Callable[[Any, Any], None]:
    """The ``connect`` of :class:`RerunSink` for a ``--rerun`` target.

    ``spawn``: start a viewer on loopback (:func:`~hacaudit.viz.serve.spawn_viewer`, when
    the recording starts); a path ending in ``.rrd``: save to that file; anything else:
    the address of a running viewer, ``HOST:PORT`` or a ``rerun+http://HOST:PORT/proxy``
    URL (checked at once: a :class:`~hacaudit.errors.ConfigError` for one that is not an
    address). A server for viewers to connect to is ``hacaudit view --serve``'s.
    """
    t = target.strip()
    if t == "spawn":
        def spawn(rec: Any, bp: Any) -> None:
            from hacaudit.viz.serve import spawn_viewer

            rec.connect_grpc(spawn_viewer().grpc_url, default_blueprint=bp)
        return spawn
    if t.endswith(".rrd"):
        return lambda rec, bp: rec.save(t, default_blueprint=bp)
    url = grpc_url(t)
    return lambda rec, bp: rec.connect_grpc(url, default_blueprint=bp)


@dataclass(frozen=True)
class Endpoint:
    """A viewer's gRPC address: its host and port, and the URL rerun-sdk takes."""

    host: str  #: as written, without the brackets of an IPv6 address
    port: int
    url: str


_SCHEMES = {"rerun": 9876, "rerun+http": 9876, "rerun+https": 443}
_HOSTNAME = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?$")
_ADDRESS_HELP = "give HOST:PORT (e.g. 127.0.0.1:9876), a port, or rerun+http://HOST:PORT/proxy"


def parse_endpoint(addr: str) -> Endpoint:
    """``HOST:PORT``, a bare port (on 127.0.0.1) or a ``rerun+http(s)://HOST:PORT/proxy``
    URL as an :class:`Endpoint`; a :class:`~hacaudit.errors.ConfigError` saying what is
    wrong with anything else.

    >>> parse_endpoint("9876").url, parse_endpoint("[::1]:9000").url
    ('rerun+http://127.0.0.1:9876/proxy', 'rerun+http://[::1]:9000/proxy')
    """
    a = addr.strip()
    if "://" in a:
        return _parse_url(addr, a)
    if a.isascii() and a.isdigit():
        return _endpoint(addr, "127.0.0.1", a, "rerun+http")
    host, colon, port = a.rpartition(":")
    if not colon or not host:
        raise ConfigError(f"viewer address {addr!r} is not HOST:PORT: {_ADDRESS_HELP}")
    return _endpoint(addr, host, port, "rerun+http")


def _parse_url(addr: str, a: str) -> Endpoint:
    scheme, _, rest = a.partition("://")
    if scheme not in _SCHEMES:
        raise ConfigError(f"viewer URL {addr!r}: the scheme must be rerun, rerun+http or rerun+https")
    netloc, slash, path = rest.partition("/")
    if slash + path != "/proxy":
        raise ConfigError(f"viewer URL {addr!r} must end in /proxy: {_ADDRESS_HELP}")
    if netloc.startswith("[") and netloc.endswith("]") or ":" not in netloc.rsplit("]", 1)[-1]:
        return _endpoint(addr, netloc, str(_SCHEMES[scheme]), scheme)
    host, _, port = netloc.rpartition(":")
    return _endpoint(addr, host, port, scheme)


def _endpoint(addr: str, host: str, port: str, scheme: str) -> Endpoint:
    """The endpoint of a host as written (``[v6]`` or a name or IPv4) and a port as text."""
    if not (port.isascii() and port.isdigit()) or not 1 <= int(port) <= 65535:
        raise ConfigError(f"viewer address {addr!r}: the port must be a number from 1 to 65535")
    bracketed = host.startswith("[") and host.endswith("]")
    bare = host[1:-1] if bracketed else host
    if bracketed or ":" in bare:
        try:
            ipaddress.IPv6Address(bare)
        except ValueError:
            raise ConfigError(f"viewer address {addr!r}: {host!r} is not an IPv6 address") from None
        return Endpoint(bare, int(port), f"{scheme}://[{bare}]:{int(port)}/proxy")
    if not _HOSTNAME.match(bare):
        raise ConfigError(f"viewer address {addr!r}: {host!r} is not a host name or IP address")
    return Endpoint(bare, int(port), f"{scheme}://{bare}:{int(port)}/proxy")


def grpc_url(addr: str) -> str:
    """``HOST:PORT`` (or a bare port, or a viewer URL) as the ``rerun+http://HOST:PORT/proxy``
    URL (see :func:`parse_endpoint`)."""
    return parse_endpoint(addr).url


def check_reachable(endpoint: Endpoint, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """A :class:`ViewerUnreachable` unless something accepts a TCP connection at ``endpoint``
    within ``timeout_s``; rerun-sdk itself would keep trying, and its flush wait for ever."""
    try:
        with socket.create_connection((endpoint.host, endpoint.port), timeout=timeout_s):
            return
    except OSError as e:
        why = "timed out" if isinstance(e, TimeoutError) else (e.strerror or str(e)).lower()
        raise ViewerUnreachable(f"no Rerun viewer at {endpoint.host}:{endpoint.port} ({why})") from None
