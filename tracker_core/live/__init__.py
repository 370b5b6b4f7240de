"""Online input (the paper's live mode): OpenCV sources, one reader thread each.

- :class:`~tracker_core.live.sources.LiveSource`: one camera index, RTSP/HTTP URL or video
  file (paced to its frame rate); keeps only the newest frame and counts the dropped ones.
- :class:`~tracker_core.live.sources.LiveFrames`: several sources; ``next()`` gives the
  newest synchronised multi-view :class:`~tracker_core.live.sources.LiveFrame`.
"""

from tracker_core.live.sources import LiveFrame, LiveFrames, LiveSource, open_capture

__all__ = ["LiveFrame", "LiveFrames", "LiveSource", "open_capture"]
