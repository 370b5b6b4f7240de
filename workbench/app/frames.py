"""Display-sized frames for the workbench: decoded once, downsized, kept in memory.

Scrubbing a timeline jumps around a video, and a seek decodes from the previous key frame
(60-120 ms for four 640x480 cameras). :class:`DisplayFrames` keeps every frame it has seen
downsized to the display width (``cv2.INTER_AREA``) in an LRU cache bounded in bytes, and a
:class:`Prefetcher` thread fills it in the background by decoding the recording sequentially
(the fast path, ~4 ms per camera) from wherever the user is, so that moving to another frame
rarely decodes at all. The tracker hands its decoded frames over too (:meth:`DisplayFrames.put`).
No viser here.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from typing import Callable, Sequence

import numpy as np

from tracker_core.errors import FieldtrackError, InputError
from workbench.app.overlays import DisplayScale, downsize

__all__ = ["DisplayFrames", "Prefetcher"]

log = logging.getLogger(__name__)


class DisplayFrames:
    """Frames of a recording downsized to ``width`` px, cached (thread-safe).

    Parameters
    ----------
    decode : callable
        ``decode(i) -> tuple of (H, W, 3) uint8 RGB``, one per camera (``recording.frames.frame``).
    n_frames : int
    width : int
        Display width, px (images narrower than this are kept as they are).
    max_bytes : int
        Cache budget; the least recently used frames go first.
    """

    def __init__(self, decode: Callable[[int], Sequence[np.ndarray]], n_frames: int, *,
                 width: int = 480, max_bytes: int = 768 * 2**20) -> None:
        if width < 16 or max_bytes < 0 or n_frames < 1:
            raise InputError("DisplayFrames", None, f"width {width}, max_bytes {max_bytes}, "
                             f"n_frames {n_frames}", "width >= 16 px, max_bytes >= 0, n_frames >= 1")
        self._decode = decode
        self.n_frames = int(n_frames)
        self.width = int(width)
        self.max_bytes = int(max_bytes)
        self._cache: OrderedDict[int, tuple[tuple[np.ndarray, ...], tuple[DisplayScale, ...]]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def __contains__(self, frame: int) -> bool:
        with self._lock:
            return frame in self._cache

    @property
    def nbytes(self) -> int:
        with self._lock:
            return self._bytes

    @property
    def full(self) -> bool:
        """True when one more frame would evict another."""
        with self._lock:
            if not self._cache:
                return self.max_bytes == 0
            per_frame = self._bytes / len(self._cache)
            return self._bytes + per_frame > self.max_bytes

    def put(self, frame: int, images: Sequence[np.ndarray]) -> None:
        """Downsize and keep the full-resolution ``images`` of ``frame``."""
        pairs = [downsize(np.ascontiguousarray(im), self.width) for im in images]
        smalls = tuple(p[0] for p in pairs)
        for s in smalls:
            s.setflags(write=False)
        entry = (smalls, tuple(p[1] for p in pairs))
        size = sum(s.nbytes for s in smalls)
        with self._lock:
            if frame in self._cache:
                self._cache.move_to_end(frame)
                return
            self._cache[frame] = entry
            self._bytes += size
            while self._bytes > self.max_bytes and len(self._cache) > 1:
                _, (old, _) = self._cache.popitem(last=False)
                self._bytes -= sum(s.nbytes for s in old)

    def replace(self, frame: int, images: Sequence[np.ndarray]) -> None:
        """Like :meth:`put`, but a frame already cached is replaced (its images changed: a live
        frame reusing a slot, ``serve --live``)."""
        with self._lock:
            old = self._cache.pop(frame, None)
            if old is not None:
                self._bytes -= sum(s.nbytes for s in old[0])
        self.put(frame, images)

    def get(self, frame: int) -> tuple[tuple[np.ndarray, ...], tuple[DisplayScale, ...]]:
        """Frame ``frame``'s display images (read-only, rig order) and their scales,
        decoding it first when it is not cached."""
        if not 0 <= frame < self.n_frames:
            raise IndexError(f"frame {frame} out of range, expected 0 <= frame < {self.n_frames}")
        with self._lock:
            hit = self._cache.get(frame)
            if hit is not None:
                self._cache.move_to_end(frame)
                return hit
        self.put(frame, self._decode(frame))
        with self._lock:
            hit = self._cache.get(frame)
        if hit is None:  # max_bytes == 0: nothing is kept
            pairs = [downsize(np.ascontiguousarray(im), self.width) for im in self._decode(frame)]
            hit = (tuple(p[0] for p in pairs), tuple(p[1] for p in pairs))
        return hit


class Prefetcher:
    """Decodes frames into a :class:`DisplayFrames` in a background thread.

    It walks forward from ``origin()`` (the user's current frame), wrapping round, and stops
    when every frame is cached or the cache is full; it sleeps while ``paused()`` is True (the
    tracker is decoding) and starts again from the new origin after :meth:`poke`.
    """

    def __init__(self, frames: DisplayFrames, *, origin: Callable[[], int],
                 paused: Callable[[], bool] = lambda: False) -> None:
        self.frames = frames
        self._origin = origin
        self._paused = paused
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._cursor = 0
        self._thread = threading.Thread(target=self._run, name="fieldtrack-prefetch", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def poke(self) -> None:
        """Look again (the user moved, or tracking finished)."""
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def _next_missing(self) -> int | None:
        """The first uncached frame at or after the scan position (None: all cached)."""
        n = self.frames.n_frames
        for _ in range(n):
            f = self._cursor % n
            if f not in self.frames:
                return f
            self._cursor = f + 1
        return None

    def _run(self) -> None:
        self._cursor = self._origin()
        while not self._stop.is_set():
            if self._wake.is_set():
                self._wake.clear()
                self._cursor = self._origin()
            frame = None if self._paused() or self.frames.full else self._next_missing()
            if frame is None:
                self._wake.wait(timeout=0.5)
                continue
            try:
                self.frames.get(frame)
            except (FieldtrackError, OSError, RuntimeError, ValueError, IndexError) as exc:
                log.warning("prefetch of frame %d failed: %s", frame, exc)
                self._cursor = frame + 1
