"""Online input and tracking (the paper's live mode): OpenCV sources, one reader thread each.

- :class:`~tracker_core.live.sources.LiveSource`: one camera index, RTSP/HTTP URL or video
  file (paced to its frame rate); keeps only the newest frame and counts the dropped ones.
- :class:`~tracker_core.live.sources.LiveFrames`: several sources; ``next()`` gives the
  newest synchronised multi-view :class:`~tracker_core.live.sources.LiveFrame`.
- :mod:`~tracker_core.live.setup`: the calibration and plates of a recording folder, without
  its footage (:func:`~tracker_core.live.setup.load_live_setup`), and the live observer.
- :mod:`~tracker_core.live.track`: :class:`~tracker_core.live.track.LiveTracker`, the frame
  loop on live frames (newest frame wins, drops counted), and its outputs.
"""

from tracker_core.live.setup import LiveSetup, live_observer, load_live_setup, recording_videos
from tracker_core.live.sources import LiveFrame, LiveFrames, LiveSource, open_capture
from tracker_core.live.track import (
    LIVE_COLUMNS,
    LiveResult,
    LiveSummary,
    LiveTracker,
    live_diagnostics,
    tracked_rate,
    write_live_outputs,
)

__all__ = [
    "LIVE_COLUMNS",
    "LiveFrame",
    "LiveFrames",
    "LiveResult",
    "LiveSetup",
    "LiveSource",
    "LiveSummary",
    "LiveTracker",
    "live_diagnostics",
    "live_observer",
    "load_live_setup",
    "open_capture",
    "recording_videos",
    "tracked_rate",
    "write_live_outputs",
]
