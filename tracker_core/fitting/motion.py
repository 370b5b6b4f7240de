"""How points fixed on the links move when the pose parameters ``q`` change.

A person's ``q`` (see :mod:`tracker_core.fitting.config`) is the root translation ``t``, the
root rotation ``w`` (a world rotation vector applied about the root, ``R <- exp(w) R``) and the
joint angles. A small change ``dq_k`` moves a point ``X`` fixed on link ``l`` by
``dq_k J_k(X)`` (metres), with

    translation    J = e_k
    root rotation  J = e_k x (X - root)
    DOF d          J = s_d x (X - pivot_d)     on the links below its joint, else 0

(``s_d``, ``pivot_d`` from :func:`~tracker_core.body.kinematics.joint_axes_world`).
:func:`point_jacobian` forms these as a dense (N, 6 + D, 3) array, for checks and small sets.

The updates only ever need the motion *along a direction* ``n_i`` per point,
``a_ik = n_i . J_k(X_i)``, and sums over points of products of those. Each ``a_i`` is linear
in the 6-vector ``psi_i = [n_i, X_i x n_i]`` with a matrix that depends on the link only:

    a_i = B[l_i] @ psi_i,     B[l] of shape (6 + D, 6),

since ``(s x (X - P)) . n = s . (X x n) - (s x P) . n``. So the normal matrix
``sum_i w_i a_i a_i^T = sum_l B[l] (sum_{i on l} w_i psi_i psi_i^T) B[l]^T`` needs only
one 6 x 6 second moment per link: :class:`MotionBasis` computes it without forming the
(N, 6 + D) matrix, in time linear in N with no large matrix product (multi-threaded BLAS on
a busy machine turned a 2000 x 22 normal matrix into 10 ms).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import joint_axes_world
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.fitting.config import N_ROOT

__all__ = ["point_jacobian", "MotionBasis"]

try:  # the per-link moments as one compiled pass (numpy otherwise)
    from tracker_core.fitting import kernels as _kernels
except (ImportError, RuntimeError):  # pragma: no cover - no numba, or no writable cache dir
    _kernels = None

_EYE = np.eye(3)


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def point_jacobian(skeleton: Skeleton, dims: BodyDimensions, pose: Pose,
                   points_in_world: np.ndarray, link: np.ndarray) -> np.ndarray:
    """Dense motion of points fixed on their links per unit change of each entry of ``q``.

    Parameters
    ----------
    skeleton, dims, pose
    points_in_world : ndarray of shape (N, 3), metres
    link : ndarray of shape (N,), intp

    Returns
    -------
    J : ndarray of shape (N, 6 + D, 3), float64
        ``J[i, k]`` = dX_i / dq_k (metres per metre or per radian), world.
    """
    x = np.asarray(points_in_world, dtype=np.float64).reshape(-1, 3)
    axes, pivots = joint_axes_world(skeleton, dims, pose)
    jac = np.zeros((x.shape[0], N_ROOT + skeleton.n_dofs, 3))
    jac[:, 0:3, :] = _EYE
    jac[:, 3:6, :] = np.cross(_EYE[None], (x - pose.root_position)[:, None, :])
    moved = skeleton.below[skeleton.dof_joint][:, np.asarray(link, dtype=np.intp)].T   # (N, D)
    jac[:, N_ROOT:, :] = np.cross(axes[None], x[:, None, :] - pivots[None]) * moved[..., None]
    return jac


def _psi(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(N, 6) ``[n, X x n]``."""
    return np.concatenate([directions, np.cross(points, directions)], axis=1)


