"""Silhouettes without a background plate: adaptive background models (method step 1).

Three models, chosen by :attr:`AdaptiveConfig.method`:

- ``"mog2"``: OpenCV's Gaussian-mixture model (Zivkovic 2004), shadow pixels rejected;
- ``"knn"``: OpenCV's k-nearest-neighbour model, shadow pixels rejected;
- ``"median"``: a temporal median of frames sampled every ``median_every`` frames, used as a
  plate by :class:`~tracker_core.segmentation.background.PlateSegmenter` (so it gets the
  same shadow-robust colour test).

Each model's raw foreground goes through the same
:func:`~tracker_core.segmentation.background.clean_mask` as plate subtraction. The median
model is pure functions (:func:`add_sample`, :func:`temporal_median_plate`) with the class
as a thin wrapper; the OpenCV models keep their state inside OpenCV.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.segmentation.background import (
    PlateSegmenter,
    SegmentationConfig,
    check_rgb_image,
    clean_mask,
)

__all__ = ["AdaptiveConfig", "AdaptiveSegmenter", "temporal_median_plate", "add_sample"]

_METHODS = ("mog2", "knn", "median")


@dataclass(frozen=True)
class AdaptiveConfig:
    """Parameters of the plate-less background models.

    Attributes
    ----------
    method : str
        ``"mog2"``, ``"knn"`` or ``"median"``.
    warmup_frames : int
        Frames seen before :meth:`AdaptiveSegmenter.update` returns a non-empty mask.
    history_frames : int
        Length of the MOG2/KNN history, frames.
    mog2_var_threshold : float
        MOG2 squared Mahalanobis distance for a pixel to match a Gaussian (OpenCV default 16).
    knn_dist2_threshold : float
        KNN squared distance threshold, squared 8-bit units (OpenCV default 400).
    learning_rate : float
        MOG2/KNN learning rate per frame in [0, 1], or -1 for OpenCV's automatic rate
        (``1 / min(2 n, history)``, fast at the start). The automatic rate learns a slowly
        moving person into the background within a few tens of frames (MOG2 counts any
        colour seen in more than 10 % of the recent frames as background), so the default
        is a fixed 0.005 (a time constant of about 200 frames).
    median_frames : int
        Frames in the median model's buffer (odd, so the median is one of the samples).
    median_every : int
        The median model samples one frame in ``median_every``.
    """

    method: str = "mog2"
    warmup_frames: int = 30
    history_frames: int = 300
    mog2_var_threshold: float = 16.0
    knn_dist2_threshold: float = 400.0
    learning_rate: float = 0.005
    median_frames: int = 15
    median_every: int = 4

    def __post_init__(self) -> None:
        def bad(field: str, value: object, expected: str) -> InputError:
            return InputError("AdaptiveConfig", field, f"got {value!r}", expected)

        if self.method not in _METHODS:
            raise bad("method", self.method, " or ".join(repr(m) for m in _METHODS))
        if self.warmup_frames < 1:
            raise bad("warmup_frames", self.warmup_frames, ">= 1")
        if self.history_frames < 1:
            raise bad("history_frames", self.history_frames, ">= 1")
        if not (self.learning_rate == -1.0 or 0.0 <= self.learning_rate <= 1.0):
            raise bad("learning_rate", self.learning_rate, "-1 or in [0, 1]")
        if self.median_frames < 1 or self.median_frames % 2 == 0:
            raise bad("median_frames", self.median_frames, "an odd integer >= 1")
        if self.median_every < 1:
            raise bad("median_every", self.median_every, ">= 1")


def temporal_median_plate(frames: Sequence[np.ndarray] | np.ndarray, *,
                          max_frames: int | None = None) -> np.ndarray:
    """Background plate as the per-pixel median of frames.

    A person who keeps moving covers each pixel in fewer than half the frames, so the
    median is the background there.

    Parameters
    ----------
    frames : sequence of ndarray of shape (H, W, 3) and dtype uint8, or ndarray (N, H, W, 3)
        RGB frames of one camera.
    max_frames : int, optional
        Use at most this many frames, evenly spaced over the sequence.

    Returns
    -------
    plate : ndarray of shape (H, W, 3) and dtype uint8

    Raises
    ------
    InputError
        When there are no frames or they differ in shape or dtype.
    """
    if len(frames) == 0:
        raise InputError("temporal_median_plate", "frames", "no frames", "at least one frame")
    index = np.arange(len(frames))
    if max_frames is not None and len(frames) > max_frames:
        index = np.unique(np.linspace(0, len(frames) - 1, max_frames).round().astype(int))
    first = check_rgb_image(frames[int(index[0])], source="temporal_median_plate", field="frames[0]")
    stack = np.empty((len(index), *first.shape), dtype=np.uint8)
    for k, i in enumerate(index):
        frame = check_rgb_image(frames[int(i)], source="temporal_median_plate", field=f"frames[{i}]")
        if frame.shape != first.shape:
            raise InputError("temporal_median_plate", f"frames[{i}]", f"shape {frame.shape}",
                             f"{first.shape} like frames[0]")
        stack[k] = frame
    n = len(index)
    # np.partition on uint8 is exact and much cheaper than np.median's float path.
    low = np.partition(stack, (n - 1) // 2, axis=0)[(n - 1) // 2]
    if n % 2 == 1:
        return low
    high = np.partition(stack, n // 2, axis=0)[n // 2]
    return ((low.astype(np.uint16) + high + 1) // 2).astype(np.uint8)


def add_sample(buffer: tuple[np.ndarray, ...], image: np.ndarray, frame_index: int,
               config: AdaptiveConfig) -> tuple[np.ndarray, ...]:
    """The median model's buffer after seeing frame ``frame_index`` (pure).

    Parameters
    ----------
    buffer : tuple of ndarray of shape (H, W, 3) and dtype uint8
        Sampled frames so far, oldest first.
    image : ndarray of shape (H, W, 3) and dtype uint8
    frame_index : int
        0-based index of ``image`` in the sequence; sampled when divisible by ``median_every``.
    config : AdaptiveConfig

    Returns
    -------
    buffer : tuple of ndarray
        At most ``median_frames`` frames; the same tuple when the frame is not sampled.
    """
    if frame_index % config.median_every != 0:
        return buffer
    return (*buffer, image.copy())[-config.median_frames:]


class AdaptiveSegmenter:
    """Stateful silhouette extractor for footage without a background plate.

    Parameters
    ----------
    config : AdaptiveConfig
    segmentation : SegmentationConfig
        Clean-up (morphology, components) and, for ``"median"``, the colour test.

    Examples
    --------
    >>> seg = AdaptiveSegmenter(AdaptiveConfig(method="mog2"))   # doctest: +SKIP
    >>> masks = [seg.update(frame) for frame in frames]           # doctest: +SKIP
    """

    def __init__(self, config: AdaptiveConfig = AdaptiveConfig(),
                 segmentation: SegmentationConfig = SegmentationConfig()) -> None:
        self.config = config
        self.segmentation = segmentation
        self.frames_seen = 0
        self._shape: tuple[int, ...] | None = None
        self._buffer: tuple[np.ndarray, ...] = ()
        self._plate: PlateSegmenter | None = None
        if config.method == "mog2":
            self._model = cv2.createBackgroundSubtractorMOG2(
                history=config.history_frames, varThreshold=config.mog2_var_threshold,
                detectShadows=True)
        elif config.method == "knn":
            self._model = cv2.createBackgroundSubtractorKNN(
                history=config.history_frames, dist2Threshold=config.knn_dist2_threshold,
                detectShadows=True)
        else:
            self._model = None

    @property
    def ready(self) -> bool:
        """True once ``warmup_frames`` frames have been seen."""
        return self.frames_seen >= self.config.warmup_frames

    def background(self) -> np.ndarray | None:
        """Current background estimate, (H, W, 3) uint8 RGB, or None before any frame."""
        if self._model is not None:
            return None if self.frames_seen == 0 else self._model.getBackgroundImage()
        return None if not self._buffer else temporal_median_plate(self._buffer)

    def raw(self, image: np.ndarray) -> np.ndarray:
        """Learn from ``image`` and return its per-pixel foreground before clean-up, (H, W) bool."""
        image = check_rgb_image(image, source="AdaptiveSegmenter", field="image")
        if self._shape is None:
            self._shape = image.shape
        elif image.shape != self._shape:
            raise InputError("AdaptiveSegmenter", "image", f"shape {image.shape}",
                             f"{self._shape} like the earlier frames")
        index = self.frames_seen
        self.frames_seen += 1
        if self._model is not None:
            # 255 = foreground, 127 = shadow (rejected), 0 = background.
            labels = self._model.apply(image, learningRate=self.config.learning_rate)
            return labels == 255
        buffer = add_sample(self._buffer, image, index, self.config)
        if buffer is not self._buffer:
            self._buffer = buffer
            self._plate = PlateSegmenter(temporal_median_plate(buffer), self.segmentation)
        return self._plate.raw(image)

    def update(self, image: np.ndarray) -> np.ndarray:
        """Learn from ``image`` and return its silhouette, (H, W) bool.

        All False until the model is :attr:`ready`.
        """
        raw = self.raw(image)
        if not self.ready:
            return np.zeros(raw.shape, dtype=bool)
        return clean_mask(raw, self.segmentation)

    def warm_up(self, frames: Sequence[np.ndarray]) -> None:
        """Feed ``frames`` to the model, discarding their masks."""
        for frame in frames:
            self.raw(frame)
