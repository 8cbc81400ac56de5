"""See a run in the Rerun viewer: plans against the actual trajectory, at every step.

* :func:`convert_log` sends the recording of a log into an ``rr.RecordingStream``
  that the caller made and gave a sink (:func:`new_recording` makes one; nothing
  here calls ``rr.init`` or touches a global recording).
* :class:`RerunSink` streams a live run the same way (``hacaudit eval --rerun``).
* :mod:`hacaudit.viz.layout` declares the entity paths and the blueprint as data;
  :mod:`hacaudit.viz.scenes` picks an env's pictures (declared as data by its
  module under ``hacaudit/envs/``); :mod:`hacaudit.viz.send` what is drawn.

rerun-sdk is a dependency of hacaudit. This package still imports without it
(a broken or hand-made environment), and the functions that need it raise
:class:`RerunMissing` with the install command.
"""

from hacaudit.viz.collect import Collector, parse_episodes
from hacaudit.viz.columns import Columns
from hacaudit.viz.convert import (
    APPLICATION_ID,
    INSTALL_HINT,
    RerunMissing,
    ViewResult,
    blueprint_for,
    convert_log,
    import_rerun,
    new_recording,
    recording_id,
)
from hacaudit.viz.live import RerunSink, grpc_url, target_sink
from hacaudit.viz.scenes import scene_for

__all__ = [
    "APPLICATION_ID",
    "INSTALL_HINT",
    "Collector",
    "Columns",
    "RerunMissing",
    "RerunSink",
    "ViewResult",
    "blueprint_for",
    "convert_log",
    "grpc_url",
    "import_rerun",
    "new_recording",
    "parse_episodes",
    "recording_id",
    "scene_for",
    "target_sink",
]
