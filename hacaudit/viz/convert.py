"""A hacaudit log -> a Rerun recording: :func:`convert_log` and :func:`new_recording`."""

from __future__ import annotations

import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hacaudit.envs.scene import Scene
from hacaudit.errors import HacauditError
from hacaudit.events import RunStarted
from hacaudit.recording.reader import LogReader, check_episodes
from hacaudit.viz.collect import VIEW_TOPICS, Collector, parse_episodes
from hacaudit.viz.layout import layout, to_blueprint
from hacaudit.viz.scenes import scene_for
from hacaudit.viz.send import Sender

#: Application id of every hacaudit recording.
APPLICATION_ID = "hacaudit"
#: The requirement to install for the viewer commands.
INSTALL_HINT = ("reinstall hacaudit, which depends on it, or: "
                "pip install 'rerun-sdk>=0.41,<0.42'")


class RerunMissing(HacauditError):
    """rerun-sdk is not installed."""


def import_rerun() -> Any:
    """The ``rerun`` module, or :class:`RerunMissing` saying how to install it."""
    try:
        import rerun
    except ImportError:
        raise RerunMissing(f"viewing needs rerun-sdk, which is missing: {INSTALL_HINT}") \
            from None
    return rerun


@dataclass
class ViewResult:
    """What :func:`convert_log` put into the recording."""

    path: Path
    scene: str  #: "mountain_car", "lunar_lander" or "none"
    episodes: int  #: episodes with at least one env step or a summary
    env_steps: int
    plans: int
    goals: int
    truncated: bool
    complete_episodes: int = 0  #: episodes whose summary is in the log (a killed run's last one is not)
    warnings: list[str] = field(default_factory=list)
    rows: dict[str, int] = field(default_factory=dict)  #: rows sent per entity path


def recording_id(meta: RunStarted, extra: str = "") -> str:
    """A recording id that is the same each time the same log (and selection) is viewed."""
    key = f"hacaudit/{meta.env_id}/{meta.kind}/{meta.seed}/{meta.wall_time_unix!r}/{extra}"
    return str(uuid.uuid5(uuid.NAMESPACE_URL, key))


BATCHER_TICK_S = 1e7  #: longer than any run: the batcher never flushes on time


def new_recording(meta: RunStarted, extra: str = "") -> Any:
    """An ``rr.RecordingStream`` for a run: deterministic id, no wall-clock properties.

    ``extra`` goes into the id (the episode selection), so that viewing other episodes
    of the same log gives another recording rather than merging into the first.

    Nothing global: the stream is not made the default recording. Give it a sink
    (``save``, ``spawn``, ``connect_grpc``, ``serve_grpc``) before sending to it.

    Its batcher flushes by size and when told to (hacaudit flushes at each episode's
    end), never on its 200 ms clock tick: otherwise how rows fall into chunks, and so
    the bytes of a saved recording, would depend on the machine's speed and load.
    """
    rr = import_rerun()
    batcher = rr.ChunkBatcherConfig(flush_tick=BATCHER_TICK_S)
    return rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(meta, extra),
                              send_properties=False, batcher_config=batcher)


def blueprint_for(scene: Scene, span: tuple[int, int] | None = None) -> Any:
    """The ``rerun.blueprint.Blueprint`` of a scene (see :mod:`hacaudit.viz.layout`);
    ``span``: the recording's first and last step, when known."""
    import_rerun()
    return to_blueprint(layout(scene), span=span)


def open_log(path: str | os.PathLike[str]) -> tuple[LogReader, Scene, str | None]:
    """The log's reader, its scene, and a warning when it has no 2D picture."""
    reader = LogReader(path)
    scene, why = scene_for(reader.metadata.env_id, tuple(reader.metadata.goal_dims), reader.metadata.goal_space)
    return reader, scene, why


def convert_log(
    path: str | os.PathLike[str],
    rec: Any,
    *,
    episodes: str | frozenset[int] | None = None,
    blueprint: bool = True,
) -> ViewResult:
    """Send the recording of the log at ``path`` into ``rec`` (whose sink is set).

    :param episodes: only these episodes: a selection like ``"0-4,9"`` or a set.
    :param blueprint: also send the layout (as the recording's default blueprint).

    A log with no plans, an env with no 2D picture, a truncated log or a selection
    naming missing episodes still gives a recording of what is there; each such case
    adds a one-line entry to :attr:`ViewResult.warnings`. A selection that matches no
    episode at all is a :class:`~hacaudit.errors.ConfigError`.
    """
    selected = parse_episodes(episodes) if isinstance(episodes, str) or episodes is None \
        else frozenset(episodes)
    reader, scene, why = open_log(path)
    meta = reader.metadata
    collector = Collector(meta.goal_dims, selected)
    handlers = collector.handlers
    warnings: list[str] = []
    indexed = selected is not None and reader.episode_index() is not None
    if indexed:  # checked before reading (a log without an index is checked after)
        _say_missing(check_episodes(reader, selected), path, warnings)
    # With a selection, only the chunks of those episodes are read (through the index).
    for topic, m in reader.messages(VIEW_TOPICS, episodes=selected):
        handlers[topic](m)
    cols = collector.take()
    present = cols.episodes()
    if selected is not None and not indexed:
        if len(present) == 0:
            check_episodes(reader, selected)  # raises, naming the episodes the log holds
        _say_missing(sorted(selected - set(present.tolist())), path, warnings)
    if reader.truncated:
        complete = len(cols.ep_episode)
        partial = len(set(cols.episode.tolist()) - set(cols.ep_episode.tolist()))
        warnings.append(f"{path} is truncated (a killed run?): the recording holds what was "
                        f"readable: {complete} complete episodes"
                        + (f" and {partial} incomplete" if partial else ""))
    if why:
        warnings.append(why)
    if len(cols.plan_step) == 0 and scene.planes:
        warnings.append(f"{path} has no plans (evaluated with --no-plans, or plans were not "
                        "recorded in training): no plan rectangles")
    if cols.n_steps == 0:
        warnings.append(f"{path} has no env steps" + (" in the selection" if selected else ""))
    if blueprint:
        span = (int(cols.step.min()), int(cols.step.max()) + 1) if cols.n_steps else None
        rec.send_blueprint(blueprint_for(scene, span), make_active=True, make_default=True)
    rec.send_recording_name(f"{meta.kind} {meta.env_id} ({Path(path).name})")
    sender = Sender(rec, scene, tuple(meta.goal_dims), meta.thresholds)
    sender.send_static(meta, str(path))
    sender.send(cols)
    return ViewResult(
        path=Path(path), scene=scene.name, episodes=len(present), env_steps=cols.n_steps,
        plans=len(cols.plan_step), goals=len(cols.goal_step), truncated=reader.truncated,
        complete_episodes=len(set(cols.ep_episode.tolist())), warnings=warnings, rows=dict(sender.rows),
    )


def _say_missing(missing: list[int], path: Any, warnings: list[str]) -> None:
    if missing:
        are = "episode is" if len(missing) == 1 else "episodes are"
        warnings.append(f"{len(missing)} selected {are} not in {path}: {_short(missing)}")


def _short(values: list[int], n: int = 8) -> str:
    head = ", ".join(str(v) for v in values[:n])
    return head + (f", ... ({len(values)} in all)" if len(values) > n else "")
