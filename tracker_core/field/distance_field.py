"""The distance field ``T`` of one camera image, its gradient, and sampling at points.

``T`` (Eq. 1-2) is **signed**: negative inside the silhouette, positive outside, zero on
the contour, ``|grad T| = 1`` elsewhere (except on the medial axes, where it has a kink).

Direction, for the force of Eq. 3-5, ``f = T grad T / |grad T|``:
``grad T`` points away from the contour outside and *towards* it inside (``T`` rises from
negative values to 0). So with signed ``T`` the step that moves a point onto the contour is
**minus** ``f`` on both sides:

    outside (T > 0): -f = -T n,   n = grad T / |grad T| points away from the contour;
    inside  (T < 0): -f = |T| n,  n points towards the contour.

Either way ``-f`` has length ``|T|`` and points at the nearest contour point;
:meth:`DistanceField.displacement_to_contour` returns exactly that. (With the unsigned
``|T|``, ``grad |T|`` points away from the contour on both sides and the step is again
``-|T| grad|T| / |grad|T||``.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import cv2
import numpy as np

from tracker_core.errors import InputError
from tracker_core.field.coarse_to_fine import march_coarse_to_fine
from tracker_core.field.config import FieldConfig
from tracker_core.field.edt import signed_edt_of_masks
from tracker_core.field.fmm import check_phi_finite, march

__all__ = [
    "DistanceField",
    "FieldSample",
    "compute_distance_field",
    "central_gradient",
    "field_difference_in_band",
]


class FieldSample(NamedTuple):
    """Values of a field at points; see :meth:`DistanceField.sample`."""

    T: np.ndarray          # (N,) float64 px, signed
    grad: np.ndarray       # (N, 2) float64 (dT/du, dT/dv), px/px
    in_image: np.ndarray   # (N,) bool, False where the point was clamped onto the image


def central_gradient(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference gradient, one-sided on the image border.

    Parameters
    ----------
    T : ndarray of shape (H, W) and dtype float32, H, W >= 2

    Returns
    -------
    Tx, Ty : ndarray of shape (H, W) and dtype float32
        ``dT/du`` (along columns) and ``dT/dv`` (along rows), units of ``T`` per px.
    """
    Tx = np.empty_like(T)
    Ty = np.empty_like(T)
    np.subtract(T[:, 2:], T[:, :-2], out=Tx[:, 1:-1])
    Tx[:, 1:-1] *= 0.5
    Tx[:, 0] = T[:, 1] - T[:, 0]
    Tx[:, -1] = T[:, -1] - T[:, -2]
    np.subtract(T[2:], T[:-2], out=Ty[1:-1])
    Ty[1:-1] *= 0.5
    Ty[0] = T[1] - T[0]
    Ty[-1] = T[-1] - T[-2]
    return Tx, Ty


