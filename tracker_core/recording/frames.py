"""Frame sources: one camera's frames (a video file or an image folder), read by index.

Every source returns images as (H, W, 3) uint8 **RGB** (OpenCV's BGR is converted here, once).
``VideoFrames`` is the single wrapper around ``cv2.VideoCapture`` and smooths over its quirks:

- the container header's frame count is not trusted (the uu-sitting AVIs say 428 and decode
  426); the count is found by decoding the file once with ``grab()`` and memoised per
  (path, mtime, size) for the life of the process;
- reading frame ``i`` right after ``i - 1`` decodes sequentially (fast); a short jump forward
  grabs the frames in between; anything else seeks with ``CAP_PROP_POS_FRAMES``, which OpenCV's
  FFmpeg backend makes exact by decoding forward from the previous key frame;
- stepping backwards frame by frame reads a few frames behind at once (see ``VideoFrames``).

Sources are safe to read from several threads (each holds a lock). Reading all cameras together,
with a cache, is ``multiview.MultiViewFrames``.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from tracker_core.errors import RecordingError
from tracker_core.recording.layout import IMAGE_EXTENSIONS, list_images

# A forward jump of at most this many frames grabs instead of seeking (a seek decodes from the
# previous key frame, typically 12-250 frames back, so grabbing a few is always cheaper).
_MAX_GRAB_AHEAD = 16

_count_cache: dict[tuple[str, int, int], tuple[int, tuple[int, int], float | None]] = {}
_count_lock = threading.Lock()


def _bgr_to_rgb(bgr: np.ndarray) -> np.ndarray:
    if bgr.ndim == 2:
        return cv2.cvtColor(bgr, cv2.COLOR_GRAY2RGB)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


@runtime_checkable
class FrameSource(Protocol):
    """One camera's frames, addressable by index.

    Attributes
    ----------
    path : Path
        The video file or image folder.
    n_frames : int
        Number of frames that really decode.
    fps : float or None
        Frame rate in frames per second; None when the source does not know it (image folders).
    size : tuple of int
        (width, height) in pixels.
    """

    path: Path

    @property
    def n_frames(self) -> int: ...

    @property
    def fps(self) -> float | None: ...

    @property
    def size(self) -> tuple[int, int]: ...

    def read(self, i: int) -> np.ndarray:
        """Frame ``i`` (0-based) as (H, W, 3) uint8 RGB."""
        ...

    def close(self) -> None: ...


def _check_index(i: int, n: int, path: Path) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
        raise TypeError(f"{path}: frame index {i!r}, expected an int")
    if not 0 <= i < n:
        raise IndexError(f"{path}: frame {i} out of range, expected 0 <= frame < {n}")
    return int(i)


def _open_capture(path: Path) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise RecordingError(path, "video", "OpenCV cannot open it", "a video file OpenCV's FFmpeg backend decodes")
    return cap


def probe_video(path: str | Path) -> tuple[int, tuple[int, int], float | None]:
    """(decoded frame count, (width, height) px, header fps or None) of a video, memoised.

    The count is found by decoding every frame once (``grab()``; about 0.3 ms per frame at
    644x486), because container headers are often wrong. The result is cached in memory per
    (resolved path, mtime_ns, size), so a rewritten file is probed again.

    Raises
    ------
    RecordingError
        The file does not open or has no decodable frame.
    """
    path = Path(path).resolve()
    try:
        st = path.stat()
    except FileNotFoundError:
        raise RecordingError(path, "video", "file not found", "an existing video file") from None
    key = (str(path), st.st_mtime_ns, st.st_size)
    with _count_lock:
        if key in _count_cache:
            return _count_cache[key]
    cap = _open_capture(path)
    try:
        ok, first = cap.read()
        if not ok or first is None:
            raise RecordingError(path, "frames", "no frame decodes", "a video with at least one frame")
        n = 1
        while cap.grab():
            n += 1
        fps = float(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()
    result = (n, (int(first.shape[1]), int(first.shape[0])), fps if np.isfinite(fps) and fps > 0 else None)
    with _count_lock:
        _count_cache[key] = result
    return result


class VideoFrames:
    """Frames of one video file through ``cv2.VideoCapture``.

    Stepping backwards one frame at a time (the workbench's "previous frame") would cost a full
    seek per frame, i.e. decoding from the previous key frame (up to ~300 frames in uu-sitting).
    So a backward step that needs a seek seeks ``read_behind - 1`` frames further back and keeps
    the frames decoded on the way (at most ``read_behind`` RGB images, about 0.9 MB each at
    644x486): the next steps back are copies.

    Parameters
    ----------
    path : str or Path
        A video OpenCV can decode (.mp4, .avi...).
    read_behind : int
        Frames kept when stepping backwards (1 disables it).

    Raises
    ------
    RecordingError
        The video does not open or has no decodable frame.
    """

    def __init__(self, path: str | Path, *, read_behind: int = 8) -> None:
        self.path = Path(path).resolve()
        self._n_frames, self._size, self._fps = probe_video(self.path)
        self._cap = _open_capture(self.path)
        self._next = 0  # index of the frame the next cap.read() returns
        self._last = -1  # index of the frame last asked for
        self._read_behind = max(1, int(read_behind))
        self._behind: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()

    @property
    def n_frames(self) -> int:
        return self._n_frames

    @property
    def fps(self) -> float | None:
        return self._fps

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    def _decode_next(self, i: int) -> np.ndarray:
        """Decode the frame at the capture's position, which must be ``i``."""
        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            self._next = -(10**9)  # unknown position: the next read seeks
            raise RecordingError(self.path, f"frame {i}", "failed to decode", f"{self._n_frames} decodable frames")
        self._next = i + 1
        return _bgr_to_rgb(bgr)

    def _move_to(self, i: int) -> None:
        """Position the capture so that the next ``cap.read()`` returns frame ``i``."""
        if i < self._next or i - self._next > _MAX_GRAB_AHEAD:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, i)
            self._next = i
            return
        while self._next < i:
            if not self._cap.grab():
                failed, self._next = self._next, -(10**9)
                raise RecordingError(self.path, f"frame {failed}", "failed to decode", f"{self._n_frames} frames")
            self._next += 1

    def read(self, i: int) -> np.ndarray:
        """Frame ``i`` as a new (H, W, 3) uint8 RGB array; sequential when ``i`` follows the last read."""
        i = _check_index(i, self._n_frames, self.path)
        with self._lock:
            if self._cap is None:
                raise RecordingError(self.path, "video", "read after close()", "an open source")
            stepped_back, self._last = i == self._last - 1, i
            if i in self._behind:
                return self._behind[i].copy()
            if stepped_back and i < self._next and self._read_behind > 1:
                first = max(0, i - self._read_behind + 1)
                self._move_to(first)
                self._behind = {j: self._decode_next(j) for j in range(first, i + 1)}
                return self._behind[i].copy()
            self._behind = {}
            self._move_to(i)
            return self._decode_next(i)

    def close(self) -> None:
        with self._lock:
            if self._cap is not None:
                self._cap.release()
                self._cap = None

    def __repr__(self) -> str:
        return f"VideoFrames({str(self.path)!r}, {self._n_frames} frames, {self._size[0]}x{self._size[1]}, fps={self._fps})"


