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
``H W / f^2``; the full grid marches all ``H W`` pixels. Everything else is limited to the
bounding box of the silhouette (``phi <= 0``) or of the fine region, except one comparison
``phi <= 0`` over the image and writing the full-size ``T`` and band mask: block fractions
outside the silhouette's box are 0, the inside march runs on the bounding box of its free
cells (its obstacle, one cell wider, cuts it off from the rest of the grid), and scikit-fmm
is called without its masked-array wrapper (:func:`~tracker_core.field.fmm.march_raw`).
These change no value.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.field.fmm import UNREACHED, check_phi, has_zero_level, march_raw, obstacle_flags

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
    return _fraction_of(np.less_equal(phi, 0.0), f)


def _fraction_of(nonpos: np.ndarray, f: int,
                 rect: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Fraction of each f x f block of the (H, W) bool ``nonpos`` that is True.

    Computed on the blocks of the bounding box of ``nonpos`` only (``rect``, as
    ``cv2.boundingRect`` gives it, if the caller has it); the others are 0. An INTER_AREA
    block mean of 0/1 values is an exact count times one rounding of ``1 / f^2`` whichever
    block it is, so this equals the mean over the whole (edge-replicated) image.
    """
    h, w = nonpos.shape
    hc, wc = -(-h // f), -(-w // f)
    frac = np.zeros((hc, wc), np.float32)
    x, y, bw, bh = cv2.boundingRect(nonpos.view(np.uint8)) if rect is None else rect
    if bw == 0 or bh == 0:
        return frac
    i0, i1 = y // f, -(-(y + bh) // f)
    j0, j1 = x // f, -(-(x + bw) // f)
    crop = nonpos[i0 * f:min(h, i1 * f), j0 * f:min(w, j1 * f)].view(np.uint8).astype(np.float32)
    frac[i0:i1, j0:j1] = cv2.resize(_pad_to_multiple(crop, f), (j1 - j0, i1 - i0),
                                    interpolation=cv2.INTER_AREA)
    return frac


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


def _extrapolated_ring(d: np.ndarray) -> np.ndarray:
    """``d`` (float32, at least 2 x 2) with one ring of linearly extrapolated cells."""
    p = np.empty((d.shape[0] + 2, d.shape[1] + 2), np.float32)
    p[1:-1, 1:-1] = d
    p[0, 1:-1] = 2 * d[0] - d[1]
    p[-1, 1:-1] = 2 * d[-1] - d[-2]
    p[:, 0] = 2 * p[:, 1] - p[:, 2]
    p[:, -1] = 2 * p[:, -2] - p[:, -3]
    return p


def _upsample_extrapolated(d: np.ndarray, f: int, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear up-sampling by ``f`` with cell centres at ``f i + (f - 1) / 2``, cropped to shape.

    The reference is ``cv2.resize`` (INTER_LINEAR) of ``d`` with one ring of linearly
    extrapolated cells, cropped by ``f`` px on every side, so the border pixels are not
    clamped. When ``f`` is a power of two and ``shape`` is the grid's size times ``f``,
    the same values are made without the (H + 2 f) x (W + 2 f) intermediate: a power of
    two makes every pixel's source position and weights exact, hence the same on the
    padded and the plain grid, so the plain grid's resize is the reference except in the
    ``f`` px strips along the border, which are taken from resizes of the 3-cell-wide
    border strips of the padded grid.
    """
    d = d.astype(np.float32)
    hc, wc = d.shape
    if hc < 2 or wc < 2:
        up = cv2.resize(d, (wc * f, hc * f), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(up[: shape[0], : shape[1]])
    p = _extrapolated_ring(d)
    h, w = shape
    if f & (f - 1) or (h, w) != (hc * f, wc * f) or hc < 3 or wc < 3:
        up = cv2.resize(p, (p.shape[1] * f, p.shape[0] * f), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(up[f:f + h, f:f + w])
    T = cv2.resize(d, (w, h), interpolation=cv2.INTER_LINEAR)
    # In the resize of a 3-cell strip of the padded grid, output rows (columns) f .. 2f - 1
    # belong to its middle cell, the image's first (last) cell row (column): they are the
    # reference's first (last) f image rows (columns), interpolated within the strip.
    wide, tall = (w + 2 * f, 3 * f), (3 * f, h + 2 * f)
    T[:f] = cv2.resize(p[:3], wide, interpolation=cv2.INTER_LINEAR)[f:2 * f, f:f + w]
    T[-f:] = cv2.resize(p[-3:], wide, interpolation=cv2.INTER_LINEAR)[f:2 * f, f:f + w]
    T[:, :f] = cv2.resize(np.ascontiguousarray(p[:, :3]), tall,
                          interpolation=cv2.INTER_LINEAR)[f:f + h, f:2 * f]
    T[:, -f:] = cv2.resize(np.ascontiguousarray(p[:, -3:]), tall,
                           interpolation=cv2.INTER_LINEAR)[f:f + h, f:2 * f]
    return T


def _march_side(psi: np.ndarray, *, obstacle: np.ndarray, f: int, order: int) -> np.ndarray:
    """Coarse distance beyond the zero level of ``psi`` (obstacle cells excluded).

    Where no cell lies beyond the level (``psi <= 0`` everywhere off the obstacle) there is
    nothing to march: every such cell is within the fine band and ``psi`` itself, the
    signed offset from the level, is returned. Otherwise obstacle (and unreached) cells
    hold the shift below (0 unless the blob is tiny); the callers read only free cells.

    The march runs on the bounding box of the free cells grown by one cell: the cells cut
    off are obstacle cells beyond an obstacle ring, which no free cell reaches, so the values
    are those of the march over the whole grid.
    """
    free = ~obstacle
    if not (psi[free] > 0).any():
        return psi
    # A blob smaller than a cell may have no cell centre within the seed level: start from
    # the nearest cell instead (an error below one cell, only for such tiny silhouettes).
    shift = max(float(psi[free].min()), 0.0)
    rows = np.flatnonzero(free.any(axis=1))
    cols = np.flatnonzero(free.any(axis=0))
    r0, r1 = max(0, rows[0] - 1), min(psi.shape[0], rows[-1] + 2)
    c0, c1 = max(0, cols[0] - 1), min(psi.shape[1], cols[-1] + 2)
    sub = psi[r0:r1, c0:c1] - shift if shift else np.ascontiguousarray(psi[r0:r1, c0:c1])
    blocked = obstacle[r0:r1, c0:c1]
    flag = obstacle_flags(blocked) if blocked.any() else None
    d_sub = march_raw(sub, dx=float(f), order=order, narrow_px=0.0, flag=flag)
    d = np.zeros(psi.shape)
    d[r0:r1, c0:c1] = d_sub
    d[d == UNREACHED] = 0.0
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
    return march_coarse_to_fine(phi, band_px=float(band_px), blend_px=float(blend_px),
                                coarse_factor=f, order=order)


def march_coarse_to_fine(phi: np.ndarray, *, band_px: float, blend_px: float,
                         coarse_factor: int, order: int, nonpos: np.ndarray | None = None,
                         nonpos_rect: tuple[int, int, int, int] | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`coarse_to_fine_distance` without the input checks, for callers that made them.

    ``phi`` is C-contiguous (H, W) float64 with a zero level, and the parameters are valid
    (as :class:`~tracker_core.field.config.FieldConfig` ensures). ``nonpos``, ``phi <= 0``
    ((H, W) bool), and ``nonpos_rect``, its ``cv2.boundingRect`` ``(x, y, w, h)``, may be
    passed if the caller has them. Returns ``(T, band_mask)`` as there.
    """
    f = coarse_factor
    h, w = phi.shape
    reach = band_px + blend_px
    seed = reach - (f - 1) * math.sqrt(2.0)

    # 1-2. Fine march on the bounding box of the fine region, the rest of the box an obstacle.
    frac = _fraction_of(np.less_equal(phi, 0.0) if nonpos is None else nonpos, f, nonpos_rect)
    region = _region_of(frac, reach_px=reach, coarse_factor=f)
    rows = np.flatnonzero(region.any(axis=1))
    cols = np.flatnonzero(region.any(axis=0))
    b0, b1, a0, a1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1     # block ranges
    r0, r1, c0, c1 = b0 * f, min(h, b1 * f), a0 * f, min(w, a1 * f)  # pixel ranges
    sub = region[b0:b1, a0:a1]
    flag = None
    if not sub.all():
        # The obstacle's flags, each block repeated f x f times (then cropped to the image).
        blocks = np.where(sub, np.int64(0), np.int64(3))
        nb, na = blocks.shape
        flag = np.broadcast_to(blocks[:, None, :, None], (nb, f, na, f)).reshape(nb * f, na * f)
        if flag.shape != (r1 - r0, c1 - c0):
            flag = np.ascontiguousarray(flag[: r1 - r0, : c1 - c0])
    phi_box = np.ascontiguousarray(phi[r0:r1, c0:c1])
    fine64 = march_raw(phi_box, dx=1.0, order=order, narrow_px=reach, flag=flag)
    reached = fine64 != UNREACHED
    fine64[~reached] = 0.0
    fine = fine64.astype(np.float32)
    fine_abs = np.abs(fine)
    # skfmm may leave tentative (upper-bound) values beyond the narrow band: drop them.
    known = reached & (fine_abs <= reach)

    # 3. Coarse marches from the fine levels T = +seed and T = -seed. Blocks outside the
    # box hold no pixel within reach: they are pure, with |T| beyond the cap.
    cap = np.float32(reach + f)
    signed = np.where(phi_box < 0, -cap, cap)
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
