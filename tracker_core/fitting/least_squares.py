"""Beyond the paper: a Gauss-Newton / Levenberg-Marquardt step over the same residuals.

Residuals: for every kept model-contour point ``r_i = T(p_i)`` (signed, px), and for a
skin pull the two pixel coordinates of ``p_hand - blob``. Each point stays fixed on its
link during the step, so with ``J_k(X)`` of :mod:`tracker_core.fitting.motion`

    dr_i/dq_k = g_i . J_k(X_i),     g_i = grad T(p_i)^T dp/dX (X_i)     (px per metre)

where ``dp/dX`` is the pinhole Jacobian of the camera (distortion's effect on the Jacobian
is ignored: it changes the step's size by the local magnification of the lens, under a few
percent for ordinary lenses, and the iteration absorbs it). The step solves

    (J^T W J + lambda diag(J^T W J) + mu I) dq = -J^T W r

over the active entries of ``q`` with Huber weights ``W`` (1 up to ``huber_px``, then
``huber_px / |r|``); ``lambda`` is ``lm_damping`` for ``"levenberg_marquardt"`` and 0 for
``"gauss_newton"``; ``mu`` is a tiny ridge (1e-9 of the mean diagonal) that keeps
unobserved entries at zero instead of making the system singular. The damping is fixed per
step: ``fit_iteration`` is a pure single step, and the frame loop's convergence test plays
the role of LM's accept/reject. Steps are capped like the paper's. The normal matrix is
accumulated per link (:class:`~tracker_core.fitting.motion.MotionBasis`), so a step costs
time linear in the number of points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.motion import MotionBasis
from tracker_core.fitting.paper_update import Increment, apply_increment, cap_increment
from tracker_core.geometry.camera import Camera

__all__ = ["ResidualRows", "pinhole_jacobian", "pinhole_gradient_t", "pinhole_gradient_from_pixels_t",
           "huber_weights",
           "least_squares_increment", "solve_increment", "least_squares_step"]


def pinhole_jacobian(camera: Camera, points_in_world: np.ndarray) -> np.ndarray:
    """d(pixel)/d(X_world) of the pinhole part of ``camera``.

    Parameters
    ----------
    camera : Camera
    points_in_world : ndarray of shape (N, 3), metres

    Returns
    -------
    ndarray of shape (N, 2, 3), float64, px per metre
        Rows ``du/dX`` and ``dv/dX``; zero for points at depth <= 1e-9 m.
    """
    x = np.asarray(points_in_world, dtype=np.float64).reshape(-1, 3)
    n = x.shape[0]
    d = np.zeros((2, 3, n))
    _pinhole_rows(camera, camera.camera_points_t(x.T), d)
    # (2, 3, N) camera-frame rows -> (N, 2, 3) world: J_world = J_camera R
    return np.ascontiguousarray((d.reshape(6, n).T @ _block_rotation(camera)).reshape(n, 2, 3))


def _block_rotation(camera: Camera) -> np.ndarray:
    """(6, 6) ``diag(R, R)``: turns both pixel rows of the Jacobian at once."""
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = camera._R
    return out


def _pinhole_rows(camera: Camera, pc: np.ndarray, d: np.ndarray) -> None:
    """Fill ``d`` (2, 3, N) with du/dX_c and dv/dX_c at camera-frame points ``pc`` (3, N)."""
    z = pc[2]
    ok = z > 1e-9
    inv = np.where(ok, 1.0 / np.where(ok, z, 1.0), 0.0)
    K = camera.K
    fx, s, fy = K[0, 0], K[0, 1], K[1, 1]
    inv2 = inv * inv
    np.multiply(inv, fx, out=d[0, 0])
    np.multiply(inv, s, out=d[0, 1])
    np.multiply(-(fx * pc[0] + s * pc[1]), inv2, out=d[0, 2])
    np.multiply(inv, fy, out=d[1, 1])
    np.multiply(-fy * pc[1], inv2, out=d[1, 2])


def pinhole_gradient_from_pixels_t(camera: Camera, pixels_t: np.ndarray, depth: np.ndarray,
                                   pixel_gradient_t: np.ndarray) -> np.ndarray:
    """:func:`pinhole_gradient_t` of points given by their pixels and depths (no distortion).

    With ``u - cx = (fx x + s y) / z`` and ``v - cy = fy y / z`` the pinhole Jacobian needs
    only the pixel and the depth of each point. ``pixels_t`` (2, N) px, ``depth`` (N,)
    metres, ``pixel_gradient_t`` (2, N); returns (3, N), px per metre, world.
    """
    z = depth
    ok = z > 1e-9
    inv = np.where(ok, 1.0 / np.where(ok, z, 1.0), 0.0)
    K = camera.K
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    gu, gv = pixel_gradient_t[0], pixel_gradient_t[1]
    gc = np.empty((3, z.shape[0]))
    np.multiply(gu, fx, out=gc[0])
    np.multiply(gv, fy, out=gc[1])
    if s != 0.0:
        gc[1] += gu * s
    np.multiply(gu, pixels_t[0] - cx, out=gc[2])
    gc[2] += gv * (pixels_t[1] - cy)
    np.negative(gc[2], out=gc[2])
    gc *= inv
    return camera._R.T @ gc


def pinhole_gradient_t(camera: Camera, points_in_camera_t: np.ndarray,
                       pixel_gradient_t: np.ndarray) -> np.ndarray:
    """``g . d(pixel)/d(X_world)`` of points stored one per column, (3, N), px per metre.

    Parameters
    ----------
    camera : Camera
    points_in_camera_t : ndarray of shape (3, N), metres, camera frame
        (``camera.camera_points_t`` of the world points).
    pixel_gradient_t : ndarray of shape (2, N)
        ``g`` per point (e.g. ``grad T``), per px.

    Returns
    -------
    ndarray of shape (3, N), world: the rows of :func:`pinhole_jacobian` weighted by ``g``
    (zero for points at depth <= 1e-9 m).
    """
    n = points_in_camera_t.shape[1]
    d = np.zeros((2, 3, n))
    _pinhole_rows(camera, points_in_camera_t, d)
    gu, gv = pixel_gradient_t[0], pixel_gradient_t[1]
    gc = d[0] * gu
    gc[1:] += d[1, 1:] * gv
    return camera._R.T @ gc


@dataclass(frozen=True, eq=False)
class ResidualRows:
    """Scalar residuals of one person, over all cameras.

    Attributes
    ----------
    points_in_world : ndarray of shape (M, 3), float64, metres
        The point each residual is measured at (fixed on its link during a step).
    link : ndarray of shape (M,), intp
    residual : ndarray of shape (M,), float64, px
    gradient_3d : ndarray of shape (M, 3), float64, px per metre
        ``dr/dX`` at the point, world.
    weight : ndarray of shape (M,), float64, >= 0
    columns : ndarray of shape (M, 6 + D), bool, or None
        Entries of ``q`` each residual depends on (None: all).
    """

    points_in_world: np.ndarray
    link: np.ndarray
    residual: np.ndarray
    gradient_3d: np.ndarray
    weight: np.ndarray
    columns: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points_in_world, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError("ResidualRows", "points_in_world", f"shape {pts.shape}", "(M, 3)")
        m = pts.shape[0]
        checks = (("link", np.intp, (m,)), ("residual", np.float64, (m,)),
                  ("gradient_3d", np.float64, (m, 3)), ("weight", np.float64, (m,)))
        object.__setattr__(self, "points_in_world", pts)
        for name, dtype, shape in checks:
            arr = np.asarray(getattr(self, name), dtype=dtype)
            if arr.shape != shape:
                raise InputError("ResidualRows", name, f"shape {arr.shape}", f"{shape}")
            object.__setattr__(self, name, arr)
        if self.columns is not None:
            cols = np.asarray(self.columns, dtype=bool)
            if cols.ndim != 2 or cols.shape[0] != m:
                raise InputError("ResidualRows", "columns", f"shape {cols.shape}", f"({m}, 6 + D)")
            object.__setattr__(self, "columns", cols)

    def __len__(self) -> int:
        return int(self.points_in_world.shape[0])


def huber_weights(residual: np.ndarray, threshold: float) -> np.ndarray:
    """IRLS weights of the Huber loss: 1 for ``|r| <= threshold``, else ``threshold / |r|``."""
    a = np.abs(np.asarray(residual, dtype=np.float64))
    return np.where(a <= threshold, 1.0, threshold / np.maximum(a, threshold))


def least_squares_increment(skeleton: Skeleton, dims: BodyDimensions, pose: Pose,
                            contour: ResidualRows, skin: ResidualRows | None,
                            config: FitConfig, *,
                            diagnostics: Increment | None = None,
                            basis: MotionBasis | None = None) -> Increment:
    """One Gauss-Newton or Levenberg-Marquardt step for one person (module docstring).

    Parameters
    ----------
    skeleton, dims, pose
    contour : ResidualRows
        The person's model-contour residuals from every camera.
    skin : ResidualRows or None
        Skin-pull residuals (two rows per pull), restricted to their limbs by ``columns``.
    config : FitConfig
        ``update`` picks the damping (``"levenberg_marquardt"``: ``lm_damping``, else 0).
    diagnostics : Increment, keyword-only, optional
        Moments, root moment and force sum to carry into the result (e.g. the paper's
        formulas on the same forces, for display); zero when absent.
    basis : MotionBasis, keyword-only, optional
        ``MotionBasis.at(skeleton, dims, pose)`` when the caller has it already.

    Returns
    -------
    Increment
    """
    n_params = N_ROOT + skeleton.n_dofs
    base = diagnostics if diagnostics is not None else Increment.zero(skeleton)
    skin = skin if skin is not None and len(skin) else None
    if len(contour) == 0 and skin is None:
        return Increment(np.zeros(n_params), base.moments, base.root_moment, base.force_sum,
                         np.zeros(n_params, np.intp))
    basis = basis if basis is not None else MotionBasis.at(skeleton, dims, pose)
    x, link, r = contour.points_in_world, contour.link, contour.residual
    w = contour.weight * huber_weights(r, config.huber_px)
    H, g = basis.normal_equations(x, link, contour.gradient_3d, w, r)
    support = basis.support(link)
    return solve_increment(skeleton, basis, H, g, support, skin, config, base)


@lru_cache(maxsize=64)
def _active(config: FitConfig, skeleton: Skeleton) -> np.ndarray:
    out = config.active_parameters(skeleton)
    out.setflags(write=False)
    return out


def solve_increment(skeleton: Skeleton, basis: MotionBasis, H: np.ndarray, g: np.ndarray,
                    support: np.ndarray, skin: ResidualRows | None, config: FitConfig,
                    base: Increment) -> Increment:
    """The step of :func:`least_squares_increment` from the contour's normal equations.

    ``H`` (6 + D, 6 + D) and ``g`` (6 + D,) are ``sum_i w_i a_i a_i^T`` and
    ``sum_i w_i r_i a_i`` over the contour rows (``H`` is modified), ``support`` their
    :meth:`MotionBasis.support`; the skin rows (or None) are added here. Moments, root
    moment and force sum are taken from ``base``.
    """
    n_params = N_ROOT + skeleton.n_dofs
    pulled = None
    if skin is not None:
        cols = skin.columns if skin.columns is not None else np.ones((len(skin), n_params), bool)
        a = basis.along(skin.points_in_world, skin.link, skin.gradient_3d) * cols
        ws = skin.weight * huber_weights(skin.residual, config.huber_px)
        H += a.T @ (a * ws[:, None])
        g += a.T @ (ws * skin.residual)
        pulled = (a != 0.0).any(axis=0)
    active = support >= config.min_points
    if pulled is not None:
        active |= pulled
    active &= _active(config, skeleton)
    dq = np.zeros(n_params)
    idx = np.flatnonzero(active)
    if idx.size:
        Hs = H[np.ix_(idx, idx)]
        diag = np.diag(Hs).copy()
        lam = config.lm_damping if config.update == "levenberg_marquardt" else 0.0
        mu = 1e-9 * max(float(diag.mean()), 1e-12)
        Hs[np.diag_indices_from(Hs)] += lam * diag + mu
        try:
            step = np.linalg.solve(Hs, -g[idx])
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(Hs, -g[idx], rcond=None)[0]
        dq[idx] = step
    return Increment(cap_increment(skeleton, dq, config), base.moments, base.root_moment,
                     base.force_sum, support)


def least_squares_step(skeleton: Skeleton, dims: BodyDimensions, pose: Pose,
                       contour: ResidualRows, skin: ResidualRows | None,
                       config: FitConfig) -> Pose:
    """The pose after one least-squares step (pure; see :func:`least_squares_increment`)."""
    inc = least_squares_increment(skeleton, dims, pose, contour, skin, config)
    return apply_increment(skeleton, pose, inc.dq)
