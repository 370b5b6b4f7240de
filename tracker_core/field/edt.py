"""Signed distance by the exact Euclidean distance transform (the ``"edt"`` backend).

OpenCV's ``distanceTransform`` with ``DIST_L2`` and ``DIST_MASK_PRECISE`` gives, for every
non-zero pixel, the exact Euclidean distance to the nearest zero pixel (Felzenszwalb &
Huttenlocher's algorithm, linear time). Run once outside and once inside the silhouette and
combine them into a signed field whose zero level lies half-way between the boundary pixel
centres, as the Fast Marching backends place it for a binary ``phi``:

    T = d_out - 1/2   outside    (d_out: distance to the nearest inside pixel centre)
    T = 1/2 - d_in    inside     (d_in:  distance to the nearest outside pixel centre)

This is exact for a straight, axis-aligned edge and within half a pixel of the staircase
contour otherwise. Only the sign of ``phi`` is used: the sub-pixel position of the zero
level that a smooth ``phi`` carries is lost (use an FMM backend to keep it).

Both transforms run with OpenCV's own implementation (Intel IPP switched off for the call,
on the calling thread only): it returns the correctly rounded float32 square root of each
exact integer squared distance, a pure function of the pixel. IPP's, which OpenCV uses by
default, is a few float32 ulps off that (relative error up to 6e-7: 6e-5 px at 640 x 480,
5e-4 px at 1280 x 960) and depends on the output buffer's address modulo 32 bytes, so the
same silhouette could give different fields.
Being a pure function, ``d_in`` can be computed on the silhouette's bounding box grown by
one pixel of outside alone: the nearest outside pixel of an inside pixel is either in the
box or can be moved onto the box's outside ring, no farther away. ``d_out`` needs the
whole image.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import cv2
import numpy as np

from tracker_core.field.fmm import check_phi
from tracker_core.errors import InputError

__all__ = ["signed_edt", "signed_edt_of_inside", "signed_edt_of_masks"]


def signed_edt(phi: np.ndarray) -> np.ndarray:
    """Signed Euclidean distance to the contour of ``phi < 0``.

    Parameters
    ----------
    phi : ndarray of shape (H, W), float
        Level-set function, negative inside; only its sign is used. A boolean silhouette
        ``mask`` can be passed as ``np.where(mask, -1.0, 1.0)``.

    Returns
    -------
    T : ndarray of shape (H, W) and dtype float32
        Negative inside, positive outside, px.

    Raises
    ------
    InputError
        When ``phi`` is malformed or every value has the same sign.
    """
    phi = check_phi(phi, source="signed_edt")
    inside = phi < 0
    if not inside.any() or inside.all():
        raise InputError("signed_edt", "phi", "no inside/outside boundary",
                         "negative values inside and non-negative outside")
    return signed_edt_of_inside(inside)


def signed_edt_of_inside(inside: np.ndarray) -> np.ndarray:
    """:func:`signed_edt` of a C-contiguous (H, W) bool silhouette with both values present."""
    inside_u8 = inside.view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(inside_u8)
    h, w = inside.shape
    rows_cols = (max(0, y - 1), min(h, y + bh + 1), max(0, x - 1), min(w, x + bw + 1))
    return signed_edt_of_masks(np.subtract(1, inside_u8, dtype=np.uint8), inside_u8, rows_cols)


@contextmanager
def _opencv_without_ipp() -> Iterator[None]:
    """OpenCV's own code paths instead of IPP's, on this thread, for the ``with`` block."""
    was = cv2.ipp.useIPP()
    if was:
        cv2.ipp.setUseIPP(False)
    try:
        yield
    finally:
        if was:
            cv2.ipp.setUseIPP(True)


def signed_edt_of_masks(outside_u8: np.ndarray, inside_u8: np.ndarray,
                        rows_cols: tuple[int, int, int, int]) -> np.ndarray:
    """Signed EDT from the two complementary masks of a silhouette.

    Parameters
    ----------
    outside_u8, inside_u8 : ndarray of shape (H, W) and dtype uint8
        1 outside (resp. inside) the silhouette, 0 elsewhere; both values present.
    rows_cols : tuple of int
        ``(r0, r1, c0, c1)``: the bounding box of the inside pixels grown by one pixel,
        clipped to the image.

    Returns
    -------
    T : ndarray of shape (H, W) and dtype float32
        ``d_out - d_in - 1/2 + inside``, px: the same float32 operations, in the same order,
        as over the whole image (outside the box ``d_in`` and ``inside`` are 0).
    """
    r0, r1, c0, c1 = rows_cols
    inside_box = np.ascontiguousarray(inside_u8[r0:r1, c0:c1])
    with _opencv_without_ipp():
        T = cv2.distanceTransform(outside_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        d_in = cv2.distanceTransform(inside_box, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # At every pixel d_out or d_in is 0, so (d_out - d_in) - 1/2 = (d_out - 1/2) - d_in;
    # then +1 inside.
    T -= np.float32(0.5)
    box = T[r0:r1, c0:c1]
    box -= d_in
    box += inside_box
    return T
