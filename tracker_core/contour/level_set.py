"""Level-set refinement of a noisy silhouette (method step 2).

The paper runs a Level Set Method on the silhouette to get the person's contour. Here the
level set is the *morphological* Chan-Vese model (Marquez-Neila, Baumela & Alvarez, "A
morphological approach to curvature-based evolution of curves and surfaces", IEEE PAMI
36(1), 2014): the level-set function is binary, ``u = 1`` inside, and each iteration

1. **region term** (Chan-Vese, piecewise-constant image model): on the boundary of ``u``
   (where ``|grad u| > 0``) set ``u = 1`` where ``lambda_in (I - c_in)^2 <
   lambda_out (I - c_out)^2`` and ``u = 0`` where it is greater, with ``c_in``, ``c_out``
   the mean of the image ``I`` inside and outside;
2. **curvature term**: ``smoothing`` applications of the morphological curvature operator,
   alternately ``SI o IS`` and ``IS o SI``, where ``SI`` (sup-inf) is the maximum of the
   erosions by the four 3-pixel line segments (horizontal, vertical, two diagonals) and
   ``IS`` (inf-sup) the minimum of the dilations. It approximates mean-curvature flow:
   bumps and dents shrink, isolated pixels vanish, straight edges stay.

Applied to a silhouette, ``I`` is the silhouette Gaussian-blurred by ``data_smooth_px``
(a soft foreground probability), and ``u`` starts from the silhouette itself. Salt noise
falls below the blurred threshold and pepper holes rise above it, so both leave; larger
holes close as far as the blur and the curvature flow reach.
"""

from __future__ import annotations

import cv2
import numpy as np

from tracker_core.errors import InputError

__all__ = ["morphological_chan_vese", "refine_silhouette", "curvature_step"]

_LINES = tuple(
    np.array(k, dtype=np.uint8)
    for k in (
        [[0, 0, 0], [1, 1, 1], [0, 0, 0]],
        [[0, 1, 0], [0, 1, 0], [0, 1, 0]],
        [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
        [[0, 0, 1], [0, 1, 0], [1, 0, 0]],
    )
)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _sup_inf(u: np.ndarray) -> np.ndarray:
    out = cv2.erode(u, _LINES[0])
    for k in _LINES[1:]:
        np.maximum(out, cv2.erode(u, k), out=out)
    return out


def _inf_sup(u: np.ndarray) -> np.ndarray:
    out = cv2.dilate(u, _LINES[0])
    for k in _LINES[1:]:
        np.minimum(out, cv2.dilate(u, k), out=out)
    return out


def curvature_step(u: np.ndarray, *, first_is: bool) -> np.ndarray:
    """One morphological curvature operator, ``SI o IS`` (``first_is``) or ``IS o SI``.

    Parameters
    ----------
    u : ndarray of shape (H, W) and dtype uint8
        Binary level set, values 0 and 1.

    Returns
    -------
    u : ndarray of shape (H, W) and dtype uint8
    """
    return _sup_inf(_inf_sup(u)) if first_is else _inf_sup(_sup_inf(u))


def morphological_chan_vese(
    image: np.ndarray,
    init: np.ndarray,
    *,
    iterations: int,
    smoothing: int = 1,
    lambda_in: float = 1.0,
    lambda_out: float = 1.0,
) -> np.ndarray:
    """Morphological Chan-Vese segmentation of ``image`` starting from ``init``.

    Parameters
    ----------
    image : ndarray of shape (H, W), float
        Image to segment (any real unit).
    init : ndarray of shape (H, W) and dtype bool
        Initial inside region.
    iterations : int
        Largest number of region + curvature iterations; it stops earlier once ``u`` is
        the same as two iterations before.
    smoothing : int
        Curvature operator applications per iteration.
    lambda_in, lambda_out : float
        Weights of the inside and outside region terms (> 0).

    Returns
    -------
    inside : ndarray of shape (H, W) and dtype bool
    """
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2 or np.asarray(init).shape != image.shape:
        raise InputError("morphological_chan_vese", "init", f"shape {np.asarray(init).shape}",
                         f"{image.shape} like the image")
    if iterations < 0 or smoothing < 0 or not (lambda_in > 0 and lambda_out > 0):
        raise InputError("morphological_chan_vese", "parameters",
                         f"iterations {iterations}, smoothing {smoothing}, "
                         f"lambdas {lambda_in}, {lambda_out}",
                         "iterations, smoothing >= 0 and lambdas > 0")
    u = np.asarray(init, dtype=bool).astype(np.uint8)
    total_sum = float(image.sum())
    n = image.size
    toggle = True
    previous = u.copy()
    for it in range(iterations):
        n_in = int(np.count_nonzero(u))
        if n_in == 0 or n_in == n:
            break
        sum_in = float(image[u.view(bool)].sum())
        c_in = sum_in / n_in
        c_out = (total_sum - sum_in) / (n - n_in)
        # |grad u| > 0 exactly on the pixels with a 4-neighbour of the other value.
        edge = np.nonzero(cv2.dilate(u, _CROSS) != cv2.erode(u, _CROSS))
        values = image[edge]
        score = lambda_in * (values - c_in) ** 2 - lambda_out * (values - c_out) ** 2
        u[edge] = np.where(score < 0, 1, np.where(score > 0, 0, u[edge]))
        for _ in range(smoothing):
            u = curvature_step(u, first_is=toggle)
            toggle = not toggle
        # The curvature operators alternate, so compare with the state two iterations ago.
        if it % 2 == 1:
            if np.array_equal(u, previous):
                break
            previous = u.copy()
    return u.astype(bool)


def refine_silhouette(
    mask: np.ndarray,
    *,
    iterations: int = 10,
    smoothing: int = 2,
    lambda_in: float = 1.0,
    lambda_out: float = 1.0,
    data_smooth_px: float = 2.0,
    margin_px: int = 8,
) -> np.ndarray:
    """Clean a noisy silhouette with the morphological Chan-Vese level set.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Raw silhouette (salt-and-pepper noise, small holes, ragged edges).
    iterations, smoothing, lambda_in, lambda_out
        See :func:`morphological_chan_vese`.
    data_smooth_px : float
        Standard deviation of the Gaussian that turns the mask into the soft image the
        region term compares against, px (0 = the mask itself).
    margin_px : int
        The level set evolves on the bounding box of the mask grown by this margin
        (for speed); it cannot grow beyond it.

    Returns
    -------
    refined : ndarray of shape (H, W) and dtype bool
        All False for an empty mask.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise InputError("refine_silhouette", "mask", f"shape {mask.shape}, dtype {mask.dtype}",
                         "(H, W) bool")
    out = np.zeros(mask.shape, dtype=bool)
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return out
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    r0, r1 = max(0, rows[0] - margin_px), min(h, rows[-1] + 1 + margin_px)
    c0, c1 = max(0, cols[0] - margin_px), min(w, cols[-1] + 1 + margin_px)
    roi = mask[r0:r1, c0:c1]
    soft = roi.astype(np.float32)
    if data_smooth_px > 0:
        soft = cv2.GaussianBlur(soft, (0, 0), data_smooth_px, borderType=cv2.BORDER_REPLICATE)
    out[r0:r1, c0:c1] = morphological_chan_vese(
        soft, roi, iterations=iterations, smoothing=smoothing,
        lambda_in=lambda_in, lambda_out=lambda_out)
    return out
