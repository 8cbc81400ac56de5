"""Compare the decoded event streams of two logs (determinism and resume checks).

Raw bytes differ between two runs of the same seed (versions, wall clock), so the
comparison is on decoded events, leaving out the fields that only record the
wall clock or the software versions.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Iterator

import numpy as np

from hacaudit.events import Event, RunEnded, RunStarted
from hacaudit.recording.reader import LogReader

#: Fields that record when or with what a run was made, not what it did.
WALL_FIELDS: dict[type, frozenset[str]] = {
    RunStarted: frozenset({"wall_time_unix", "versions"}),
    RunEnded: frozenset({"wall_s"}),
}


def event_stream(path: str | os.PathLike[str]) -> Iterator[Event]:
    """Every event of the log at ``path``, in file order."""
    return LogReader(path).events()


def _same_value(a, b) -> bool:
    x, y = np.asarray(a), np.asarray(b)
    if x.shape != y.shape:
        return False
    if x.dtype.kind in "fc" and y.dtype.kind in "fc":
        return bool(np.array_equal(x, y, equal_nan=True))
    return bool(np.array_equal(x, y))


def event_difference(a: Event, b: Event) -> str | None:
    """How ``a`` and ``b`` differ (first field), ignoring :data:`WALL_FIELDS`; None if equal."""
    if type(a) is not type(b):
        return f"{type(a).__name__} vs {type(b).__name__}"
    skip = WALL_FIELDS.get(type(a), frozenset())
    for f in dataclasses.fields(a):
        if f.name not in skip and not _same_value(getattr(a, f.name), getattr(b, f.name)):
            return f"{type(a).__name__}.{f.name}: {getattr(a, f.name)!r} vs {getattr(b, f.name)!r}"
    return None


def first_difference(a: Iterable[Event], b: Iterable[Event], *, prefix: bool = False) -> str | None:
    """Where two event streams first differ, or None if they are the same.

    With ``prefix``, ``a`` may be shorter than ``b`` (a killed run's log against a
    finished one): only its events are compared.
    """
    ia, ib = iter(a), iter(b)
    i = 0
    while True:
        x, y = next(ia, None), next(ib, None)
        if x is None and (y is None or prefix):
            return None
        if x is None or y is None:
            return f"event {i}: one stream ends here, the other goes on"
        diff = event_difference(x, y)
        if diff is not None:
            return f"event {i}: {diff}"
        i += 1
