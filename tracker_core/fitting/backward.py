"""Beyond the paper: the image contour pulls the model's outline too (the backward term).

The paper's forces run one way: every model contour point goes down the image's distance
field. A part of the silhouette that no model contour point is near pulls nothing: an arm
swung out from the body while the model's arm lies inside the torso's silhouette keeps
every model point on some image contour, and the fit is content (the chamfer distance is not
symmetric). The backward term adds, per camera, for every ``backward_stride``-th image
contour pixel ``q`` within ``max_distance_px`` of the model's kept contour points, a
residual: its distance to the nearest of them, ``p_n``,

    r_q = |p_n - q|,     dr_q/dp_n = (p_n - q) / |p_n - q|

so that ``p_n`` (fixed on its link, like the forward rows' points) moves towards ``q``. The
rows join the least-squares step (:mod:`tracker_core.fitting.least_squares`) weighted by
``backward_weight``; the paper's update has no such term.

Image contour pixels are the field's inside pixels next to the zero level
(``DistanceField.contour_mask``), moved onto the zero level along the gradient (half a pixel
out), so that an aligned outline gives zero residual. Left out are:

- pixels where the field's gradient was zeroed (the unsure region of static clutter,
  ``DistanceField.without_gradient``): they cannot be told from the clutter;
- points on silhouette components that no kept model contour point lies on (another
  person far away, a shadow or a stray blob the model never reached: the forward term
  ignores them, and so does this one);
- points inside the projected model, still inside it ``INSIDE_PROBE_PX`` further out along
  the image's outward normal: the edges of holes and slits in the silhouette that the model
  covers (a one-pixel slit between an arm and the torso has no model contour point within
  9 px). Too much model is the forward term's business; the backward term pulls the model
  out to silhouette it leaves unexplained.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from tracker_core.field.distance_field import DistanceField

__all__ = ["BackwardMatches", "image_contour_points", "match_backward"]

try:  # compiled matching (numpy and a k-d tree without numba)
    from tracker_core.fitting import kernels as _kernels
except (ImportError, RuntimeError):  # pragma: no cover - no numba, or no writable cache dir
    _kernels = None

_CACHE_ATTR = "_backward_points"
_GRID_CELL_PX = 4.0

INSIDE_PROBE_PX = 2.0
"""How far out along the image's normal an image contour point inside the model is probed, px."""


def _image_contour(field: DistanceField) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """(points, outward unit normals) both (K, 2) float64, the silhouette component of each
    point (K,) int32, the component label image (H, W) int32 (0 outside) and the number of
    labels; cached on the (immutable) field."""
    cached = getattr(field, _CACHE_ATTR, None)
    if cached is not None:
        return cached
    if not field.has_contour:
        points, unit = np.zeros((0, 2)), np.zeros((0, 2))
        component, labels = np.zeros(0, np.int32), np.zeros(field.shape, np.int32)
        n_labels = 1
    else:
        # Label and scan only a box holding every inside and every contour pixel, starting
        # it an even number of pixels in, so that the labelling (2 x 2 blocks) numbers the
        # components as on the whole image.
        inside = (field.T < 0).view(np.uint8)
        boxes = [cv2.boundingRect(m) for m in (inside, field.contour_mask.view(np.uint8))]
        boxes = [(x, y, x + bw, y + bh) for x, y, bw, bh in boxes if bw > 0 and bh > 0]
        x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
        x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
        x0, y0 = x0 - x0 % 2, y0 - y0 % 2
        labels = np.zeros(field.shape, np.int32)
        n_labels, labels[y0:y1, x0:x1] = cv2.connectedComponents(
            np.ascontiguousarray(inside[y0:y1, x0:x1]), connectivity=8)
        v, u = np.nonzero(field.contour_mask[y0:y1, x0:x1])
        v += y0
        u += x0
        q = np.column_stack([u, v]).astype(np.float64)
        s = field.sample(q)
        norm = np.hypot(s.grad[:, 0], s.grad[:, 1])
        ok = norm > 1e-3
        unit = s.grad[ok] / norm[ok, None]
        points = q[ok] - s.T[ok, None] * unit
        component = labels[v[ok], u[ok]].astype(np.int32)
    for a in (points, unit, component, labels):
        a.setflags(write=False)
    out = (points, unit, component, labels, int(n_labels))
    object.__setattr__(field, _CACHE_ATTR, out)
    return out


def image_contour_points(field: DistanceField) -> np.ndarray:
    """The image contour of ``field`` as sub-pixel points on its zero level, (K, 2) float64
    px (u, v), raster order; cached on the field (it is immutable).

    Each contour pixel ``q`` becomes ``q - T(q) grad T(q)``; pixels without gradient are
    left out.
    """
    return _image_contour(field)[0]


