"""How a long command stops: SIGINT and SIGTERM both raise KeyboardInterrupt.

Both signals are set here, not left to Python's defaults: a command started with SIGINT
ignored (as a shell starts a background job) still stops on it, and SIGTERM (``kill``, a CI
runner, a scheduler, systemd) stops it as a Ctrl-C does, so its ``finally`` blocks run:
a sweep hands its runs one Ctrl-C each, ``view --serve`` stops its server.
"""

from __future__ import annotations

import contextlib
import signal
import threading


def _interrupt(_signum, _frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def stop_on_signals():
    """Within the block, SIGINT and SIGTERM raise KeyboardInterrupt in the main thread; the
    handlers before it are put back after. Elsewhere than the main thread (where no handler
    can be set) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


__all__ = ["stop_on_signals"]
