"""Contour of a silhouette: polylines, contour pixels and a sub-pixel level-set function.

Two methods, chosen by :attr:`ContourConfig.method`:

- ``"opencv"`` (fast path): the silhouette as it is, traced by ``cv2.findContours``;
- ``"level_set"``: the silhouette first cleaned by the morphological Chan-Vese level set
  (:func:`tracker_core.contour.level_set.refine_silhouette`), then traced.

Either way the result carries ``phi``, the signed level-set function the distance-field
stage marches from: ``phi = 1/2 - G_sigma * mask`` (negative inside, positive outside).
Blurring the binary mask by a Gaussian of ``phi_smooth_px`` moves the zero level off the
pixel staircase onto a smooth curve through it, which places a straight or gently curved
boundary with sub-pixel accuracy; structures thinner than about ``2 sigma`` fade below the
level and are dropped.

Polylines go through the centres of the boundary pixels of the silhouette (those with a
4-neighbour outside), as ``cv2.findContours`` returns them: half a pixel inside the edge of
the pixel mask, where the zero level of ``phi`` runs. ``cv2.findContours`` counts pixels on
the image border as boundary pixels; ``phi`` (and so the distance field) has no zero level
there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.contour.level_set import refine_silhouette
from tracker_core.errors import InputError
from tracker_core.segmentation.background import check_mask

__all__ = [
    "ContourConfig",
    "Contour",
    "extract_contour",
    "fill_holes",
    "phi_from_mask",
    "contour_from_silhouette",
]

_METHODS = ("opencv", "level_set")


@dataclass(frozen=True)
class ContourConfig:
    """How the contour is taken from a silhouette.

    Attributes
    ----------
    method : str
        ``"opencv"`` or ``"level_set"``.
    include_holes : bool
        Keep holes in the silhouette (e.g. between arm and torso) and trace their
        boundaries; False fills them, so ``phi`` and the polylines agree.
    min_points : int
        Polylines with fewer points are dropped.
    phi_smooth_px : float
        Standard deviation of the Gaussian that makes ``phi`` from the mask, px (0 = a
        binary ``phi``, zero level on the pixel edges).
    level_set_iterations : int
        Largest number of Chan-Vese iterations (``"level_set"``).
    level_set_smoothing : int
        Curvature operator applications per iteration.
    level_set_lambda_in, level_set_lambda_out : float
        Region-term weights.
    level_set_data_smooth_px : float
        Gaussian blur of the mask compared against by the region term, px.
    level_set_margin_px : int
        How far beyond the mask's bounding box the level set may grow, px.
    """

    method: str = "opencv"
    include_holes: bool = True
    min_points: int = 3
    phi_smooth_px: float = 1.0
    level_set_iterations: int = 10
    level_set_smoothing: int = 2
    level_set_lambda_in: float = 1.0
    level_set_lambda_out: float = 1.0
    level_set_data_smooth_px: float = 2.0
    level_set_margin_px: int = 8

    def __post_init__(self) -> None:
        def bad(field: str, value: object, expected: str) -> InputError:
            return InputError("ContourConfig", field, f"got {value!r}", expected)

        if self.method not in _METHODS:
            raise bad("method", self.method, "'opencv' or 'level_set'")
        if self.min_points < 1:
            raise bad("min_points", self.min_points, ">= 1")
        if self.phi_smooth_px < 0 or self.level_set_data_smooth_px < 0:
            raise bad("phi_smooth_px/level_set_data_smooth_px",
                      (self.phi_smooth_px, self.level_set_data_smooth_px), ">= 0")
        if self.level_set_iterations < 0 or self.level_set_smoothing < 0 or self.level_set_margin_px < 0:
            raise bad("level_set_iterations/smoothing/margin_px",
                      (self.level_set_iterations, self.level_set_smoothing, self.level_set_margin_px),
                      ">= 0")
        if not (self.level_set_lambda_in > 0 and self.level_set_lambda_out > 0):
            raise bad("level_set_lambda_in/out", (self.level_set_lambda_in, self.level_set_lambda_out), "> 0")


@dataclass(frozen=True, eq=False)
class Contour:
    """The contour ``I_h`` of one camera's silhouette.

    Attributes
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        The silhouette the contour bounds (cleaned, for ``"level_set"``).
    polylines : tuple of ndarray of shape (N, 2) and dtype float64
        Closed curves through boundary-pixel centres, (u, v) px, outer boundaries and
        (with ``include_holes``) hole boundaries; the last point connects to the first.
    contour_mask : ndarray of shape (H, W) and dtype bool
        The pixels of ``polylines``.
    phi : ndarray of shape (H, W) and dtype float64
        Level-set function, negative inside, zero on the sub-pixel contour.
    method : str
        The method that made it.
    """

    mask: np.ndarray
    polylines: tuple[np.ndarray, ...]
    contour_mask: np.ndarray
    phi: np.ndarray
    method: str

    @property
    def is_empty(self) -> bool:
        """True when there is no contour (nobody in view)."""
        return len(self.polylines) == 0


def extract_contour(mask: np.ndarray, *, include_holes: bool = True,
                    min_points: int = 3) -> tuple[list[np.ndarray], np.ndarray]:
    """Trace the boundaries of a silhouette with OpenCV.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Silhouette.
    include_holes : bool
        Also trace hole boundaries.
    min_points : int
        Drop polylines with fewer points.

    Returns
    -------
    polylines : list of ndarray of shape (N, 2) and dtype float64
        Closed curves through boundary-pixel centres, (u, v) px, longest first.
    contour_mask : ndarray of shape (H, W) and dtype bool
        The pixels the polylines pass through.

    Notes
    -----
    Only the silhouette's bounding box grown by one pixel (clipped to the image) is traced,
    with the box's offset added back: a ring of background (or the image border, where the
    box reaches it) surrounds the silhouette as in the whole image, and the raster order of
    its pixels is the same, so the curves and their order are those of the whole image.
    """
    mask = check_mask(mask, source="extract_contour")
    mode = cv2.RETR_LIST if include_holes else cv2.RETR_EXTERNAL
    contour_mask = np.zeros(mask.shape, dtype=bool)
    r0, r1, c0, c1 = _box(mask, 1)
    if r1 <= r0:
        return [], contour_mask
    found, _ = cv2.findContours(np.ascontiguousarray(mask[r0:r1, c0:c1]).view(np.uint8), mode,
                                cv2.CHAIN_APPROX_NONE, offset=(int(c0), int(r0)))
    polylines = [c.reshape(-1, 2).astype(np.float64) for c in found if len(c) >= min_points]
    polylines.sort(key=len, reverse=True)
    for p in polylines:
        contour_mask[p[:, 1].astype(np.intp), p[:, 0].astype(np.intp)] = True
    return polylines, contour_mask


def _box(mask: np.ndarray, margin: int, align: int = 1) -> tuple[int, int, int, int]:
    """Rows ``r0:r1``, columns ``c0:c1`` of the bounding box of ``mask`` grown by ``margin``
    px and clipped to the image, ``c0`` rounded down to a multiple of ``align`` and ``c1`` up
    (or to ``W``); ``(0, 0, 0, 0)`` for an empty mask."""
    x, y, bw, bh = cv2.boundingRect(mask.view(np.uint8))
    if bw == 0 or bh == 0:
        return 0, 0, 0, 0
    h, w = mask.shape
    c0 = max(0, x - margin) // align * align
    c1 = min(w, -(-(x + bw + margin) // align) * align)
    return max(0, y - margin), min(h, y + bh + margin), c0, c1


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """The silhouette with every hole filled, (H, W) bool (background not reachable from
    the image border through 4-connected background pixels becomes foreground)."""
    mask = check_mask(mask, source="fill_holes")
    found, _ = cv2.findContours(np.ascontiguousarray(mask).view(np.uint8), cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, found, -1, 1, thickness=cv2.FILLED)
    return filled.view(bool) | mask


def phi_from_mask(mask: np.ndarray, *, smooth_px: float = 1.0) -> np.ndarray:
    """Signed level-set function of a silhouette, zero on a sub-pixel contour.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Silhouette.
    smooth_px : float
        Standard deviation of the Gaussian applied to the mask, px; 0 gives the binary
        ``phi = +-1/2`` whose zero level runs along the pixel edges.

    Returns
    -------
    phi : ndarray of shape (H, W) and dtype float64
        ``1/2 - (G * mask)``: in [-1/2, 1/2], negative inside, positive outside.

    Notes
    -----
    ``G * mask`` (``cv2.GaussianBlur``, float32, edges replicated) is exactly 0 farther than
    the kernel's radius from the mask, so the blur runs on the mask's bounding box grown by
    more than that radius: there the replicated edge holds zeros, as the image does. The
    box's columns start and end on multiples of 32 px (or at the image's right edge), so
    each pixel has the same place in OpenCV's vectorised row loops as in the whole image
    (a box ending elsewhere can differ from the whole image's blur by float32 rounding in
    its last few columns, which fall into the scalar tail of the loop).
    """
    mask = check_mask(mask, source="phi_from_mask")
    phi = np.full(mask.shape, 0.5)
    margin = math.ceil(4.0 * smooth_px) + 3 if smooth_px > 0 else 0   # > OpenCV's float radius
    r0, r1, c0, c1 = _box(mask, margin, align=32)
    if r1 <= r0:
        return phi
    m = mask[r0:r1, c0:c1].astype(np.float32)
    if smooth_px > 0:
        m = cv2.GaussianBlur(m, (0, 0), smooth_px, borderType=cv2.BORDER_REPLICATE)
    np.subtract(0.5, m, out=phi[r0:r1, c0:c1], dtype=np.float64)  # = 0.5 - float64(m)
    return phi


def contour_from_silhouette(mask: np.ndarray, config: ContourConfig = ContourConfig()) -> Contour:
    """Contour of a silhouette by the method ``config`` names.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Silhouette from the segmentation stage.
    config : ContourConfig

    Returns
    -------
    Contour
        Empty (no polylines, ``phi > 0`` everywhere) for an empty mask.
    """
    mask = check_mask(mask, source="contour_from_silhouette")
    if config.method == "level_set":
        mask = refine_silhouette(
            mask, iterations=config.level_set_iterations, smoothing=config.level_set_smoothing,
            lambda_in=config.level_set_lambda_in, lambda_out=config.level_set_lambda_out,
            data_smooth_px=config.level_set_data_smooth_px, margin_px=config.level_set_margin_px)
    if not config.include_holes:
        mask = fill_holes(mask)
    polylines, contour_mask = extract_contour(mask, include_holes=config.include_holes,
                                              min_points=config.min_points)
    phi = phi_from_mask(mask, smooth_px=config.phi_smooth_px)
    return Contour(mask=mask, polylines=tuple(polylines), contour_mask=contour_mask,
                   phi=phi, method=config.method)
