"""What the workbench draws on a camera image: pure numpy/OpenCV, no viser.

Images are (H, W, 3) uint8 RGB. Everything is drawn *after* downsizing, at display
resolution, so lines stay crisp and cheap; coordinates given in the camera's full-resolution
pixels (OpenCV's convention: (u, v) = (column, row), origin at the centre of the top-left
pixel) are mapped with a :class:`DisplayScale`.

- :func:`downsize` shrinks an image to a width (``cv2.INTER_AREA``) and returns its scale;
- :func:`colourise_field` turns a distance field ``T`` (px, negative inside) into a diverging
  heat map with iso-distance lines;
- :func:`silhouette_view` shows a silhouette over the dimmed image;
- :func:`draw_polylines`, :func:`draw_points`, :func:`draw_forces`, :func:`draw_segments`,
  :func:`draw_markers` and :func:`draw_label` draw in place and return the image;
- :func:`encode_jpeg` is what leaves for the browser (viser encodes with the same call).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from tracker_core.errors import InputError

__all__ = [
    "DisplayScale",
    "colourise_field",
    "downsize",
    "draw_forces",
    "draw_label",
    "draw_markers",
    "draw_points",
    "draw_polylines",
    "draw_segments",
    "encode_jpeg",
    "resize_field",
    "silhouette_view",
]

_SHIFT = 4  # cv2 fixed-point bits: sub-pixel drawing to 1/16 px
_ONE = 1 << _SHIFT

Colour = tuple[int, int, int]


@dataclass(frozen=True)
class DisplayScale:
    """Maps full-resolution pixels to display pixels: ``u' = (u + 0.5) sx - 0.5``.

    Attributes
    ----------
    sx, sy : float
        Display width / source width and display height / source height.
    """

    sx: float = 1.0
    sy: float = 1.0

    def pixels(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) display pixels of (N, 2) source pixels (float64)."""
        p = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        return np.stack([(p[:, 0] + 0.5) * self.sx - 0.5, (p[:, 1] + 0.5) * self.sy - 0.5], axis=1)

    def vectors(self, d_uv: np.ndarray) -> np.ndarray:
        """(N, 2) display-pixel displacements of (N, 2) source displacements."""
        d = np.asarray(d_uv, dtype=np.float64).reshape(-1, 2)
        return d * np.array([self.sx, self.sy])


def _check_rgb(image: np.ndarray, name: str = "image") -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 \
            or image.shape[2] != 3:
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", None)
        raise InputError("overlays", name, f"shape {shape} dtype {dtype}", "(H, W, 3) uint8 RGB")
    return image


def downsize(image: np.ndarray, max_width: int) -> tuple[np.ndarray, DisplayScale]:
    """``image`` shrunk to at most ``max_width`` columns (aspect kept), and its scale.

    An image already narrower is returned as a copy at scale 1 (never enlarged).
    """
    _check_rgb(image)
    if max_width < 1:
        raise InputError("downsize", "max_width", f"{max_width}", "a width >= 1 px")
    h, w = image.shape[:2]
    if w <= max_width:
        return image.copy(), DisplayScale()
    nw = int(max_width)
    nh = max(1, round(h * nw / w))
    small = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA)
    return small, DisplayScale(nw / w, nh / h)


