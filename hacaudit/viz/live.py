"""A live event sink: stream a running evaluation (or training) into Rerun.

:class:`RerunSink` is an :class:`~hacaudit.events.EventSink`. It gathers events with
the same :class:`~hacaudit.viz.collect.Collector` as :func:`~hacaudit.viz.convert_log`
and sends them with ``send_columns`` at the end of every episode (and at ``close``),
so the viewer shows each episode as soon as it ends, drawn exactly as
``hacaudit view`` draws it from the log.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from hacaudit.events import EpisodeSummary, EvalResult, Event, RunStarted
from hacaudit.viz.collect import Collector
from hacaudit.viz.convert import blueprint_for, import_rerun, new_recording
from hacaudit.viz.scenes import scene_for
from hacaudit.viz.send import Sender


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
            self.rec.flush()
            if self._owns_rec:
                self.rec.disconnect()  # a file gets its footer; a viewer keeps what it got


def target_sink(target: str) -> Callable[[Any, Any], None]:
    """The ``connect`` of :class:`RerunSink` for a ``--rerun`` target.

    ``spawn``: start a viewer; a path ending in ``.rrd``: save to that file; ``serve``:
    host a gRPC server for viewers to connect to; anything else: the address of a
    running viewer, ``HOST:PORT`` or a ``rerun+http://HOST:PORT/proxy`` URL.
    """
    t = target.strip()
    if t == "spawn":
        return lambda rec, bp: rec.spawn(default_blueprint=bp)
    if t == "serve":
        def serve(rec: Any, bp: Any) -> None:
            url = rec.serve_grpc(default_blueprint=bp)
            print(f"rerun: serving at {url} (open it with: rerun --connect {url})",
                  file=sys.stderr)
        return serve
    if t.endswith(".rrd"):
        return lambda rec, bp: rec.save(t, default_blueprint=bp)
    url = grpc_url(t)
    return lambda rec, bp: rec.connect_grpc(url, default_blueprint=bp)


def grpc_url(addr: str) -> str:
    """``HOST:PORT`` (or a bare port) as the ``rerun+http://HOST:PORT/proxy`` URL."""
    a = addr.strip()
    if "://" in a:
        return a
    if a.isdigit():
        a = f"127.0.0.1:{a}"
    return f"rerun+http://{a}/proxy"
