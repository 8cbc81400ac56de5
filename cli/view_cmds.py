"""``hacaudit view``: a log as a Rerun recording; and the live sink of ``eval --rerun``.

rerun-sdk is imported when a command runs, not with this module; its absence is one
line saying how to install it (exit 2).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer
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
    grpc_port: int = typer.Option(9876, "--grpc-port", help="--serve: port of the gRPC proxy."),
    bind: str | None = typer.Option(None, "--bind", help="--serve: the address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 shares it on every interface)."),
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

    --serve listens on 127.0.0.1 only; --bind ADDR shares the recording
    with whoever can reach ADDR, and says so in one line.

    Example: hacaudit view runs/x/eval.mcap --episodes 0-4 --save x.rrd

    Exit codes: 0 ok, 2 usage error (or rerun-sdk not installed), 3 unreadable log.
    """
    from hacaudit.viz import convert_log, import_rerun, new_recording, parse_episodes
    from hacaudit.viz.convert import open_log

    _check_view_options(save, spawn, connect, serve, bind)
    import_rerun()
    selected = parse_episodes(episodes)
    reader, _scene, _why = open_log(log)
    if selected is not None and reader.episode_index() is not None:
        from hacaudit.recording.reader import check_episodes

        check_episodes(reader, selected)  # before anything is written (cheap with an index)
    if save is not None:
        _check_save(save, overwrite)
    existed = save is not None and save.exists()
    rec = new_recording(reader.metadata, extra=episodes or "")
    where, server, addr = _send_to(rec, save, connect, serve, bind, grpc_port, web_port)
    t0 = time.perf_counter()
    try:
        result = convert_log(log, rec, episodes=selected)
    except BaseException:
        if server is not None:
            server.stop()
        if save is not None and not existed:  # no half recording left behind
            rec.disconnect()
            save.unlink(missing_ok=True)
        raise
    for w in result.warnings:
        say(err, f"warning: {w}")
    rec.flush()
    rec.disconnect()  # a saved file gets its footer; a viewer or the server keeps what it got
    say(out, f"{result.env_steps:,} env steps, {result.episodes} episodes, "
             f"{result.goals:,} goals, {result.plans:,} plans of {log} "
             f"→ {where} in {time.perf_counter() - t0:.1f} s")
    if server is not None:
        _serve_until_stopped(server, addr)


def _check_view_options(save, spawn, connect, serve, bind) -> None:
    """At most one of the four ways to send a recording; ``--bind`` only with ``--serve``."""
    chosen = [name for name, on in (("--save", save is not None), ("--spawn", spawn),
                                    ("--connect", connect is not None), ("--serve", serve)) if on]
    if len(chosen) > 1:
        fail(f"choose one of --save, --spawn, --connect, --serve (got {', '.join(chosen)})", EXIT_USAGE)
    if bind is not None and not serve:
        fail("--bind goes with --serve", EXIT_USAGE)


def _check_save(save: Path, overwrite: bool) -> None:
    """``--save``: a file that may be written, in a folder that exists."""
    from hacaudit.errors import OutputExistsError

    if save.is_dir():
        raise OutputExistsError(f"{save} is a directory, not a recording file", replaceable=False)
    if save.exists() and not overwrite:
        raise OutputExistsError(f"{save} exists")
    if not save.parent.exists():
        fail(f"cannot write {save}: folder {save.parent} does not exist", EXIT_USAGE)


def _send_to(rec, save: Path | None, connect: str | None, serve: bool, bind: str | None,
             grpc_port: int, web_port: int):
    """Point the recording at its destination: (where, in words; the server and its address
    when serving, else None and None)."""
    if save is not None:
        rec.save(str(save))
        return str(save), None, None
    if connect is not None:
        from hacaudit.viz import grpc_url

        url = grpc_url(connect)
        rec.connect_grpc(url)
        return f"the viewer at {url}", None, None
    if serve:
        from hacaudit.viz.serve import DEFAULT_BIND, check_bind, sharing_notice, start_server

        addr = check_bind(bind or DEFAULT_BIND)
        notice = sharing_notice(addr)
        if notice:
            say(err, f"warning: {notice}")
        server = start_server(addr, grpc_port=grpc_port, web_port=web_port)
        rec.connect_grpc(server.grpc_url)
        return f"{server.grpc_url} (web viewer: {server.web_url})", server, addr
    rec.spawn()
    return "a new Rerun viewer", None, None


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
    """The live sink of ``hacaudit eval --rerun TARGET`` (spawn, HOST:PORT / URL, FILE.rrd)."""
    from hacaudit.errors import ConfigError, OutputExistsError
    from hacaudit.viz import RerunSink, target_sink

    t = target.strip()
    if t == "serve":
        raise ConfigError("--rerun serve is for hacaudit view; for a live evaluation start a "
                          "viewer (rerun) and pass --rerun HOST:PORT, or --rerun spawn")
    if t.endswith(".rrd"):
        p = Path(t)
        if p.exists() and not overwrite:
            raise OutputExistsError(f"{p} exists")
        if not p.parent.exists():
            raise ConfigError(f"cannot write {p}: folder {p.parent} does not exist")
    return RerunSink(target_sink(t))
