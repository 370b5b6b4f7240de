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

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.motion import MotionBasis
from tracker_core.fitting.paper_update import Increment, apply_increment, cap_increment
from tracker_core.geometry.camera import Camera

__all__ = ["ResidualRows", "pinhole_jacobian", "huber_weights", "least_squares_increment",
           "least_squares_step"]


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
    pc = x @ camera.rotation.T + camera.translation
    z = pc[:, 2]
    ok = z > 1e-9
    inv = np.where(ok, 1.0 / np.where(ok, z, 1.0), 0.0)
    K = camera.K
    fx, s, fy = K[0, 0], K[0, 1], K[1, 1]
    d = np.zeros((x.shape[0], 2, 3))
    d[:, 0, 0] = fx * inv
    d[:, 0, 1] = s * inv
    d[:, 0, 2] = -(fx * pc[:, 0] + s * pc[:, 1]) * inv * inv
    d[:, 1, 1] = fy * inv
    d[:, 1, 2] = -fy * pc[:, 1] * inv * inv
    return d @ camera.rotation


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
                            diagnostics: Increment | None = None) -> Increment:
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
    basis = MotionBasis.at(skeleton, dims, pose)
    x, link, r = contour.points_in_world, contour.link, contour.residual
    w = contour.weight * huber_weights(r, config.huber_px)
    H = basis.normal_matrix(x, link, contour.gradient_3d, w)
    g = basis.gradient(x, link, contour.gradient_3d, w * r)
    support = basis.support(link)
    pulled = np.zeros(n_params, dtype=bool)
    if skin is not None:
        cols = skin.columns if skin.columns is not None else np.ones((len(skin), n_params), bool)
        a = basis.along(skin.points_in_world, skin.link, skin.gradient_3d) * cols
        ws = skin.weight * huber_weights(skin.residual, config.huber_px)
        H += a.T @ (a * ws[:, None])
        g += a.T @ (ws * skin.residual)
        pulled = (a != 0.0).any(axis=0)
    active = config.active_parameters(skeleton) & ((support >= config.min_points) | pulled)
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
