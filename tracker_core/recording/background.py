"""Background plates: one image of the empty scene per camera.

A plate is a still image (.png/.jpg) used as is, or a video of the empty scene whose per-pixel
temporal median over up to ``max_frames`` evenly spaced frames becomes the plate (the median
removes anything that passes through in fewer than half of those frames, and sensor noise).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tracker_core.errors import RecordingError
from tracker_core.recording.frames import FrameSource, VideoFrames, read_image
from tracker_core.recording.layout import IMAGE_EXTENSIONS

DEFAULT_PLATE_FRAMES = 50


def plate_frame_indices(n_frames: int, max_frames: int = DEFAULT_PLATE_FRAMES) -> np.ndarray:
    """Up to ``max_frames`` evenly spaced indices in ``[0, n_frames)``, first and last included.

    Returns
    -------
    ndarray of shape (k,), int64, strictly increasing, k = min(n_frames, max_frames)
    """
    if n_frames < 1 or max_frames < 1:
        raise ValueError(f"n_frames={n_frames}, max_frames={max_frames}, expected both >= 1")
    k = min(n_frames, max_frames)
    return np.unique(np.round(np.linspace(0, n_frames - 1, k)).astype(np.int64))


def median_plate(source: FrameSource, *, max_frames: int = DEFAULT_PLATE_FRAMES) -> np.ndarray:
    """Per-pixel temporal median of evenly spaced frames of ``source``.

    Returns
    -------
    ndarray of shape (H, W, 3), uint8, RGB
        For an even number of frames the mean of the two middle values, rounded half to even.
    """
    indices = plate_frame_indices(source.n_frames, max_frames)
    stack = np.stack([source.read(int(i)) for i in indices])  # increasing: mostly sequential decoding
    plate = np.median(stack, axis=0, overwrite_input=True)
    return np.round(plate).astype(np.uint8)


def load_plate(
    path: str | Path,
    *,
    expected_size: tuple[int, int] | None = None,
    camera: str | None = None,
    max_frames: int = DEFAULT_PLATE_FRAMES,
) -> np.ndarray:
    """The background plate stored at ``path`` (still image or video).

    Parameters
    ----------
    path : str or Path
        .png/.jpg/.jpeg image, or a video of the empty scene.
    expected_size : (int, int) or None
        (width, height) px the plate must have (the camera's size).
    camera : str or None
        Camera name, for the error message.
    max_frames : int
        Frames sampled from a video for the median.

    Returns
    -------
    ndarray of shape (H, W, 3), uint8, RGB

    Raises
    ------
    RecordingError
        The file does not decode, or its size is not ``expected_size``.
    """
    path = Path(path)
    if path.suffix.lower() in IMAGE_EXTENSIONS:
        plate = read_image(path)
    else:
        video = VideoFrames(path)
        try:
            plate = median_plate(video, max_frames=max_frames)
        finally:
            video.close()
    size = (int(plate.shape[1]), int(plate.shape[0]))
    if expected_size is not None and size != tuple(expected_size):
        who = f"camera {camera!r}" if camera else "the camera"
        raise RecordingError(
            path, "size", f"{size[0]}x{size[1]} px",
            f"{expected_size[0]}x{expected_size[1]} px (the image size of {who})",
        )
    plate.setflags(write=False)
    return plate