def _bounding_rect(mask_u8: np.ndarray) -> tuple[int, int, int, int]:
    """Rows ``r0:r1`` and columns ``c0:c1`` of the non-zero pixels of a uint8 image grown by
    one pixel (clipped to the image); an empty range for an all-zero image."""
    x, y, bw, bh = cv2.boundingRect(mask_u8)
    h, w = mask_u8.shape
    if bw == 0 or bh == 0:
        return 0, 0, 0, 0
    return max(0, y - 1), min(h, y + bh + 1), max(0, x - 1), min(w, x + bw + 1)


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _inner_boundary(inside: np.ndarray, rows_cols: tuple[int, int, int, int] | None = None, *,
                    inside_box: np.ndarray | None = None) -> np.ndarray:
    """Inside pixels with a 4-neighbour outside (the image border does not count).

    Parameters
    ----------
    inside : ndarray of shape (H, W) and dtype bool
        The silhouette (only its shape is read when ``inside_box`` is given).
    rows_cols : tuple of int, optional
        ``(r0, r1, c0, c1)``: a box holding every inside pixel and, where it does not reach
        the image border, a one-pixel ring of outside pixels around them; default the
        silhouette's bounding box grown by one pixel.
    inside_box : ndarray of shape (r1 - r0, c1 - c0) and dtype bool, optional
        ``inside[r0:r1, c0:c1]``, if the caller has it.

    Returns
    -------
    ndarray of shape (H, W) and dtype bool
        Pixels outside the box are outside the silhouette: only the box is eroded (its ring
        and the image border give the same neighbours as the whole image would).
    """
    out = np.zeros(inside.shape, dtype=bool)
    r0, r1, c0, c1 = _bounding_rect(inside.view(np.uint8)) if rows_cols is None else rows_cols
    if r1 <= r0 or c1 <= c0:
        return out
    m = np.ascontiguousarray(inside[r0:r1, c0:c1] if inside_box is None else inside_box)
    np.logical_and(m, cv2.erode(m.view(np.uint8), _CROSS) == 0, out=out[r0:r1, c0:c1])
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False, init=False)
class DistanceField:
    """Signed distance field of one image and its gradient.

    Attributes
    ----------
    T : ndarray of shape (H, W) and dtype float32
        Signed distance to the contour, px: negative inside the silhouette, positive outside.
    Tx, Ty : ndarray of shape (H, W) and dtype float32
        ``dT/du`` and ``dT/dv``, px per px (unit length off the medial axes): the arrays
        given to the constructor, or, when it was given None for both (as
        :func:`compute_distance_field` does), :func:`central_gradient` of ``T`` computed on
        first access. :meth:`sample` then evaluates the same central differences only at the
        pixels it reads, with bit-identical results.
    contour_mask : ndarray of shape (H, W) and dtype bool
        Inside pixels next to the zero level (4-neighbour outside): the contour pixels.
    band_mask : ndarray of shape (H, W) and dtype bool
        Where ``T`` is the full-resolution value: everywhere for ``"fmm"`` and ``"edt"``,
        ``|T| <= band_px`` for ``"coarse_to_fine"``.
    backend : str
        ``"fmm"``, ``"coarse_to_fine"``, ``"edt"``, or ``"empty"`` (no contour in view).

    Arrays are read-only. Build one with :func:`compute_distance_field` or
    :meth:`DistanceField.empty`, or as ``DistanceField(T, Tx, Ty, contour_mask, band_mask,
    backend)`` (``Tx`` and ``Ty`` both arrays, or both None for central differences).
    """

    T: np.ndarray
    contour_mask: np.ndarray
    band_mask: np.ndarray
    backend: str

    def __init__(self, T: np.ndarray, Tx: np.ndarray | None, Ty: np.ndarray | None,
                 contour_mask: np.ndarray, band_mask: np.ndarray, backend: str) -> None:
        if (Tx is None) != (Ty is None):
            raise InputError("DistanceField", "Tx" if Tx is None else "Ty", "None",
                             "Tx and Ty both arrays, or both None")
        arrays = {"T": T, "Tx": Tx, "Ty": Ty, "contour_mask": contour_mask, "band_mask": band_mask}
        for name, a in arrays.items():
            if a is None:
                continue
            if a.shape != T.shape:
                raise InputError("DistanceField", name, f"shape {a.shape}", f"{T.shape} like T")
            _frozen(a)
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "contour_mask", contour_mask)
        object.__setattr__(self, "band_mask", band_mask)
        object.__setattr__(self, "backend", backend)
        object.__setattr__(self, "_grad", None if Tx is None else (Tx, Ty))

    @classmethod
    def empty(cls, shape: tuple[int, int], *, inside: bool = False) -> DistanceField:
        """Field of an image with no contour: the silhouette is empty (or everything).

        ``T`` is the image diagonal (negated when ``inside``), a finite bound on any real
        distance, and the gradient is zero, so forces and displacements vanish.
        """
        h, w = shape
        value = np.float32(math.hypot(h, w) * (-1.0 if inside else 1.0))
        zeros = np.zeros((h, w), np.float32)
        return cls(T=np.full((h, w), value), Tx=zeros, Ty=zeros.copy(),
                   contour_mask=np.zeros((h, w), bool), band_mask=np.zeros((h, w), bool),
                   backend="empty")

    def _gradient(self) -> tuple[np.ndarray, np.ndarray]:
        grad = self._grad
        if grad is None:
            Tx, Ty = central_gradient(self.T)
            grad = (_frozen(Tx), _frozen(Ty))
            object.__setattr__(self, "_grad", grad)
        return grad

    @property
    def Tx(self) -> np.ndarray:
        """``dT/du``, (H, W) float32 px per px, read-only (see the class docstring)."""
        return self._gradient()[0]

    @property
    def Ty(self) -> np.ndarray:
        """``dT/dv``, (H, W) float32 px per px, read-only (see the class docstring)."""
        return self._gradient()[1]

    def without_gradient(self, mask: np.ndarray) -> DistanceField:
        """The same field with ``Tx = Ty = 0`` on ``mask`` ((H, W) bool): contour points
        there get no force and drop out of the fit (``|grad T|`` below
        :data:`~tracker_core.fitting.forces.MIN_GRADIENT`), those next to it a weaker one
        (bilinear sampling). ``T`` is unchanged."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != self.shape:
            raise InputError("DistanceField.without_gradient", "mask", f"shape {mask.shape}",
                             f"{self.shape} like T")
        zero = np.float32(0.0)
        return DistanceField(self.T, np.where(mask, zero, self.Tx), np.where(mask, zero, self.Ty),
                             self.contour_mask, self.band_mask, self.backend)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the image."""
        return self.T.shape

    @property
    def has_contour(self) -> bool:
        """False for a field made by :meth:`empty`."""
        return self.backend != "empty"

    @cached_property
    def abs_T(self) -> np.ndarray:
        """Unsigned distance ``|T|``, (H, W) float32 px, read-only."""
        return _frozen(np.abs(self.T))

    def sample(self, points: np.ndarray) -> FieldSample:
        """Bilinear values of ``T`` and its gradient at sub-pixel points.

        Parameters
        ----------
        points : ndarray of shape (N, 2)
            Pixel positions (u, v), px, origin at the centre of the top-left pixel.

        Returns
        -------
        FieldSample
            ``T`` (N,) float64, ``grad`` (N, 2) float64 as (dT/du, dT/dv), and
            ``in_image`` (N,) bool: False for points off the image
            (outside ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``). Every point is clamped to the
            pixel-centre rectangle ``[0, W - 1] x [0, H - 1]`` before interpolation.
            The gradient is the bilinear interpolation of ``Tx`` and ``Ty``; without
            gradient arrays, their central differences (:func:`central_gradient`) are
            evaluated at the four pixels around each point only, from the 4 x 4 pixels of
            ``T`` around them.
        """
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise InputError("DistanceField.sample", "points", f"shape {p.shape}", "(N, 2) pixels (u, v)")
        if not np.isfinite(p).all():
            raise InputError("DistanceField.sample", "points", "contains NaN or infinity", "finite pixels")
        h, w = self.T.shape
        u, v = p[:, 0], p[:, 1]
        in_image = (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)
        uc = np.clip(u, 0.0, w - 1.0)
        vc = np.clip(v, 0.0, h - 1.0)
        u0 = np.minimum(uc.astype(np.intp), w - 2)
        v0 = np.minimum(vc.astype(np.intp), h - 2)
        fu = uc - u0
        fv = vc - v0
        # Arrays are laid out (..., N), N contiguous. Weights of the pixels (v0 + i, u0 + j):
        # (1 - fu) (1 - fv), fu (1 - fv), (1 - fu) fv, fu fv.
        n = len(p)
        row_w = np.empty((2, n))
        np.subtract(1, fv, out=row_w[0])
        row_w[1] = fv
        col_w = np.empty((2, n))
        np.subtract(1, fu, out=col_w[0])
        col_w[1] = fu
        weights = (row_w[:, None, :] * col_w[None, :, :]).reshape(4, n)
        terms = _cell_values(self.T, self._grad, u0, v0).reshape(3, 4, n) * weights   # float64
        # Summed in the order (0, 0), (0, 1), (1, 0), (1, 1).
        out = terms[:, 0] + terms[:, 1]
        out += terms[:, 2]
        out += terms[:, 3]
        return FieldSample(T=out[0], grad=np.ascontiguousarray(out[1:].T), in_image=in_image)

    def displacement_to_contour(self, points: np.ndarray) -> np.ndarray:
        """Step ``-T grad T / |grad T|`` that moves each point onto the contour.

        Parameters
        ----------
        points : ndarray of shape (N, 2)
            Pixel positions (u, v), px.

        Returns
        -------
        step : ndarray of shape (N, 2) and dtype float64
            Length ``|T|``, pointing at the nearest contour point from either side; zero
            where the gradient vanishes (a flat or empty field).
        """
        s = self.sample(points)
        norm = np.linalg.norm(s.grad, axis=1)
        scale = np.divide(-s.T, norm, out=np.zeros_like(norm), where=norm > 1e-6)
        return s.grad * scale[:, None]


