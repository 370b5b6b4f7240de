"""Silhouette by subtracting a background plate, robust to cast shadows (method step 1).

Colour model (per pixel, after an optional median filter of image and plate, which
removes sensor noise without moving edges as a Gaussian blur would): write the
image colour ``I`` and the plate colour ``B`` as RGB vectors in 8-bit units and split ``I``
into its part along ``B`` and the rest,

    alpha = (I . B) / |B|^2            brightness ratio (1 = same brightness as the plate)
    CD    = |I - alpha B|              colour distortion, 8-bit units

A shadow darkens the plate but keeps its chromaticity: ``alpha`` in
``[shadow_min_ratio, 1]`` and a small ``CD``. A pixel is foreground when

- its chromaticity differs: ``CD > max(chroma_threshold * |I|, chroma_floor)``
  (``CD / |I|`` is the sine of the angle between ``I`` and ``B``; the floor keeps dark,
  noisy pixels from flipping), or
- it is darker than any shadow: ``alpha < shadow_min_ratio`` and ``(1 - alpha)|B| > noise_floor``, or
- it is brighter than the plate: ``alpha > highlight_max_ratio`` and
  ``(alpha - 1)|B| > noise_floor``.

The raw mask is then cleaned by :func:`clean_mask`: morphological opening and closing,
small enclosed holes filled, and only the person-sized connected components kept.

:class:`PlateSegmenter` gives :func:`colour_foreground`'s mask bit for bit, faster: what depends
only on the plate is computed once, and the rest a few rows at a time on the 8-bit channels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.errors import InputError

__all__ = [
    "SegmentationConfig",
    "PlateSegmenter",
    "segment_with_plate",
    "colour_foreground",
    "clean_mask",
    "check_rgb_image",
    "check_mask",
]


@dataclass(frozen=True)
class SegmentationConfig:
    """Parameters of plate subtraction and of the mask clean-up shared by every segmenter.

    Attributes
    ----------
    median_px : int
        Aperture of the median filter applied to image and plate, px (odd; 0 or 1 = none).
    chroma_threshold : float
        Largest sine of the angle between image and plate colour still counted as
        background (unitless, 0.08 is about 4.6 degrees).
    shadow_min_ratio : float
        Darkest brightness ratio ``alpha`` a shadow can have (unitless, in (0, 1)). The
        trade-off of dark clothes against deep shadows: at 0.5 grey trousers over a dark
        floor tile stay foreground (``fieldtrack bench accuracy``: two synthetic people on 4
        cameras 59 mm against 159 mm at 0.35, sit down and stand up 98 against 199 mm), while
        uu-sitting's contact shadows join its silhouette (IoU 0.75 to 0.81 against 0.78 to
        0.82). ``benchmarks/configs/real-footage.toml`` holds the other choice.
    highlight_max_ratio : float
        Brightest ratio still counted as background (unitless, >= 1).
    noise_floor : float
        Smallest brightness difference (along the plate colour) that can be foreground,
        8-bit RGB units. Brightness drifts with exposure and lighting far more than hue.
    chroma_floor : float
        Smallest colour distortion ``CD`` that can be foreground, 8-bit RGB units. Sensor
        noise gives a median ``CD`` of about 2 (rendered and real footage alike); a shaded
        hand over a beige floor has ``CD`` 12 to 18, and at 15 the hands fell out of the
        silhouette and the fit hid the forearms in the torso. Low floors let in the colour
        fringe that video compression (chroma subsampling) leaves around a person.
    open_px, close_px : int
        Diameters of the elliptical opening and closing kernels, px (0 = skip).
    min_area_fraction : float
        Smallest connected component kept, as a fraction of the image area.
    max_components : int
        Largest number of components kept (the largest ones), e.g. the number of people.
    max_hole_area_fraction : float
        Background holes enclosed by the foreground smaller than this fraction of the
        image area are filled (0 = keep every hole).
    """

    median_px: int = 3
    chroma_threshold: float = 0.08
    shadow_min_ratio: float = 0.5
    highlight_max_ratio: float = 1.3
    noise_floor: float = 15.0
    chroma_floor: float = 9.0
    open_px: int = 3
    close_px: int = 7
    min_area_fraction: float = 0.002
    max_components: int = 4
    max_hole_area_fraction: float = 0.0005

    def __post_init__(self) -> None:
        _require(self.median_px in (0, 1) or (self.median_px >= 3 and self.median_px % 2 == 1),
                 "median_px", self.median_px, "0, 1 or an odd integer >= 3")
        _require(self.chroma_threshold > 0, "chroma_threshold", self.chroma_threshold, "> 0")
        _require(0 < self.shadow_min_ratio < 1, "shadow_min_ratio", self.shadow_min_ratio, "in (0, 1)")
        _require(self.highlight_max_ratio >= 1, "highlight_max_ratio", self.highlight_max_ratio, ">= 1")
        _require(self.noise_floor >= 0, "noise_floor", self.noise_floor, ">= 0")
        _require(self.chroma_floor >= 0, "chroma_floor", self.chroma_floor, ">= 0")
        _require(self.open_px >= 0 and self.close_px >= 0, "open_px/close_px",
                 (self.open_px, self.close_px), "integers >= 0")
        _require(0 <= self.min_area_fraction < 1, "min_area_fraction", self.min_area_fraction, "in [0, 1)")
        _require(self.max_components >= 1, "max_components", self.max_components, ">= 1")
        _require(0 <= self.max_hole_area_fraction < 1, "max_hole_area_fraction",
                 self.max_hole_area_fraction, "in [0, 1)")


def _require(ok: bool, field: str, value: object, expected: str) -> None:
    if not ok:
        raise InputError("SegmentationConfig", field, f"got {value!r}", expected)


def check_rgb_image(image: np.ndarray, *, source: str, field: str = "image") -> np.ndarray:
    """Check that ``image`` is an (H, W, 3) uint8 RGB array and return it as an ndarray.

    Raises
    ------
    InputError
        Naming ``source`` and ``field`` when the shape or dtype is wrong.
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 2 or image.shape[1] < 2:
        raise InputError(source, field, f"shape {image.shape}", "(H, W, 3) RGB with H, W >= 2")
    if image.dtype != np.uint8:
        raise InputError(source, field, f"dtype {image.dtype}", "uint8")
    return image


