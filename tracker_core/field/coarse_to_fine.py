"""Coarse-to-fine Fast Marching: fine near the contour, coarse far from it (method step 3).

The paper builds the distance field "finely near the contour and coarsely far from it" for
speed. Here:

1. **Where to be fine.** The image is cut into ``f x f`` blocks (``f = coarse_factor``). A
   block is a *contour block* when it holds pixels of both signs of ``phi``, or is pure and
   touches a pure block of the other sign. Dilating the contour blocks by
   ``ceil((reach + 1) / f) + 1`` blocks (``reach = band_px + blend_px``) gives a region ``R``
   that provably holds every pixel within ``reach`` of the contour.
2. **Fine march.** FMM on the bounding box of ``R`` only, with the rest of the box an
   obstacle and the march stopped at ``reach``. FMM values depend only on smaller values,
   and the straight path from a pixel to its nearest contour point stays within ``R``, so
   inside the band these values equal the full-grid FMM's exactly.
3. **Coarse march, seeded by the fine one.** On the ``f``-times coarser grid, each cell
   holds the block mean ``m`` of the fine signed ``T`` (exact within the band: a signed
   distance is linear across the contour, so the mean is the value at the cell centre).
   Two marches start from the fine levels ``T = +s`` and ``T = -s``
   (``s = reach - (f - 1) sqrt 2``, so every block straddling them is fully known):
   outside, ``d_out`` from the zero level of ``m - s``; inside, ``d_in`` from that of
   ``-m - s``; each with the far side as an obstacle (and skipped when nothing lies beyond
   its level). Then ``T = s + d_out`` outside and ``T = -(s + d_in)`` inside (the distance
   to a curve at distance ``s`` from the contour is the distance to the contour minus
   ``s``). Between the two levels both formulas reproduce ``m``, so ``T`` is continuous
   across the contour on the coarse grid. Seeding from the fine field, rather than from a
   coarse copy of ``phi``, keeps limbs thinner than a coarse cell (the level ``T = +s``
   surrounds them) and starts the coarse march from sub-pixel accurate values.
4. **Combine.** The coarse ``T`` is up-sampled bilinearly (linearly extrapolated at the
   image border); within ``band_px`` the fine values are kept, and over the next
   ``blend_px`` they fade linearly into the coarse ones.

Accuracy: in the band, the full-grid FMM's values (to float32 rounding). Beyond it, within
about a pixel of them (scikit-fmm places a front to about a quarter of a cell, here
``f / 4`` px), except at medial-axis tips such as a disc's centre, where bilinear
up-sampling rounds the cone of ``|T|`` by up to ``f / sqrt 2``.

Cost: the fine march scales with the band's area (the ``2 reach`` wide strip along the
contour) plus a small per-pixel cost over its bounding box, the coarse ones with
``H W / f^2``; the full grid marches all ``H W`` pixels.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.field.fmm import check_phi, has_zero_level, march

__all__ = ["coarse_to_fine_distance", "march_coarse_to_fine", "fine_region"]


def _pad_to_multiple(a: np.ndarray, f: int) -> np.ndarray:
    h, w = a.shape
    ph, pw = (-h) % f, (-w) % f
    if ph == 0 and pw == 0:
        return a
    return cv2.copyMakeBorder(a, 0, ph, 0, pw, cv2.BORDER_REPLICATE)


def fine_region(phi: np.ndarray, *, reach_px: float, coarse_factor: int) -> np.ndarray:
    """Blocks that must be marched finely to know ``T`` within ``reach_px`` of the contour.

    Parameters
    ----------
    phi : ndarray of shape (H, W) and dtype float64
        Level-set function, negative inside.
    reach_px : float
        Distance from the contour that must be covered, px.
    coarse_factor : int
        Block size ``f``, px.

    Returns
    -------
    region : ndarray of shape (ceil(H / f), ceil(W / f)) and dtype bool
        True for the blocks of ``R`` (block ``(i, j)`` covers rows ``f i .. f i + f - 1``).
    """
    return _region_of(_inside_fraction(phi, coarse_factor), reach_px=reach_px, coarse_factor=coarse_factor)


def _inside_fraction(phi: np.ndarray, f: int) -> np.ndarray:
    """Fraction of each f x f block with ``phi <= 0``, (ceil(H / f), ceil(W / f)) float32."""
    nonpos = _pad_to_multiple((phi <= 0).view(np.uint8).astype(np.float32), f)
    hc, wc = nonpos.shape[0] // f, nonpos.shape[1] // f
    return cv2.resize(nonpos, (wc, hc), interpolation=cv2.INTER_AREA)


def _region_of(frac: np.ndarray, *, reach_px: float, coarse_factor: int) -> np.ndarray:
    f = coarse_factor
    eps = 0.5 / (f * f)
    pure_in = (frac > 1.0 - eps).view(np.uint8)
    pure_out = (frac < eps).view(np.uint8)
    ring = np.ones((3, 3), np.uint8)
    contour = ~(pure_in.astype(bool) | pure_out.astype(bool))
    contour |= (pure_in & cv2.dilate(pure_out, ring)).astype(bool)
    contour |= (pure_out & cv2.dilate(pure_in, ring)).astype(bool)
    k = math.ceil((reach_px + 1.0) / f) + 1
    grow = np.ones((2 * k + 1, 2 * k + 1), np.uint8)
    return cv2.dilate(contour.view(np.uint8), grow).astype(bool)


def _upsample_extrapolated(d: np.ndarray, f: int, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear up-sampling by ``f`` with cell centres at ``f i + (f - 1) / 2``, cropped to shape."""
    d = d.astype(np.float32)
    if d.shape[0] >= 2 and d.shape[1] >= 2:
        # One ring of linearly extrapolated cells, so the border pixels are not clamped.
        p = np.empty((d.shape[0] + 2, d.shape[1] + 2), np.float32)
        p[1:-1, 1:-1] = d
        p[0, 1:-1] = 2 * d[0] - d[1]
        p[-1, 1:-1] = 2 * d[-1] - d[-2]
        p[:, 0] = 2 * p[:, 1] - p[:, 2]
        p[:, -1] = 2 * p[:, -2] - p[:, -3]
        up = cv2.resize(p, (p.shape[1] * f, p.shape[0] * f), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(up[f:f + shape[0], f:f + shape[1]])
    up = cv2.resize(d, (d.shape[1] * f, d.shape[0] * f), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(up[: shape[0], : shape[1]])


def _march_side(psi: np.ndarray, *, obstacle: np.ndarray, f: int, order: int) -> np.ndarray:
    """Coarse distance beyond the zero level of ``psi`` (obstacle cells excluded).

    Where no cell lies beyond the level (``psi <= 0`` everywhere off the obstacle) there is
    nothing to march: every such cell is within the fine band and ``psi`` itself, the
    signed offset from the level, is returned.
    """
    free = ~obstacle
    if not (psi[free] > 0).any():
        return psi
    # A blob smaller than a cell may have no cell centre within the seed level: start from
    # the nearest cell instead (an error below one cell, only for such tiny silhouettes).
    shift = max(float(psi[free].min()), 0.0)
    d, _ = march(psi - shift, dx=float(f), order=order, narrow_px=0.0,
                 obstacle=obstacle if obstacle.any() else None)
    return d + shift


def coarse_to_fine_distance(
    phi: np.ndarray,
    *,
    band_px: float,
    blend_px: float,
    coarse_factor: int,
    order: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance to the zero level of ``phi``, fine in a band and coarse elsewhere.

    Parameters
    ----------
    phi : ndarray of shape (H, W), float
        Level-set function: negative inside, positive outside.
    band_px : float
        Half-width of the band keeping the full-resolution FMM values, px.
    blend_px : float
        Width of the ring beyond the band where fine fades into coarse, px (> 0).
    coarse_factor : int
        Coarse grid spacing, px (>= 2).
    order : {1, 2}
        FMM stencil order, both grids.

    Returns
    -------
    T : ndarray of shape (H, W) and dtype float32
        Signed distance, negative inside, px.
    band_mask : ndarray of shape (H, W) and dtype bool
        True where ``|T| <= band_px`` and ``T`` is the full-resolution FMM value.

    Raises
    ------
    InputError
        When ``phi`` is malformed, has no zero level, or the band is too narrow for the
        coarse factor (``band_px + blend_px`` must exceed ``(f - 1) sqrt 2 + 1/2``).
    """
    phi = check_phi(phi, source="coarse_to_fine_distance")
    if not has_zero_level(phi):
        raise InputError("coarse_to_fine_distance", "phi", "no zero level", "values of both signs")
    f = int(coarse_factor)
    if f < 2:
        raise InputError("coarse_to_fine_distance", "coarse_factor", f"got {coarse_factor!r}", ">= 2")
    if order not in (1, 2):
        raise InputError("coarse_to_fine_distance", "order", f"got {order!r}", "1 or 2")
    if not blend_px > 0:
        raise InputError("coarse_to_fine_distance", "blend_px", f"got {blend_px!r}", "> 0")
    reach = float(band_px) + float(blend_px)
    if reach - (f - 1) * math.sqrt(2.0) <= 0.5:
        raise InputError("coarse_to_fine_distance", "band_px + blend_px", f"{reach} px",
                         f"> {(f - 1) * math.sqrt(2.0) + 0.5:.2f} px for coarse_factor {f}")
    return march_coarse_to_fine(phi, phi < 0, band_px=float(band_px), blend_px=float(blend_px),
                                coarse_factor=f, order=order)


def march_coarse_to_fine(phi: np.ndarray, inside: np.ndarray, *, band_px: float, blend_px: float,
                         coarse_factor: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`coarse_to_fine_distance` without the input checks, for callers that made them.

    ``phi`` is C-contiguous float64 with a zero level, ``inside`` is ``phi < 0``, and the
    parameters are valid (as :class:`~tracker_core.field.config.FieldConfig` ensures).
    """
    f = coarse_factor
    h, w = phi.shape
    reach = band_px + blend_px
    seed = reach - (f - 1) * math.sqrt(2.0)

    # 1-2. Fine march on the bounding box of the fine region, the rest of the box an obstacle.
    frac = _inside_fraction(phi, f)
    region = _region_of(frac, reach_px=reach, coarse_factor=f)
    rows = np.flatnonzero(region.any(axis=1))
    cols = np.flatnonzero(region.any(axis=0))
    b0, b1, a0, a1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1     # block ranges
    r0, r1, c0, c1 = b0 * f, min(h, b1 * f), a0 * f, min(w, a1 * f)  # pixel ranges
    sub = region[b0:b1, a0:a1]
    obstacle = None
    if not sub.all():
        obstacle = ~np.repeat(np.repeat(sub, f, axis=0), f, axis=1)[: r1 - r0, : c1 - c0]
    fine, reached = march(np.ascontiguousarray(phi[r0:r1, c0:c1]), dx=1.0, order=order,
                          narrow_px=reach, obstacle=obstacle)
    fine = fine.astype(np.float32)
    fine_abs = np.abs(fine)
    # skfmm may leave tentative (upper-bound) values beyond the narrow band: drop them.
    known = reached & (fine_abs <= reach)

    # 3. Coarse marches from the fine levels T = +seed and T = -seed. Blocks outside the
    # box hold no pixel within reach: they are pure, with |T| beyond the cap.
    cap = np.float32(reach + f)
    inside_box = inside[r0:r1, c0:c1]
    signed = np.where(inside_box, -cap, cap)
    np.copyto(signed, fine, where=known)
    mean = np.where(frac > 0.5, -cap, cap).astype(np.float32)
    mean[b0:b1, a0:a1] = cv2.resize(_pad_to_multiple(signed, f), (a1 - a0, b1 - b0),
                                    interpolation=cv2.INTER_AREA)
    mean = mean.astype(np.float64)
    d_out = _march_side(mean - seed, obstacle=mean < -f, f=f, order=order)
    d_in = _march_side(-mean - seed, obstacle=mean > f, f=f, order=order)
    coarse = np.where(mean < 0, -(seed + d_in), seed + d_out)
    T = _upsample_extrapolated(coarse, f, (h, w))

    # 4. Fine values in the band, fading into the coarse ones over blend_px.
    box = T[r0:r1, c0:c1]
    weight = (np.float32(reach) - fine_abs) * np.float32(1.0 / blend_px)
    np.clip(weight, 0.0, 1.0, out=weight)
    weight *= known
    fine -= box
    fine *= weight
    box += fine
    band_mask = np.zeros((h, w), dtype=bool)
    band_mask[r0:r1, c0:c1] = known & (fine_abs <= band_px)
    return T, band_mask
