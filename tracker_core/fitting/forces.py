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

In a camera without distortion, the field sample, the 2D forces, the multi-person rules
and the 3D directions run as compiled loops (:mod:`tracker_core.fitting.kernels`, numba);
the back-projection stays the matrix product below, and the results are the same bit for
bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.field.distance_field import DistanceField
from tracker_core.fitting.model_contour import ModelContour
from tracker_core.geometry.camera import Camera

try:  # compiled loops for one person in a camera without distortion (numpy otherwise)
    from tracker_core.fitting import kernels as _kernels
except (ImportError, RuntimeError):  # pragma: no cover - no numba, or no writable cache dir
    _kernels = None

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
    # Set by contour_forces: the same vectors one quantity per row ("gradient_t" (2, N),
    # "forces_3d_t" and "direction_3d_t" (3, N)), for the fit's own use.
    _derived: dict | None = field(default=None, init=False, repr=False)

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


def _lookup_dilated(masks: np.ndarray, pixels: np.ndarray, radius_px: float,
                    boxes: np.ndarray | None = None, person: np.ndarray | None = None) -> np.ndarray:
    """``_lookup(_dilated(masks, radius_px), pixels)`` without dilating whole images.

    Each mask is dilated inside a box around its pixels grown by the radius only: outside it
    the dilated mask is 0, and inside it the crop's dilation is the whole image's (the
    pixels around the crop are 0). The box is ``boxes[p]`` (``x0, y0, x1, y1``, exclusive,
    any box holding every set pixel of mask ``p``) or, without ``boxes``, the mask's
    bounding rectangle. With ``person`` (N,) only the rows where ``person != p`` are looked
    up (the others stay False): what the multi-person rules need. (P, N) bool, False off
    the image.
    """
    r = int(np.ceil(radius_px))
    if r <= 0:
        out = _lookup(masks, pixels)
        if person is not None:
            out &= np.arange(masks.shape[0])[:, None] != person[None, :]
        return out
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    _, h, w = masks.shape
    q = np.rint(pixels)
    u, v = q[:, 0], q[:, 1]
    out = np.zeros((masks.shape[0], len(pixels)), dtype=bool)
    for k, (m, o) in enumerate(zip(masks, out)):
        if boxes is None:
            x, y, bw, bh = cv2.boundingRect(m.view(np.uint8))
        else:
            x, y = int(boxes[k, 0]), int(boxes[k, 1])
            bw, bh = int(boxes[k, 2]) - x, int(boxes[k, 3]) - y
        if bw <= 0 or bh <= 0:
            continue
        y0, y1, x0, x1 = max(0, y - r), min(h, y + bh + r), max(0, x - r), min(w, x + bw + r)
        inside = (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
        if person is not None:
            inside &= person != k
        sel = np.flatnonzero(inside)
        if not sel.size:
            continue
        us, vs = u[sel].astype(np.intp), v[sel].astype(np.intp)
        # Only the looked-up pixels matter: dilate the crop around them (grown by the
        # radius, so every window they read is inside it).
        x0, x1 = max(x0, int(us.min()) - r), min(x1, int(us.max()) + r + 1)
        y0, y1 = max(y0, int(vs.min()) - r), min(y1, int(vs.max()) + r + 1)
        near = cv2.dilate(np.ascontiguousarray(m[y0:y1, x0:x1]).view(np.uint8), kernel)
        o[sel] = near[vs - y0, us - x0].view(bool)
    return out


def _in_other(masks: np.ndarray, person: np.ndarray, pixels_t: np.ndarray) -> np.ndarray:
    """(N,) bool: whether each point's nearest pixel is set in another person's mask."""
    n_persons, h, w = masks.shape
    q = np.rint(pixels_t)
    u, v = q[0], q[1]
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    flat = np.where(inside, v * w + u, 0.0).astype(np.intp)
    out = np.zeros(u.shape[0], dtype=bool)
    for k in range(n_persons):
        hit = masks[k].reshape(-1)[flat]
        hit &= person != k
        out |= hit
    out &= inside
    return out


def _compiled_sample(field: DistanceField, p_t: np.ndarray, max_distance_px: float) -> tuple:
    """:func:`~tracker_core.fitting.kernels.single_person_forces` of the points ``p_t`` on
    ``field``: ``(kept, T, unit, unit_r, f2, f2_r, resultant)``."""
    grad = field._grad
    T_img = field.T
    Tx, Ty = (T_img, T_img) if grad is None else grad
    return _kernels.single_person_forces(np.ascontiguousarray(p_t), T_img, Tx, Ty,
                                         grad is not None, MIN_GRADIENT, float(max_distance_px))


def _compiled_result(camera: Camera, contour: ModelContour, kept, T, unit, unit_r, f2, f2_r,
                     resultant: np.ndarray) -> ContourForces:
    """The :class:`ContourForces` of the compiled paths: the back-projection as in the numpy
    code, the unit 3D directions by the kernel."""
    f3 = camera.steps_at_depth_t(f2, contour.depth)
    d3, d3_r = _kernels.unit_directions(camera._A[:, :2] @ unit, kept)
    out = ContourForces(kept=kept, T=T, gradient=unit_r, forces_2d=f2_r,
                        forces_3d=np.ascontiguousarray(f3.T), direction_3d=d3_r,
                        resultant_2d=resultant)
    object.__setattr__(out, "_derived", {"gradient_t": unit, "forces_3d_t": f3,
                                         "direction_3d_t": d3})
    return out


def _single_person_compiled(camera: Camera, field: DistanceField, contour: ModelContour,
                            p_t: np.ndarray, max_distance_px: float) -> ContourForces:
    """:func:`contour_forces` of one person in a camera without distortion, with the
    compiled loops of :mod:`tracker_core.fitting.kernels` (the same arrays, bit for bit:
    the field sample and the 2D forces there, the back-projection here as below)."""
    *sampled, res = _compiled_sample(field, p_t, max_distance_px)
    return _compiled_result(camera, contour, *sampled, res.reshape(1, 2))


def _multi_person_compiled(camera: Camera, field: DistanceField, contour: ModelContour,
                           p_t: np.ndarray, max_distance_px: float,
                           person_margin_px: float) -> ContourForces:
    """:func:`contour_forces` of several persons in a camera without distortion, with the
    compiled loops (the same arrays as the numpy code below): the field sample and 2D
    forces of :func:`single_person_forces`, then :func:`multi_person_rules`."""
    kept, T, unit, unit_r, f2, f2_r, _ = _compiled_sample(field, p_t, max_distance_px)
    person = contour.person
    r = int(np.ceil(person_margin_px))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * max(r, 0) + 1,) * 2)
    if _kernels.multi_person_rules(p_t, T, unit, kept, person, contour.person_masks, disc,
                                   float(max_distance_px)):
        drop = ~kept
        T[drop] = 0.0
        unit[:, drop] = 0.0
        unit_r[drop] = 0.0
        f2[:, drop] = 0.0
        f2_r[drop] = 0.0
    n_persons = contour.n_persons
    resultant = np.stack([np.bincount(person, weights=f2[0], minlength=n_persons),
                          np.bincount(person, weights=f2[1], minlength=n_persons)], axis=1)
    return _compiled_result(camera, contour, kept, T, unit, unit_r, f2, f2_r, resultant)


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
    derived = contour._derived
    p_t = derived["pixels_t"] if derived is not None else np.ascontiguousarray(p.T)
    if (_kernels is not None and camera._pinhole and n and min(field.shape) >= 2
            and p_t.dtype == np.float64 and np.isfinite(p_t).all()):
        if contour.n_persons == 1:
            return _single_person_compiled(camera, field, contour, p_t, max_distance_px)
        return _multi_person_compiled(camera, field, contour, p_t, max_distance_px,
                                      person_margin_px)
    s = field.sample(p)
    T_raw, grad, in_image = s.T, s.grad.T, s.in_image                           # grad (2, N)
    gnorm = np.hypot(grad[0], grad[1])
    kept = in_image & (gnorm >= MIN_GRADIENT) & np.isfinite(T_raw)
    unit = grad / np.where(kept, gnorm, 1.0)
    T = np.where(kept, T_raw, 0.0)

    n_persons = contour.n_persons
    if n_persons > 1 and n:
        person = contour.person
        in_other = _in_other(contour.person_masks, person, p_t)
        # The image-contour point each is pulled to is p - T unit (before the clip).
        target = (p_t - T * unit).T
        boxes = derived["boxes"] if derived is not None else None
        near = _lookup_dilated(contour.person_masks, target, person_margin_px, boxes, person)
        onto_other = near.any(axis=0) & (T != 0)
        far = np.abs(T) > max_distance_px
        kept &= ~(in_other | onto_other | far)
        T = np.where(kept, T, 0.0)
    magnitude = np.maximum(T, -max_distance_px)
    np.minimum(magnitude, max_distance_px, out=magnitude)
    np.subtract(0.0, magnitude, out=magnitude)          # -|T| clipped, +0 where dropped
    unit = np.where(kept, unit, 0.0)
    f2 = magnitude * unit                                                        # (2, N)

    z = contour.depth
    if camera._pinhole:
        # Without distortion the back-projection is linear in the pixel at a given depth:
        # X(p + s, z) - X(p, z) = z R^T K^-1 [s; 0] (the depth drops out of the direction).
        f3 = camera.steps_at_depth_t(f2, z)
        d3 = camera._A[:, :2] @ unit
    else:
        px = np.empty((2, 3 * n))
        px[:, :n] = p_t
        np.add(p_t, f2, out=px[:, n:2 * n])
        np.add(p_t, unit, out=px[:, 2 * n:])
        world = camera.pixels_at_depth_t(px, np.concatenate([z, z, z]))
        base = world[:, :n]
        f3 = np.where(kept, world[:, n:2 * n] - base, 0.0)
        d3 = world[:, 2 * n:] - base
    d3norm = np.sqrt(d3[0] * d3[0] + d3[1] * d3[1] + d3[2] * d3[2])
    ok = kept & (d3norm > 0)
    d3 = np.where(ok, d3 / np.where(ok, d3norm, 1.0), 0.0)
    resultant = np.stack([np.bincount(contour.person, weights=f2[0], minlength=n_persons),
                          np.bincount(contour.person, weights=f2[1], minlength=n_persons)], axis=1)
    out = ContourForces(kept=kept, T=T, gradient=np.ascontiguousarray(unit.T),
                        forces_2d=np.ascontiguousarray(f2.T), forces_3d=np.ascontiguousarray(f3.T),
                        direction_3d=np.ascontiguousarray(d3.T), resultant_2d=resultant)
    object.__setattr__(out, "_derived", {"gradient_t": unit, "forces_3d_t": f3,
                                         "direction_3d_t": d3})
    return out