def check_mask(mask: np.ndarray, *, source: str, field: str = "mask",
               shape: tuple[int, int] | None = None) -> np.ndarray:
    """Check that ``mask`` is an (H, W) bool array (of ``shape`` when given) and return it."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.shape[0] < 2 or mask.shape[1] < 2:
        raise InputError(source, field, f"shape {mask.shape}", "(H, W) with H, W >= 2")
    if mask.dtype != np.bool_:
        raise InputError(source, field, f"dtype {mask.dtype}", "bool")
    if shape is not None and mask.shape != tuple(shape):
        raise InputError(source, field, f"shape {mask.shape}", f"{tuple(shape)} like the image")
    return mask


def _filtered(image: np.ndarray, median_px: int) -> np.ndarray:
    if median_px >= 3:
        return cv2.medianBlur(np.ascontiguousarray(image), median_px)
    return np.ascontiguousarray(image)


def _as_float(image: np.ndarray, median_px: int) -> np.ndarray:
    return _filtered(image, median_px).astype(np.float32)


def colour_foreground(image_f: np.ndarray, plate_f: np.ndarray, plate_norm2: np.ndarray,
                      config: SegmentationConfig) -> np.ndarray:
    """Per-pixel shadow-robust colour test, before any clean-up.

    Parameters
    ----------
    image_f, plate_f : ndarray of shape (H, W, 3) and dtype float32
        Image and plate colours, 8-bit units (already median-filtered as the config asks).
    plate_norm2 : ndarray of shape (H, W) and dtype float32
        ``|B|^2`` of the plate, precomputed.
    config : SegmentationConfig

    Returns
    -------
    mask : ndarray of shape (H, W) and dtype bool
        True where the pixel differs from the plate by more than a shadow would.
    """
    plate_norm2 = np.asarray(plate_norm2, dtype=np.float32)
    return _colour_foreground(image_f, plate_f, 1.0 / np.maximum(plate_norm2, np.float32(1e-6)),
                              np.sqrt(plate_norm2), config)


_SUM3 = np.ones((1, 3), np.float32)


def _channel_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel dot product of two (H, W, 3) float32 images, (H, W) float32 (OpenCV, no temporaries in numpy)."""
    return cv2.transform(cv2.multiply(np.ascontiguousarray(a, np.float32),
                                      np.ascontiguousarray(b, np.float32)), _SUM3)


