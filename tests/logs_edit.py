"""Edit a log's events and write them again: the wrong and inconsistent logs of the audit's
verification tests, made from a clean log whose truth is known by construction."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from hacaudit.recording import LogReader, McapRecorder


def events_of(path: Path) -> list:
    return list(LogReader(path).events())


def write_events(path: Path, events: list) -> Path:
    with McapRecorder(path, overwrite=True) as rec:
        for e in events:
            rec.emit(e)
    return path


def edited(src: Path, dst: Path, edit: Callable[[list], list]) -> Path:
    """``src``'s events, passed through ``edit`` (a list in, a list out), written to ``dst``."""
    return write_events(dst, edit(events_of(src)))


def replace_all(kind: type, **changes) -> Callable[[list], list]:
    """An edit that replaces fields of every event of ``kind``; a change may be a function of the event."""
    def edit(evs: list) -> list:
        return [dataclasses.replace(e, **{k: (v(e) if callable(v) else v) for k, v in changes.items()})
                if isinstance(e, kind) else e for e in evs]
    return edit


def index_of(evs: list, kind: type, n: int = 0) -> int:
    """Position of the ``n``-th event of ``kind``."""
    return [i for i, e in enumerate(evs) if isinstance(e, kind)][n]
