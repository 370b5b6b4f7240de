"""Skin-colour pixels and blobs, the hand and foot positions of Eq. 12-17.

Two box models in a colour space that separates brightness from chromaticity:

- ``"ycrcb"`` (default): ``Cr`` in [133, 173] and ``Cb`` in [77, 127] (Chai & Ngan 1999),
  8-bit ITU-R BT.601 values as OpenCV computes them;
- ``"hsv"``: hue in [0, 50] degrees, saturation in [0.23, 0.68], value in [0.35, 1]
  (Sobottka & Pitas 1996).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.segmentation.background import check_mask, check_rgb_image

__all__ = ["SkinConfig", "Blob", "detect_skin", "skin_blobs"]

_MODELS = ("ycrcb", "hsv")


@dataclass(frozen=True)
class SkinConfig:
    """Skin colour model.

    Attributes
    ----------
    model : str
        ``"ycrcb"`` or ``"hsv"``.
    y_range, cr_range, cb_range : tuple of float
        Inclusive (low, high) bounds of Y, Cr, Cb, 8-bit units (``"ycrcb"`` model).
    hue_deg : tuple of float
        Inclusive hue interval, degrees in [0, 360); ``low > high`` wraps through 0
        (e.g. ``(340, 50)``) (``"hsv"`` model).
    saturation, value : tuple of float
        Inclusive bounds of saturation and value, fractions in [0, 1] (``"hsv"`` model).
    open_px : int
        Diameter of the elliptical opening that removes isolated skin pixels (0 = none).
    min_blob_area_px : int
        Smallest blob the tracker uses, px; pass it to :func:`skin_blobs`.
    """

    model: str = "ycrcb"
    y_range: tuple[float, float] = (0.0, 255.0)
    cr_range: tuple[float, float] = (133.0, 173.0)
    cb_range: tuple[float, float] = (77.0, 127.0)
    hue_deg: tuple[float, float] = (0.0, 50.0)
    saturation: tuple[float, float] = (0.23, 0.68)
    value: tuple[float, float] = (0.35, 1.0)
    open_px: int = 3
    min_blob_area_px: int = 30

    def __post_init__(self) -> None:
        if self.model not in _MODELS:
            raise InputError("SkinConfig", "model", f"got {self.model!r}", "'ycrcb' or 'hsv'")
        for name in ("y_range", "cr_range", "cb_range", "saturation", "value"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise InputError("SkinConfig", name, f"got {(lo, hi)!r}", "low <= high")
        lo, hi = self.hue_deg
        if not (0 <= lo < 360 and 0 <= hi <= 360):
            raise InputError("SkinConfig", "hue_deg", f"got {(lo, hi)!r}", "degrees in [0, 360]")
        if self.open_px < 0 or self.min_blob_area_px < 1:
            raise InputError("SkinConfig", "open_px/min_blob_area_px",
                             f"got {(self.open_px, self.min_blob_area_px)!r}",
                             "open_px >= 0, min_blob_area_px >= 1")


@dataclass(frozen=True, eq=False)
class Blob:
    """One connected skin region.

    Attributes
    ----------
    centroid : ndarray of shape (2,) and dtype float64
        Mean pixel position (u, v), px.
    area : int
        Number of pixels.
    bbox : tuple of int
        (u0, v0, width, height) of the bounding box, px.
    """

    centroid: np.ndarray
    area: int
    bbox: tuple[int, int, int, int]


def _within(channel: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    return (channel >= bounds[0]) & (channel <= bounds[1])


def detect_skin(image: np.ndarray, config: SkinConfig = SkinConfig(),
                mask: np.ndarray | None = None) -> np.ndarray:
    """Pixels of skin colour.

    Parameters
    ----------
    image : ndarray of shape (H, W, 3) and dtype uint8
        RGB image.
    config : SkinConfig
    mask : ndarray of shape (H, W) and dtype bool, optional
        Restrict the answer to these pixels (usually the person's silhouette).

    Returns
    -------
    skin : ndarray of shape (H, W) and dtype bool
    """
    image = check_rgb_image(image, source="detect_skin")
    if mask is None:
        return _detect_skin(image, config, None)
    mask = check_mask(mask, source="detect_skin", shape=image.shape[:2])
    # Only the mask's bounding box can hold skin; grown by more than the opening reaches,
    # the crop's answer is the whole image's (the test is per pixel, zero around the crop).
    skin = np.zeros(mask.shape, dtype=bool)
    x, y, bw, bh = cv2.boundingRect(mask.view(np.uint8))
    if bw == 0 or bh == 0:
        return skin
    r = config.open_px // 2 + 1
    h, w = mask.shape
    y0, y1, x0, x1 = max(0, y - r), min(h, y + bh + r), max(0, x - r), min(w, x + bw + r)
    skin[y0:y1, x0:x1] = _detect_skin(np.ascontiguousarray(image[y0:y1, x0:x1]), config,
                                      mask[y0:y1, x0:x1])
    return skin


def _detect_skin(image: np.ndarray, config: SkinConfig, mask: np.ndarray | None) -> np.ndarray:
    """:func:`detect_skin` of checked inputs."""
    if config.model == "ycrcb":
        ycrcb = cv2.cvtColor(image, cv2.COLOR_RGB2YCrCb)
        skin = (_within(ycrcb[..., 0], config.y_range) & _within(ycrcb[..., 1], config.cr_range)
                & _within(ycrcb[..., 2], config.cb_range))
    else:
        # Full-range hue: 0..255 maps to 0..360 degrees.
        hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
        hue = hsv[..., 0] * (360.0 / 256.0)
        lo, hi = config.hue_deg
        in_hue = (hue >= lo) & (hue <= hi) if lo <= hi else (hue >= lo) | (hue <= hi)
        skin = (in_hue & _within(hsv[..., 1] / 255.0, config.saturation)
                & _within(hsv[..., 2] / 255.0, config.value))
    if mask is not None:
        skin &= mask
    if config.open_px > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.open_px, config.open_px))
        skin = cv2.morphologyEx(skin.view(np.uint8), cv2.MORPH_OPEN, kernel).view(bool)
    return skin


def skin_blobs(mask: np.ndarray, min_area: int) -> list[Blob]:
    """Connected skin regions of at least ``min_area`` pixels, largest first.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Skin pixels, e.g. from :func:`detect_skin`.
    min_area : int
        Smallest area kept, px (``SkinConfig.min_blob_area_px``).

    Returns
    -------
    blobs : list of Blob
        8-connected components, sorted by decreasing area (ties by position).
    """
    mask = check_mask(mask, source="skin_blobs")
    x, y, bw, bh = cv2.boundingRect(mask.view(np.uint8))
    if bw == 0 or bh == 0:
        return []
    # Label the bounding box only, from an even pixel (the labelling scans 2 x 2 blocks, so the
    # components come in the whole image's order), and shift the statistics back. Centroids
    # are integer pixel sums over the area, recovered exactly from the crop's.
    h, w = mask.shape
    x0, y0 = x - x % 2, y - y % 2
    x1, y1 = min(w, x + bw + 1), min(h, y + bh + 1)
    crop = np.ascontiguousarray(mask[y0:y1, x0:x1]).view(np.uint8)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(crop, connectivity=8)
    offset = np.array([x0, y0], dtype=np.float64)
    blobs = []
    for i in range(1, n):
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < min_area:
            continue
        sums = np.rint(centroids[i] * area) + offset * area
        blobs.append(Blob(centroid=sums / area, area=area,
                          bbox=(int(stats[i, 0]) + x0, int(stats[i, 1]) + y0,
                                int(stats[i, 2]), int(stats[i, 3]))))
    return sorted(blobs, key=lambda b: -b.area)
