"""``hacaudit view``: a log as a Rerun recording; and the live sink of ``eval --rerun``.

rerun-sdk is imported when a command runs, not with this module; its absence is one
line saying how to install it (exit 2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import typer
from hacaudit_cli.audit_output import check_writable, require_complete_episode
from hacaudit_cli.terminal import EXIT_USAGE, err, exit_codes, fail, out, say


@exit_codes
def view_cmd(
    log: Path = typer.Argument(..., help="A hacaudit log: train.mcap or eval.mcap."),
    save: Path | None = typer.Option(None, "--save", help="Write the recording to this .rrd file (open it later with: rerun OUT.rrd)."),
    spawn: bool = typer.Option(False, "--spawn", help="Open it in a new Rerun viewer (the default)."),
    connect: str | None = typer.Option(None, "--connect", help="Send it to a running viewer: HOST:PORT or rerun+http://HOST:PORT/proxy."),
    serve: bool = typer.Option(False, "--serve", help="Serve it (gRPC and a web viewer) until Ctrl-C."),
    episodes: str | None = typer.Option(None, "--episodes", help="Only these episodes, e.g. 0-4,9."),
    overwrite: bool = typer.Option(False, help="Replace an existing --save file."),
    web_port: int = typer.Option(9090, "--web-port", help="--serve: port of the web viewer."),
    grpc_port: int = typer.Option(9876, "--grpc-port", help="--serve: port of the gRPC proxy; --spawn: port of the new viewer."),
    bind: str | None = typer.Option(None, "--bind", help="--serve or --spawn: the address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 shares it on every interface)."),
) -> None:
    """See a run in the Rerun viewer: the agent's goals and plans against its trajectory.

    At every step: the env drawn in 2D (MountainCar's hill and phase
    plane, LunarLander's ground, pad and lander; any other env: each goal
    dim as a time series with the goal and its reach band), the current
    goal as a rectangle of the thresholds' size (red: agent, yellow:
    teacher), the plan as progressively darker green rectangles, the
    episode's trajectory, and where goals were reached (cyan) or missed
    (magenta). Plots of the reward, the reward collected against the
    goal's desired minimum, the distance to the goal and the reach rate
    per episode; the goal events as a text log. Timelines: step, episode.

    A log without plans, an env without a 2D picture, or a truncated log
    gives a recording of what is there, with a warning.

    Every viewer it starts (--spawn, --serve) listens on 127.0.0.1 only;
    --bind ADDR shares the recording with whoever can reach ADDR, and says
    so in one line. Without a display (DISPLAY, WAYLAND_DISPLAY), --spawn
    is refused: use --save or --serve.

    Example: hacaudit view runs/x/eval.mcap --episodes 0-4 --save x.rrd

    Exit codes: 0 ok, 2 usage error (or rerun-sdk not installed, no display
    for a viewer, no viewer at --connect), 3 unreadable log.
    """
    from hacaudit.viz import convert_log, import_rerun, new_recording, parse_episodes
    from hacaudit.viz.convert import open_log

    selected = parse_episodes(episodes)
    way = _check_view_options(save, spawn, connect, serve, bind, grpc_port, web_port)
    quiet_rerun_sdk()
    import_rerun()
    reader, _scene, _why = open_log(log)
    require_complete_episode(log, reader)
    if selected is not None and reader.episode_index() is not None:
        from hacaudit.recording.reader import check_episodes

        check_episodes(reader, selected)  # before anything is written (cheap with an index)
    if save is not None:
        _check_save(save, overwrite)
    existed = save is not None and save.exists()
    rec = new_recording(reader.metadata, extra=episodes or "")
    where, server, addr = _send_to(rec, way, save, bind, grpc_port, web_port)
    t0 = time.perf_counter()
    try:
        result = convert_log(log, rec, episodes=selected)
        if result.complete_episodes == 0:  # e.g. an index that names episodes whose data is damaged
            from hacaudit.errors import LogError

            raise LogError(f"{log} has no complete episode")
        for w in result.warnings:
            say(err, f"warning: {w}")
        _flush(rec, way, where, server)
    except BaseException:
        if way.kind == "serve":
            server.stop()
        if save is not None and not existed:  # no half recording left behind
            rec.disconnect()
            save.unlink(missing_ok=True)
        raise
    rec.disconnect()  # a saved file gets its footer; a viewer or the server keeps what it got
    say(out, f"{result.env_steps:,} env steps, {result.episodes} episodes, "
             f"{result.goals:,} goals, {result.plans:,} plans of {log} "
             f"→ {where} in {time.perf_counter() - t0:.1f} s")
    if way.kind == "serve":
        _serve_until_stopped(server, addr)


def quiet_rerun_sdk() -> None:
    """Keep rerun-sdk's own log lines (a lost connection, a failed flush) off stderr, where
    hacaudit says what went wrong in one line; a ``RUST_LOG`` of the user's own is kept.
    Set before rerun-sdk is first imported."""
    import os

    os.environ.setdefault("RUST_LOG", "off")


#: Why ``--spawn`` (the default) is refused where no window can open, and what works instead.
NO_DISPLAY = ("no display for a Rerun viewer window (none of DISPLAY, WAYLAND_DISPLAY, WAYLAND_SOCKET "
              "is set): write a file with {save} (open it on a machine with a display: "
              "rerun OUT.rrd), or {serve}")


def _check_view_options(save, spawn, connect, serve, bind, grpc_port, web_port):
    """The way chosen (a :class:`Way`): at most one of the four; ``--bind`` only with a
    viewer hacaudit starts; ports and addresses that can be used; a display for ``--spawn``.
    All before the log is read."""
    from hacaudit.viz.live import parse_endpoint
    from hacaudit.viz.serve import check_bind, check_port, check_ports, has_display

    chosen = [name for name, on in (("--save", save is not None), ("--spawn", spawn),
                                    ("--connect", connect is not None), ("--serve", serve)) if on]
    if len(chosen) > 1:
        fail(f"choose one of --save, --spawn, --connect, --serve (got {', '.join(chosen)})", EXIT_USAGE)
    if bind is not None and (save is not None or connect is not None):
        fail("--bind goes with --serve or --spawn (the viewers that hacaudit starts)", EXIT_USAGE)
    if bind is not None:
        check_bind(bind)
    if connect is not None:
        return Way("connect", parse_endpoint(connect))
    if save is not None:
        return Way("save")
    if serve:
        check_ports(grpc_port, web_port)
        return Way("serve")
    check_port("--grpc-port", grpc_port)
    if not has_display():
        fail(NO_DISPLAY.format(save="--save OUT.rrd", serve="serve a web viewer with --serve"), EXIT_USAGE)
    return Way("spawn")


@dataclass(frozen=True)
class Way:
    """How a recording leaves ``view``: saved, sent to a viewer (``endpoint``), served, spawned."""

    kind: str  #: "save", "connect", "serve" or "spawn"
    endpoint: object = None  #: --connect's :class:`~hacaudit.viz.live.Endpoint`


def _check_save(save: Path, overwrite: bool) -> None:
    """``--save``: a file that may be written, in a folder that exists."""
    from hacaudit.errors import OutputExistsError

    if save.is_dir():
        raise OutputExistsError(f"{save} is a directory, not a recording file", replaceable=False)
    if save.exists() and not overwrite:
        raise OutputExistsError(f"{save} exists")
    check_writable(save, "--save")


def _send_to(rec, way: Way, save: Path | None, bind: str | None, grpc_port: int, web_port: int):
    """Point the recording at its destination: (where, in words; the viewer or server
    hacaudit started, else None; the address served on, else None)."""
    if way.kind == "save":
        save.parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(save))
        return str(save), None, None
    if way.kind == "connect":
        from hacaudit.viz.live import check_reachable

        check_reachable(way.endpoint)  # rerun-sdk would wait for it for ever
        rec.connect_grpc(way.endpoint.url)
        return f"the viewer at {way.endpoint.url}", None, None
    from hacaudit.viz.serve import (
        DEFAULT_BIND,
        check_bind,
        sharing_notice,
        spawn_viewer,
        start_server,
    )

    addr = check_bind(bind or DEFAULT_BIND)
    notice = sharing_notice(addr)
    if notice:
        say(err, f"warning: {notice}")
    if way.kind == "serve":
        server = start_server(addr, grpc_port=grpc_port, web_port=web_port)
        rec.connect_grpc(server.grpc_url)
        return f"{server.grpc_url} (web viewer: {server.web_url})", server, addr
    viewer = spawn_viewer(addr, grpc_port)
    rec.connect_grpc(viewer.grpc_url)
    where = "a new Rerun viewer" if viewer.process is not None else "the Rerun viewer already running"
    return f"{where} ({viewer.grpc_url})", viewer, addr


def _flush(rec, way: Way, where: str, started) -> None:
    """Everything sent, within a bound when it goes to a viewer; a viewer hacaudit started
    that stopped on the way says why (its last line)."""
    from hacaudit.viz.live import ViewerUnreachable, flush_to_viewer

    if way.kind == "save":
        rec.flush()
        return
    spawned = started if way.kind == "spawn" else None
    try:
        flush_to_viewer(rec, where)
    except ViewerUnreachable as e:
        why = spawned.why_stopped() if spawned else None
        raise (ViewerUnreachable(why) if why else e) from None
    why = spawned.why_stopped() if spawned else None
    if why:
        raise ViewerUnreachable(why)


def _serve_until_stopped(server, addr: str) -> None:
    """Keep serving until Ctrl-C or SIGTERM (exit 0, the server stopped with it); a server
    that stops by itself is an error (exit 2).

    Both signals are handled (:func:`~hacaudit.runs.stopping.stop_on_signals`): a command
    started with SIGINT ignored still stops on it, and SIGTERM does not leave the server
    running on its own.
    """
    from hacaudit.runs.stopping import stop_on_signals

    with stop_on_signals():
        try:  # a signal right after the line below, before the wait, stops the server too
            out.print(f"serving on {addr}; Ctrl-C to stop", markup=False)
            code = server.wait()
            fail(f"the Rerun server stopped by itself (exit code {code})", EXIT_USAGE)
        except KeyboardInterrupt:
            out.print("stopped", markup=False)
        finally:
            server.stop()


def rerun_watcher(target: str, overwrite: bool = False):
    """The live sink of ``hacaudit eval --rerun TARGET`` (spawn, HOST:PORT / URL, FILE.rrd),
    checked before the evaluation starts: a target that cannot take the recording ends the
    command before anything is written."""
    from hacaudit.errors import ConfigError, OutputExistsError
    from hacaudit.viz import RerunSink, target_sink
    from hacaudit.viz.live import check_reachable, parse_endpoint
    from hacaudit.viz.serve import has_display

    quiet_rerun_sdk()
    t = target.strip()
    if t == "serve":
        raise ConfigError("--rerun serve is for hacaudit view; for a live evaluation start a "
                          "viewer (rerun) and pass --rerun HOST:PORT, or --rerun spawn")
    if t == "spawn":
        if not has_display():
            raise ConfigError(NO_DISPLAY.format(save="--rerun OUT.rrd",
                                                serve="serve the log afterwards with hacaudit view LOG --serve"))
    elif t.endswith(".rrd"):
        p = Path(t)
        if p.is_dir():
            raise OutputExistsError(f"{p} is a directory, not a recording file", replaceable=False)
        if p.exists() and not overwrite:
            raise OutputExistsError(f"{p} exists")
        if not p.parent.exists():
            raise ConfigError(f"cannot write {p}: folder {p.parent} does not exist")
    else:
        check_reachable(parse_endpoint(t))
    return RerunSink(target_sink(t))