_STENCIL = np.array([-1, 0, 1, 2], dtype=np.intp)
_HALF = np.float32(0.5)


def _cell_values(T: np.ndarray, grad: tuple[np.ndarray, np.ndarray] | None, u0: np.ndarray,
                 v0: np.ndarray) -> np.ndarray:
    """``T``, ``Tx`` and ``Ty`` at the four pixels of each point's cell.

    Parameters
    ----------
    T : ndarray of shape (H, W) and dtype float32
    grad : tuple of two ndarray of shape (H, W) and dtype float32, or None
        ``(Tx, Ty)``; None for :func:`central_gradient` of ``T``, evaluated here at the
        four pixels only, from the 4 x 4 pixels around them, with the same float32
        operations (the difference of the two neighbours, halved off the image border; the
        one-sided difference on it).
    u0, v0 : ndarray of shape (N,) and dtype intp
        Column and row of each cell's top-left pixel, ``0 <= u0 <= W - 2``,
        ``0 <= v0 <= H - 2``.

    Returns
    -------
    ndarray of shape (3, 2, 2, N) and dtype float32
        ``[k, i, j]`` is ``T``, ``Tx``, ``Ty`` (k = 0, 1, 2) at ``(v0 + i, u0 + j)``.
    """
    h, w = T.shape
    n = len(u0)
    out = np.empty((3, 2, 2, n), np.float32)
    if grad is not None:
        idx = (v0 + _STENCIL[1:3, None])[:, None, :] * w + (u0 + _STENCIL[1:3, None])[None]
        for k, a in enumerate((T, *grad)):
            np.take(a.reshape(-1), idx, out=out[k])
        return out
    rows = v0 + _STENCIL[:, None]                       # (4, N): v0 - 1 .. v0 + 2, clamped
    cols = u0 + _STENCIL[:, None]
    np.maximum(rows[0], 0, out=rows[0])
    np.minimum(rows[3], h - 1, out=rows[3])
    np.maximum(cols[0], 0, out=cols[0])
    np.minimum(cols[3], w - 1, out=cols[3])
    rows *= w
    g = np.take(T.reshape(-1), rows[:, None, :] + cols[None, :, :])   # (4, 4, N)
    out[0] = g[1:3, 1:3]
    # Central differences, halved; on the image border (u0 = 0, u0 + 1 = W - 1, and the
    # same for rows) the one-sided difference, unhalved.
    tx, ty = out[1], out[2]
    np.subtract(g[1:3, 2:4], g[1:3, 0:2], out=tx)
    tx *= _HALF
    np.subtract(g[2:4, 1:3], g[0:2, 1:3], out=ty)
    ty *= _HALF
    for j, at in ((0, np.flatnonzero(u0 == 0)), (1, np.flatnonzero(u0 == w - 2))):
        if at.size:
            tx[:, j, at] = g[1:3, j + 2, at] - g[1:3, j, at]
    for i, at in ((0, np.flatnonzero(v0 == 0)), (1, np.flatnonzero(v0 == h - 2))):
        if at.size:
            ty[i, :, at] = (g[i + 2, 1:3][:, at] - g[i, 1:3][:, at]).T
    return out