def _colour_foreground(image_f: np.ndarray, plate_f: np.ndarray, plate_inv_norm2: np.ndarray,
                       plate_norm: np.ndarray, config: SegmentationConfig) -> np.ndarray:
    """:func:`colour_foreground` with the plate's ``1 / |B|^2`` and ``|B|`` precomputed."""
    dot = _channel_dot(image_f, plate_f)
    image_norm2 = _channel_dot(image_f, image_f)
    alpha = dot * plate_inv_norm2
    # |I - alpha B|^2 = |I|^2 - alpha^2 |B|^2 (I splits into orthogonal parts); compared, not
    # rooted, so no clamp at 0 is needed.
    cd2 = image_norm2 - alpha * dot
    floor2 = np.float32(config.chroma_floor) ** 2
    colour = cd2 > np.maximum(np.float32(config.chroma_threshold) ** 2 * image_norm2, floor2)
    off = (alpha - 1.0) * plate_norm  # brightness change along the plate colour, 8-bit units
    colour |= (alpha < config.shadow_min_ratio) & (off < -config.noise_floor)
    colour |= (alpha > config.highlight_max_ratio) & (off > config.noise_floor)
    return colour


# Pixels of the colour test at a time (whole rows): a strip keeps its float32 temporaries
# (256 KiB each) in the L2 cache, where a whole 640 x 480 frame's (1.2 MiB each) would not fit.
_STRIP_PX = 1 << 16


def _darker_than_shadow(dot: np.ndarray, plate_inv_norm2: np.ndarray, plate_norm: np.ndarray,
                        config: SegmentationConfig) -> np.ndarray:
    """The darker-than-any-shadow test of :func:`colour_foreground` at float32 ``dot = I . B``."""
    alpha = dot * plate_inv_norm2
    off = np.subtract(alpha, 1.0)
    off *= plate_norm
    test = alpha < config.shadow_min_ratio
    test &= off < -config.noise_floor
    return test


def _brighter_than_plate(dot: np.ndarray, plate_inv_norm2: np.ndarray, plate_norm: np.ndarray,
                         config: SegmentationConfig) -> np.ndarray:
    """The brighter-than-the-plate test of :func:`colour_foreground` at float32 ``dot = I . B``."""
    alpha = dot * plate_inv_norm2
    off = np.subtract(alpha, 1.0)
    off *= plate_norm
    test = alpha > config.highlight_max_ratio
    test &= off > config.noise_floor
    return test


