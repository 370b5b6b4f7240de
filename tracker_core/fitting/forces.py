"""Forces on the model contour from the distance field (method step 5, Eq. 3-5).

Sign. The field ``T`` of :mod:`tracker_core.field` is negative inside the silhouette and
positive outside, so ``grad T`` points *away* from the image contour outside and *towards*
it inside. The paper's ``f = T grad T / |grad T|`` (Eq. 3-4) therefore points away from the
contour on both sides; the force that moves a model-contour point onto the image contour is
its negative,

    f_i = -T(p_i) grad T(p_i) / |grad T(p_i)|,

of length ``|T|`` (clipped at ``max_distance_px``). A model contour left of the silhouette
(outside it, ``T > 0``, gradient pointing left) is pushed right; one inside a silhouette
(a model too large, ``T < 0``, gradient pointing outwards) is pulled inwards.

Each 2D force is back-projected at its point's depth, ``f'_i = X(p_i + f_i, z_i) -
X(p_i, z_i)`` with ``X(p, z) = camera.pixels_at_depth(p, z)``: the 3D displacement (metres,
world) the paper applies to the body (Eq. 5-11). ``direction_3d`` is the same
back-projection of a one-pixel step along ``grad T``, normalised: the 3D direction in which
the point's motion is observed, which the updates use to normalise their steps.

Dropped points (``kept`` False, zero force): off the image, where the field has no gradient
(an empty field, a flat plateau), and three multi-person rules. With several people one field
holds every silhouette's contour, and the nearest image contour of a point may be the
*other* person's. A point of person ``p`` is dropped

1. when it lies inside another person's projected model (it cannot be on ``p``'s outline
   there), or
2. when the image-contour point it is pulled to (``p_i - T grad T / |grad T|``, before
   the clip at ``max_distance_px``) lies within ``person_margin_px`` of another person's
   projected model: that contour is the neighbour's outline.

3. when it is further than ``max_distance_px`` from every image contour. Alone, such a
   point is only clipped (the one person can only be pulled to its own silhouette, and the
   clip keeps a wide capture range); with neighbours, the direction of a field that far
   from its contour (coarse, in the coarse-to-fine field) no longer says whose contour it
   leads to.

Rule 2 keeps every force that ends on ``p``'s own outline or in empty space, and drops the
ones that would drag ``p`` onto a neighbour (the "swap"). It looks at the unclipped target,
and at a margin around the neighbour rather than inside it, so that thin parts (a hand
3 px wide) count. Where two people touch in the image, both lose the points along the
shared boundary: there the image cannot tell whose contour it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.field.distance_field import DistanceField
from tracker_core.fitting.model_contour import ModelContour
from tracker_core.geometry.camera import Camera

__all__ = ["ContourForces", "contour_forces", "MIN_GRADIENT"]

MIN_GRADIENT = 0.1
"""Points where ``|grad T|`` is below this (px per px) have no usable direction."""


@dataclass(frozen=True, eq=False)
class ContourForces:
    """Forces on the points of one camera's :class:`ModelContour` (same order).

    Attributes
    ----------
    kept : ndarray of shape (N,), bool
        Points used by the update (see the module docstring for the dropped ones).
    T : ndarray of shape (N,), float64, px
        Signed field value at the points (0 where dropped).
    gradient : ndarray of shape (N, 2), float64
        ``grad T`` at the points, unit length where kept (0 where dropped).
    forces_2d : ndarray of shape (N, 2), float64, px
        ``f_i``, towards the image contour, length ``min(|T|, max_distance_px)``.
    forces_3d : ndarray of shape (N, 3), float64, metres, world
        ``f'_i``, the back-projection of ``f_i`` at the point's depth.
    direction_3d : ndarray of shape (N, 3), float64, unit, world
        Back-projected direction of ``grad T`` (0 where dropped).
    resultant_2d : ndarray of shape (P, 2), float64, px
        ``F = sum_i f_i`` per person (Eq. 5).
    """

    kept: np.ndarray
    T: np.ndarray
    gradient: np.ndarray
    forces_2d: np.ndarray
    forces_3d: np.ndarray
    direction_3d: np.ndarray
    resultant_2d: np.ndarray

    def __len__(self) -> int:
        return int(self.kept.shape[0])

    @property
    def abs_T(self) -> np.ndarray:
        """(M,) ``|T|`` at the kept points, px."""
        return np.abs(self.T[self.kept])


def _lookup(masks: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """(P, N) bool: ``masks[p]`` at the nearest pixel of each point (False off the image)."""
    _, h, w = masks.shape
    q = np.rint(pixels)
    u, v = q[:, 0], q[:, 1]
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros((masks.shape[0], len(pixels)), dtype=bool)
    out[:, inside] = masks[:, v[inside].astype(np.intp), u[inside].astype(np.intp)]
    return out


def _dilated(masks: np.ndarray, radius_px: float) -> np.ndarray:
    """Each (H, W) mask grown by ``radius_px`` (a disc), (P, H, W) bool."""
    r = int(np.ceil(radius_px))
    if r <= 0:
        return masks
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return np.stack([cv2.dilate(m.view(np.uint8), kernel).view(bool) for m in masks])


def _lookup_dilated(masks: np.ndarray, pixels: np.ndarray, radius_px: float) -> np.ndarray:
    """``_lookup(_dilated(masks, radius_px), pixels)`` without dilating whole images.

    Each mask is dilated inside its bounding box grown by the radius only: outside it the
    dilated mask is 0, and inside it the crop's dilation is the whole image's (the pixels
    around the crop are 0). (P, N) bool, False off the image.
    """
    r = int(np.ceil(radius_px))
    if r <= 0:
        return _lookup(masks, pixels)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    _, h, w = masks.shape
    q = np.rint(pixels)
    u, v = q[:, 0], q[:, 1]
    out = np.zeros((masks.shape[0], len(pixels)), dtype=bool)
    for m, o in zip(masks, out):
        x, y, bw, bh = cv2.boundingRect(m.view(np.uint8))
        if bw == 0 or bh == 0:
            continue
        y0, y1, x0, x1 = max(0, y - r), min(h, y + bh + r), max(0, x - r), min(w, x + bw + r)
        near = cv2.dilate(np.ascontiguousarray(m[y0:y1, x0:x1]).view(np.uint8), kernel)
        sel = np.flatnonzero((u >= x0) & (u < x1) & (v >= y0) & (v < y1))
        o[sel] = near[v[sel].astype(np.intp) - y0, u[sel].astype(np.intp) - x0].view(bool)
    return out


def contour_forces(camera: Camera, field: DistanceField, contour: ModelContour, *,
                   max_distance_px: float = 40.0, person_margin_px: float = 3.0) -> ContourForces:
    """The forces of Eq. 3-4 on every point of ``contour``, in 2D and back-projected.

    Parameters
    ----------
    camera : Camera
        The camera ``contour`` was projected into.
    field : DistanceField
        Its distance field; shape ``(camera.height, camera.width)``.
    contour : ModelContour
    max_distance_px : float, keyword-only
        Clip of ``|T|``, px.
    person_margin_px : float, keyword-only
        Margin of multi-person rule 2, px.

    Returns
    -------
    ContourForces
    """
    if field.shape != (camera.height, camera.width):
        raise InputError("contour_forces", "field", f"shape {field.shape}",
                         f"({camera.height}, {camera.width}) like camera {camera.name!r}")
    n = len(contour)
    p = contour.pixels
    s = field.sample(p)
    gnorm = np.hypot(s.grad[:, 0], s.grad[:, 1])
    kept = s.in_image & (gnorm >= MIN_GRADIENT) & np.isfinite(s.T)
    unit = s.grad / np.where(kept, gnorm, 1.0)[:, None]
    T = np.where(kept, s.T, 0.0)
    magnitude = np.clip(T, -max_distance_px, max_distance_px)
    f2 = -magnitude[:, None] * unit

    n_persons = contour.n_persons
    if n_persons > 1 and n:
        others = np.arange(n_persons)[:, None] != contour.person[None, :]        # (P, N)
        in_other = (_lookup(contour.person_masks, p) & others).any(axis=0)
        # The image-contour point each is pulled to is p - T unit (before the clip).
        target = p - T[:, None] * unit
        near = _lookup_dilated(contour.person_masks, target, person_margin_px)
        onto_other = (near & others).any(axis=0) & (T != 0)
        far = np.abs(T) > max_distance_px
        kept &= ~(in_other | onto_other | far)
    unit = np.where(kept[:, None], unit, 0.0)
    f2 = np.where(kept[:, None], f2, 0.0)
    T = np.where(kept, T, 0.0)

    z = contour.depth
    world = camera.pixels_at_depth(np.concatenate([p, p + f2, p + unit]), np.concatenate([z, z, z]))
    base = world[:n]
    f3 = np.where(kept[:, None], world[n:2 * n] - base, 0.0)
    d3 = world[2 * n:] - base
    d3norm = np.linalg.norm(d3, axis=1)
    ok = kept & (d3norm > 0)
    d3 = np.where(ok[:, None], d3 / np.where(ok, d3norm, 1.0)[:, None], 0.0)
    resultant = np.zeros((n_persons, 2))
    np.add.at(resultant, contour.person, f2)
    return ContourForces(kept=kept, T=T, gradient=unit, forces_2d=f2, forces_3d=f3,
                         direction_3d=d3, resultant_2d=resultant)