def compute_distance_field(phi: np.ndarray, config: FieldConfig = FieldConfig()) -> DistanceField:
    """Distance field of the zero level of ``phi`` with the backend ``config`` names.

    Parameters
    ----------
    phi : ndarray of shape (H, W), float
        Level-set function of the silhouette: negative inside, positive outside, its zero
        level the contour (e.g. ``Contour.phi``, or ``np.where(mask, -0.5, 0.5)``).
    config : FieldConfig

    Returns
    -------
    DistanceField
        :meth:`DistanceField.empty` when ``phi`` has no zero level (nobody in view; for
        ``"edt"`` also when ``phi < 0`` holds nowhere or everywhere). The gradient arrays
        are computed on first access (:class:`DistanceField`).
    """
    phi = check_phi_finite(phi, source="compute_distance_field")
    backend = config.backend
    h, w = shape = phi.shape
    if backend == "edt":
        # Both signs needed: some phi < 0 and some phi >= 0.
        outside_u8 = np.greater_equal(phi, 0.0).view(np.uint8)
        n_out = np.count_nonzero(outside_u8)
        if n_out == 0 or n_out == h * w:
            return DistanceField.empty(shape, inside=n_out == 0)
        inside = np.subtract(1, outside_u8, dtype=np.uint8).view(bool)
        rows_cols = _bounding_rect(inside.view(np.uint8))
        T = signed_edt_of_masks(outside_u8, inside.view(np.uint8), rows_cols)
        return DistanceField(T=T, Tx=None, Ty=None, contour_mask=_inner_boundary(inside, rows_cols),
                             band_mask=np.ones(shape, dtype=bool), backend=backend)
    # A zero level: min(phi) <= 0 <= max(phi).
    nonpos = np.less_equal(phi, 0.0)
    n_nonpos = np.count_nonzero(nonpos)
    if n_nonpos == 0:
        return DistanceField.empty(shape, inside=False)
    if n_nonpos == h * w and phi.max() < 0.0:
        return DistanceField.empty(shape, inside=True)
    if backend == "fmm":
        T64, _ = march(phi, dx=1.0, order=config.fmm_order, narrow_px=0.0)
        T = T64.astype(np.float32)
        band = np.ones(shape, dtype=bool)
        contour = _inner_boundary(np.less(phi, 0.0))
    else:
        rect = cv2.boundingRect(nonpos.view(np.uint8))
        T, band = march_coarse_to_fine(phi, band_px=config.band_px, blend_px=config.blend_px,
                                       coarse_factor=config.coarse_factor, order=config.fmm_order,
                                       nonpos=nonpos, nonpos_rect=rect)
        # Every inside pixel (phi < 0) is in phi <= 0: its box grown by one pixel holds them
        # and their ring.
        x, y, bw, bh = rect
        r0, r1, c0, c1 = max(0, y - 1), min(h, y + bh + 1), max(0, x - 1), min(w, x + bw + 1)
        contour = _inner_boundary(nonpos, (r0, r1, c0, c1), inside_box=phi[r0:r1, c0:c1] < 0.0)
    return DistanceField(T=T, Tx=None, Ty=None, contour_mask=contour, band_mask=band,
                         backend=backend)


def field_difference_in_band(a: DistanceField, b: DistanceField, *,
                             band: np.ndarray | None = None) -> tuple[float, float]:
    """Largest and mean ``|a.T - b.T|`` over a band, px.

    Parameters
    ----------
    a, b : DistanceField
        Fields of the same image.
    band : ndarray of shape (H, W) and dtype bool, optional
        Pixels compared; default ``a.band_mask & b.band_mask``.

    Returns
    -------
    max, mean : float
        Over the band, px.
    """
    if a.shape != b.shape:
        raise InputError("field_difference_in_band", "b", f"shape {b.shape}", f"{a.shape} like a")
    band = a.band_mask & b.band_mask if band is None else np.asarray(band, dtype=bool)
    if band.shape != a.shape:
        raise InputError("field_difference_in_band", "band", f"shape {band.shape}", f"{a.shape}")
    if not band.any():
        raise InputError("field_difference_in_band", "band", "no pixels", "a non-empty band")
    diff = np.abs(a.T[band].astype(np.float64) - b.T[band])
    return float(diff.max()), float(diff.mean())
