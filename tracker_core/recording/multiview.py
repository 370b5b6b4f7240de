"""All cameras' frames together: one multi-view frame per time step, with a small LRU cache.

``MultiViewFrames.frame(i)`` is random access (the workbench scrubs a timeline) and
``iter_frames(start, stop)`` is the fast sequential path (each video decodes its next frame).
The cameras are decoded in parallel threads (OpenCV releases the GIL while decoding).

Frame counts and rates must agree between cameras. The default is strict: a camera with another
frame count is a ``RecordingError`` naming it and the difference, because a short video usually
means a dropped or cut file and silently truncating the others would hide it. ``trim=True``
truncates every camera to the shortest and logs a warning; ``counts`` keeps the per-camera
counts so ``fieldtrack inspect`` can show them.
"""

from __future__ import annotations

import logging
import os
from collections import Counter, OrderedDict
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from threading import Lock
from types import MappingProxyType

import numpy as np

from tracker_core.errors import RecordingError
from tracker_core.recording.frames import FrameSource

logger = logging.getLogger(__name__)

FPS_TOLERANCE = 0.01  # relative; 29.97 vs 30 fps passes, 25 vs 30 does not


def _check_counts(sources: Mapping[str, FrameSource], trim: bool) -> int:
    """The common frame count; raises (or trims, logging) when the cameras disagree."""
    counts = {name: s.n_frames for name, s in sources.items()}
    shortest = min(counts.values())
    if len(set(counts.values())) == 1:
        return shortest
    if trim:
        logger.warning(
            "cameras disagree on frame count (%s); trimming all to the shortest, %d frames",
            ", ".join(f"{k}: {v}" for k, v in counts.items()), shortest,
        )
        return shortest
    tally = Counter(counts.values())
    reference = max(tally, key=lambda n: (tally[n], n))  # the most common count; ties: the longest
    agree = [k for k, v in counts.items() if v == reference]
    differ = [k for k, v in counts.items() if v != reference]
    problems = [
        f"camera {k!r} has {counts[k]} frames, {abs(counts[k] - reference)} "
        f"{'fewer' if counts[k] < reference else 'more'} than the {reference} of {', '.join(agree)}"
        for k in differ
    ]
    raise RecordingError(
        sources[differ[0]].path, "frame count", "; ".join(problems),
        f"the same number of frames in every camera (or load with trim=True to cut all to {shortest})",
    )


def _check_fps(sources: Mapping[str, FrameSource]) -> float | None:
    """The common frame rate of the sources that know theirs (None if none does)."""
    known = {name: s.fps for name, s in sources.items() if s.fps is not None}
    if not known:
        return None
    first, ref = next(iter(known.items()))
    for name, fps in known.items():
        if abs(fps / ref - 1.0) > FPS_TOLERANCE:
            raise RecordingError(
                sources[name].path, "fps",
                f"camera {name!r} runs at {fps:g} fps, {100 * abs(fps / ref - 1):.1f}% off the {ref:g} fps of {first!r}",
                f"the same frame rate in every camera (within {100 * FPS_TOLERANCE:g}%)",
            )
    return ref