@dataclass(frozen=True, eq=False)
class BackwardMatches:
    """One camera's image contour points matched to the model's kept contour points.

    Attributes
    ----------
    point : ndarray of shape (K,), intp
        Index of the matched point in the camera's ``ModelContour`` (all points, not only
        the kept ones).
    distance_px : ndarray of shape (K,), float64, px
        ``|p_n - q|``.
    direction : ndarray of shape (K, 2), float64
        ``(p_n - q) / |p_n - q|`` (zero where the distance is zero).
    pixels : ndarray of shape (K, 2), float64, px (u, v)
        The image contour points ``q``.
    """

    point: np.ndarray
    distance_px: np.ndarray
    direction: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return int(self.point.shape[0])

    @classmethod
    def empty(cls) -> BackwardMatches:
        return cls(np.zeros(0, np.intp), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)))

    def for_person(self, person_of_point: np.ndarray, person: int) -> BackwardMatches:
        """The matches whose model point is ``person``'s (``person_of_point``: the contour's
        ``person`` array)."""
        sel = person_of_point[self.point] == person
        return BackwardMatches(self.point[sel], self.distance_px[sel], self.direction[sel],
                               self.pixels[sel])


def match_backward(field: DistanceField, model_pixels: np.ndarray, kept: np.ndarray, *,
                   max_distance_px: float, stride: int = 1,
                   model_mask: np.ndarray | None = None,
                   model_targets: np.ndarray | None = None) -> BackwardMatches:
    """Every ``stride``-th image contour point of ``field`` within ``max_distance_px`` of a
    kept model contour point, with the nearest such point; without those deep inside
    ``model_mask`` (module docstring).

    Parameters
    ----------
    field : DistanceField
    model_pixels : ndarray of shape (N, 2), px (u, v)
        The model contour's points (``ModelContour.pixels``).
    kept : ndarray of shape (N,), bool
        Which of them take part (``ContourForces.kept``).
    max_distance_px : float
        Image points farther than this from every kept model point are left out (another
        person's outline, clutter), px.
    stride : int, keyword-only
        Take every ``stride``-th image contour point (raster order).
    model_mask : ndarray of shape (H, W) and dtype bool, keyword-only, optional
        The projected model (``ModelContour.mask``).
    model_targets : ndarray of shape (N, 2), keyword-only, optional
        Where the forward term sends each model point, just inside the image contour
        (``p - (T + 0.5) grad T``); with it, only the silhouette components some kept
        point is sent to take part.
    """
    image, normal, component, labels, n_labels = _image_contour(field)
    if _kernels is not None:
        no = np.zeros((0, 2))
        point, dist, direction, pixels = _kernels.backward_matches(
            np.ascontiguousarray(model_pixels, dtype=np.float64), np.ascontiguousarray(kept),
            no if model_targets is None else np.ascontiguousarray(model_targets, np.float64),
            model_targets is not None, image, normal, component, int(stride), labels, n_labels,
            np.zeros((1, 1), bool) if model_mask is None else model_mask,
            model_mask is not None, INSIDE_PROBE_PX, float(max_distance_px), _GRID_CELL_PX)
        return BackwardMatches(point, dist, direction, pixels)
    return _match_backward_numpy(image, normal, component, labels, n_labels, model_pixels, kept,
                                 max_distance_px, stride, model_mask, model_targets)


def _match_backward_numpy(image, normal, component, labels, n_labels, model_pixels, kept,
                          max_distance_px, stride, model_mask, model_targets) -> BackwardMatches:
    """:func:`match_backward` without numba (the kernel computes the same arrays)."""
    candidates = np.flatnonzero(kept)
    if stride > 1:
        image, normal, component = image[::stride], normal[::stride], component[::stride]
    if model_targets is not None and candidates.size and image.shape[0]:
        # The components the forward term pulls the kept points to.
        h, w = labels.shape
        t = model_targets[candidates]
        u = np.clip(np.rint(t[:, 0]).astype(np.intp), 0, w - 1)
        v = np.clip(np.rint(t[:, 1]).astype(np.intp), 0, h - 1)
        reached = np.zeros(n_labels, bool)
        reached[labels[v, u]] = True
        reached[0] = False
        on = reached[component]
        image, normal = image[on], normal[on]
    if model_mask is not None and image.shape[0]:
        h, w = model_mask.shape
        probe = image + INSIDE_PROBE_PX * normal
        u = np.clip(np.rint(probe[:, 0]).astype(np.intp), 0, w - 1)
        v = np.clip(np.rint(probe[:, 1]).astype(np.intp), 0, h - 1)
        outside = ~model_mask[v, u]
        image = image[outside]
    if candidates.size == 0 or image.shape[0] == 0:
        return BackwardMatches.empty()
    model = np.ascontiguousarray(model_pixels[candidates], dtype=np.float64)
    dist, idx = cKDTree(model).query(image, k=1, distance_upper_bound=max_distance_px)
    ok = np.isfinite(dist)
    if not ok.any():
        return BackwardMatches.empty()
    dist, idx = dist[ok], idx[ok]
    delta = model[idx] - image[ok]
    direction = np.zeros_like(delta)
    nz = dist > 1e-9
    direction[nz] = delta[nz] / dist[nz, None]
    return BackwardMatches(candidates[idx], dist, direction, image[ok])
