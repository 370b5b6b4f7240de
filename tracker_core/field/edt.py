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
"""

from __future__ import annotations

import cv2
import numpy as np

from tracker_core.field.fmm import check_phi
from tracker_core.errors import InputError

__all__ = ["signed_edt", "signed_edt_of_inside"]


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
    outside_u8 = np.ascontiguousarray(1 - inside_u8)
    d_out = cv2.distanceTransform(outside_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d_in = cv2.distanceTransform(inside_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # d_out is 0 inside and d_in is 0 outside, so their difference carries both halves;
    # then -1/2 outside and +1/2 inside.
    T = d_out - d_in
    T -= np.float32(0.5)
    T += inside
    return T