def _first_false(holds, guess: np.ndarray, top: np.ndarray) -> np.ndarray:
    """Per pixel, the smallest whole number ``d`` in ``[0, top)`` where ``holds`` fails, else ``top``.

    Parameters
    ----------
    holds : callable
        ``holds(d, index)`` -> bool array: the test at the float32 whole numbers ``d`` for the
        pixels ``index`` (flat indices; None = all, in order). Pixel by pixel it must hold on an
        initial run of the whole numbers (where it holds at ``d``, it holds below ``d``).
    guess, top : ndarray of shape (N,) and dtype float32
        An estimate of the answer (within 1 of it for almost every pixel) and the end of the
        range (whole numbers below 2^24), for each of the N pixels.

    Returns
    -------
    first : ndarray of shape (N,) and dtype float32
        Whole numbers, exact whatever the guess: where the answer is not within 1 of the guess,
        it is searched for over the whole range.
    """
    lo = np.minimum(np.maximum(guess - 1, 0), top)
    hi = np.minimum(lo + 2, top)
    # Inside the window [lo, hi] the answer is lo plus the number of d in [lo, hi) where the
    # test holds; it is inside iff the test holds at lo - 1 (or lo = 0) and fails at hi (or hi = top).
    first = lo + (holds(lo, None) & (lo < hi))
    first += holds(lo + 1, None) & (lo + 1 < hi)
    inside = (lo == 0) | holds(lo - 1, None)
    inside &= (hi == top) | ~holds(hi, None)
    miss = np.flatnonzero(~inside)
    if miss.size:
        low, high = np.zeros(miss.size, np.float32), top[miss]
        active = np.arange(miss.size)
        while active.size:
            mid = np.floor((low[active] + high[active]) / 2)
            below = holds(mid, miss[active])
            low[active[below]] = mid[below] + 1
            high[active[~below]] = mid[~below]
            active = active[low[active] < high[active]]
        first[miss] = low
    return first


def _brightness_bounds(plate_sum: np.ndarray, plate_norm2: np.ndarray, plate_inv_norm2: np.ndarray,
                       plate_norm: np.ndarray, config: SegmentationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on ``I . B`` equivalent to the shadow and highlight tests, pixel by pixel.

    Both tests depend on the image only through the whole number ``d = I . B`` and are monotone
    in it (``alpha`` and the brightness change are rounded products of ``d`` with non-negative
    numbers), so over the values an 8-bit image can give (``0 .. 255 * sum(B)``) each is one
    comparison of ``d`` with a per-pixel whole number, found here, exactly, by evaluating the
    tests themselves around the real-valued bounds.

    Parameters
    ----------
    plate_sum, plate_norm2 : ndarray of shape (H, W) and dtype float32
        ``B_r + B_g + B_b`` and ``|B|^2`` of the filtered plate (whole numbers), 8-bit units.
    plate_inv_norm2, plate_norm : ndarray of shape (H, W) and dtype float32
        ``1 / |B|^2`` (as :class:`PlateSegmenter` forms it) and ``|B|``.
    config : SegmentationConfig

    Returns
    -------
    darker_below, brighter_from : ndarray of shape (H, W) and dtype float32
        Whole numbers: for every 8-bit image, the pixel is darker than any shadow iff
        ``d < darker_below`` and brighter than the plate iff ``d >= brighter_from``.
    """
    shape = plate_norm.shape
    inv, norm, n2 = plate_inv_norm2.ravel(), plate_norm.ravel(), plate_norm2.ravel()
    top = plate_sum.ravel() * np.float32(255) + np.float32(1)  # one past the largest I . B
    # Real-valued bounds: alpha = d / |B|^2 against the tests' bounds on alpha (NaN, where
    # |B| = 0, becomes 0 below; the guess only has to be close for speed).
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.float32(config.noise_floor) / norm
        dark = np.minimum(np.float32(config.shadow_min_ratio), 1 - step) * n2
        bright = np.maximum(np.float32(config.highlight_max_ratio), 1 + step) * n2
    dark_guess = np.ceil(np.fmin(np.fmax(dark, 0), top))
    bright_guess = np.floor(np.fmin(np.fmax(bright, 0), top)) + 1

    def pick(a: np.ndarray, i: np.ndarray | None) -> np.ndarray:
        return a if i is None else a[i]

    darker_below = _first_false(
        lambda d, i: _darker_than_shadow(d, pick(inv, i), pick(norm, i), config), dark_guess, top)
    brighter_from = _first_false(
        lambda d, i: ~_brighter_than_plate(d, pick(inv, i), pick(norm, i), config), bright_guess, top)
    return darker_below.reshape(shape), brighter_from.reshape(shape)


def _ellipse(diameter_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (diameter_px, diameter_px))


def clean_mask(raw: np.ndarray, config: SegmentationConfig) -> np.ndarray:
    """Morphology, hole filling and connected-component selection of a raw foreground mask.

    Parameters
    ----------
    raw : ndarray of shape (H, W) and dtype bool
        Raw per-pixel foreground.
    config : SegmentationConfig
        Uses ``open_px``, ``close_px``, ``max_hole_area_fraction``, ``min_area_fraction``
        and ``max_components``.

    Returns
    -------
    mask : ndarray of shape (H, W) and dtype bool
        The kept components (possibly none: an all-False mask is a valid answer).
    """
    raw = check_mask(raw, source="clean_mask", field="raw")
    out = np.zeros(raw.shape, dtype=bool)
    box = _foreground_box(raw, config.open_px + config.close_px + 2)
    if box is None:
        return out
    # Work inside the foreground's bounding box grown by more than the kernels reach: outside
    # it everything is background in the whole-image result too, and a background region
    # touching the box's edge joins the outer background (not an enclosed hole), so the
    # result is the whole-image one.
    y0, y1, x0, x1 = box
    m = raw[y0:y1, x0:x1].view(np.uint8)
    if config.open_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _ellipse(config.open_px))
    # Raw foreground is speckled all over the image (sensor noise, compression), so the box
    # is usually most of it; the opening removes the speckles. The rest (closing, holes,
    # components) only needs the opened foreground's box grown by more than the closing
    # reaches: by the same argument, the result is the one over the whole box. The sub-box
    # starts an even number of pixels into the box, so connected-component labelling (which
    # scans 2 x 2 blocks) numbers the components in the same order.
    sub = _foreground_box(m, config.close_px + 2)
    if sub is None:
        return out
    sy0, sy1, sx0, sx1 = sub
    sy0 -= sy0 % 2
    sx0 -= sx0 % 2
    _clean_opened(m[sy0:sy1, sx0:sx1].copy(), raw.size, config,
                  out=out[y0 + sy0:y0 + sy1, x0 + sx0:x0 + sx1])
    return out


def _foreground_box(mask: np.ndarray, margin: int) -> tuple[int, int, int, int] | None:
    """(y0, y1, x0, x1) of the True pixels grown by ``margin``, clipped; None if none."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    h, w = mask.shape
    return (max(0, int(rows[0]) - margin), min(h, int(rows[-1]) + 1 + margin),
            max(0, int(cols[0]) - margin), min(w, int(cols[-1]) + 1 + margin))


def _clean_box(raw: np.ndarray, area: int, config: SegmentationConfig) -> np.ndarray:
    """:func:`clean_mask` of a crop; ``area`` is the whole image's, px."""
    m = raw.astype(np.uint8)
    if config.open_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _ellipse(config.open_px))
    return _clean_opened(m, area, config)