def cross_t(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``a x b`` of vectors stored one per column: (3, N) x (3, N) -> (3, N)."""
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


def link_sums_t(link: np.ndarray, rows: np.ndarray, n_links: int) -> np.ndarray:
    """Sum the columns of ``rows`` (K, N) per link -> (K, L).

    Each run of equal consecutive links is summed with one ``reduceat``, and the runs are
    added per link with one small matrix product; the contour points of one camera come
    link by link, so there are a few runs per link, not one per point.
    """
    k, n = rows.shape
    if n == 0:
        return np.zeros((k, n_links))
    link = np.asarray(link)
    change = np.flatnonzero(link[1:] != link[:-1])
    starts = np.empty(change.shape[0] + 1, dtype=np.intp)
    starts[0] = 0
    np.add(change, 1, out=starts[1:])
    runs = np.add.reduceat(rows, starts, axis=1)                                # (K, R)
    run_link = link[starts]
    if starts.shape[0] <= n_links and (np.diff(run_link) > 0).all():
        out = np.zeros((k, n_links))
        out[:, run_link] = runs
        return out
    onehot = np.zeros((starts.shape[0], n_links))
    onehot[np.arange(starts.shape[0]), run_link] = 1.0
    return runs @ onehot


@lru_cache(maxsize=64)
def _template(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose-independent parts of :class:`MotionBasis`: (L, 6 + D, 6) with the identity
    blocks of the root, ``moved`` (L, D) bool and as float (L, D, 1)."""
    moved = skeleton.below[skeleton.dof_joint].T.copy()                         # (L, D)
    b = np.zeros((skeleton.n_links, N_ROOT + skeleton.n_dofs, 6))
    b[:, 0:3, 0:3] = _EYE
    b[:, 3:6, 3:6] = _EYE
    mf = moved[:, :, None].astype(np.float64)
    for a in (b, moved, mf):
        a.setflags(write=False)
    return b, moved, mf


@dataclass(frozen=True, eq=False)
class MotionBasis:
    """The per-link matrices ``B`` of one person at one pose (see the module docstring).

    Attributes
    ----------
    basis : ndarray of shape (L, 6 + D, 6), float64
    moved : ndarray of shape (L, D), bool
        Which DOFs move each link.
    n_links, n_params : int
    root : ndarray of shape (3,), the root position, metres
    axes, pivots : ndarray of shape (D, 3)
        :func:`~tracker_core.body.kinematics.joint_axes_world` at the pose.
    """

    basis: np.ndarray
    moved: np.ndarray
    n_links: int
    n_params: int
    root: np.ndarray
    axes: np.ndarray
    pivots: np.ndarray

    @classmethod
    def at(cls, skeleton: Skeleton, dims: BodyDimensions, pose: Pose, *,
           axes_pivots: tuple[np.ndarray, np.ndarray] | None = None) -> MotionBasis:
        """The basis of ``skeleton`` with ``dims`` at ``pose``.

        ``axes_pivots``, keyword-only: ``joint_axes_world(skeleton, dims, pose)`` when the
        caller has it already (e.g. from
        :func:`~tracker_core.body.kinematics.forward_kinematics_with_axes`).
        """
        axes, pivots = axes_pivots if axes_pivots is not None else \
            joint_axes_world(skeleton, dims, pose)
        template, moved, mf = _template(skeleton)
        n_links, n_params = skeleton.n_links, N_ROOT + skeleton.n_dofs
        b = template.copy()
        root = np.array(pose.root_position, dtype=np.float64)
        b[:, 3:6, 0:3] = -_skew(root)
        sxp = cross_t(axes.T, pivots.T).T                                        # s x P
        np.multiply(mf, -sxp, out=b[:, N_ROOT:, 0:3])
        np.multiply(mf, axes, out=b[:, N_ROOT:, 3:6])
        return cls(b, moved, n_links, n_params, root, axes, pivots)

    # ----- per point --------------------------------------------------------------------
    def along(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """``a[i, k] = directions[i] . J_k(X_i)``, (N, 6 + D) (dense; for small N and tests)."""
        return np.einsum("nkj,nj->nk", self.basis[link], _psi(points, directions))

    def motion_along(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                     dq: np.ndarray) -> np.ndarray:
        """``directions[i] . (sum_k dq_k J_k(X_i))``: each point's motion under ``dq``, (N,)."""
        per_link = np.einsum("lkj,k->lj", self.basis, dq)                      # (L, 6)
        return np.einsum("nj,nj->n", per_link[link], _psi(points, directions))

    # ----- sums over points ---------------------------------------------------------------
    def _link_sums(self, link: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum ``values`` (N, ...) per link -> (L, ...)."""
        values = np.asarray(values)
        flat = values.reshape(len(link), int(np.prod(values.shape[1:], dtype=np.intp)))
        sums = link_sums_t(link, np.ascontiguousarray(flat.T), self.n_links)    # (K, L)
        return np.ascontiguousarray(sums.T).reshape((self.n_links,) + values.shape[1:])

    @property
    def _flat(self) -> np.ndarray:
        """(6 + D, 6 L): the per-link matrices side by side, ``[B_0 | B_1 | ...]``."""
        flat = self.__dict__.get("_flat_cache")
        if flat is None:
            flat = np.ascontiguousarray(self.basis.transpose(1, 0, 2)).reshape(self.n_params, -1)
            self.__dict__["_flat_cache"] = flat
        return flat

    def from_link_moments(self, second: np.ndarray, first: np.ndarray | None = None):
        """``sum_l B_l S_l B_l^T`` (6 + D, 6 + D) and, with ``first`` (L, 6),
        ``sum_l B_l s_l`` (6 + D,): the normal matrix and gradient from per-link moments
        ``S_l = sum_i w_i psi_i psi_i^T`` (``second``, (L, 6, 6)) and
        ``s_l = sum_i w_i r_i psi_i``."""
        bs = np.matmul(self.basis, second)                                        # (L, K, 6)
        flat_bs = np.ascontiguousarray(bs.transpose(1, 0, 2)).reshape(self.n_params, -1)
        H = flat_bs @ self._flat.T
        if first is None:
            return H
        return H, self._flat @ first.reshape(-1)

    def normal_equations(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                         weights: np.ndarray, residuals: np.ndarray):
        """``(normal_matrix(points, link, directions, weights),
        gradient(points, link, directions, weights * residuals))`` in one pass."""
        x_t, d_t = np.ascontiguousarray(points.T), np.ascontiguousarray(directions.T)
        second, first = link_moments_t(link, x_t, d_t, weights, residuals, self.n_links)
        return self.from_link_moments(second, first)

    def normal_matrix(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                      weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_i a_i^T``, (6 + D, 6 + D)."""
        x_t, d_t = np.ascontiguousarray(points.T), np.ascontiguousarray(directions.T)
        second, _ = link_moments_t(link, x_t, d_t, weights, None, self.n_links)
        return self.from_link_moments(second)

    def normal_diagonal(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                        weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_ik^2``, (6 + D,)."""
        x_t, d_t = np.ascontiguousarray(points.T), np.ascontiguousarray(directions.T)
        second, _ = link_moments_t(link, x_t, d_t, weights, None, self.n_links)
        return ((self.basis @ second) * self.basis).sum(axis=(0, 2))

    def gradient(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                 weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_i``, (6 + D,) (pass ``w_i r_i`` for a residual-weighted sum)."""
        first = self._link_sums(link, weights[:, None] * _psi(points, directions))
        return np.einsum("lkj,lj->k", self.basis, first)

    def squared_norms(self, points: np.ndarray, link: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i |J_k(X_i)|^2``, (6 + D,), from per-link moments of the points.

        ``|s x (X - P)|^2 = |X - P|^2 - (s . (X - P))^2`` summed over a link needs only
        ``sum w``, ``sum w X`` and ``sum w X X^T`` of its points.
        """
        x = np.asarray(points, dtype=np.float64)
        moments = self._link_sums(link, np.concatenate(
            [weights[:, None], weights[:, None] * x,
             (weights[:, None, None] * x[:, :, None] * x[:, None, :]).reshape(-1, 9)], axis=1))
        total_w, total_x, total_xx = moments[:, 0].sum(), moments[:, 1:4].sum(0), \
            moments[:, 4:].sum(0).reshape(3, 3)
        out = np.empty(self.n_params)
        out[0:3] = total_w
        root = self.root
        rr = np.diag(total_xx) - 2.0 * root * total_x + root * root * total_w   # sum w r_k^2
        out[3:6] = rr.sum() - rr
        mf = self.moved.astype(np.float64).T                                      # (D, L)
        c, b, a = mf @ moments[:, 0], mf @ moments[:, 1:4], (mf @ moments[:, 4:]).reshape(-1, 3, 3)
        s, p = self.axes, self.pivots
        dist2 = np.trace(a, axis1=1, axis2=2) - 2.0 * np.einsum("dc,dc->d", p, b) \
            + np.einsum("dc,dc->d", p, p) * c
        sp = np.einsum("dc,dc->d", s, p)
        along2 = np.einsum("di,dij,dj->d", s, a, s) - 2.0 * sp * np.einsum("dc,dc->d", s, b) \
            + sp * sp * c
        out[N_ROOT:] = np.maximum(dist2 - along2, 0.0)
        return out

    def support(self, link: np.ndarray) -> np.ndarray:
        """Number of points each entry of ``q`` moves, (6 + D,) intp."""
        return self.support_of_counts(np.bincount(link, minlength=self.n_links))

    def support_of_counts(self, counts: np.ndarray) -> np.ndarray:
        """:meth:`support` from the number of points on each link, (L,) -> (6 + D,) intp."""
        out = np.empty(self.n_params, dtype=np.intp)
        out[:N_ROOT] = counts.sum()
        out[N_ROOT:] = counts @ self.moved
        return out


# Upper triangle of a 6 x 6 second moment, and its mirror.
_IU, _JU = np.triu_indices(6)
_FULL = np.zeros((6, 6), dtype=np.intp)
_FULL[_IU, _JU] = np.arange(_IU.size)
_FULL[_JU, _IU] = np.arange(_IU.size)


def link_moments_t(link: np.ndarray, points_t: np.ndarray, directions_t: np.ndarray,
                   weights: np.ndarray, residuals: np.ndarray | None, n_links: int,
                   extra_t: np.ndarray | None = None):
    """Per-link moments of ``psi_i = [n_i, X_i x n_i]`` for :class:`MotionBasis`.

    Parameters
    ----------
    link : ndarray of shape (N,), intp
    points_t, directions_t : ndarray of shape (3, N)
        ``X_i`` and ``n_i`` one per column.
    weights : ndarray of shape (N,)
    residuals : ndarray of shape (N,) or None
    n_links : int
    extra_t : ndarray of shape (K, N), optional
        More rows to sum per link, unweighted.

    Returns
    -------
    second : ndarray of shape (L, 6, 6)
        ``sum_i w_i psi_i psi_i^T`` per link.
    first : ndarray of shape (L, 6) or None
        ``sum_i w_i r_i psi_i`` per link (None without ``residuals``).
    extra : ndarray of shape (K, L)
        Only when ``extra_t`` is given: its per-link sums.

    Each link's terms are added in row order (a compiled loop,
    :func:`~tracker_core.fitting.kernels.link_moments`, or ``numpy.add.at`` without numba:
    the same sums bit for bit).
    """
    if _kernels is not None and link.shape[0]:
        return _link_moments_compiled(link, points_t, directions_t, weights, residuals,
                                      n_links, extra_t)
    return _link_moments_numpy(link, points_t, directions_t, weights, residuals, n_links,
                               extra_t)


def _link_moments_compiled(link, points_t, directions_t, weights, residuals, n_links, extra_t):
    """:func:`link_moments_t` by :func:`~tracker_core.fitting.kernels.link_moments`."""
    f64 = np.float64
    has_r = residuals is not None
    extra = np.zeros((0, link.shape[0])) if extra_t is None else np.asarray(extra_t, f64)
    sums = _kernels.link_moments(np.asarray(link, np.intp), np.asarray(points_t, f64),
                                 np.asarray(directions_t, f64),
                                 np.broadcast_to(np.asarray(weights, f64), link.shape),
                                 np.asarray(residuals, f64) if has_r else np.zeros(0), has_r,
                                 extra, int(n_links))
    second = sums[:_IU.size].T[:, _FULL]                                          # (L, 6, 6)
    first = np.ascontiguousarray(sums[_IU.size:_IU.size + 6].T) if has_r else None
    if extra_t is not None:
        return second, first, sums[_IU.size + 6:]
    return second, first


def _link_moments_numpy(link, points_t, directions_t, weights, residuals, n_links, extra_t):
    """:func:`link_moments_t` by numpy (the reference of the compiled version)."""
    n = link.shape[0]
    n_first = 0 if residuals is None else 6
    n_extra = 0 if extra_t is None else extra_t.shape[0]
    psi = np.empty((6, n))
    psi[:3] = directions_t
    cross_t(points_t, directions_t, out=psi[3:])
    wpsi = psi * weights
    rows = np.empty((_IU.size + n_first + n_extra, n))
    k = 0
    for i in range(6):  # row i of the upper triangle: (w psi_i) psi_j, j >= i
        np.multiply(wpsi[i], psi[i:], out=rows[k:k + 6 - i])
        k += 6 - i
    if residuals is not None:
        np.multiply(wpsi, residuals, out=rows[_IU.size:_IU.size + 6])
    if extra_t is not None:
        rows[_IU.size + n_first:] = extra_t
    # Each link's rows added in row order from zero (the compiled code's sums, bit for bit).
    sums_l = np.zeros((n_links, rows.shape[0]))
    np.add.at(sums_l, link, rows.T)
    sums = sums_l.T                                                               # (K, L)
    second = sums[:_IU.size].T[:, _FULL]                                          # (L, 6, 6)
    first = np.ascontiguousarray(sums[_IU.size:_IU.size + 6].T) if residuals is not None else None
    if extra_t is not None:
        return second, first, sums[_IU.size + n_first:]
    return second, first
