"""The recorder in a child process (:class:`PipedRecorder`), and :func:`open_recorder`, which
picks it where processes can fork."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hacaudit.errors import LogError, OutputExistsError, RecordingError
from hacaudit.events import Event, RunStarted
from hacaudit.recording.codec import ENCODERS
from hacaudit.recording.writer import FLUSH_AFTER, McapRecorder


class PipedRecorder:
    """:class:`McapRecorder` in a child process: the trainer only encodes.

    The parent encodes each event (protobuf) and hands the child a batch at every
    point where the log is flushed (each episode end and evaluation); the child
    writes and flushes the MCAP file. Writing costs the trainer about a third of
    what it costs in-process, and the log survives the trainer: if the parent is
    killed, the child finishes writing what it was sent and closes the file
    properly. The child ignores SIGINT, so Ctrl-C reaches only the trainer, which
    then finishes the log through :meth:`close`.
    """

    _BATCH = 10_000  # events held at most before a batch goes out (very long episodes)

    def __init__(self, path: str | os.PathLike[str], *, overwrite: bool = False, **kwargs: Any):
        import multiprocessing

        self.path = Path(path)
        ctx = multiprocessing.get_context("fork")
        self._conn, child_conn = ctx.Pipe()
        self._proc = ctx.Process(target=_write_in_child,
                                 args=(child_conn, self._conn, self.path, overwrite, kwargs),
                                 daemon=True, name="hacaudit-recorder")
        self._proc.start()
        child_conn.close()
        status = self._conn.recv()
        if status[0] != "ok":
            self._proc.join()
            raise _rebuild_error(status)
        self._batch: list[Any] = []
        self._encoders = ENCODERS
        self._closed = False
        #: events handed to the child so far (RunStarted included; kept ones with ``keep_from``)
        self.messages = int(kwargs["keep_from"][1]) if kwargs.get("keep_from") else 0

    def emit(self, event: Event) -> None:
        cls = type(event)
        if cls is RunStarted:
            self._batch.append(event)
        else:
            self._batch.append((cls, event.step, self._encoders[cls](event).SerializeToString()))
        self.messages += 1
        if cls in FLUSH_AFTER or len(self._batch) >= self._BATCH:
            self._send()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record, written in order with the events."""
        self._batch.append((_METADATA, name, {str(k): str(v) for k, v in data.items()}))
        self._send()

    def sync(self) -> int:
        """Wait until the child has written and flushed every event sent; return their count.

        A resume state saved after ``sync()`` never counts an event the file lacks,
        even if the whole process group is killed right after.
        """
        self._batch.append(_SYNC)
        self._send()
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            raise self._child_failed() from None
        if reply[0] != "synced":
            self._closed = True
            self._proc.join()
            raise _rebuild_error(reply)
        return self.messages

    def _send(self) -> None:
        if self._batch:
            try:
                self._conn.send(self._batch)
            except (BrokenPipeError, EOFError, OSError):
                raise self._child_failed() from None
            self._batch = []

    def _child_failed(self) -> Exception:
        """The child stopped: its own report of why (disk full...) when it left one."""
        self._closed = True
        status = self._last_word()
        self._proc.join()
        if status is not None:
            return _rebuild_error(status)
        return RecordingError(f"the recorder of {self.path} stopped (exit code {self._proc.exitcode})")

    def _last_word(self) -> tuple | None:
        """The error status the child sent before it stopped, if it sent one."""
        try:
            if self._conn.poll(5):
                status = self._conn.recv()
                return status if status[0] == "error" else None
        except (EOFError, OSError):
            pass
        return None

    def close(self) -> None:
        """Send what is left, let the child finish the file, and wait for it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._batch:
                self._conn.send(self._batch)
            self._conn.send(None)
            status = self._conn.recv()
        except (BrokenPipeError, EOFError, OSError):
            status = self._last_word() or ("error", "RecordingError", f"the recorder of {self.path} stopped")
        self._proc.join()
        self._conn.close()
        if status[0] != "closed":
            raise _rebuild_error(status)

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> PipedRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_recorder(path: str | os.PathLike[str], *, overwrite: bool = False,
                  keep_from: tuple[str | os.PathLike[str], int] | None = None,
                  new_start: RunStarted | None = None) -> PipedRecorder | McapRecorder:
    """The recorder for a run: :class:`PipedRecorder` where processes can fork, else in-process.

    ``keep_from``, ``new_start``: see :class:`McapRecorder`.
    """
    import multiprocessing

    if "fork" in multiprocessing.get_all_start_methods():
        return PipedRecorder(path, overwrite=overwrite, keep_from=keep_from, new_start=new_start)
    return McapRecorder(path, overwrite=overwrite, keep_from=keep_from, new_start=new_start)


def _write_in_child(conn, parent_end, path: Path, overwrite: bool, kwargs: dict) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The fork copied the parent's end of the pipe: close it here, or the child
    # would never see end-of-file when the parent dies.
    parent_end.close()
    try:
        rec = McapRecorder(path, overwrite=overwrite, **kwargs)
    except Exception as e:  # reported to the parent, raised there
        conn.send(("error", type(e).__name__, str(e), getattr(e, "replaceable", True)))
        return
    conn.send(("ok",))
    status: tuple = ("closed",)
    try:
        while True:
            try:
                batch = conn.recv()
            except EOFError:  # the parent is gone: finish the file with what arrived
                break
            if batch is None:
                break
            for item in batch:
                if isinstance(item, str):  # _SYNC
                    rec.flush()
                    conn.send(("synced", rec.messages))
                elif isinstance(item, tuple):
                    if item[0] == _METADATA:
                        rec.add_metadata(item[1], item[2])
                    else:
                        rec.emit_encoded(*item)
                else:
                    rec.emit(item)
    except Exception as e:
        status = ("error", type(e).__name__, str(e))
        try:  # tell the parent now, while it may still be listening
            conn.send(status)
        except (BrokenPipeError, OSError):
            pass
    finally:
        try:
            rec.close()
        except Exception as e:
            if status[0] == "closed":
                status = ("error", type(e).__name__, str(e))
        if status[0] == "closed":
            try:
                conn.send(status)
            except (BrokenPipeError, OSError):
                pass


def _rebuild_error(status: tuple) -> Exception:
    _, name, message, *more = status
    if name == "OutputExistsError":
        return OutputExistsError(message, replaceable=bool(more[0]) if more else True)
    if name in ("ValueError", "TypeError"):
        return {"ValueError": ValueError, "TypeError": TypeError}[name](message)
    if name == "RecordingError":
        return RecordingError(message)
    if name == "LogError":
        return LogError(message)
    return RecordingError(f"{name}: {message}")


# Markers in the parent-to-child batches besides encoded events.
_SYNC = "sync"
_METADATA = "metadata"


__all__ = ["PipedRecorder", "open_recorder"]