def read_image(path: str | Path) -> np.ndarray:
    """A still image file as (H, W, 3) uint8 RGB.

    Raises
    ------
    RecordingError
        The file does not decode (missing, truncated or not an image).
    """
    path = Path(path)
    data = np.fromfile(str(path), dtype=np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if bgr is None:
        raise RecordingError(path, "image", "failed to decode", "a readable " + "/".join(IMAGE_EXTENSIONS) + " file")
    return _bgr_to_rgb(bgr)


class ImageFolderFrames:
    """Frames stored as one image per frame in a folder, in natural file-name order.

    Parameters
    ----------
    folder : str or Path
        Folder of .png/.jpg/.jpeg files (``frame2.png`` comes before ``frame10.png``).
    fps : float or None
        Frame rate to report (image files carry none).

    Raises
    ------
    RecordingError
        The folder has no images or its first image does not decode. A later image that fails
        to decode, or whose size differs from the first, raises when it is read.
    """

    def __init__(self, folder: str | Path, *, fps: float | None = None) -> None:
        self.path = Path(folder).resolve()
        if not self.path.is_dir():
            raise RecordingError(self.path, "images", "folder not found", "a folder of frame images")
        self.files = tuple(list_images(self.path))
        if not self.files:
            raise RecordingError(
                self.path, "images", "no frame images", "one " + "/".join(IMAGE_EXTENSIONS) + " file per frame"
            )
        first = read_image(self.files[0])
        self._size = (int(first.shape[1]), int(first.shape[0]))
        self._fps = fps

    @property
    def n_frames(self) -> int:
        return len(self.files)

    @property
    def fps(self) -> float | None:
        return self._fps

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    def read(self, i: int) -> np.ndarray:
        """Frame ``i`` as (H, W, 3) uint8 RGB."""
        i = _check_index(i, len(self.files), self.path)
        image = read_image(self.files[i])
        if (image.shape[1], image.shape[0]) != self._size:
            raise RecordingError(
                self.files[i], "size", f"{image.shape[1]}x{image.shape[0]} px",
                f"{self._size[0]}x{self._size[1]} px like {self.files[0].name}",
            )
        return image

    def close(self) -> None:
        """Nothing to release (files are opened per read)."""

    def __repr__(self) -> str:
        return f"ImageFolderFrames({str(self.path)!r}, {len(self.files)} frames, {self._size[0]}x{self._size[1]})"