class MultiViewFrames:
    """Synchronised frames of several cameras.

    Parameters
    ----------
    sources : mapping of str to FrameSource
        Camera name -> source, in rig order (the order of ``frame(i)``'s images).
    trim : bool
        False (default): differing frame counts raise ``RecordingError``. True: use the
        shortest count and log a warning.
    cache_frames : int
        How many multi-view frames the LRU cache keeps (0 disables it).
    workers : int or None
        Decoding threads; None: one per camera, at most the CPU count; 1: decode serially.

    Raises
    ------
    RecordingError
        Cameras disagree on frame count (unless ``trim``) or on frame rate (by more than 1%).
    """

    def __init__(
        self,
        sources: Mapping[str, FrameSource],
        *,
        trim: bool = False,
        cache_frames: int = 8,
        workers: int | None = None,
    ) -> None:
        if not sources:
            raise ValueError("MultiViewFrames: no sources, expected at least one camera")
        if cache_frames < 0:
            raise ValueError(f"MultiViewFrames: cache_frames={cache_frames}, expected >= 0")
        self._sources = dict(sources)
        self._n_frames = _check_counts(self._sources, trim)
        self._fps = _check_fps(self._sources)
        self._cache: OrderedDict[int, tuple[np.ndarray, ...]] = OrderedDict()
        self._cache_size = int(cache_frames)
        self._lock = Lock()
        if workers is None:
            workers = min(len(self._sources), os.cpu_count() or 1)
        self._workers = max(1, int(workers))
        self._executor: ThreadPoolExecutor | None = None

    # ----- description ---------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of multi-view frames (the shortest camera's count when trimmed)."""
        return self._n_frames

    @property
    def fps(self) -> float | None:
        """Common frame rate of the sources, frames per second (None if no source knows it)."""
        return self._fps

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(self._sources)

    @property
    def sources(self) -> Mapping[str, FrameSource]:
        """Camera name -> source (read-only view)."""
        return MappingProxyType(self._sources)

    @property
    def counts(self) -> dict[str, int]:
        """Camera name -> frames that camera really has (before any trimming)."""
        return {k: s.n_frames for k, s in self._sources.items()}

    @property
    def trimmed(self) -> bool:
        """True when some camera has more frames than ``n_frames``."""
        return any(s.n_frames != self._n_frames for s in self._sources.values())

    @property
    def sizes(self) -> dict[str, tuple[int, int]]:
        """Camera name -> (width, height) px."""
        return {k: s.size for k, s in self._sources.items()}

    def __len__(self) -> int:
        return self._n_frames

    # ----- reading -------------------------------------------------------------------------
    def _decode(self, i: int) -> tuple[np.ndarray, ...]:
        srcs = list(self._sources.values())
        if self._workers > 1 and len(srcs) > 1:
            if self._executor is None:
                self._executor = ThreadPoolExecutor(self._workers, thread_name_prefix="fieldtrack-decode")
            images = tuple(self._executor.map(lambda s: s.read(i), srcs))
        else:
            images = tuple(s.read(i) for s in srcs)
        for im in images:
            im.setflags(write=False)
        return images

    def frame(self, i: int) -> tuple[np.ndarray, ...]:
        """Multi-view frame ``i``: one (H, W, 3) uint8 RGB image per camera, in rig order.

        The arrays are shared with the cache and therefore read-only; copy one to modify it.
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"frame index {i!r}, expected an int")
        if not 0 <= i < self._n_frames:
            raise IndexError(f"frame {i} out of range, expected 0 <= frame < {self._n_frames}")
        i = int(i)
        with self._lock:
            if i in self._cache:
                self._cache.move_to_end(i)
                return self._cache[i]
        images = self._decode(i)
        if self._cache_size:
            with self._lock:
                self._cache[i] = images
                self._cache.move_to_end(i)
                while len(self._cache) > self._cache_size:
                    self._cache.popitem(last=False)
        return images

    def iter_frames(self, start: int = 0, stop: int | None = None) -> Iterator[tuple[int, tuple[np.ndarray, ...]]]:
        """Yield ``(i, images)`` for ``start <= i < stop`` (default: to the end), decoding sequentially."""
        stop = self._n_frames if stop is None else min(int(stop), self._n_frames)
        if not 0 <= start <= self._n_frames:
            raise IndexError(f"start {start} out of range, expected 0 <= start <= {self._n_frames}")
        for i in range(int(start), stop):
            yield i, self.frame(i)

    def cached(self) -> tuple[int, ...]:
        """Indices in the cache, least recently used first."""
        with self._lock:
            return tuple(self._cache)

    def close(self) -> None:
        """Release the decoders and threads; reading afterwards raises."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
        for s in self._sources.values():
            s.close()
        with self._lock:
            self._cache.clear()

    def __repr__(self) -> str:
        return f"MultiViewFrames({list(self._sources)}, {self._n_frames} frames, fps={self._fps})"