def _clean_opened(m: np.ndarray, area: int, config: SegmentationConfig,
                  out: np.ndarray | None = None) -> np.ndarray:
    """:func:`_clean_box` after the opening: closing, hole filling, components (``m`` uint8 0/1).

    The (h, w) bool result of the (h, w) ``m`` is written to ``out`` when given (an all-False
    (h, w) bool array or view), else to a new array, and returned. ``m`` may be changed.
    """
    if out is None:
        out = np.zeros(m.shape, dtype=bool)
    if config.close_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _ellipse(config.close_px))
    if config.max_hole_area_fraction > 0 and m.any():
        _fill_small_holes(m, config.max_hole_area_fraction * area)
    h, w = m.shape
    # Labels and statistics do not depend on the label type; 16-bit labels are about 3 times
    # faster when they cannot overflow: labelling makes at most one (provisional) label per
    # 2 x 2 block and at most one per foreground pixel.
    most = min(((h + 1) // 2) * ((w + 1) // 2), cv2.countNonZero(m))
    ltype = cv2.CV_16U if most < 65535 else cv2.CV_32S
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8, ltype=ltype)
    if n <= 1:
        return out
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = np.argsort(-areas, kind="stable")[: config.max_components]
    keep_labels = 1 + order[areas[order] >= config.min_area_fraction * area]
    if 1 <= len(keep_labels) <= 2:  # a comparison per label is cheaper than a look-up
        np.equal(labels, keep_labels[0], out=out)
        if len(keep_labels) == 2:
            out |= labels == keep_labels[1]
    elif len(keep_labels) > 2:
        keep = np.zeros(n, dtype=bool)
        keep[keep_labels] = True
        np.take(keep, labels, out=out, mode="clip")  # labels are in range; "clip" is unbuffered
    return out


def _fill_small_holes(m: np.ndarray, max_area: float) -> None:
    """Set to 1, in place, the background regions of ``m`` (uint8 0/1) smaller than
    ``max_area`` px that do not touch its edge (4-connected background, so a hole is
    enclosed by 8-connected foreground).

    The background touching the edge is flood-filled (4-connected) from a background frame one
    pixel wide around ``m``; what background is left is the holes, whose 4-connected components
    (the same regions, with the same areas) are labelled only inside their bounding box.
    """
    h, w = m.shape
    framed = np.zeros((h + 2, w + 2), np.uint8)
    framed[1:-1, 1:-1] = m
    cv2.floodFill(framed, None, (0, 0), 2, flags=4)
    holes = np.equal(framed[1:-1, 1:-1], 0).view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(holes)
    if bw == 0:
        return
    holes, target = holes[y:y + bh, x:x + bw], m[y:y + bh, x:x + bw]
    count = cv2.countNonZero(holes)
    if count < max_area:  # every hole is small
        target |= holes
        return
    ltype = cv2.CV_16U if count < 65535 else cv2.CV_32S  # at most one label per hole pixel
    n, labels, stats, _ = cv2.connectedComponentsWithStats(holes, connectivity=4, ltype=ltype)
    small = stats[:, cv2.CC_STAT_AREA] < max_area
    small[0] = False  # label 0 is everything but the holes
    if small.any():
        target[small[labels]] = 1


class PlateSegmenter:
    """Plate subtraction with everything that depends only on the plate computed once.

    The colour test is :func:`colour_foreground`'s, bit for bit, done in strips of rows with
    OpenCV on the 8-bit channels: ``I . B`` and ``|I|^2`` are sums of products of 8-bit values
    (exact in float32), the chromaticity test repeats :func:`colour_foreground`'s float32
    operations, and the shadow and highlight tests, which depend on the image only through
    ``I . B``, are two comparisons with per-pixel bounds found from the plate
    (:func:`_brightness_bounds`).

    Parameters
    ----------
    plate : ndarray of shape (H, W, 3) and dtype uint8
        Background plate, RGB.
    config : SegmentationConfig

    Examples
    --------
    >>> seg = PlateSegmenter(plate, SegmentationConfig())   # doctest: +SKIP
    >>> mask = seg(image)                                    # doctest: +SKIP
    """

    def __init__(self, plate: np.ndarray, config: SegmentationConfig = SegmentationConfig()) -> None:
        plate = check_rgb_image(plate, source="PlateSegmenter", field="plate")
        self.config = config
        self.shape = plate.shape
        plate_u8 = _filtered(plate, config.median_px)
        plate_f = plate_u8.astype(np.float32)
        plate_norm2 = _channel_dot(plate_f, plate_f)
        # (H, W) float32: 1 / |B|^2 and |B| (8-bit units), as colour_foreground forms them.
        self._plate_inv_norm2 = 1.0 / np.maximum(plate_norm2, np.float32(1e-6))
        # Three (H, W) uint8 planes of the filtered plate.
        self._plate_planes = tuple(np.ascontiguousarray(plate_u8[..., c]) for c in range(3))
        # (H, W) float32 whole numbers: darker than any shadow iff I . B < _darker_below,
        # brighter than the plate iff I . B >= _brighter_from.
        self._darker_below, self._brighter_from = _brightness_bounds(
            cv2.transform(plate_f, _SUM3), plate_norm2, self._plate_inv_norm2, np.sqrt(plate_norm2),
            config)
        self._chroma2 = np.float32(config.chroma_threshold) ** 2
        self._floor2 = np.float32(config.chroma_floor) ** 2

    def raw(self, image: np.ndarray) -> np.ndarray:
        """Per-pixel foreground before clean-up, (H, W) bool (:func:`colour_foreground`'s mask)."""
        image = check_rgb_image(image, source="PlateSegmenter", field="image")
        if image.shape != self.shape:
            raise InputError("PlateSegmenter", "image", f"shape {image.shape}",
                             f"the plate's shape {self.shape}")
        image = _filtered(image, self.config.median_px)
        h, w = self.shape[:2]
        rows = max(1, min(h, _STRIP_PX // w))
        out = np.empty((h, w), dtype=bool)
        # Per-strip scratch, reused strip after strip: three uint8 channel planes, three float32
        # images (I . B, |I|^2 then the chromaticity threshold, the colour distortion) and a flag.
        planes = [np.empty((rows, w), np.uint8) for _ in range(3)]
        dot_buf, norm2_buf, cd2_buf = (np.empty((rows, w), np.float32) for _ in range(3))
        flag_buf = np.empty((rows, w), dtype=bool)
        p0, p1, p2 = self._plate_planes
        for y0 in range(0, h, rows):
            y1 = min(h, y0 + rows)
            n = y1 - y0
            i0, i1, i2 = cv2.split(image[y0:y1], [q[:n] for q in planes])
            dot = cv2.multiply(i0, p0[y0:y1], dst=dot_buf[:n], dtype=cv2.CV_32F)
            dot = cv2.accumulateProduct(i1, p1[y0:y1], dot)
            dot = cv2.accumulateProduct(i2, p2[y0:y1], dot)
            norm2 = cv2.multiply(i0, i0, dst=norm2_buf[:n], dtype=cv2.CV_32F)
            norm2 = cv2.accumulateSquare(i1, norm2)
            norm2 = cv2.accumulateSquare(i2, norm2)
            cd2 = np.multiply(dot, self._plate_inv_norm2[y0:y1], out=cd2_buf[:n])  # alpha
            cd2 *= dot
            np.subtract(norm2, cd2, out=cd2)  # |I|^2 - alpha^2 |B|^2, as colour_foreground
            threshold = np.multiply(norm2, self._chroma2, out=norm2)
            np.maximum(threshold, self._floor2, out=threshold)
            colour = np.greater(cd2, threshold, out=out[y0:y1])
            flag = np.less(dot, self._darker_below[y0:y1], out=flag_buf[:n])
            colour |= flag
            np.greater_equal(dot, self._brighter_from[y0:y1], out=flag)
            colour |= flag
        return out

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Silhouette of ``image``, (H, W) bool; all False when nobody is in view."""
        return clean_mask(self.raw(image), self.config)


def segment_with_plate(image: np.ndarray, plate: np.ndarray,
                       config: SegmentationConfig = SegmentationConfig()) -> np.ndarray:
    """Silhouette of the person (or people) in ``image`` against a background plate.

    Parameters
    ----------
    image : ndarray of shape (H, W, 3) and dtype uint8
        Camera image, RGB.
    plate : ndarray of shape (H, W, 3) and dtype uint8
        The same camera's empty background, RGB.
    config : SegmentationConfig

    Returns
    -------
    mask : ndarray of shape (H, W) and dtype bool
        True on the person; all False when the image matches the plate.

    Raises
    ------
    InputError
        When either array is not (H, W, 3) uint8 or their shapes differ.
    """
    image = check_rgb_image(image, source="segment_with_plate", field="image")
    plate = check_rgb_image(plate, source="segment_with_plate", field="plate")
    if image.shape != plate.shape:
        raise InputError("segment_with_plate", "plate", f"shape {plate.shape}",
                         f"the image's shape {image.shape}")
    return PlateSegmenter(plate, config)(image)
