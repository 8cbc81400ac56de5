"""``hacaudit view``: a log as a Rerun recording; and the live sink of ``eval --rerun``.

Registered on the main app by ``register``. rerun-sdk is optional: it is imported when
a command runs, and its absence is one line saying how to install it (exit 2).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer


def _main():
    from hacaudit_cli import main

    return main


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
    m = _main()

    def body():
        from hacaudit.errors import OutputExistsError
        from hacaudit.viz import convert_log, grpc_url, import_rerun, new_recording, parse_episodes
        from hacaudit.viz.convert import open_log

        chosen = [name for name, on in (("--save", save is not None), ("--spawn", spawn),
                                        ("--connect", connect is not None), ("--serve", serve)) if on]
        if len(chosen) > 1:
            m.fail(f"choose one of --save, --spawn, --connect, --serve (got {', '.join(chosen)})",
                   m.EXIT_USAGE)
        if bind is not None and not serve:
            m.fail("--bind goes with --serve", m.EXIT_USAGE)
        import_rerun()
        selected = parse_episodes(episodes)
        reader, _scene, _why = open_log(log)
        if selected is not None and reader.episode_index() is not None:
            from hacaudit.recording.reader import check_episodes

            check_episodes(reader, selected)  # before anything is written (cheap with an index)
        if save is not None:
            if save.is_dir():
                raise OutputExistsError(f"{save} is a directory, not a recording file")
            if save.exists() and not overwrite:
                raise OutputExistsError(f"{save} exists (pass --overwrite to replace it)")
            if not save.parent.exists():
                m.fail(f"cannot write {save}: folder {save.parent} does not exist", m.EXIT_USAGE)
        existed = save is not None and save.exists()
        rec = new_recording(reader.metadata, extra=episodes or "")
        if save is not None:
            rec.save(str(save))
            where = str(save)
        elif connect is not None:
            url = grpc_url(connect)
            rec.connect_grpc(url)
            where = f"the viewer at {url}"
        elif serve:
            from hacaudit.viz.serve import DEFAULT_BIND, check_bind, sharing_notice, start_server

            addr = check_bind(bind or DEFAULT_BIND)
            notice = sharing_notice(addr)
            if notice:
                m.err.print(f"warning: {notice}", soft_wrap=True, markup=False, highlight=False)
            server = start_server(addr, grpc_port=grpc_port, web_port=web_port)
            rec.connect_grpc(server.grpc_url)
            where = f"{server.grpc_url} (web viewer: {server.web_url})"
        else:
            rec.spawn()
            where = "a new Rerun viewer"
        t0 = time.perf_counter()
        try:
            result = convert_log(log, rec, episodes=selected)
        except BaseException:
            if serve:
                server.stop()
            if save is not None and not existed:  # no half recording left behind
                rec.disconnect()
                save.unlink(missing_ok=True)
            raise
        for w in result.warnings:
            m.err.print(f"warning: {w}", soft_wrap=True, markup=False, highlight=False)
        rec.flush()
        rec.disconnect()  # a saved file gets its footer; a viewer or the server keeps what it got
        m.out.print(f"{result.env_steps:,} env steps, {result.episodes} episodes, "
                    f"{result.goals:,} goals, {result.plans:,} plans of {log} "
                    f"→ {where} in {time.perf_counter() - t0:.1f} s", soft_wrap=True, markup=False)
        if serve:
            m.out.print(f"serving on {addr}; Ctrl-C to stop", markup=False)
            try:
                code = server.wait()
                m.fail(f"the Rerun server stopped by itself (exit code {code})", m.EXIT_USAGE)
            except KeyboardInterrupt:
                m.out.print("stopped", markup=False)
            finally:
                server.stop()

    m.guarded(body)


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
            raise OutputExistsError(f"{p} exists (pass --overwrite to replace it)")
        if not p.parent.exists():
            raise ConfigError(f"cannot write {p}: folder {p.parent} does not exist")
    return RerunSink(target_sink(t))


def register(app: typer.Typer) -> None:
    """Add the view command to ``app``."""
    app.command("view")(view_cmd)
