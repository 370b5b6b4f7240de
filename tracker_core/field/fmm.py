"""The one seam to scikit-fmm: signed distance from the zero level of a level-set function.

scikit-fmm (``skfmm``) solves the Eikonal equation ``|grad T| = 1`` with ``T = 0`` on the
zero level of ``phi`` by the Fast Marching Method (Eq. 1-2 of the method). Its quirks are
smoothed over here and nowhere else:

- it returns a ``numpy.ma.MaskedArray`` when a narrow band (or an obstacle mask) leaves
  points unreached, and a plain ndarray otherwise: :func:`signed_distance` always returns a
  plain array plus a boolean "reached" mask;
- it raises a bare ``ValueError`` when ``phi`` has no zero level: here that is checked up
  front (:func:`has_zero_level`) and reported as an :class:`~tracker_core.errors.InputError`;
- it wants C-contiguous float64 input and marks obstacles through a masked array.

The march itself is scikit-fmm's C routine ``skfmm.cfmm.cFastMarcher``, called directly with
the arrays ``skfmm.distance`` would build (int64 point flags, obstacles flagged ``MASK``; an
all-zero int64 extension mask; unreached points come back as ``sys.float_info.max``).
That skips the wrapper's full-size masked-array temporaries; the values are the same
function's on the same input. A one-off check at import compares the two on a small grid
and falls back to ``skfmm.distance`` if the private routine is missing or differs.

Sign convention: ``T`` has the sign of ``phi``; with ``phi < 0`` inside the silhouette,
``T`` is negative inside and positive outside, and the zero level of ``phi`` is located
with sub-pixel accuracy by linear interpolation between neighbouring pixels.
"""

from __future__ import annotations

import sys

import numpy as np
import skfmm

from tracker_core.errors import InputError

__all__ = ["signed_distance", "march", "march_raw", "has_zero_level", "check_phi", "check_phi_range",
           "check_phi_finite", "obstacle_flags", "UNREACHED"]


def check_phi(phi: np.ndarray, *, source: str) -> np.ndarray:
    """Return ``phi`` as a C-contiguous (H, W) float64 array, or raise InputError.

    Parameters
    ----------
    phi : ndarray of shape (H, W), real dtype
        Level-set function, negative inside the silhouette, positive outside, px.
    source : str
        Name of the caller, for the error message.
    """
    return check_phi_range(phi, source=source)[0]


