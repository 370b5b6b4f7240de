"""Live multi-view input: OpenCV sources read by one thread each, newest frame wins.

The paper tracks online: the tracker takes the newest image of every camera when it is
ready for the next frame, and the frames that arrived meanwhile are dropped rather than
queued (a queue would make the tracker fall further and further behind).

- :class:`LiveSource`: one OpenCV capture (a camera index, an RTSP/HTTP URL or a video
  file) read by its own thread. A file is paced to its own frame rate (or ``fps``), as if a
  camera were producing it; a camera or stream is read as fast as it delivers. Only the
  newest frame is kept; every frame overwritten before anyone took it counts as dropped.
- :class:`LiveFrames`: several sources; :meth:`LiveFrames.next` waits for a frame newer than
  the last one it returned from every source and returns one :class:`LiveFrame` (the newest
  image of each camera, RGB), with the frames dropped since the previous call.

Images are (H, W, 3) uint8 RGB like the rest of the core; times are ``time.monotonic()``
seconds.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from tracker_core.errors import InputError

__all__ = ["LiveFrame", "LiveFrames", "LiveSource", "open_capture"]


def _parse_spec(spec) -> int | str:
    if isinstance(spec, bool):
        raise InputError("live source", None, repr(spec), "a camera index, an URL or a video file")
    if isinstance(spec, (int, np.integer)):
        return int(spec)
    text = str(spec)
    if text.isdigit():
        return int(text)
    return text


def _is_file(spec: int | str) -> bool:
    return isinstance(spec, str) and "://" not in spec


def open_capture(spec) -> cv2.VideoCapture:
    """An opened ``cv2.VideoCapture`` for ``spec`` (index, URL or file).

    Raises
    ------
    InputError
        The file does not exist or OpenCV cannot open the source.
    """
    parsed = _parse_spec(spec)
    if _is_file(parsed) and not Path(parsed).is_file():
        raise InputError("live source", str(spec), "no such file",
                         "an existing video file, a camera index or an URL")
    cap = cv2.VideoCapture(parsed)
    if not cap.isOpened():
        cap.release()
        raise InputError("live source", str(spec), "OpenCV cannot open it",
                         "a readable video file, a connected camera index or a reachable URL")
    return cap


class LiveSource:
    """One capture read by a background thread; keeps only the newest frame.

    Parameters
    ----------
    spec : int, str or Path
        Camera index, URL or video file.
    name : str, keyword-only, optional
        Camera name (default ``str(spec)``).
    fps : float, keyword-only, optional
        Pace of a video file, frames per second (default: the file's own rate, else 30).
        Ignored for cameras and streams, which deliver at their own pace.
    loop : bool, keyword-only
        Restart a video file at its end instead of ending.

    Attributes
    ----------
    produced : int
        Frames read from the capture so far.
    dropped : int
        Frames overwritten before :meth:`take` returned them.
    ended : bool
        The file ended (without ``loop``) or the capture failed.
    """

    def __init__(self, spec, *, name: str | None = None, fps: float | None = None,
                 loop: bool = False) -> None:
        self.spec = _parse_spec(spec)
        self.name = name or str(spec)
        if fps is not None and not (fps > 0):
            raise InputError("live source", self.name, f"fps {fps!r}", "a frame rate > 0")
        self._cap = open_capture(spec)
        self.is_file = _is_file(self.spec)
        native = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(fps) if fps else (native if native > 0 else 30.0)
        self.loop = bool(loop)
        self._cond = threading.Condition()
        self._frame: np.ndarray | None = None
        self._seq = 0          # sequence number of the newest frame (1-based; 0: none yet)
        self._taken = 0        # sequence number of the last frame taken
        self._stamp = 0.0
        self.produced = 0
        self.dropped = 0
        self.ended = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"live-{self.name}", daemon=True)
        self._thread.start()

    # --- the reader thread ---------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / self.fps
        start = time.monotonic()
        k = 0
        try:
            while not self._stop.is_set():
                if self.is_file:
                    # Pace to the file's rate: frame k is due at start + k * period.
                    wait = start + k * period - time.monotonic()
                    if wait > 0 and self._stop.wait(wait):
                        break
                ok, bgr = self._cap.read()
                if not ok:
                    if self.is_file and self.loop and self.produced:
                        self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        continue
                    break
                rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                with self._cond:
                    if self._seq > self._taken:
                        self.dropped += 1  # the previous newest frame was never taken
                    self._frame = rgb
                    self._seq += 1
                    self._stamp = time.monotonic()
                    self.produced += 1
                    self._cond.notify_all()
                k += 1
        finally:
            with self._cond:
                self.ended = True
                self._cond.notify_all()

    # --- the consumer side ---------------------------------------------------------------
    @property
    def sequence(self) -> int:
        """Number of the newest frame read (1-based; 0 before the first)."""
        with self._cond:
            return self._seq

    def wait_newer(self, than: int, timeout: float | None = None) -> bool:
        """Wait until a frame newer than sequence ``than`` exists; False on timeout or end."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._seq <= than:
                if self.ended:
                    return False
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return False
                self._cond.wait(remaining)
            return True

    def take(self) -> tuple[np.ndarray | None, int, float]:
        """The newest frame (RGB, not copied: the thread replaces, never writes into it),
        its sequence number and its arrival time; marks it taken."""
        with self._cond:
            self._taken = self._seq
            return self._frame, self._seq, self._stamp

    def close(self) -> None:
        """Stop the thread and release the capture."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._cap.release()

    def __repr__(self) -> str:
        return f"LiveSource({self.name!r}, fps={self.fps:g}, produced={self.produced}, dropped={self.dropped})"


@dataclass(frozen=True, eq=False)
class LiveFrame:
    """The newest synchronised multi-view frame.

    Attributes
    ----------
    index : int
        0-based count of frames returned by this :class:`LiveFrames`.
    images : tuple of ndarray of shape (H, W, 3) and dtype uint8
        One RGB image per source, source order.
    sequences : tuple of int
        Per source, the 1-based number of the frame read (frames since the start).
    stamps : tuple of float
        Per source, when the frame arrived, ``time.monotonic()`` seconds.
    dropped : tuple of int
        Per source, frames dropped since the previous :meth:`LiveFrames.next`.
    """

    index: int
    images: tuple[np.ndarray, ...]
    sequences: tuple[int, ...]
    stamps: tuple[float, ...]
    dropped: tuple[int, ...]

    @property
    def skew_secs(self) -> float:
        """Spread of the arrival times over the sources, seconds."""
        return float(max(self.stamps) - min(self.stamps)) if self.stamps else 0.0


class LiveFrames:
    """Several live sources read together; :meth:`next` gives the newest frame of each.

    Parameters
    ----------
    specs : sequence of int, str or Path
        One per camera, in the rig's order.
    names : sequence of str, keyword-only, optional
        Camera names (default ``cam01``, ``cam02``...).
    fps : float, keyword-only, optional
        Pace of video files (default each file's own rate).
    loop : bool, keyword-only
        Restart video files at their end.

    Use as a context manager or call :meth:`close`. Iterating yields frames until a source
    ends.

    Examples
    --------
    >>> with LiveFrames(["videos/cam01.mp4", "videos/cam02.mp4"]) as live:  # doctest: +SKIP
    ...     for frame in live:
    ...         result = tracker.step(observer.observe(frame.index, frame.images))
    """

    def __init__(self, specs: Sequence, *, names: Sequence[str] | None = None,
                 fps: float | None = None, loop: bool = False) -> None:
        specs = list(specs)
        if not specs:
            raise InputError("LiveFrames", "specs", "no sources", "at least one camera, URL or file")
        names = list(names) if names is not None else [f"cam{k + 1:02d}" for k in range(len(specs))]
        if len(names) != len(specs):
            raise InputError("LiveFrames", "names", f"{len(names)} names for {len(specs)} sources",
                             "one name per source")
        self.sources: list[LiveSource] = []
        try:
            for spec, name in zip(specs, names):
                self.sources.append(LiveSource(spec, name=name, fps=fps, loop=loop))
        except BaseException:
            self.close()
            raise
        self._last = [0] * len(self.sources)
        self._dropped_seen = [0] * len(self.sources)
        self._count = 0

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.sources)

    @property
    def dropped(self) -> tuple[int, ...]:
        """Per source, frames dropped so far (read but never returned)."""
        return tuple(s.dropped for s in self.sources)

    @property
    def ended(self) -> bool:
        """Whether any source has ended (no newer multi-view frame will come)."""
        return any(s.ended and s.sequence <= last for s, last in zip(self.sources, self._last))

    def next(self, timeout: float | None = 5.0) -> LiveFrame | None:
        """Wait for a frame newer than the last returned one from every source.

        Returns
        -------
        LiveFrame or None
            None when a source ended or ``timeout`` seconds passed without a new frame.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        for s, last in zip(self.sources, self._last):
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not s.wait_newer(last, remaining):
                return None
        images, seqs, stamps, dropped = [], [], [], []
        for k, s in enumerate(self.sources):
            image, seq, stamp = s.take()
            total = s.dropped
            images.append(image)
            seqs.append(seq)
            stamps.append(stamp)
            dropped.append(total - self._dropped_seen[k])
            self._dropped_seen[k] = total
            self._last[k] = seq
        frame = LiveFrame(self._count, tuple(images), tuple(seqs), tuple(stamps), tuple(dropped))
        self._count += 1
        return frame

    def __iter__(self):
        while True:
            frame = self.next(timeout=None)
            if frame is None:
                return
            yield frame

    def close(self) -> None:
        for s in self.sources:
            s.close()

    def __enter__(self) -> LiveFrames:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
