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

Sign convention: ``T`` has the sign of ``phi``; with ``phi < 0`` inside the silhouette,
``T`` is negative inside and positive outside, and the zero level of ``phi`` is located
with sub-pixel accuracy by linear interpolation between neighbouring pixels.
"""

from __future__ import annotations

import numpy as np
import skfmm

from tracker_core.errors import InputError

__all__ = ["signed_distance", "march", "has_zero_level", "check_phi", "check_phi_range"]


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
    phi = np.asarray(phi)
    if phi.ndim != 2 or phi.shape[0] < 2 or phi.shape[1] < 2:
        raise InputError(source, "phi", f"shape {phi.shape}", "(H, W) with H, W >= 2")
    if not (np.issubdtype(phi.dtype, np.floating) or np.issubdtype(phi.dtype, np.integer)):
        raise InputError(source, "phi", f"dtype {phi.dtype}", "a real (float) dtype")
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    lo, hi = float(phi.min()), float(phi.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(source, "phi", "contains NaN or infinity", "finite values")
    return phi, lo, hi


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
    arg = phi if obstacle is None else np.ma.MaskedArray(phi, obstacle)
    d = skfmm.distance(arg, dx=dx, order=order, narrow=narrow_px)
    if isinstance(d, np.ma.MaskedArray):
        reached = ~np.ma.getmaskarray(d)
        T = np.ma.getdata(d).astype(np.float64, copy=False)
        T[~reached] = 0.0
    else:
        reached = np.ones(phi.shape, dtype=bool)
        T = np.asarray(d, dtype=np.float64)
    return T, reached
