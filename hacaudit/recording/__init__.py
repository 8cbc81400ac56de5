"""Recording layer: hacaudit events to and from MCAP logs (protobuf messages).

* :class:`McapRecorder` is the :class:`~hacaudit.events.EventSink` that writes a log;
  :class:`PipedRecorder` runs one in a child process, so training only encodes.
* :class:`LogReader` / :func:`iter_events` read it back into the same event classes;
  ``LogReader.table(topic)`` gives one topic as a pyarrow table (:mod:`.tables`).
* :data:`STEP_NS`: MCAP log time per env step (1 ms): ``log_time = step * STEP_NS``;
  :mod:`.format` holds every MCAP format fact of a log (magic, opcodes, metadata names).
"""

from hacaudit.recording.format import STEP_NS
from hacaudit.recording.piped import PipedRecorder, open_recorder
from hacaudit.recording.reader import LogReader, iter_events
from hacaudit.recording.schema import TOPICS
from hacaudit.recording.writer import McapRecorder

__all__ = ["STEP_NS", "TOPICS", "LogReader", "McapRecorder", "PipedRecorder", "iter_events", "open_recorder"]