def check_phi_range(phi: np.ndarray, *, source: str) -> tuple[np.ndarray, float, float]:
    """:func:`check_phi`, also returning ``min(phi)`` and ``max(phi)``.

    The finiteness test reads the extremes (NaN propagates through both, an infinity is one
    of them), so the array is scanned twice instead of three times.
    """
    phi = _as_phi(phi, source=source)
    lo, hi = float(phi.min()), float(phi.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(source, "phi", "contains NaN or infinity", "finite values")
    return phi, lo, hi


def check_phi_finite(phi: np.ndarray, *, source: str) -> np.ndarray:
    """:func:`check_phi` without the extremes: one pass over the values instead of two."""
    phi = _as_phi(phi, source=source)
    if not np.isfinite(phi).all():
        raise InputError(source, "phi", "contains NaN or infinity", "finite values")
    return phi


def _as_phi(phi: np.ndarray, *, source: str) -> np.ndarray:
    phi = np.asarray(phi)
    if phi.ndim != 2 or phi.shape[0] < 2 or phi.shape[1] < 2:
        raise InputError(source, "phi", f"shape {phi.shape}", "(H, W) with H, W >= 2")
    if not (np.issubdtype(phi.dtype, np.floating) or np.issubdtype(phi.dtype, np.integer)):
        raise InputError(source, "phi", f"dtype {phi.dtype}", "a real (float) dtype")
    return np.ascontiguousarray(phi, dtype=np.float64)


def has_zero_level(phi: np.ndarray) -> bool:
    """True when ``phi`` (any shape) has a zero level, i.e. ``min(phi) <= 0 <= max(phi)``.

    On a connected grid, values of both signs imply a sign change between two neighbours,
    and an exact zero is itself on the level; so this is necessary and sufficient.
    """
    return bool(phi.min() <= 0.0 <= phi.max())


def signed_distance(
    phi: np.ndarray,
    *,
    dx: float = 1.0,
    order: int = 2,
    narrow_px: float | None = None,
    obstacle: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed Euclidean distance to the zero level of ``phi``, by Fast Marching.

    Parameters
    ----------
    phi : ndarray of shape (H, W), float
        Level-set function: negative inside, positive outside; its zero level is the contour.
    dx : float
        Grid spacing, px of the output unit (use the coarse factor on a coarse grid).
    order : {1, 2}
        Order of the finite-difference stencil (2 is more accurate, a little slower).
    narrow_px : float, optional
        Stop marching at this distance (same unit as ``dx``); farther points are not
        reached. None marches over the whole grid.
    obstacle : ndarray of shape (H, W) and dtype bool, optional
        Points the front must not enter (they are left unreached). Values at reached
        points are unchanged as long as every straight path from them to their nearest
        contour point avoids the obstacle.

    Returns
    -------
    T : ndarray of shape (H, W) and dtype float64
        Signed distance, sign of ``phi``, in the unit of ``dx``; 0 where not reached.
    reached : ndarray of shape (H, W) and dtype bool
        True where ``T`` was computed.

    Raises
    ------
    InputError
        When ``phi`` is malformed or has no zero level (an empty or full silhouette).
    """
    phi = check_phi(phi, source="signed_distance")
    if order not in (1, 2):
        raise InputError("signed_distance", "order", f"got {order!r}", "1 or 2")
    if not dx > 0:
        raise InputError("signed_distance", "dx", f"got {dx!r}", "> 0")
    if not has_zero_level(phi):
        side = "positive (empty silhouette)" if phi.min() > 0 else "negative (full silhouette)"
        raise InputError("signed_distance", "phi", f"every value is {side}, no zero level",
                         "values of both signs")
    if obstacle is not None:
        obstacle = np.asarray(obstacle, dtype=bool)
        if obstacle.shape != phi.shape:
            raise InputError("signed_distance", "obstacle", f"shape {obstacle.shape}",
                             f"{phi.shape} like phi")
    narrow = 0.0 if narrow_px is None else float(narrow_px)
    if narrow < 0:
        raise InputError("signed_distance", "narrow_px", f"got {narrow_px!r}", ">= 0 or None")
    return march(phi, dx=float(dx), order=order, narrow_px=narrow, obstacle=obstacle)


def march(phi: np.ndarray, *, dx: float, order: int, narrow_px: float,
          obstacle: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`signed_distance` without the input checks, for callers that made them.

    ``phi`` is C-contiguous float64 with a zero level outside ``obstacle``;
    ``narrow_px = 0`` means no narrow band. Returns ``(T, reached)`` as there.
    """
    flag = None if obstacle is None else obstacle_flags(obstacle)
    T = march_raw(phi, dx=dx, order=order, narrow_px=narrow_px, flag=flag)
    reached = T != UNREACHED
    if reached.all():
        return T, np.ones(phi.shape, dtype=bool)
    T[~reached] = 0.0
    return T, reached


_MASK_FLAG = 3          # skfmm.pfmm.MASK: a point the front must not enter
UNREACHED = sys.float_info.max
"""The value scikit-fmm's C routine leaves at masked and unreached points."""


def obstacle_flags(obstacle: np.ndarray) -> np.ndarray:
    """scikit-fmm's point flags for an obstacle mask, (H, W) int64 (MASK on the obstacle)."""
    flag = obstacle.astype(np.int64)
    flag *= _MASK_FLAG
    return flag


def _march_direct(phi: np.ndarray, *, dx: float, order: int, narrow_px: float,
                  flag: np.ndarray | None) -> np.ndarray:
    if flag is None:
        flag = np.zeros(phi.shape, np.int64)
    dxs = np.full(phi.ndim, float(dx))
    ext_mask = np.zeros(phi.shape, np.int64)
    # (phi, dx, flag, speed, ext_mask, self_test, mode DISTANCE, order, narrow, periodic)
    return _cFastMarcher(phi, dxs, flag, None, ext_mask, 0, 0, int(order), float(narrow_px), 0)


def _march_wrapped(phi: np.ndarray, *, dx: float, order: int, narrow_px: float,
                   flag: np.ndarray | None) -> np.ndarray:
    arg = phi if flag is None else np.ma.MaskedArray(phi, flag == _MASK_FLAG)
    d = skfmm.distance(arg, dx=dx, order=order, narrow=narrow_px)
    if isinstance(d, np.ma.MaskedArray):
        T = np.ma.getdata(d).astype(np.float64)
        T[np.ma.getmaskarray(d)] = UNREACHED
        return T
    return np.asarray(d, dtype=np.float64)


def march_raw(phi: np.ndarray, *, dx: float, order: int, narrow_px: float,
              flag: np.ndarray | None = None) -> np.ndarray:
    """One Fast March, scikit-fmm's values as they come.

    Parameters
    ----------
    phi : ndarray of shape (H, W) and dtype float64, C-contiguous
        Level-set function with a zero level outside the obstacle.
    dx : float
        Grid spacing.
    order : {1, 2}
        Stencil order.
    narrow_px : float
        Narrow-band half-width in the unit of ``dx``, 0 for none.
    flag : ndarray of shape (H, W) and dtype int64, optional
        :func:`obstacle_flags` of the obstacle; **overwritten** by the march.

    Returns
    -------
    T : ndarray of shape (H, W) and dtype float64
        Signed distance; ``sys.float_info.max`` at obstacle and unreached points.
    """
    return _march(phi, dx=dx, order=order, narrow_px=narrow_px, flag=flag)


def _select_march():
    """The direct call when it reproduces ``skfmm.distance`` on a small test grid."""
    try:
        vv, uu = np.mgrid[:12, :13]
        phi = np.hypot(uu - 6.3, vv - 5.7) - 3.1
        obstacle = (uu > 10) | (vv < 1)
        for order, narrow, obst in ((2, 0.0, None), (2, 2.5, obstacle), (1, 0.0, obstacle)):
            flag = None if obst is None else obstacle_flags(obst)
            a = _march_direct(phi, dx=2.0, order=order, narrow_px=narrow, flag=flag)
            flag = None if obst is None else obstacle_flags(obst)
            b = _march_wrapped(phi, dx=2.0, order=order, narrow_px=narrow, flag=flag)
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and np.array_equal(a, b)):
                return _march_wrapped
        return _march_direct
    except Exception:  # noqa: BLE001 - any failure of the private routine means: do not use it
        return _march_wrapped


try:
    from skfmm.cfmm import cFastMarcher as _cFastMarcher
except ImportError:  # pragma: no cover - depends on the installed scikit-fmm
    _cFastMarcher = None
_march = _march_wrapped if _cFastMarcher is None else _select_march()