def resize_field(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) float array resampled (bilinear) to ``size = (width, height)``, values kept."""
    v = np.asarray(values, dtype=np.float32)
    if v.ndim != 2:
        raise InputError("resize_field", "values", f"shape {v.shape}", "(H, W)")
    if (v.shape[1], v.shape[0]) == tuple(size):
        return v
    return cv2.resize(v, tuple(int(s) for s in size), interpolation=cv2.INTER_LINEAR)


def _field_lut(clip_px: float, iso_px: float, px_per_value: float) -> np.ndarray:
    """(256, 1, 3) uint8 colours of the 256 bins of ``T`` over ``[-clip_px, clip_px]``."""
    t = np.linspace(-1.0, 1.0, 256)
    white = np.array([250.0, 250.0, 250.0])
    inside = np.array([45.0, 95.0, 215.0])    # T < 0: blue
    outside = np.array([225.0, 110.0, 80.0])  # T > 0: red
    a = np.abs(t)[:, None]
    lut = np.where(t[:, None] < 0, (1 - a) * white + a * inside, (1 - a) * white + a * outside)
    if iso_px > 0:
        value = np.abs(t) * clip_px                       # |T| at the bin centre, px
        bin_px = 2.0 * clip_px / 255.0
        width = max(bin_px, 0.5 / max(px_per_value, 1e-6))
        near = np.minimum(np.mod(value, iso_px), iso_px - np.mod(value, iso_px)) < width / 2
        near &= (value > bin_px) & (value < clip_px - bin_px)
        lut[near] *= 0.7
    return np.clip(lut, 0, 255).astype(np.uint8).reshape(256, 1, 3)


def colourise_field(T: np.ndarray, *, clip_px: float = 30.0, iso_px: float = 5.0,
                    px_per_value: float = 1.0) -> np.ndarray:
    """A distance field as a diverging heat map.

    Parameters
    ----------
    T : ndarray of shape (H, W), float
        Signed distance, px (negative inside the silhouette, positive outside).
    clip_px : float, keyword-only
        ``|T|`` at which the colour saturates (blue inside, red outside, white on the contour).
    iso_px : float, keyword-only
        Spacing of the darker iso-distance lines inside ``clip_px``, px (0: none).
    px_per_value : float, keyword-only
        Display pixels per unit of ``T`` (the display scale when ``T`` was resampled), so the
        iso lines stay about one display pixel wide.

    Returns
    -------
    ndarray of shape (H, W, 3), uint8 RGB

    ``T`` is quantised to 256 bins over ``[-clip_px, clip_px]`` (``2 clip_px / 255`` px
    each) and coloured by one table look-up.
    """
    t = np.asarray(T, dtype=np.float32)
    if t.ndim != 2:
        raise InputError("colourise_field", "T", f"shape {t.shape}", "(H, W)")
    if not clip_px > 0:
        raise InputError("colourise_field", "clip_px", f"{clip_px!r}", "> 0 px")
    k = np.float32(127.5 / clip_px)
    idx = np.clip(t * k + np.float32(127.5), 0, 255).astype(np.uint8)
    grey3 = cv2.merge([idx, idx, idx])
    return cv2.LUT(grey3, _field_lut(float(clip_px), float(iso_px), float(px_per_value)))


CLUTTER_RGB = (0, 160, 255)
"""Tint of static clutter taken out of the plate subtraction, in :func:`silhouette_view`."""
UNSURE_RGB = (255, 0, 200)
"""Tint of the unsure region (no force from there), in :func:`silhouette_view`."""


def _mask_like(mask: np.ndarray, shape: tuple[int, int], field: str) -> np.ndarray:
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise InputError("silhouette_view", field, f"shape {m.shape}", "(H, W) bool")
    h, w = shape
    if m.shape != (h, w):
        m = cv2.resize(m.view(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).view(bool)
    return m


def silhouette_view(image: np.ndarray, mask: np.ndarray, *, clutter: np.ndarray | None = None,
                    unsure: np.ndarray | None = None) -> np.ndarray:
    """The silhouette (white) over the image dimmed to 35 %; same size as ``image``.

    ``clutter`` (foreground against the plate but taken out as static clutter) is tinted
    :data:`CLUTTER_RGB` and ``unsure`` (where the fit takes no force) :data:`UNSURE_RGB`,
    both outside the silhouette, the unsure tint on top. Masks (h, w) bool are resampled
    (nearest) to the image size when they differ.
    """
    _check_rgb(image)
    h, w = image.shape[:2]
    m = _mask_like(mask, (h, w), "mask")
    out = (image.astype(np.float32) * 0.35)
    out[m] += 0.65 * 255.0
    dimmed = out.copy()
    for extra, rgb, field in ((clutter, CLUTTER_RGB, "clutter"), (unsure, UNSURE_RGB, "unsure")):
        if extra is not None:
            e = _mask_like(extra, (h, w), field) & ~m
            out[e] = 0.5 * dimmed[e] + 0.5 * np.float32(rgb)
    return np.clip(out, 0, 255).astype(np.uint8)


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(points, dtype=np.float64) * _ONE).astype(np.int32)


def _finite_rows(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a.reshape(len(a), -1)).all(axis=1)


def draw_polylines(image: np.ndarray, polylines: Sequence[np.ndarray], scale: DisplayScale,
                   colour: Colour, *, thickness: int = 1, closed: bool = True) -> np.ndarray:
    """Draw (N, 2) source-pixel polylines (closed by default) onto ``image`` in place."""
    _check_rgb(image)
    curves = [_fixed(scale.pixels(p)) for p in polylines if len(p) >= 2]
    if curves:
        cv2.polylines(image, curves, closed, colour, thickness, cv2.LINE_AA, _SHIFT)
    return image


def draw_points(image: np.ndarray, pixels: np.ndarray, scale: DisplayScale, colour: Colour,
                *, radius: int = 1) -> np.ndarray:
    """Draw (N, 2) source pixels as filled dots of ``radius`` display px, in place."""
    _check_rgb(image)
    p = scale.pixels(pixels)
    p = p[_finite_rows(p)]
    if radius <= 1:
        h, w = image.shape[:2]
        q = np.round(p).astype(np.intp)
        ok = (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        image[q[ok, 1], q[ok, 0]] = colour
        return image
    for x, y in _fixed(p):
        cv2.circle(image, (int(x), int(y)), radius * _ONE, colour, -1, cv2.LINE_AA, _SHIFT)
    return image


def draw_forces(image: np.ndarray, pixels: np.ndarray, forces_2d: np.ndarray,
                scale: DisplayScale, colour: Colour, *, every: int = 1, gain: float = 1.0,
                min_length_px: float = 0.5) -> np.ndarray:
    """Draw force arrows from (N, 2) source pixels along (N, 2) forces (px), in place.

    Every ``every``-th point is drawn; arrows are ``gain`` times the force; forces shorter
    than ``min_length_px`` display pixels are left out.
    """
    _check_rgb(image)
    p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    f = np.asarray(forces_2d, dtype=np.float64).reshape(-1, 2)
    if p.shape != f.shape:
        raise InputError("draw_forces", "forces_2d", f"shape {f.shape}", f"{p.shape} like pixels")
    sel = slice(None, None, max(1, int(every)))
    start = scale.pixels(p[sel])
    vec = scale.vectors(f[sel]) * gain
    keep = _finite_rows(start) & _finite_rows(vec) & (np.linalg.norm(vec, axis=1) >= min_length_px)
    for a, b in zip(_fixed(start[keep]), _fixed(start[keep] + vec[keep])):
        cv2.arrowedLine(image, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), colour, 1,
                        cv2.LINE_AA, _SHIFT, 0.3)
    return image


def draw_segments(image: np.ndarray, segments: np.ndarray, scale: DisplayScale, colour: Colour,
                  *, thickness: int = 2) -> np.ndarray:
    """Draw (B, 2, 2) source-pixel line segments (a skeleton) onto ``image`` in place."""
    _check_rgb(image)
    s = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    s = s[_finite_rows(s)]
    if len(s):
        ends = _fixed(scale.pixels(s.reshape(-1, 2))).reshape(-1, 2, 2)
        cv2.polylines(image, list(ends), False, colour, thickness, cv2.LINE_AA, _SHIFT)
    return image


def draw_markers(image: np.ndarray, pixels: np.ndarray, scale: DisplayScale, colour: Colour,
                 *, radius: int = 3) -> np.ndarray:
    """Draw (N, 2) source-pixel markers as ringed dots, in place."""
    draw_points(image, pixels, scale, (255, 255, 255), radius=radius + 1)
    return draw_points(image, pixels, scale, colour, radius=radius)


def draw_label(image: np.ndarray, text: str, *, colour: Colour = (255, 255, 255)) -> np.ndarray:
    """Write ``text`` in the top-left corner on a dark band, in place."""
    _check_rgb(image)
    scale = max(0.35, image.shape[1] / 900.0)
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(image, (0, 0), (tw + 8, th + base + 6), (20, 20, 20), -1)
    cv2.putText(image, text, (4, th + 3), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    return image


def encode_jpeg(image: np.ndarray, quality: int = 80) -> bytes:
    """JPEG bytes of an RGB image (what viser sends for a JPEG image)."""
    _check_rgb(image)
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                            [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
    if not ok:
        raise InputError("encode_jpeg", "image", "OpenCV could not encode it", "an RGB image")
    return data.tobytes()
