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
from tracker_core.field.edt import signed_edt_of_inside
from tracker_core.field.fmm import check_phi_range, march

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


def _inner_boundary(inside: np.ndarray) -> np.ndarray:
    """Inside pixels with a 4-neighbour outside (the image border does not count)."""
    m = inside.view(np.uint8)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    return inside & (cv2.erode(m, cross) == 0)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class DistanceField:
    """Signed distance field of one image and its gradient.

    Attributes
    ----------
    T : ndarray of shape (H, W) and dtype float32
        Signed distance to the contour, px: negative inside the silhouette, positive outside.
    Tx, Ty : ndarray of shape (H, W) and dtype float32
        ``dT/du`` and ``dT/dv`` by central differences, px per px (unit length off the
        medial axes).
    contour_mask : ndarray of shape (H, W) and dtype bool
        Inside pixels next to the zero level (4-neighbour outside): the contour pixels.
    band_mask : ndarray of shape (H, W) and dtype bool
        Where ``T`` is the full-resolution value: everywhere for ``"fmm"`` and ``"edt"``,
        ``|T| <= band_px`` for ``"coarse_to_fine"``.
    backend : str
        ``"fmm"``, ``"coarse_to_fine"``, ``"edt"``, or ``"empty"`` (no contour in view).

    Arrays are read-only. Build one with :func:`compute_distance_field` or
    :meth:`DistanceField.empty`.
    """

    T: np.ndarray
    Tx: np.ndarray
    Ty: np.ndarray
    contour_mask: np.ndarray
    band_mask: np.ndarray
    backend: str

    def __post_init__(self) -> None:
        for name in ("T", "Tx", "Ty", "contour_mask", "band_mask"):
            a = getattr(self, name)
            if a.shape != self.T.shape:
                raise InputError("DistanceField", name, f"shape {a.shape}", f"{self.T.shape} like T")
            _frozen(a)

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
        i00 = v0 * w + u0
        w00, w01 = (1 - fu) * (1 - fv), fu * (1 - fv)
        w10, w11 = (1 - fu) * fv, fu * fv

        def bilinear(a: np.ndarray) -> np.ndarray:
            flat = a.ravel()
            return (flat[i00] * w00 + flat[i00 + 1] * w01
                    + flat[i00 + w] * w10 + flat[i00 + w + 1] * w11)

        grad = np.stack([bilinear(self.Tx), bilinear(self.Ty)], axis=1)
        return FieldSample(T=bilinear(self.T), grad=grad, in_image=in_image)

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
        :meth:`DistanceField.empty` when ``phi`` has no zero level (nobody in view).
    """
    phi, lo, hi = check_phi_range(phi, source="compute_distance_field")
    inside = phi < 0
    if not lo <= 0.0 <= hi or (config.backend == "edt" and (not inside.any() or inside.all())):
        return DistanceField.empty(phi.shape, inside=bool(inside.all()))
    if config.backend == "fmm":
        T64, _ = march(phi, dx=1.0, order=config.fmm_order, narrow_px=0.0)
        T = T64.astype(np.float32)
        band = np.ones(phi.shape, dtype=bool)
    elif config.backend == "edt":
        T = signed_edt_of_inside(inside)
        band = np.ones(phi.shape, dtype=bool)
    else:
        T, band = march_coarse_to_fine(phi, inside, band_px=config.band_px, blend_px=config.blend_px,
                                       coarse_factor=config.coarse_factor, order=config.fmm_order)
    Tx, Ty = central_gradient(T)
    return DistanceField(T=T, Tx=Tx, Ty=Ty, contour_mask=_inner_boundary(inside),
                         band_mask=band, backend=config.backend)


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
